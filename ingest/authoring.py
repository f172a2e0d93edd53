"""Authoring a session: a capture and its configuration -> a commented ``session.toml``
skeleton (:func:`session_skeleton`, used by ``radarlab init``), and the check of a finished
session that reports every problem at once (:func:`validate_session`, ``radarlab validate``).

The skeleton holds what the files say (format, files, the waveform as read, the device the
configuration names) and marks what only the experimenter knows with ``TODO``: the receiver's
powers and gains, the reference targets, the interferers and the activation plan (a stub of
one interference-free step from the first frame). Every key is documented in
``docs/manifest.md``.
"""

from __future__ import annotations

import re
import tomllib
import warnings
from collections.abc import Callable, Collection, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import xarray as xr

from radarlab.errors import InputError, ManifestError
from radarlab.waveform import WAVEFORM_KEYS, Waveform

__all__ = [
    "Validation",
    "config_device",
    "guess_columns",
    "session_skeleton",
    "stated_waveform",
    "validate_session",
]

#: config suffixes read by :func:`ingest.tiprofile.read_waveform_config`
_TI_CONFIG_SUFFIXES = (".cfg", ".lua", ".json")


def stated_waveform(path: str | Path) -> Waveform:
    """The waveform of a *stated-parameters* file: a ``.toml`` with a ``[waveform]`` table (or
    the waveform keys at its top level), for recordings whose parameters are only stated in
    prose (e.g. OpenRadar's cubes). Keys and units as ``[waveform]`` in docs/manifest.md."""
    p = Path(path)
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as err:
        raise InputError(f"not a TOML file of stated waveform parameters: {err}", path=p) from None
    table = data.get("waveform", data)
    unknown = sorted(set(table) - set(WAVEFORM_KEYS))
    if unknown:
        raise InputError(
            f"unknown waveform key(s) {', '.join(unknown)}",
            path=p,
            fix=f"use the [waveform] keys: {', '.join(WAVEFORM_KEYS)}",
        )
    try:
        return Waveform.from_attrs(table)
    except (TypeError, ValueError, KeyError) as err:
        raise InputError(f"incomplete stated waveform: {err}", path=p, fix="see docs/manifest.md") from None


def read_config(path: str | Path) -> tuple[Waveform, dict[str, Any]]:
    """A waveform configuration (SDK .cfg, Studio .lua / .json, or a stated-parameters .toml)
    -> (waveform, layout options it implies)."""
    p = Path(path)
    if p.suffix.lower() == ".toml":
        return stated_waveform(p), {}
    from ingest.tiprofile import read_waveform_config

    return read_waveform_config(p)


def config_device(path: str | Path | None) -> str:
    """The device a waveform configuration names ("IWR1843", "xWR18xx", ...), else "unknown".

    Read from the SDK profile's ``% Platform:`` comment, the Studio script's last
    ``SelectChipVersion`` (or ``mmWaveDevice`` in a JSON setup)."""
    if path is None:
        return "unknown"
    try:
        text = Path(path).read_text(encoding="utf-8", errors="replace")[:200_000]
    except OSError:
        return "unknown"
    found = re.findall(r"SelectChipVersion\(\s*\"([^\"]+)\"", text)
    if found:
        name = found[-1].upper()
        return re.sub(r"^XWR", "IWR", name) if re.match(r"^XWR\d{4}$", name) else name
    m = re.search(r"Platform\s*:\s*([A-Za-z]+\d+[0-9xX]*)", text) or re.search(
        r"\"mmWaveDevice\"\s*:\s*\"([^\"]+)\"", text
    )
    return m.group(1) if m else "unknown"


#: dataset name -> header names it is guessed from (lower case) in a CSV log without a column map
_COLUMN_GUESSES: dict[str, tuple[str, ...]] = {
    "detection_frame": ("frame", "frame_id", "frame_number", "frame_no", "scan"),
    "time_s": ("time", "timestamp", "t", "stamp"),
    "range_m": ("range", "r", "rng", "distance"),
    "azimuth_deg": ("azimuth", "az", "angle"),
    "elevation_deg": ("elevation", "el"),
    "velocity_mps": ("velocity", "doppler", "v", "vel", "radial_velocity"),
    "snr_db": ("snr",),
    "noise_db": ("noise",),
    "power_db": ("power", "intensity"),
    "rcs_dbsm": ("rcs",),
    "x_m": ("x",),
    "y_m": ("y",),
    "z_m": ("z",),
}


def guess_columns(path: str | Path) -> dict[str, str]:
    """A ``[recording.columns]`` map guessed from a CSV/TSV log's header: dataset name ->
    header name, for the headers named as in :data:`_COLUMN_GUESSES` (case-insensitive)."""
    with open(path, encoding="utf-8", errors="replace") as fh:
        header = fh.readline().strip()
    names = [n.strip().strip('"') for n in re.split(r"[,\t;]", header) if n.strip()]
    lower = {n.lower(): n for n in names}
    out = {}
    for dataset_name, guesses in _COLUMN_GUESSES.items():
        if dataset_name in names:
            continue
        hit = next((lower[g] for g in guesses if g in lower), None)
        if hit is not None:
            out[dataset_name] = hit
    return out


