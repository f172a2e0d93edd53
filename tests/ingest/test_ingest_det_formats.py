"""Round trips of every detection-log format: a known detection list written by the format's own
library (pandas, h5py, asammdf, rosbags writers, scipy.io.savemat, h5py v7.3-style), read back by
radarlab's opener, compared value by value; plus the format-specific bad inputs."""

from __future__ import annotations

import warnings
from pathlib import Path

import h5py
import numpy as np
import pandas as pd
import pytest

from ingest.csvlog import open_csv
from ingest.formats import get_opener
from ingest.h5table import open_h5table
from ingest.matlog import open_mat
from ingest.mdf4 import open_mdf4
from ingest.rosbag import open_rosbag
from radarlab.datasets import validate_detections
from radarlab.errors import InputError

#: detections per frame of the reference log; frame 3 has none
COUNTS = [3, 1, 4, 0, 2, 5]
FRAME_TIME_S = 0.05 * np.arange(len(COUNTS)) + 1.0
N_SLOTS = 6


@pytest.fixture(scope="module")
def truth() -> pd.DataFrame:
    """The reference detections in dataset units."""
    rng = np.random.default_rng(7)
    n = sum(COUNTS)
    frame = np.repeat(np.arange(len(COUNTS)), COUNTS)
    return pd.DataFrame(
        {
            "frame": frame,
            "time_s": FRAME_TIME_S[frame],
            "range_m": rng.uniform(1.0, 60.0, n),
            "azimuth_deg": rng.uniform(-60.0, 60.0, n),
            "velocity_mps": rng.uniform(-20.0, 20.0, n),
            "snr_db": rng.uniform(8.0, 40.0, n),
        }
    )


COLS = {"range_m": "rng", "azimuth_deg": "az", "velocity_mps": "vel", "snr_db": "snr", "time_s": "t"}


def _in_file_units(df: pd.DataFrame) -> dict[str, np.ndarray]:
    """The columns as a test bench would log them: rad, km/h, linear SNR."""
    return {
        "frame": df["frame"].to_numpy(),
        "t": df["time_s"].to_numpy(),
        "rng": df["range_m"].to_numpy(),
        "az": np.radians(df["azimuth_deg"].to_numpy()),
        "vel": df["velocity_mps"].to_numpy() * 3.6,
        "snr": 10 ** (df["snr_db"].to_numpy() / 10),
    }


FILE_UNITS = {"azimuth_deg": "rad", "velocity_mps": "km/h", "snr_db": "linear"}


def _check(
    ds, df: pd.DataFrame, *, all_frames: bool, rtol: float = 1e-9, fmt: str, empty_time_known: bool = True
) -> None:
    """``ds`` holds ``df``; ``all_frames``: also the empty frame 3, whose time is NaN unless the
    container states it."""
    validate_detections(ds)
    assert ds.attrs["format"] == fmt and ds.attrs["source"] == "recording" and ds.attrs["radar"] == "B"
    for name in ("range_m", "azimuth_deg", "velocity_mps", "snr_db"):
        np.testing.assert_allclose(ds[name].values, df[name].to_numpy(), rtol=rtol, atol=1e-5, err_msg=name)
    np.testing.assert_array_equal(ds["detection_frame"].values, df["frame"].to_numpy())
    counts = np.asarray(COUNTS) if all_frames else np.asarray([c for c in COUNTS if c])
    np.testing.assert_array_equal(ds["n_detections"].values, counts)
    times = FRAME_TIME_S.copy() if all_frames else FRAME_TIME_S[np.asarray(COUNTS) > 0]
    if all_frames and not empty_time_known:
        times[3] = np.nan
    np.testing.assert_allclose(ds["frame_time_s"].values, times, rtol=1e-12)
    # derived cartesian coordinates agree with the polar ones
    np.testing.assert_allclose(np.hypot(ds["x_m"], ds["y_m"]), ds["range_m"], rtol=1e-6)


# ----------------------------------------------------------------------------------------- CSV


