"""One entry point for every recording: ``open_recording(path)`` opens a raw file, one of
radarlab's own files or a whole session, and returns a dataset of radarlab's data model."""

from __future__ import annotations

import re
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from ingest.formats import FORMATS, get_opener, guess_format
from ingest.manifest import apply_activation, is_session, load_session
from radarlab.datasets import is_adc, validate_adc, validate_detections, validate_maps
from radarlab.errors import InputError
from radarlab.session import Session
from radarlab.waveform import Waveform

__all__ = [
    "check_layout",
    "check_manifest",
    "open_recording",
    "open_session",
    "recording_frames",
]

#: formats holding radarlab's own files, whose ``radar`` attribute is kept as written
_OWN_FORMATS = ("netcdf", "hdf5")


def check_layout(ds: xr.Dataset, stated: Waveform | None, source: str | Path | None) -> None:
    """Raise :class:`InputError` with the fix where the chirps and channels of an ADC dataset
    are not what the stated waveform (a configuration file or ``[waveform]``, named by
    ``source``) describes: ``n_chirps`` chirps of ``n_rx`` channels, or a TDM-MIMO cube of
    ``n_chirps / n_tx`` loops of ``n_tx * n_rx`` virtual channels."""
    if stated is None or not is_adc(ds):
        return
    n_chirp, n_channel = int(ds.sizes["chirp"]), int(ds.sizes["channel"])
    n, t, r = int(stated.n_chirps), int(stated.n_tx), int(stated.n_rx)
    loops = n // t if t else n
    if (n_chirp == n and n_channel == r) or (t > 1 and n_chirp == loops and n_channel == t * r):
        return
    if n_channel % r == 0 and n_channel // r > 1:
        tx = n_channel // r
        fix = f"n_chirps = {n_chirp * tx}, n_tx = {tx}, n_rx = {r}"
    else:
        fix = f"n_chirps = {n_chirp}, n_tx = 1, n_rx = {n_channel}"
    where = Path(source).name if source else "the stated waveform"
    raise InputError(
        f"{where} describes {n} chirps = {loops} loops x {t} TX, {r} RX; "
        f"the data have {n_chirp} chirps x {n_channel} channels",
        path=ds.attrs.get("source_files", [""])[0] or None,
        fix=f"use this recording's configuration, or a [waveform] with {fix}",
    )


#: a command-line option named in a reader's error -> the same for the Python API
_API_NAMES = {"--partial": "partial=True", "--config": "config=", "--format": "format="}
_SESSION_NAMES = {"--partial": "[recording] partial = true", "--config": "[recording] waveform_file"}


def _reword(err: InputError, *, session: bool) -> InputError:
    """The error with every command-line option it names followed by the keyword argument of
    :func:`open_recording` (or, for a session, the manifest key) that does the same."""
    names = _SESSION_NAMES if session else _API_NAMES
    text = str(err)
    for flag, alt in names.items():
        if alt not in text:
            text = re.sub(rf"{flag}\b", f"{flag} or {alt}", text)
    if text != str(err):
        err.args = (text,)
    return err


def _stated_waveform(waveform: Waveform | None, config: Path | None) -> Waveform | None:
    if waveform is not None:
        return waveform
    if config is None:
        return None
    from ingest.authoring import read_config

    return read_config(config)[0]


def check_manifest(session: Session, ds: xr.Dataset) -> None:
    """Raise :class:`InputError` where the manifest contradicts its files: a ``[waveform]``
    table that disagrees with the recording's waveform file, or a ``[simulation] n_frames``
    that is not the recording's frame count, a ``[waveform]`` whose samples per chirp are not
    the recording's."""
    if session.waveform is not None and is_adc(ds) and ds.sizes["sample"] != session.waveform.n_samples:
        raise InputError(
            f"the manifest's waveform says {session.waveform.n_samples} samples per chirp "
            f"but the recording has {ds.sizes['sample']}",
            path=session.manifest,
            fix="correct [waveform] n_samples or the recording's layout",
        )
    rec = session.recording
    if session.waveform is not None and rec is not None and rec.waveform_file is not None:
        from ingest.tiprofile import read_waveform_config

        file_wf, _ = read_waveform_config(rec.waveform_file)
        bad = []
        for key in (
            "carrier_hz",
            "slope_hz_per_s",
            "sample_rate_hz",
            "n_samples",
            "chirp_duration_s",
            "pri_s",
            "n_chirps",
            "n_rx",
            "n_tx",
        ):
            a, b = getattr(session.waveform, key), getattr(file_wf, key)
            if not np.isclose(float(a), float(b), rtol=1e-6, atol=0.0):
                bad.append(f"{key} = {a:g} in [waveform] but {b:g} in {rec.waveform_file.name}")
        if bad:
            raise InputError(
                "the manifest disagrees with its waveform file: " + "; ".join(bad),
                path=session.manifest,
                fix="remove the [waveform] table or correct it to match the recording's profile",
            )
    n_sim = dict(session.simulation or {}).get("n_frames")
    if n_sim is not None and "frame" in ds.sizes and int(n_sim) != int(ds.sizes["frame"]):
        raise InputError(
            f"[simulation] n_frames = {int(n_sim)} but the recording has {int(ds.sizes['frame'])} frames",
            path=session.manifest,
            fix="correct n_frames (or remove it: the twin then takes the recording's count)",
        )