def _toml(value: Any) -> str:
    from ingest.manifest import _toml_value

    return _toml_value(value)


def _path_for(path: Path, session_dir: Path) -> tuple[str, bool]:
    """The manifest string for ``path`` and whether it lies outside ``session_dir``."""
    path, session_dir = path.resolve(), session_dir.resolve()
    try:
        return str(path.relative_to(session_dir)), False
    except ValueError:
        return str(path), True


def _waveform_lines(wf: Waveform, *, commented: bool) -> list[str]:
    prefix = "# " if commented else ""
    attrs = wf.to_attrs()
    return [f"{prefix}{k} = {_toml(attrs[k])}" for k in WAVEFORM_KEYS if k in attrs]


def session_skeleton(
    capture: str | Path,
    session_dir: str | Path,
    *,
    config: str | Path | None = None,
    format: str | None = None,
    partial: bool = False,
    propose_steps: Callable[[xr.Dataset], Sequence[Mapping[str, float]]] | None = None,
) -> tuple[str, xr.Dataset]:
    """Inspect ``capture`` (and its waveform ``config``) and return the text of a commented
    ``session.toml`` for a session in ``session_dir`` with the dataset it opens to.

    The capture is opened through :func:`ingest.recording.open_recording` (so a configuration
    that disagrees with the data is refused here, with the fix). Paths outside
    ``session_dir`` are written absolute with ``allow_outside_paths = true``; nothing is copied
    or modified. ``propose_steps(ds)`` (an ADC recording only) gives the activation steps the
    noise floor suggests (``start_frame``, ``delta_db`` dB), written as comments beside the
    stub plan."""
    from ingest.formats import FORMATS, guess_format
    from ingest.recording import open_recording
    from radarlab.datasets import is_adc

    capture = Path(capture).resolve()
    session_dir = Path(session_dir).resolve()
    cfg = Path(config).resolve() if config is not None else None
    fmt = format or guess_format(capture)
    columns: dict[str, str] = {}
    try:
        ds = open_recording(capture, format=fmt, config=cfg, partial=partial)
    except InputError as err:
        if fmt != "csv" or "missing column" not in str(err):
            raise
        columns = guess_columns(capture)
        if not columns:
            raise
        ds = open_recording(capture, format=fmt, config=cfg, partial=partial, options={"columns": columns})
    adc = is_adc(ds)
    kind = FORMATS[fmt].kind if fmt in FORMATS else "any"
    device = config_device(cfg)
    name = re.sub(r"[^A-Za-z0-9_.-]+", "-", session_dir.name) or "session"

    files, outside = _path_for(capture, session_dir)
    lines = [
        f"# session.toml written by `radarlab init` from {capture.name}"
        + (f" and {cfg.name}" if cfg else ""),
        "# Every key, its unit and complete examples: docs/manifest.md. Fill in the TODOs, then",
        f"# run `radarlab validate {session_dir}`.",
        f"name = {_toml(name)}",
        'environment = "field"  # TODO: "anechoic" or "field"',
        f"radar = {_toml(device)}  # from the configuration; "
        + '"B" (CA-CFAR) or "C" (fixed threshold) make the twin a detection-level radar',
        f"description = {_toml(f'TODO: set-up and provenance of {capture.name}')}",
        "",
        "[recording]",
        f"format = {_toml(fmt)}",
        f"files = [{_toml(files)}]",
    ]
    wf_outside = False
    if cfg is not None and cfg.suffix.lower() in _TI_CONFIG_SUFFIXES:
        wf_path, wf_outside = _path_for(cfg, session_dir)
        lines.append(f"waveform_file = {_toml(wf_path)}  # the waveform is read from here")
    if outside or wf_outside:
        lines.append(
            "allow_outside_paths = true  # the files stay where they are; move them into the folder "
            "and drop this to make the session self-contained"
        )
    if partial:
        lines.append("partial = true  # keep the trailing partial frame (its missing chirps marked invalid)")
    if fmt == "npy":
        dims = list(ds.attrs.get("source_dims", []))
        if dims:
            lines.append(f"dims = {_toml(dims)}  # the names of the array's axes")
    if columns:
        lines += [
            "",
            "[recording.columns]  # TODO: check; guessed from the header (dataset name = column in the file)",
            *(f"{k} = {_toml(v)}" for k, v in columns.items()),
            "# units are the dataset names' (m, deg, m/s, s, dB) unless [recording.units] says otherwise",
        ]
    lines.append("")
    wf_attrs = {k: ds.attrs[k] for k in WAVEFORM_KEYS if k in ds.attrs}
    waveform = None
    try:
        waveform = Waveform.from_attrs(wf_attrs) if wf_attrs else None
    except (TypeError, ValueError, KeyError):
        waveform = None
    if cfg is not None and cfg.suffix.lower() in _TI_CONFIG_SUFFIXES and waveform is not None:
        lines.append(f"# [waveform] as read from {cfg.name} ({waveform.summary()}):")
        lines += _waveform_lines(waveform, commented=True)
    elif waveform is not None and (adc or cfg is not None):
        lines.append(
            "[waveform]" + (f"  # as stated in {cfg.name}" if cfg else "  # as read from the capture")
        )
        lines += _waveform_lines(waveform, commented=False)
    else:
        lines += [
            "# TODO: [waveform] of the radar (a detection log does not state it; the simulated twin",
            "# needs it). Keys and units: docs/manifest.md, e.g.",
            "# [waveform]",
            "# carrier_hz = 77e9",
            "# slope_hz_per_s = 14e12",
        ]
    lines += [
        "",
        "[receiver]  # TODO: your radar's values (radarlab's defaults shown)",
        "tx_power_dbm = 10.0",
        "tx_gain_dbi = 14.0",
        "rx_gain_dbi = 14.0",
        "noise_figure_db = 14.0",
        "",
        "# TODO: the reference reflectors, one table each:",
        "# [[targets]]",
        '# name = "cr"',
        "# rcs_dbsm = 10.0",
        "# range_m = 3.5",
        "",
        "# TODO: the interfering radars, one table each (ids are used by [[activation]]):",
        "# [[interferers]]",
        "# id = 1",
        "# range_m = 7.0",
        "# azimuth_deg = 0.0",
        "# erp_dbm = 16.5",
        '# waveform = "USRR"',
        "",
    ]
    first = int(ds["frame"].values[0]) if "frame" in ds.coords and ds.sizes.get("frame", 0) else 0
    n_frames = int(ds.sizes.get("frame", 0))
    proposed_steps = propose_steps(ds) if propose_steps is not None and adc else None
    if proposed_steps:
        found = ", ".join(f"{int(p['start_frame'])} ({float(p['delta_db']):+.1f} dB)" for p in proposed_steps)
        lines += [
            "# radarlab steps (noise-floor change points) proposes steps starting at frames",
            f'# {found}: add an [[activation]] table at each with its active ids and source = "detected"',
        ]
    lines += [
        f"# TODO: the activation plan ({n_frames} frames from frame {first}); a stub of one",
        "# interference-free step. Add a step wherever the set of active interferers changes:",
        "# [[activation]]",
        "# start_frame = ...",
        "# active = [1, 2]",
        "[[activation]]",
        f"start_frame = {max(first, 0)}",
        "active = []",
    ]
    if (kind == "detections" or not adc) and not columns:
        at = lines.index("[receiver]  # TODO: your radar's values (radarlab's defaults shown)")
        lines[at:at] = [
            "# (detection log) [recording.columns] maps dataset names to the log's columns where",
            '# they differ, e.g. range_m = "range"; [recording.units] their units (docs/manifest.md)',
            "",
        ]
    return "\n".join(lines) + "\n", ds