@pytest.mark.parametrize("suffix,sep", [(".csv", ","), (".tsv", "\t")])
def test_csv_round_trip(tmp_path, truth, suffix, sep):
    path = tmp_path / f"log{suffix}"
    pd.DataFrame(_in_file_units(truth)).to_csv(path, sep=sep, index=False)
    ds = open_csv(
        [path], options={"columns": COLS, "units": FILE_UNITS, "frame_column": "frame", "all_frames": True}
    )
    _check(ds, truth, all_frames=True, fmt="csv", empty_time_known=False)
    assert ds.attrs["frame_recovery"] == "column"


def test_csv_pyarrow_engine_and_split_files(tmp_path, truth):
    cols = _in_file_units(truth)
    half = 5
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    pd.DataFrame(cols).iloc[:half].to_csv(a, index=False)
    pd.DataFrame(cols).iloc[half:].to_csv(b, index=False)
    ds = open_csv([a, b], options={"columns": COLS, "units": FILE_UNITS, "engine": "pyarrow"})
    _check(ds, truth, all_frames=False, fmt="csv")
    assert ds.attrs["source_files"] == [str(a), str(b)]


def test_csv_malformed_line_error_and_partial(tmp_path, truth):
    path = tmp_path / "cut.csv"
    pd.DataFrame(_in_file_units(truth)).to_csv(path, index=False)
    with open(path, "a") as f:
        f.write("5,1.25,3.0,0.1,2.0,100,7,8,9\n")  # a line with too many fields
    opts = {"columns": COLS, "units": FILE_UNITS}
    with pytest.raises(InputError, match="malformed line.*partial=True"):
        open_csv([path], options=opts)
    with pytest.warns(UserWarning, match="skipped 1 malformed line"):
        ds = open_csv([path], options=opts, partial=True)
    assert ds.sizes["detection"] == len(truth)


def test_csv_empty_file_header_only_and_bad_engine(tmp_path):
    path = tmp_path / "empty.csv"
    path.write_text("")
    with pytest.raises(InputError, match="empty"):
        open_csv([path])
    header = tmp_path / "header.csv"
    header.write_text("frame,time_s,range_m,azimuth_deg,velocity_mps,snr_db\n")
    ds = open_csv([header])
    assert ds.sizes == {"detection": 0, "frame": 0}
    with pytest.raises(InputError, match="option engine must be 'c' or 'pyarrow'"):
        open_csv([header], options={"engine": "python"})


# ---------------------------------------------------------------------------------------- HDF5


def test_h5_compound_round_trip(tmp_path, truth):
    cols = _in_file_units(truth)
    table = np.zeros(len(truth), dtype=[(k, "<f8") for k in cols])
    for k, v in cols.items():
        table[k] = v
    path = tmp_path / "log.h5"
    with h5py.File(path, "w") as f:
        f.create_dataset("radar/detections", data=table)
        f["radar"].attrs["note"] = "not a column"
    ds = open_h5table([path], options={"columns": COLS, "units": FILE_UNITS, "frame_column": "frame"})
    _check(ds, truth, all_frames=False, fmt="h5table")
    assert ds.attrs["hdf5_table"] == "/radar/detections"


def test_h5_column_datasets_with_unit_attributes(tmp_path, truth):
    cols = _in_file_units(truth)
    path = tmp_path / "cols.h5"
    with h5py.File(path, "w") as f:
        g = f.create_group("log")
        for k, v in cols.items():
            g[k] = v
        g["az"].attrs["units"] = "rad"  # declared by the file: no units option needed
        g["vel"].attrs["units"] = b"km/h"
    ds = open_h5table(
        [path], options={"columns": COLS, "units": {"snr_db": "linear"}, "frame_column": "frame"}
    )
    _check(ds, truth, all_frames=False, fmt="h5table")


def test_h5_table_choice(tmp_path, truth):
    path = tmp_path / "two.h5"
    with h5py.File(path, "w") as f:
        for name in ("a", "b"):
            f[f"{name}/rng"] = np.ones(3)
    with pytest.raises(InputError, match=r"2 candidate detection tables .*: /a, /b"):
        open_h5table([path])
    with pytest.raises(InputError, match="no dataset or group '/c'"):
        open_h5table([path], options={"table": "/c"})
    bad = tmp_path / "not.h5"
    bad.write_bytes(b"plain text, not HDF5")
    with pytest.raises(InputError, match="not an HDF5 file"):
        open_h5table([bad])