def open_session(
    session: Session,
    *,
    partial: bool = False,
    chunks: Mapping[str, int] | None = None,
    format: str | None = None,
) -> xr.Dataset:
    """Open the recording of a validated session, with its activation plan applied; a trailing
    partial frame is kept when ``partial`` or the manifest's ``[recording] partial = true``."""
    if session.recording is None:
        raise InputError(
            "the session has no [recording] table",
            path=session.manifest,
            fix="add [recording] with format and files, or use 'radarlab simulate' for a layout",
        )
    rec = session.recording
    fmt = format or rec.format
    opener = get_opener(fmt)
    options = dict(rec.options)
    partial = bool(options.pop("partial", False)) or partial  # [recording] partial = true
    ds = opener(
        list(rec.files),
        waveform=session.waveform,
        config=rec.waveform_file,
        options=options,
        partial=partial,
    )
    check_manifest(session, ds)
    check_layout(
        ds,
        _stated_waveform(session.waveform, rec.waveform_file),
        rec.waveform_file if session.waveform is None else session.manifest,
    )
    ds = apply_activation(ds, session)
    if "frame" in ds.dims and session.activation:
        n_frames = ds.sizes["frame"]
        first = min((s.start_frame for s in session.activation if s.start_frame is not None), default=0)
        if first >= n_frames:
            warnings.warn(
                f"{session.manifest}: the activation plan starts at frame {first} but the "
                f"recording has only {n_frames} frames",
                stacklevel=2,
            )
    if chunks is not None:
        ds = ds.chunk(dict(chunks))
    return ds


def open_recording(
    path: str | Path,
    *,
    format: str | None = None,
    config: str | Path | None = None,
    options: Mapping[str, Any] | None = None,
    waveform: Waveform | None = None,
    partial: bool = False,
    chunks: Mapping[str, int] | None = None,
) -> xr.Dataset:
    """Open a recording lazily as an ADC or detection dataset.

    ``path`` is a raw file (format from ``format`` or the file name), a radarlab netCDF/HDF5
    file, or a session (folder or ``session.toml``; its manifest gives the format, files,
    waveform, layout and activation plan). ``config`` is a waveform configuration file (SDK
    .cfg, Studio .lua or .json, or a ``.toml`` of stated parameters,
    :func:`ingest.authoring.stated_waveform`); ``options`` the format options (the manifest's
    ``[recording]`` keys such as ``layout`` or ``columns``); ``partial`` keeps a trailing
    partial frame (its missing chirps marked invalid). With ``chunks`` the data are dask arrays.

    A stated waveform whose chirps or channels disagree with the data is refused with the fix
    (:func:`check_layout`). A raw file's ``radar`` attribute is what the configuration says
    (the device it names, e.g. "IWR1843"), else ``options["radar"]``, else "unknown": a
    recording is radar A or B only when a session says so. An error that names a command-line
    option (``--partial``) also names the keyword argument (``partial=True``) or, for a
    session, the manifest key (``[recording] partial = true``).
    """
    try:
        p = Path(path)
        if not p.exists():
            raise InputError("no such file or folder", path=p)
        if is_session(p):
            session = load_session(p)
            return open_session(session, partial=partial, chunks=chunks, format=format)
        if p.is_dir():
            raise InputError(
                "a folder without session.toml",
                path=p,
                fix="point at a file, or add a session.toml describing the recording",
            )
        fmt = format or guess_format(p)
        if fmt not in FORMATS:
            raise InputError(f"unknown format {fmt!r}; known formats: {', '.join(FORMATS)}", path=p)
        if fmt == "netcdf" and _is_processed(p):
            return _processed_detections(p)
        opener = get_opener(fmt)
        cfg = Path(config) if config else None
        if cfg is not None and cfg.suffix.lower() == ".toml" and waveform is None:
            from ingest.authoring import stated_waveform

            waveform, cfg = stated_waveform(cfg), None
        ds = opener(
            [p],
            waveform=waveform,
            config=cfg,
            options=dict(options or {}),
            partial=partial,
        )
        used_cfg = cfg or (Path(ds.attrs["config_file"]) if ds.attrs.get("config_file") else None)
        check_layout(ds, _stated_waveform(waveform, used_cfg), used_cfg if waveform is None else None)
        if fmt not in _OWN_FORMATS:
            from ingest.authoring import config_device

            label = (options or {}).get("radar") or config_device(used_cfg)
            ds = ds.assign_attrs(radar=str(label))
        if is_adc(ds):
            validate_adc(ds)
        elif "detection" in ds.dims:
            validate_detections(ds)
        if chunks is not None:
            ds = ds.chunk(dict(chunks))
        return ds
    except InputError as err:
        raise _reword(err, session=is_session(path)) from err.__cause__


def _is_processed(path: Path) -> bool:
    """True for a file ``radarlab process`` wrote (netCDF groups /maps and /detections)."""
    import h5py

    try:
        with h5py.File(path, "r") as f:
            return "maps" in f and "detections" in f
    except (OSError, ValueError):
        return False


def _processed_detections(path: Path) -> xr.Dataset:
    """The detection dataset of a ``radarlab process`` output, with the result's attributes
    (the maps stay in the file's /maps group: :func:`radarlab.chain.result.open_processed`)."""
    from radarlab.chain.result import open_processed

    tree = open_processed(path)
    validate_maps(tree["maps"].to_dataset())
    det = tree["detections"].to_dataset()
    det.attrs = {**dict(tree.attrs), **dict(det.attrs), "maps_group": "/maps"}
    return validate_detections(det)


def recording_frames(session: Session) -> int | None:
    """Frames of the session's recording (None where the session has no recording); the
    count a simulated twin of the same length takes."""
    if session.recording is None or not session.recording.files:
        return None
    return int(open_session(session, chunks={}).sizes["frame"])