@dataclass
class Validation:
    """What :func:`validate_session` found: ``problems`` (each one line naming its key or
    file), ``warnings`` (the opener's), and the dataset's summary where it opened."""

    manifest: Path
    problems: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    summary: Mapping[str, Any] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return not self.problems


def validate_session(path: str | Path, *, analysis_keys: Collection[str] | None = None) -> Validation:
    """Check a session completely: every manifest problem at once (the problem collection of
    :func:`ingest.manifest.parse_session`, with ``analysis_keys`` for ``[analysis]``), then,
    when the manifest is sound, that its recording opens and agrees with it (its warnings
    are kept). Never raises for a problem of the session; returns them."""
    from ingest.manifest import find_manifest, load_session
    from ingest.recording import open_session

    manifest = find_manifest(path)
    out = Validation(manifest)
    try:
        session = load_session(manifest, analysis_keys=analysis_keys)
    except ManifestError as err:
        out.problems += err.problems
        return out
    except InputError as err:
        out.problems.append(str(err))
        return out
    if session.recording is None:
        out.problems.append("recording: missing (add [recording] with format and files)")
        return out
    if not session.activation:
        out.warnings.append("no [[activation]] plan: radarlab compare needs one")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            ds = open_session(session, chunks={})
        except (InputError, ValueError) as err:
            out.problems.append(f"recording: {err}")
            ds = None
    out.warnings += [str(w.message) for w in caught]
    if ds is not None:
        out.summary = {
            "kind": "adc" if "adc" in ds.data_vars else "detections",
            "dims": {k: int(v) for k, v in ds.sizes.items()},
            "radar": session.radar,
        }
    return out