def test_h5_registry_name():
    assert get_opener("h5table") is open_h5table


# ---------------------------------------------------------------------------------------- MDF4


def _frames_matrix(truth: pd.DataFrame, name: str, scale=lambda v: v) -> np.ndarray:
    """(frame, slot) values, unused slots NaN."""
    out = np.full((len(COUNTS), N_SLOTS), np.nan)
    for f, grp in truth.groupby("frame"):
        out[f, : len(grp)] = scale(grp[name].to_numpy())
    return out


MDF_QUANTITIES = {
    "range": ("range_m", "m", lambda v: v),
    "azimuth": ("azimuth_deg", "rad", np.radians),
    "velocity": ("velocity_mps", "km/h", lambda v: v * 3.6),
    "snr": ("snr_db", "dB", lambda v: v),
}
MDF_COLS = {v[0]: k for k, v in MDF_QUANTITIES.items()}


def test_mdf4_array_signals_with_count(tmp_path, truth):
    from asammdf import MDF, Signal

    sigs = []
    for name, (col, unit, scale) in MDF_QUANTITIES.items():
        samples = np.zeros(len(COUNTS), dtype=[(name, "<f8", (N_SLOTS,))])
        samples[name] = np.nan_to_num(_frames_matrix(truth, col, scale), nan=0.0)  # zero-padded slots
        sigs.append(Signal(samples, FRAME_TIME_S, name=name, unit=unit))
    sigs.append(Signal(np.asarray(COUNTS, dtype=np.uint8), FRAME_TIME_S, name="n_detections"))
    mdf = MDF(version="4.10")
    mdf.append(sigs)
    path = tmp_path / "array.mf4"
    mdf.save(path, overwrite=True)
    ds = open_mdf4([path], options={"columns": MDF_COLS})
    _check(ds, truth, all_frames=True, fmt="mdf4")
    assert ds.attrs["mdf_layout"] == "array" and ds.attrs["mdf_count_signal"] == "n_detections"


def test_mdf4_slot_signals_without_count(tmp_path, truth):
    from asammdf import MDF, Signal

    sigs = []
    for name, (col, unit, scale) in MDF_QUANTITIES.items():
        mat = _frames_matrix(truth, col, scale)  # unused slots NaN
        sigs += [Signal(mat[:, k], FRAME_TIME_S, name=f"{name}_{k}", unit=unit) for k in range(N_SLOTS)]
    mdf = MDF(version="4.10")
    mdf.append(sigs)
    path = tmp_path / "slots.mf4"
    mdf.save(path, overwrite=True)
    ds = open_mdf4([path], options={"columns": MDF_COLS})
    _check(ds, truth, all_frames=True, fmt="mdf4")
    assert ds.attrs["mdf_layout"] == "slots"


def test_mdf4_flat_layout_and_bad_count(tmp_path, truth):
    from asammdf import MDF, Signal

    t = truth["time_s"].to_numpy()
    sigs = [Signal(truth["frame"].to_numpy().astype(np.uint32), t, name="frame_counter")]
    sigs += [
        Signal(scale(truth[col].to_numpy()), t, name=name, unit=unit)
        for name, (col, unit, scale) in MDF_QUANTITIES.items()
    ]
    mdf = MDF(version="4.10")
    mdf.append(sigs)
    path = tmp_path / "flat.mf4"
    mdf.save(path, overwrite=True)
    ds = open_mdf4([path], options={"columns": MDF_COLS, "frame_column": "frame_counter"})
    _check(ds, truth, all_frames=False, fmt="mdf4")
    with pytest.raises(InputError, match="count_signal 'nope' is not in the file"):
        open_mdf4([path], options={"columns": MDF_COLS, "layout": "slots", "count_signal": "nope"})
    bad = tmp_path / "bad.mf4"
    bad.write_bytes(b"\0" * 64)
    with pytest.raises(InputError, match="not a readable MDF file"):
        open_mdf4([bad])


