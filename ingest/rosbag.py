"""ROS1 bags, ROS2 bags (sqlite3 or MCAP storage) and MCAP files (the ``rosbags`` package, no
ROS install): ``sensor_msgs/PointCloud2`` point clouds, one message per radar frame, as the TI
mmWave ROS driver publishes them (float32 fields x, y, z, intensity, velocity) and similar.
:mod:`ingest.columns` does the column map (which names point fields), units and geometry.

Reader options: ``topic`` (default: the first PointCloud2 topic of the bag) and ``time_source``:
``"auto"`` (default: ``header.stamp``, or the bag's record time for messages whose stamp is
zero), ``"header"`` or ``"record"``. Frame times are s since 1970-01-01 UTC (ROS time).

Default column map: ``x_m = "x"``, ``y_m = "y"``, ``z_m = "z"``, ``velocity_mps = "velocity"``
(also ``doppler``), ``intensity = "intensity"`` and ``snr_db = "snr"`` or, where the cloud has no
``snr`` field, ``snr_db = "intensity"`` (the TI driver publishes the detection's SNR in dB,
in 0.1 dB steps, as the point intensity); the attribute ``column_map`` states what was used.
Range, azimuth and elevation are derived from x, y, z (x forward, y left, z up).
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from ingest.columns import (
    ColumnOptions,
    ColumnTable,
    IngestWarning,
    open_log,
)
from radarlab.errors import InputError
from radarlab.waveform import Waveform

__all__ = ["ROSBAG_OPTIONS", "open_rosbag", "pointcloud2_array"]

ROSBAG_OPTIONS: dict[str, str] = {
    "topic": "PointCloud2 topic (default: the first one in the bag)",
    "time_source": "'auto' (header.stamp, record time where it is zero), 'header' or 'record'",
}
POINTCLOUD2 = "sensor_msgs/msg/PointCloud2"
#: PointField datatype codes -> numpy type characters.
_POINTFIELD_TYPES = {1: "i1", 2: "u1", 3: "i2", 4: "u2", 5: "i4", 6: "u4", 7: "f4", 8: "f8"}
_DEFAULTS = {"x_m": "x", "y_m": "y", "z_m": "z", "velocity_mps": "velocity", "intensity": "intensity"}


def pointcloud2_array(msg: Any) -> np.ndarray:
    """The points of a deserialized PointCloud2 message as a structured array (one field per
    scalar point field, in the message's byte order)."""
    order = ">" if msg.is_bigendian else "<"
    names, formats, offsets = [], [], []
    for f in msg.fields:
        if f.datatype not in _POINTFIELD_TYPES:
            raise ValueError(f"point field {f.name!r} has unknown datatype {f.datatype}")
        if f.count != 1:
            continue  # vector fields are not detection columns
        names.append(f.name)
        formats.append(order + _POINTFIELD_TYPES[f.datatype])
        offsets.append(f.offset)
    dtype = np.dtype({"names": names, "formats": formats, "offsets": offsets, "itemsize": msg.point_step})
    n_points = int(msg.height) * int(msg.width)
    data = np.asarray(msg.data, dtype=np.uint8)
    if msg.height > 1 and msg.row_step != msg.width * msg.point_step:
        rows = data[: msg.height * msg.row_step].reshape(msg.height, msg.row_step)[
            :, : msg.width * msg.point_step
        ]
        data = np.ascontiguousarray(rows).reshape(-1)
    return np.frombuffer(np.ascontiguousarray(data), dtype=dtype, count=n_points)


def _messages(reader: Any, conns: list[Any], topic: str, path: Path) -> Any:
    """``reader.messages(...)`` with errors raised while iterating (a damaged chunk, a cut
    index) turned into one :class:`InputError` line, as the bag's opening is."""
    it = iter(reader.messages(connections=conns))
    n = 0
    while True:
        try:
            item = next(it)
        except StopIteration:
            return
        except InputError:
            raise
        except Exception as err:  # rosbags raises its own errors for damaged chunks
            raise InputError(
                f"reading message {n} on {topic} failed ({type(err).__name__}: {err}): the bag is damaged",
                path=path,
                fix="reindex a ROS1 bag that was not closed ('rosbag reindex'), or re-record",
            ) from None
        n += 1
        yield item


def _read_one(path: Path, opts: ColumnOptions) -> ColumnTable:
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    time_source = opts.reader.get("time_source", "auto")
    if time_source not in ("auto", "header", "record"):
        raise InputError(
            f"option time_source must be 'auto', 'header' or 'record', got {time_source!r}", path=path
        )
    try:
        reader = AnyReader([path], default_typestore=get_typestore(Stores.LATEST))
        reader.open()
    except Exception as err:  # rosbags raises its own errors for unreadable or unindexed bags
        raise InputError(
            f"not a readable ROS bag / MCAP file ({type(err).__name__}: {err})",
            path=path,
            fix="reindex a ROS1 bag that was not closed ('rosbag reindex')",
        ) from None
    try:
        topics = {c.topic: c.msgtype for c in reader.connections}
        topic = opts.reader.get("topic")
        if topic is None:
            clouds = [c.topic for c in reader.connections if c.msgtype == POINTCLOUD2]
            if not clouds:
                raise InputError(
                    f"no {POINTCLOUD2} topic; the bag has: "
                    f"{', '.join(f'{t} ({m})' for t, m in topics.items()) or 'no topics'}",
                    path=path,
                    fix="record the radar's PointCloud2 topic, or name it with topic = ...",
                )
            topic = clouds[0]
            if len(set(clouds)) > 1:
                warnings.warn(
                    f"{path}: several PointCloud2 topics ({', '.join(dict.fromkeys(clouds))}); reading "
                    f"{topic}; choose another with topic = ... in [recording]",
                    IngestWarning,
                    stacklevel=4,
                )
        elif topic not in topics:
            raise InputError(
                f"no topic {topic!r}; the bag has: {', '.join(f'{t} ({m})' for t, m in topics.items())}",
                path=path,
            )
        elif topics[topic] != POINTCLOUD2:
            raise InputError(f"topic {topic!r} carries {topics[topic]}, not {POINTCLOUD2}", path=path)
        conns = [c for c in reader.connections if c.topic == topic]
        clouds_per_msg: list[np.ndarray] = []
        record_ns: list[int] = []
        header_ns: list[int] = []
        dtype = None
        for conn, timestamp, raw in _messages(reader, conns, topic, path):
            try:
                msg = reader.deserialize(raw, conn.msgtype)
            except Exception as err:  # rosbags' deserializers raise many kinds on damaged bytes
                raise InputError(
                    f"message {len(clouds_per_msg)} on {topic} cannot be decoded ({type(err).__name__}: "
                    f"{err}): the bag is damaged",
                    path=path,
                ) from None
            try:
                points = pointcloud2_array(msg)
            except (ValueError, TypeError, AttributeError) as err:
                raise InputError(
                    f"message {len(clouds_per_msg)} on {topic}: malformed PointCloud2 ({err})", path=path
                ) from None
            if dtype is None:
                dtype = points.dtype
            elif points.dtype != dtype:
                raise InputError(
                    f"message {len(clouds_per_msg)} on {topic} has point fields "
                    f"{points.dtype.names}, the first had {dtype.names}",
                    path=path,
                )
            clouds_per_msg.append(points)
            record_ns.append(int(timestamp))
            header_ns.append(int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec))
    finally:
        reader.close()
    n_frames = len(clouds_per_msg)
    rec = np.asarray(record_ns, dtype=np.int64)
    hdr = np.asarray(header_ns, dtype=np.int64)
    zero = hdr == 0
    if time_source == "record":
        ns, source = rec, "bag record time"
    elif time_source == "header":
        if zero.any():
            raise InputError(
                f"{int(zero.sum())} of {n_frames} messages on {topic} have a zero header.stamp",
                path=path,
                fix="use time_source = 'auto' or 'record'",
            )
        ns, source = hdr, "header.stamp"
    elif zero.all():
        ns, source = rec, "bag record time (header.stamp is zero in every message)"
    else:
        ns = np.where(zero, rec, hdr)
        source = "header.stamp" + (
            f" (bag record time in {int(zero.sum())} messages whose stamp is zero)" if zero.any() else ""
        )
    points = np.concatenate(clouds_per_msg) if clouds_per_msg else np.zeros(0, dtype or np.float32)
    names = list(points.dtype.names or ())
    columns = {n: points[n] for n in names}
    row_frame = np.repeat(np.arange(n_frames), [c.shape[0] for c in clouds_per_msg])
    defaults = dict(_DEFAULTS)
    if "velocity" not in names and "doppler" in names:
        defaults["velocity_mps"] = "doppler"
    defaults["snr_db"] = "snr" if "snr" in names else "intensity"
    table = ColumnTable(
        columns,
        row_frame=row_frame,
        frame_time_s=ns.astype(np.float64) * 1e-9,
        n_frames=n_frames,
        time_source=source,
        attrs={
            "ros_topic": topic,
            "ros_msgtype": POINTCLOUD2,
            "time_reference": "seconds since 1970-01-01 UTC",
            "point_fields": names,
        },
        defaults=defaults,
    )
    return table


def open_rosbag(
    paths: list[Path],
    *,
    waveform: Waveform | None = None,
    config: Path | None = None,
    options: Mapping[str, Any] | None = None,
    partial: bool = False,
) -> xr.Dataset:
    """Open ROS bag(s) / MCAP file(s) (in the order of ``paths``; a ROS2 bag is its folder or
    its .db3/.mcap file) as a detection dataset, one frame per PointCloud2 message (empty clouds
    are frames without detections). ``config`` and ``partial`` do not apply."""
    return open_log(
        paths,
        options,
        reader_options=ROSBAG_OPTIONS,
        read_one=_read_one,
        format="rosbag",
        waveform=waveform,
        folders=True,
    )
