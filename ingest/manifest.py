"""Session manifests (``session.toml``): read into and written from :class:`radarlab.session.Session`.

A session is a folder with its raw files and a ``session.toml`` (every key: ``docs/manifest.md``):
``name``, ``environment`` ("anechoic" | "field"), ``radar``; ``[recording]`` (format, files,
waveform_file, ``[recording.layout]``, ``[recording.columns]``, ``[recording.units]`` and other
format options); ``[waveform]``; ``[receiver]``; ``[[targets]]``; ``[[interferers]]`` (with
``emulates`` for power-scaled field placements); ``[[activation]]``; and the free-form
``[simulation]`` and ``[analysis]`` tables read by the simulator and the analyses. Within
``[analysis]``, ``[analysis.chain]`` holds processing-chain settings (the fields of
:class:`radarlab.chain.pipeline.ChainConfig`); for a detection-level radar it describes the
radar's own detector, which the simulated twin then runs -- e.g. ``cfar_correlation = false``
for a CA-CFAR with the textbook factor for independent cells.

:func:`load_session` validates everything and reports every problem at once with its key path.

Over 500 lines because one validating parser for every table of session.toml, reporting all
problems at once.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Collection, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from radarlab.errors import InputError, ManifestError
from radarlab.session import (
    ENVIRONMENTS,
    STEP_SOURCES,
    ActivationStep,
    Emulation,
    Interferer,
    Receiver,
    RecordingSpec,
    Session,
    Target,
)
from radarlab.waveform import RADAR_TYPES, WAVEFORM_KEYS, Waveform

__all__ = [
    "MANIFEST_NAME",
    "apply_activation",
    "find_manifest",
    "is_session",
    "load_session",
    "experiment_of_attrs",
    "open_experiment",
    "outside_paths",
    "parse_session",
    "require_session",
    "unknown_key_message",
    "write_session",
]

MANIFEST_NAME = "session.toml"
_TOP_KEYS = {
    "name",
    "environment",
    "radar",
    "description",
    "recording",
    "waveform",
    "receiver",
    "targets",
    "interferers",
    "activation",
    "simulation",
    "analysis",
}
_RECORDING_KEYS = {"format", "files", "waveform_file", "allow_outside_paths"}  # + format options
#: extra ``[recording]`` option keys a format's opener reads besides the layout keys
#: (:data:`ingest.adclayout.LAYOUT_KEYS` and the ``[recording.layout]`` sub-table); formats not
#: listed here pass their options through unchecked (the opener checks them)
_FORMAT_OPTION_KEYS: dict[str, frozenset[str]] = {
    "dca1000": frozenset(),
    "pcap": frozenset({"data_port"}),
}
_RECEIVER_KEYS = ("tx_power_dbm", "tx_gain_dbi", "rx_gain_dbi", "noise_figure_db")
#: Physically possible values (a radar's transmit power dBm, antenna gains dBi, noise figure
#: dB, EIRP dBm, RCS dBsm): outside them a value is a typo, refused before any arithmetic.
_LIMITS = {
    "tx_power_dbm": (-50.0, 60.0),
    "tx_gain_dbi": (-20.0, 60.0),
    "rx_gain_dbi": (-20.0, 60.0),
    "noise_figure_db": (0.0, 40.0),
    "erp_dbm": (-50.0, 80.0),
    "rcs_dbsm": (-60.0, 60.0),
}
_TARGET_KEYS = {"name", "rcs_dbsm", "range_m", "azimuth_deg", "velocity_mps", "elevation_deg"}
_INTERFERER_KEYS = {
    "id",
    "array",
    "range_m",
    "azimuth_deg",
    "erp_dbm",
    "waveform",
    "emulates",
    "boresight_deg",
    "polarization",
    "name",
    "elevation_deg",
}
_ACTIVATION_KEYS = {"start_frame", "start_time_s", "active", "source"}


def is_session(path: str | Path) -> bool:
    """True for a folder holding a ``session.toml`` or a path to a ``.toml`` manifest."""
    p = Path(path)
    return (p.is_dir() and (p / MANIFEST_NAME).is_file()) or (p.suffix == ".toml" and p.is_file())


def require_session(path: str | Path, command: str = "compare") -> Path:
    """``path`` if it is a session, else :class:`InputError` saying that ``command`` needs a
    session with an activation plan and how to make one (``radarlab init``)."""
    p = Path(path)
    if is_session(p):
        return p
    what = "a folder without session.toml" if p.is_dir() else f"a {p.suffix or 'plain'} file"
    raise InputError(
        f"{command} needs a session (folder or session.toml with an [[activation]] plan), not {what}",
        path=p,
        fix="make one: radarlab init CAPTURE [--config CFG] -o SESSION_DIR, then radarlab validate",
    )


def find_manifest(path: str | Path) -> Path:
    """The manifest file of a session folder or manifest path."""
    p = Path(path)
    if p.is_dir():
        m = p / MANIFEST_NAME
        if not m.is_file():
            raise InputError(
                f"no {MANIFEST_NAME} in this folder",
                path=p,
                fix="point at a session folder or its session.toml",
            )
        return m.resolve()
    if not p.is_file():
        raise InputError("no such file or folder", path=p)
    return p.resolve()


def load_session(path: str | Path, *, analysis_keys: Collection[str] | None = None) -> Session:
    """Read and validate a session from its folder or its ``session.toml``.

    Raises :class:`~radarlab.errors.ManifestError` listing every problem with its key path
    (``analysis_keys``: see :func:`parse_session`).
    """
    manifest = find_manifest(path)
    try:
        data = tomllib.loads(manifest.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as err:
        raise InputError(f"not valid TOML: {err}", path=manifest) from None
    except UnicodeDecodeError:
        raise InputError("not a UTF-8 text file", path=manifest) from None
    return parse_session(data, manifest, analysis_keys=analysis_keys)


def unknown_key_message(key: str, allowed: Collection[str], table: str) -> str:
    """``unknown key (known: ...)`` for ``key`` of ``table``, short enough for one error line:
    the full list of known keys when it fits in about 150 characters, else the closest ones
    and the section of docs/manifest.md that lists them all."""
    import difflib

    known = sorted(allowed)
    listing = ", ".join(known)
    close = difflib.get_close_matches(key, known, n=3, cutoff=0.6)
    hint = f"did you mean {' or '.join(close)}? " if close else ""
    if len(listing) <= 150:
        return f"unknown key ({hint}known: {listing})"
    section = table.split("[")[0]
    return f"unknown key ({hint}{len(known)} known keys, listed under [{section}] in docs/manifest.md)"


class _Problems:
    def __init__(self) -> None:
        self.items: list[str] = []

    def add(self, key: str, message: str) -> None:
        self.items.append(f"{key}: {message}")

    def number(
        self,
        table: Mapping[str, Any],
        key: str,
        path: str,
        *,
        required: bool = True,
        default: float | None = None,
        positive: bool = False,
        minimum: float | None = None,
        limits: tuple[float, float] | None = None,
    ) -> float | None:
        if key not in table:
            if required:
                self.add(f"{path}.{key}", "missing")
            return default
        value = table[key]
        if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
            self.add(f"{path}.{key}", f"must be a finite number, got {value!r}")
            return default
        if positive and value <= 0:
            self.add(f"{path}.{key}", f"must be positive, got {value!r}")
            return default
        if minimum is not None and value < minimum:
            self.add(f"{path}.{key}", f"must be >= {minimum}, got {value!r}")
            return default
        if limits is not None and not limits[0] <= value <= limits[1]:
            self.add(f"{path}.{key}", f"must lie in [{limits[0]:g}, {limits[1]:g}], got {value!r}")
            return default
        return float(value)

    def unknown(self, table: Mapping[str, Any], allowed: set[str], path: str) -> None:
        """One problem per key of ``table`` not in ``allowed``, naming the known keys (the
        closest ones and a pointer to docs/manifest.md where the full list is too long for
        one line)."""
        for key in table:
            if key not in allowed:
                self.add(f"{path}.{key}", unknown_key_message(key, allowed, path))


def _waveform_from_table(table: Mapping[str, Any], path: str, problems: _Problems) -> Waveform | None:
    for key in table:
        if key not in WAVEFORM_KEYS and key not in ("name",):
            problems.add(f"{path}.{key}", f"unknown waveform key (known: {', '.join(WAVEFORM_KEYS)})")
    try:
        return Waveform.from_attrs(table)
    except (ValueError, TypeError) as err:
        problems.add(path, str(err))
        return None


def _recording_option_keys(fmt: str) -> set[str] | None:
    """Known ``[recording]`` option keys of ``fmt``; None where the opener checks its own."""
    if fmt not in _FORMAT_OPTION_KEYS:
        return None
    from ingest.adclayout import LAYOUT_KEYS

    return set(_RECORDING_KEYS) | {"layout", "partial"} | set(LAYOUT_KEYS) | set(_FORMAT_OPTION_KEYS[fmt])


def _inside(path: Path, root: Path) -> bool:
    return path == root or root in path.parents


def outside_paths(session: Session) -> list[Path]:
    """The session's recording files and waveform file that lie outside its folder (allowed
    only with ``[recording] allow_outside_paths = true``)."""
    rec, root = session.recording, session.root
    if rec is None or root is None:
        return []
    paths = [*rec.files, *([rec.waveform_file] if rec.waveform_file is not None else [])]
    return [f for f in paths if not _inside(Path(f), Path(root).resolve())]


def _check_tables(data: Mapping[str, Any], p: _Problems, analysis_keys: Collection[str] | None) -> None:
    """Refuse unknown keys in ``[simulation]``, ``[analysis.chain]`` and (with
    ``analysis_keys``) ``[analysis]``."""
    sim = data.get("simulation")
    if isinstance(sim, dict) and sim:
        from radarlab.sim.scenes import SIMULATION_KEYS

        p.unknown(sim, set(SIMULATION_KEYS), "simulation")
    ana = data.get("analysis")
    if not isinstance(ana, dict):
        return
    if analysis_keys is not None:
        p.unknown(ana, set(analysis_keys) | {"chain"}, "analysis")
    chain = ana.get("chain")
    if chain is None:
        return
    if not isinstance(chain, dict):
        p.add("analysis.chain", "must be a table")
        return
    import dataclasses

    from radarlab.chain.pipeline import ChainConfig

    p.unknown(chain, {f.name for f in dataclasses.fields(ChainConfig)}, "analysis.chain")


def parse_session(
    data: Mapping[str, Any], manifest: str | Path, *, analysis_keys: Collection[str] | None = None
) -> Session:
    """Validate a manifest already parsed from TOML; ``manifest`` anchors relative paths.

    Every problem is collected and raised at once as a :class:`ManifestError`. The keys of
    ``[simulation]`` (:data:`radarlab.sim.scenes.SIMULATION_KEYS`) and ``[analysis.chain]``
    (the fields of :class:`radarlab.chain.pipeline.ChainConfig`) are always checked; those of
    ``[analysis]`` only when the caller passes ``analysis_keys`` (the analyses own that list, the
    fields of :class:`analyses.curves.AnalysisConfig`, and ingest may not import analyses;
    ``radarlab validate`` passes it, and the analyses refuse unknown keys when they run)."""
    manifest = Path(manifest).resolve()
    root = manifest.parent
    p = _Problems()
    p.unknown(data, _TOP_KEYS, "session")

    name = str(data.get("name", root.name))
    environment = data.get("environment", "field")
    if environment not in ENVIRONMENTS:
        p.add("environment", f"must be one of {ENVIRONMENTS}, got {environment!r}")
    radar = str(data.get("radar", "A"))

    recording: RecordingSpec | None = None
    rec = data.get("recording")
    waveform_file: Path | None = None
    if rec is not None:
        if not isinstance(rec, dict):
            p.add("recording", "must be a table")
        else:
            fmt = rec.get("format")
            if not isinstance(fmt, str):
                p.add("recording.format", 'missing (e.g. format = "dca1000")')
            else:
                from ingest.formats import FORMATS

                if fmt not in FORMATS:
                    p.add("recording.format", f"unknown format {fmt!r} (known: {', '.join(FORMATS)})")
                known_opts = _recording_option_keys(fmt)
                if known_opts is not None:
                    p.unknown(rec, known_opts, "recording")
            if not isinstance(rec.get("partial", False), bool):
                p.add("recording.partial", f"must be true or false, got {rec['partial']!r}")
            allow_outside = rec.get("allow_outside_paths", False)
            if not isinstance(allow_outside, bool):
                p.add("recording.allow_outside_paths", f"must be true or false, got {allow_outside!r}")
                allow_outside = False
            files = rec.get("files", [])
            if isinstance(files, str):
                files = [files]
            if not isinstance(files, list) or not files or not all(isinstance(f, str) for f in files):
                p.add("recording.files", "must be a non-empty list of file names")
                files = []
            paths = []
            for i, f in enumerate(files):
                fp = (root / f).resolve()
                if not fp.exists():
                    p.add(f"recording.files[{i}]", f"{f!r} does not exist in {root}")
                elif not allow_outside and not _inside(fp, root):
                    p.add(
                        f"recording.files[{i}]",
                        f"{f!r} lies outside the session folder (move it in, or set "
                        "[recording] allow_outside_paths = true)",
                    )
                paths.append(fp)
            wf = rec.get("waveform_file")
            if wf is not None:
                waveform_file = (root / str(wf)).resolve()
                if not waveform_file.is_file():
                    p.add("recording.waveform_file", f"{wf!r} does not exist in {root}")
                    waveform_file = None
                elif not allow_outside and not _inside(waveform_file, root):
                    p.add(
                        "recording.waveform_file",
                        f"{wf!r} lies outside the session folder (move it in, or set "
                        "[recording] allow_outside_paths = true)",
                    )
            options = {k: v for k, v in rec.items() if k not in _RECORDING_KEYS}
            recording = RecordingSpec(str(fmt), tuple(paths), waveform_file, options)

    waveform: Waveform | None = None
    if "waveform" in data:
        if not isinstance(data["waveform"], dict):
            p.add("waveform", "must be a table")
        else:
            waveform = _waveform_from_table(data["waveform"], "waveform", p)
    elif waveform_file is not None:
        from ingest.tiprofile import read_waveform_config

        try:
            waveform, _ = read_waveform_config(waveform_file)
        except (InputError, ValueError) as err:
            p.add("recording.waveform_file", str(err))

    rx_table = data.get("receiver", {})
    receiver = Receiver()
    if not isinstance(rx_table, dict):
        p.add("receiver", "must be a table")
    else:
        values = {
            k: p.number(
                rx_table, k, "receiver", required=False, default=getattr(receiver, k), limits=_LIMITS[k]
            )
            for k in _RECEIVER_KEYS
        }
        extra = {k: v for k, v in rx_table.items() if k not in _RECEIVER_KEYS}
        receiver = Receiver(**values, extra=extra)  # type: ignore[arg-type]

    targets: list[Target] = []
    for i, t in enumerate(data.get("targets", [])):
        key = f"targets[{i}]"
        if not isinstance(t, dict):
            p.add(key, "must be a table")
            continue
        p.unknown(t, _TARGET_KEYS, key)
        rng_m = p.number(t, "range_m", key, positive=True)
        rcs = p.number(t, "rcs_dbsm", key, required=False, default=10.0, limits=_LIMITS["rcs_dbsm"])
        az = p.number(t, "azimuth_deg", key, required=False, default=0.0)
        vel = p.number(t, "velocity_mps", key, required=False, default=0.0)
        el = p.number(t, "elevation_deg", key, required=False, default=0.0)
        if rng_m is not None:
            targets.append(Target(str(t.get("name", f"target{i}")), rcs, rng_m, az, vel, el))  # type: ignore[arg-type]
    names = [t.name for t in targets]
    if len(set(names)) != len(names):
        p.add("targets", f"target names must be unique, got {names}")

    interferers: list[Interferer] = []
    for i, it in enumerate(data.get("interferers", [])):
        key = f"interferers[{i}]"
        if not isinstance(it, dict):
            p.add(key, "must be a table")
            continue
        p.unknown(it, _INTERFERER_KEYS, key)
        iid = it.get("id")
        if isinstance(iid, bool) or not isinstance(iid, int):
            p.add(f"{key}.id", f"must be an integer, got {iid!r}")
            continue
        rng_m = p.number(it, "range_m", key, positive=True)
        az = p.number(it, "azimuth_deg", key, required=False, default=0.0)
        erp = p.number(it, "erp_dbm", key, limits=_LIMITS["erp_dbm"])
        wf = it.get("waveform", "LRR")
        if isinstance(wf, str):
            if wf.upper() not in RADAR_TYPES:
                p.add(
                    f"{key}.waveform",
                    f"unknown preset {wf!r} (known: {', '.join(RADAR_TYPES)}, "
                    "or an inline table of waveform keys)",
                )
        elif isinstance(wf, dict):
            _waveform_from_table(wf, f"{key}.waveform", p)
        else:
            p.add(f"{key}.waveform", "must be a preset name or a table")
        emulates = None
        if "emulates" in it:
            em = it["emulates"]
            if not isinstance(em, dict):
                p.add(f"{key}.emulates", "must be a table { range_m = ..., erp_dbm = ... }")
            else:
                p.unknown(em, {"range_m", "erp_dbm"}, f"{key}.emulates")
                er = p.number(em, "range_m", f"{key}.emulates", positive=True)
                ep = p.number(em, "erp_dbm", f"{key}.emulates", limits=_LIMITS["erp_dbm"])
                if er is not None and ep is not None:
                    emulates = Emulation(er, ep)
        array = it.get("array", 0)
        if isinstance(array, bool) or not isinstance(array, int):
            p.add(f"{key}.array", f"must be an integer, got {array!r}")
            array = 0
        pol = it.get("polarization", "vertical")
        if pol not in ("vertical", "horizontal"):
            p.add(f"{key}.polarization", f"must be 'vertical' or 'horizontal', got {pol!r}")
        bore = p.number(it, "boresight_deg", key, required=False, default=0.0)
        el = p.number(it, "elevation_deg", key, required=False, default=0.0)
        if rng_m is not None and erp is not None:
            interferers.append(
                Interferer(
                    iid,
                    rng_m,
                    az,
                    erp,
                    wf,
                    array,
                    emulates,
                    bore,  # type: ignore[arg-type]
                    str(pol),
                    str(it.get("name", "")),
                    el,
                )
            )  # type: ignore[arg-type]
    ids = [it.id for it in interferers]
    dup = sorted({x for x in ids if ids.count(x) > 1})
    if dup:
        p.add("interferers", f"duplicate ids {dup}")

    activation: list[ActivationStep] = []
    known = set(ids)
    for i, st in enumerate(data.get("activation", [])):
        key = f"activation[{i}]"
        if not isinstance(st, dict):
            p.add(key, "must be a table")
            continue
        p.unknown(st, _ACTIVATION_KEYS, key)
        active = st.get("active", [])
        if not isinstance(active, list) or not all(
            isinstance(a, int) and not isinstance(a, bool) for a in active
        ):
            p.add(f"{key}.active", "must be a list of interferer ids")
            active = []
        unknown = [a for a in active if a not in known]
        if unknown:
            p.add(f"{key}.active", f"names unknown interferer id(s) {unknown} (known: {sorted(known)})")
        source = st.get("source", "planned")
        if source not in STEP_SOURCES:
            p.add(f"{key}.source", f"must be one of {', '.join(STEP_SOURCES)}, got {source!r}")
            source = "planned"
        has_f, has_t = "start_frame" in st, "start_time_s" in st
        if has_f == has_t:
            p.add(key, "give exactly one of start_frame or start_time_s")
            continue
        if has_f:
            sf = st["start_frame"]
            if isinstance(sf, bool) or not isinstance(sf, int) or sf < 0:
                p.add(f"{key}.start_frame", f"must be an integer >= 0, got {sf!r}")
                continue
            activation.append(ActivationStep(tuple(active), start_frame=sf, source=source))
        else:
            ts = p.number(st, "start_time_s", key, minimum=0.0)
            if ts is not None:
                activation.append(ActivationStep(tuple(active), start_time_s=ts, source=source))
    kinds = {s.start_frame is None for s in activation}
    if len(kinds) > 1:
        p.add("activation", "mixes start_frame and start_time_s; use one of them throughout")
    starts = [s.start_frame if s.start_frame is not None else s.start_time_s for s in activation]
    if any(b <= a for a, b in zip(starts, starts[1:])):  # type: ignore[operator]
        p.add("activation", f"steps must start in increasing order, got {starts}")

    for key in ("simulation", "analysis"):
        if key in data and not isinstance(data[key], dict):
            p.add(key, "must be a table")
    _check_tables(data, p, analysis_keys)

    if p.items:
        raise ManifestError(manifest, p.items)
    return Session(
        root=root,
        manifest=manifest,
        name=name,
        environment=str(environment),
        radar=radar,
        recording=recording,
        waveform=waveform,
        receiver=receiver,
        targets=tuple(targets),
        interferers=tuple(interferers),
        activation=tuple(activation),
        simulation=dict(data.get("simulation", {})),
        analysis=dict(data.get("analysis", {})),
        description=str(data.get("description", "")),
    )


def apply_activation(ds: xr.Dataset, session: Session) -> xr.Dataset:
    """Set the ``active_interferers`` coordinate of a dataset from the session's activation
    plan, and record the session in the attributes. Frames before the first step have 0
    interferers when a plan exists; without a plan the values are left as they are."""
    out = ds
    if session.activation:
        frame = ds["frame"].values
        t = ds["frame_time_s"].values if "frame_time_s" in ds.variables else None
        counts = session.active_count(frame, t)
        attrs_act = {
            "units": "1",
            "long_name": "active interferers",
            "comment": "from the session's activation plan",
        }
        out = out.assign_coords(active_interferers=("frame", counts, attrs_act))
    attrs = dict(out.attrs)
    attrs.update(
        {
            "session": session.name,
            "environment": session.environment,
            "radar": session.radar,
            "session_manifest": str(session.manifest),
        }
    )
    return out.assign_attrs(attrs)


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | np.integer):
        return str(int(value))
    if isinstance(value, float | np.floating):
        return repr(float(value))
    if isinstance(value, str | Path):
        text = str(value).replace("\\", "\\\\").replace('"', '\\"')
        return f'"{text}"'
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    if isinstance(value, Mapping):
        return "{ " + ", ".join(f"{k} = {_toml_value(v)}" for k, v in value.items()) + " }"
    raise TypeError(f"cannot write {type(value).__name__} to TOML")


def write_session(data: Mapping[str, Any], path: str | Path) -> Path:
    """Write a manifest (the same structure :func:`parse_session` reads) to ``path`` atomically.

    Scalars come first, then tables (``recording`` with its sub-tables, ``waveform``,
    ``receiver``, ``simulation``, ``analysis``), then arrays of tables (``targets``,
    ``interferers``, ``activation``).
    """
    from radarlab.io import atomic_path

    lines: list[str] = []
    scalars = {
        k: v
        for k, v in data.items()
        if not isinstance(v, Mapping | list)
        or (isinstance(v, list) and not (v and isinstance(v[0], Mapping)))
    }
    for k, v in scalars.items():
        lines.append(f"{k} = {_toml_value(v)}")

    def table(name: str, tbl: Mapping[str, Any]) -> None:
        lines.append("")
        lines.append(f"[{name}]")
        subs = {}
        for k, v in tbl.items():
            if isinstance(v, Mapping):
                subs[k] = v
            else:
                lines.append(f"{k} = {_toml_value(v)}")
        for k, v in subs.items():
            table(f"{name}.{k}", v)

    for k, v in data.items():
        if isinstance(v, Mapping):
            table(k, v)
    for k, v in data.items():
        if isinstance(v, list) and v and isinstance(v[0], Mapping):
            for item in v:
                lines.append("")
                lines.append(f"[[{k}]]")
                for kk, vv in item.items():
                    lines.append(f"{kk} = {_toml_value(vv)}")
    target = Path(path)
    with atomic_path(target, suffix=".toml.part") as tmp:
        tmp.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return target


def open_experiment(spec: str | Path) -> Session:
    """A preset name (:data:`radarlab.sim.presets.PRESETS`) or a session (folder or
    ``session.toml``) -> :class:`~radarlab.session.Session`."""
    from radarlab.sim.presets import PRESETS, preset_session

    text = str(spec)
    if text.lower() in PRESETS:
        return preset_session(text)
    if not is_session(spec):
        raise InputError(
            f"{text!r} is neither a preset layout nor a session",
            fix=f"use one of {', '.join(PRESETS)} or a session folder / session.toml",
        )
    return load_session(spec)


def experiment_of_attrs(attrs: Mapping[str, Any]) -> Session | None:
    """The experiment a simulated dataset was made from, found through its ``layout`` and
    ``layout_source`` attributes (a preset name, or the session manifest's path); ``None``
    where the dataset does not say or the source is gone."""
    from radarlab.sim.presets import PRESETS, preset_session

    name, source = attrs.get("layout"), attrs.get("layout_source")
    if not name or not source:
        return None
    if source == "preset":
        return preset_session(str(name)) if str(name).lower() in PRESETS else None
    return load_session(source) if is_session(source) else None