def test_mdf4_missing_signal_names_the_signals(tmp_path, truth):
    from asammdf import MDF, Signal

    mdf = MDF(version="4.10")
    mdf.append(
        [Signal(np.ones(3), np.arange(3.0), name="range_0"), Signal(np.ones(3), np.arange(3.0), name="snr_0")]
    )
    path = tmp_path / "few.mf4"
    mdf.save(path, overwrite=True)
    with pytest.raises(
        InputError, match=r"missing column\(s\): .*velocity_mps.*The file has: 'range', 'snr'"
    ):
        open_mdf4([path], options={"columns": {"snr_db": "snr", "range_m": "range"}})


def test_mdf4_signal_in_two_groups_is_one_clear_error(tmp_path):
    from asammdf import MDF, Signal

    t = np.arange(3.0)
    mdf = MDF(version="4.10")
    mdf.append([Signal(np.ones(3), t, name=n) for n in ("range", "az", "v", "snr", "frame")])
    mdf.append([Signal(np.ones(3), t, name="range")])
    path = tmp_path / "dup.mf4"
    mdf.save(path, overwrite=True)
    with pytest.raises(InputError, match='cannot read signals .*Multiple occurrences for channel "range"'):
        open_mdf4(
            [path],
            options={
                "columns": {"range_m": "range", "azimuth_deg": "az", "velocity_mps": "v", "snr_db": "snr"}
            },
        )


# ------------------------------------------------------------------------------------ ROS bags

FIELDS = ("x", "y", "z", "intensity", "velocity")


def _clouds(truth: pd.DataFrame) -> list[np.ndarray]:
    """One structured point array (TI driver layout, point_step 32) per frame."""
    dtype = np.dtype(
        {"names": list(FIELDS), "formats": ["<f4"] * 5, "offsets": [0, 4, 8, 16, 20], "itemsize": 32}
    )
    out = []
    for f in range(len(COUNTS)):
        grp = truth[truth["frame"] == f]
        r, az = grp["range_m"].to_numpy(), np.radians(grp["azimuth_deg"].to_numpy())
        el = np.radians(5.0)
        pts = np.zeros(len(grp), dtype)
        pts["x"], pts["y"], pts["z"] = (
            r * np.cos(el) * np.cos(az),
            r * np.cos(el) * np.sin(az),
            r * np.sin(el),
        )
        pts["intensity"], pts["velocity"] = grp["snr_db"].to_numpy(), grp["velocity_mps"].to_numpy()
        out.append(pts)
    return out


def _clouds_one_point() -> np.ndarray:
    dtype = np.dtype(
        {"names": list(FIELDS), "formats": ["<f4"] * 5, "offsets": [0, 4, 8, 16, 20], "itemsize": 32}
    )
    return np.ones(1, dtype)


def _pointcloud2(typestore, pts: np.ndarray, stamp_ns: int, ros1: bool):
    t = typestore.types
    field_cls = t["sensor_msgs/msg/PointField"]
    fields = [field_cls(name=n, offset=o, datatype=7, count=1) for n, o in zip(FIELDS, (0, 4, 8, 16, 20))]
    stamp = t["builtin_interfaces/msg/Time"](sec=stamp_ns // 1_000_000_000, nanosec=stamp_ns % 1_000_000_000)
    header = (
        t["std_msgs/msg/Header"](seq=0, stamp=stamp, frame_id="radar")
        if ros1
        else t["std_msgs/msg/Header"](stamp=stamp, frame_id="radar")
    )
    data = np.frombuffer(pts.tobytes(), dtype=np.uint8)
    return t["sensor_msgs/msg/PointCloud2"](
        header=header,
        height=1,
        width=len(pts),
        fields=fields,
        is_bigendian=False,
        point_step=32,
        row_step=32 * len(pts),
        data=data,
        is_dense=True,
    )


RECORD_NS = (1_700_000_000.0 + FRAME_TIME_S) * 1e9


def test_ros1_bag_round_trip_record_time(tmp_path, truth):
    from rosbags.rosbag1 import Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS1_NOETIC)
    path = tmp_path / "radar.bag"
    with Writer(path) as w:
        imu = w.add_connection("/imu", "std_msgs/msg/Header", typestore=ts)
        conn = w.add_connection("/radar/points", "sensor_msgs/msg/PointCloud2", typestore=ts)
        other = w.add_connection("/radar2/points", "sensor_msgs/msg/PointCloud2", typestore=ts)
        w.write(
            other,
            int(RECORD_NS[0]),
            ts.serialize_ros1(_pointcloud2(ts, _clouds_one_point(), 0, True), "sensor_msgs/msg/PointCloud2"),
        )
        for pts, rec in zip(_clouds(truth), RECORD_NS):
            w.write(
                imu,
                int(rec) - 1000,
                ts.serialize_ros1(
                    ts.types["std_msgs/msg/Header"](
                        seq=0, stamp=ts.types["builtin_interfaces/msg/Time"](sec=0, nanosec=0), frame_id=""
                    ),
                    "std_msgs/msg/Header",
                ),
            )
            w.write(
                conn,
                int(rec),
                ts.serialize_ros1(_pointcloud2(ts, pts, 0, True), "sensor_msgs/msg/PointCloud2"),
            )
    with pytest.warns(UserWarning, match="several PointCloud2 topics .*reading /radar/points"):
        ds = open_rosbag([path])
    assert open_rosbag([path], options={"topic": "/radar2/points"}).sizes["frame"] == 1
    expect = truth.assign(time_s=truth["time_s"] + 1_700_000_000.0)
    _check_ros(ds, expect, rtol=2e-6)
    assert ds.attrs["time_source"].startswith("bag record time")
    assert ds.attrs["ros_topic"] == "/radar/points"
    np.testing.assert_allclose(ds["frame_time_s"].values, RECORD_NS * 1e-9, rtol=0, atol=1e-6)
    with pytest.raises(InputError, match="zero header.stamp"):
        open_rosbag([path], options={"time_source": "header", "topic": "/radar/points"})
    with pytest.raises(InputError, match=r"topic '/imu' carries std_msgs/msg/Header"):
        open_rosbag([path], options={"topic": "/imu"})
    with pytest.raises(InputError, match="no topic '/none'; the bag has: /imu"):
        open_rosbag([path], options={"topic": "/none"})


def _check_ros(ds, truth: pd.DataFrame, rtol: float) -> None:
    validate_detections(ds)
    assert ds.attrs["format"] == "rosbag"
    np.testing.assert_array_equal(ds["n_detections"].values, COUNTS)  # the empty frame is kept
    np.testing.assert_allclose(ds["range_m"].values, truth["range_m"], rtol=rtol)
    np.testing.assert_allclose(ds["azimuth_deg"].values, truth["azimuth_deg"], rtol=0, atol=1e-4)
    np.testing.assert_allclose(ds["elevation_deg"].values, 5.0, atol=1e-4)
    np.testing.assert_allclose(ds["velocity_mps"].values, truth["velocity_mps"], rtol=rtol)
    np.testing.assert_allclose(ds["snr_db"].values, truth["snr_db"], rtol=rtol)
    np.testing.assert_allclose(ds["intensity"].values, truth["snr_db"], rtol=rtol)
    assert {"x_m", "y_m", "z_m"} <= set(ds.data_vars)


@pytest.mark.parametrize("storage", ["sqlite3", "mcap"])
def test_ros2_bag_round_trip_header_time(tmp_path, truth, storage):
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    path = tmp_path / f"bag_{storage}"
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    header_ns = (1_600_000_000.0 + FRAME_TIME_S) * 1e9
    with Writer(path, version=9, storage_plugin=plugin) as w:
        conn = w.add_connection("/ti_mmwave/radar_scan_pcl", "sensor_msgs/msg/PointCloud2", typestore=ts)
        for pts, rec, hdr in zip(_clouds(truth), RECORD_NS, header_ns):
            w.write(
                conn,
                int(rec),
                ts.serialize_cdr(_pointcloud2(ts, pts, int(hdr), False), "sensor_msgs/msg/PointCloud2"),
            )
    ds = open_rosbag([path])
    _check_ros(ds, truth, rtol=2e-6)
    assert ds.attrs["time_source"] == "header.stamp"
    np.testing.assert_allclose(ds["frame_time_s"].values, header_ns * 1e-9, rtol=0, atol=1e-6)
    rec = open_rosbag([path], options={"time_source": "record", "time_origin": "first"})
    np.testing.assert_allclose(rec["frame_time_s"].values, FRAME_TIME_S - FRAME_TIME_S[0], atol=1e-6)
    if storage == "mcap":  # a bare .mcap file opens as well
        mcap = next(path.glob("*.mcap"))
        np.testing.assert_array_equal(open_rosbag([mcap])["n_detections"].values, COUNTS)


def test_rosbag_without_pointcloud(tmp_path):
    from rosbags.rosbag1 import Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS1_NOETIC)
    path = tmp_path / "imu.bag"
    with Writer(path) as w:
        conn = w.add_connection("/imu", "std_msgs/msg/Header", typestore=ts)
        w.write(
            conn,
            1,
            ts.serialize_ros1(
                ts.types["std_msgs/msg/Header"](
                    seq=0, stamp=ts.types["builtin_interfaces/msg/Time"](sec=0, nanosec=0), frame_id=""
                ),
                "std_msgs/msg/Header",
            ),
        )
    with pytest.raises(InputError, match=r"no sensor_msgs/msg/PointCloud2 topic; the bag has: /imu"):
        open_rosbag([path])
    short = tmp_path / "short.bag"
    pts = _clouds_one_point()
    msg = _pointcloud2(ts, pts, 0, True)
    msg.width = 5  # claims 5 points, carries 1
    with Writer(short) as w:
        conn = w.add_connection("/radar", "sensor_msgs/msg/PointCloud2", typestore=ts)
        w.write(conn, 1, ts.serialize_ros1(msg, "sensor_msgs/msg/PointCloud2"))
    with pytest.raises(InputError, match="message 0 on /radar: malformed PointCloud2"):
        open_rosbag([short])
    junk = tmp_path / "junk.bag"
    junk.write_bytes(b"#ROSBAG V2.0\n" + b"\0" * 20)
    with pytest.raises(InputError, match="not a readable ROS bag"):
        open_rosbag([junk])


# ------------------------------------------------------------------------------------- MATLAB


def test_mat_v5_column_arrays_and_struct(tmp_path, truth):
    from scipy.io import savemat

    cols = _in_file_units(truth)
    path = tmp_path / "cols.mat"
    savemat(path, {k: v.reshape(-1, 1) for k, v in cols.items()})  # N x 1 column vectors
    opts = {"columns": COLS, "units": FILE_UNITS, "frame_column": "frame"}
    ds = open_mat([path], options=opts)
    _check(ds, truth, all_frames=False, fmt="mat")
    assert ds.attrs["mat_variable"] == "(top-level vectors)"
    path2 = tmp_path / "struct.mat"
    savemat(path2, {"dets": cols, "other": np.arange(3)})
    ds2 = open_mat([path2], options=opts)
    _check(ds2, truth, all_frames=False, fmt="mat")
    assert ds2.attrs["mat_variable"] == "dets"


def test_mat_v5_struct_arrays(tmp_path, truth):
    from scipy.io import savemat

    cols = _in_file_units(truth)
    per_det = np.zeros(len(truth), dtype=[(k, "O") for k in cols])
    for i in range(len(truth)):
        per_det[i] = tuple(cols[k][i] for k in cols)
    path = tmp_path / "dets.mat"
    savemat(path, {"dets": per_det})
    ds = open_mat([path], options={"columns": COLS, "units": FILE_UNITS, "frame_column": "frame"})
    _check(ds, truth, all_frames=False, fmt="mat")
    # one element per frame, vectors inside, a per-frame time stamp; frame 3 is empty
    names = ["rng", "az", "vel", "snr"]
    per_frame = np.zeros(len(COUNTS), dtype=[(k, "O") for k in [*names, "t"]])
    frame = cols["frame"]
    for f in range(len(COUNTS)):
        per_frame[f] = (*[cols[k][frame == f] for k in names], FRAME_TIME_S[f])
    path2 = tmp_path / "frames.mat"
    savemat(path2, {"scans": per_frame})
    ds2 = open_mat([path2], options={"columns": COLS, "units": FILE_UNITS})
    _check(ds2, truth, all_frames=True, fmt="mat")
    assert ds2.attrs["frame_recovery"] == "container"


def _write_v73(path: Path, variables: dict) -> None:
    """A MATLAB 7.3 file as MATLAB lays it out: HDF5 with a 512-byte user block, column vectors
    stored transposed (1 x N), structs as groups, struct arrays as groups of reference datasets."""
    with h5py.File(path, "w", userblock_size=512) as f:
        for name, value in variables.items():
            if isinstance(value, dict):
                g = f.create_group(name)
                g.attrs["MATLAB_class"] = np.bytes_("struct")
                for k, v in value.items():
                    g[k] = np.asarray(v, dtype=np.float64).reshape(1, -1)
                    g[k].attrs["MATLAB_class"] = np.bytes_("double")
            elif isinstance(value, list):  # struct array: each field a (N, 1) array of references
                g = f.create_group(name)
                g.attrs["MATLAB_class"] = np.bytes_("struct")
                refs_group = f.require_group("#refs#")
                for k in value[0]:
                    refs = []
                    for i, element in enumerate(value):
                        d = refs_group.create_dataset(
                            f"{name}_{k}_{i}", data=np.asarray(element[k], float).reshape(1, -1)
                        )
                        d.attrs["MATLAB_class"] = np.bytes_("double")
                        refs.append(d.ref)
                    g.create_dataset(k, data=np.array(refs, dtype=h5py.ref_dtype).reshape(-1, 1))
            else:
                f[name] = np.asarray(value, dtype=np.float64).reshape(1, -1)
                f[name].attrs["MATLAB_class"] = np.bytes_("double")
    with open(path, "r+b") as fh:
        fh.write(
            b"MATLAB 7.3 MAT-file, Platform: GLNXA64, Created on: Sun Dec 13 00:00:00 2026 HDF5 schema 1.00 ."
        )


def test_mat_v73_columns_struct_and_struct_array(tmp_path, truth):
    cols = _in_file_units(truth)
    opts = {"columns": COLS, "units": FILE_UNITS, "frame_column": "frame"}
    p1 = tmp_path / "v73cols.mat"
    _write_v73(p1, cols)
    _check(open_mat([p1], options=opts), truth, all_frames=False, fmt="mat")
    p2 = tmp_path / "v73struct.mat"
    _write_v73(p2, {"dets": cols})
    ds2 = open_mat([p2], options=opts)
    _check(ds2, truth, all_frames=False, fmt="mat")
    assert ds2.attrs["mat_version"] == "7.3"
    p3 = tmp_path / "v73frames.mat"
    frame = cols["frame"]
    scans = [
        {**{k: cols[k][frame == f] for k in ("rng", "az", "vel", "snr")}, "t": FRAME_TIME_S[f]}
        for f in range(len(COUNTS))
    ]
    _write_v73(p3, {"scans": scans})
    ds3 = open_mat([p3], options={"columns": COLS, "units": FILE_UNITS})
    _check(ds3, truth, all_frames=True, fmt="mat")


def test_mat_variable_choice_and_bad_file(tmp_path, truth):
    from scipy.io import savemat

    path = tmp_path / "two.mat"
    savemat(path, {"a": {"rng": np.ones(2)}, "b": {"rng": np.ones(2)}})
    with pytest.raises(InputError, match="several struct variables: a, b"):
        open_mat([path])
    with pytest.raises(InputError, match="no variable 'c'; the file has: a, b"):
        open_mat([path], options={"variable": "c"})
    bad = tmp_path / "bad.mat"
    bad.write_bytes(b"not a mat file at all" * 10)
    with pytest.raises(InputError, match="not a readable MATLAB file"):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            open_mat([bad])
