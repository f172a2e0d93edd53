"""The whole comparison job of ``radarlab compare``: ingest a session, process it, analyse it,
simulate its twin from the same manifest, analyse that the same way, compare, and write the
report folder.

The intermediate results (the per-step curves of each source, with their warnings) are kept in
the content-addressed :class:`analyses.cache.Cache`, keyed on the session's files and manifest,
the analysis and chain settings, the twin's seed and the radarlab version; a second run with
the same inputs reads them back and reports the same numbers.

What is judged (``passed``, ``--check``): the *primary* curve (:func:`analyses.curves.primary_loss`:
the noise-floor rise for ADC sessions, the SNR loss of the reference target seen most often
for detection logs), measured against simulated, within the tolerance. The SNR loss of every
other reference target is compared and reported too, for information.
"""

from __future__ import annotations

import warnings as pywarnings
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from analyses.cache import Cache
from analyses.compare import DEFAULT_TOLERANCE_DB, Agreement, agreement
from analyses.curves import AnalysisConfig, adc_curves, curves_to_json, detection_curves, primary_loss
from analyses.report import (
    ReportFigure,
    detector_figure,
    figure_png_base64,
    mitigation_figure,
    noise_rise_figure,
    range_figure,
    snr_figure,
    write_report,
)
from radarlab import __version__
from radarlab.datasets import is_adc
from radarlab.errors import InputError

__all__ = ["ComparisonResult", "run_comparison"]

#: Version of the cached curve datasets' layout; part of every cache key (bump when it changes).
CURVES_FORMAT = 4
#: Steps of the job, for the progress bar.
STAGES = ("ingest", "measured curves", "simulated twin", "compare", "mitigation", "figures", "report")

Progress = Callable[[str], None]


@dataclass
class ComparisonResult:
    """What one comparison produced: the metrics (everything in the report), the curves of each
    source, the agreements and the written files."""

    metrics: dict[str, Any]
    curves: dict[str, xr.Dataset]
    agreements: list[Agreement]
    files: dict[str, Path] = field(default_factory=dict)

    @property
    def passed(self) -> bool | None:
        """The verdict on the primary curve (None without a simulation)."""
        return self.metrics.get("passed")


def _chain_config(session: Any, mitigate: str | None):
    from radarlab.chain.pipeline import ChainConfig

    chain = dict(session.analysis.get("chain", {})) if isinstance(session.analysis.get("chain"), dict) else {}
    if mitigate:
        chain["mitigation"] = mitigate
    return ChainConfig.from_mapping(chain)


def _analysis_config(session: Any) -> AnalysisConfig:
    values = {k: v for k, v in dict(session.analysis).items() if k != "chain"}
    return AnalysisConfig.from_mapping(values)


def _association(
    det: xr.Dataset, session: Any, cfg: AnalysisConfig
) -> tuple[xr.DataArray, xr.DataArray, xr.DataArray, xr.DataArray | None]:
    """(detected, snr_db, n_false, noise_db) per frame of a detection log."""
    from analyses.association import associate_targets

    assoc = associate_targets(det, session.targets, range_tol_m=cfg.gate_m)
    noise = None
    if "noise_db" in det and det["noise_db"].dims == ("detection",) and det.sizes["detection"]:
        frame_idx = xr.DataArray(det["detection_frame"].values, dims="detection")
        per_frame = det["noise_db"].groupby(frame_idx.rename("frame")).mean()
        noise = per_frame.reindex(frame=det["frame"].values).assign_coords(
            active_interferers=("frame", det["active_interferers"].values)
        )
    return assoc["detected"], assoc["snr_db"], assoc["other_detections"], noise


def _curves_of(
    ds: xr.Dataset,
    session: Any,
    cfg: AnalysisConfig,
    chain_cfg: Any,
    progress: Callable[[Iterable[Any], int], Iterable[Any]] | None,
) -> tuple[xr.Dataset, list[str]]:
    if is_adc(ds):
        from radarlab.chain.pipeline import process

        ranges = [t.range_m for t in session.targets] or None
        proc = process(ds, chain_cfg, target_ranges_m=ranges, progress=progress)
        return adc_curves(proc, session, cfg)
    if not session.targets:
        raise InputError(
            "a detection log can only be analysed against reference targets, and the session lists none",
            path=session.manifest,
            fix="add [[targets]] to the manifest",
        )
    detected, snr, n_false, noise = _association(ds, session, cfg)
    return detection_curves(detected, snr, n_false, session, cfg, noise_db=noise)


def _cached_curves(
    cache: Cache, key: str, make: Callable[[], tuple[xr.Dataset, list[str]]]
) -> tuple[xr.Dataset, list[str]]:
    stored = cache.get_dataset(key)
    notes = cache.get_json(key)
    if stored is not None and notes is not None:
        cache.hits += 1
        return stored, list(notes.get("warnings", []))
    cache.misses += 1
    curves, warns = make()
    if cache.enabled:
        cache.put_dataset(key, curves)
        cache.put_json(key, {"warnings": warns})
        back = cache.get_dataset(key)
        if back is not None:
            curves = back
    return curves, warns


#: The twin's default seed (``radarlab compare --seed``). A fixed constant, independent of any
#: seed the recording was made with: the twin knows the set-up, not the interferers' draws.
DEFAULT_TWIN_SEED = 20261214
#: Default twin length: ``TWIN_FACTOR`` times the recording's frames per step, at least
#: ``TWIN_MIN_FACTOR`` times, and otherwise capped at ``TWIN_MAX_FRAMES`` frames in all.
TWIN_FACTOR = 32
TWIN_MIN_FACTOR = 8
TWIN_MAX_FRAMES = 3000


def twin_seed(session: Any, seed: int | None) -> int:
    """The twin's seed: ``seed`` if given, else :data:`DEFAULT_TWIN_SEED`. A ``[simulation] seed``
    in the manifest is not used (see :func:`run_comparison`'s warning): a seed written beside a
    recording may be the one it was made with, and replaying it would make measurement and twin
    agree by construction."""
    return DEFAULT_TWIN_SEED if seed is None else int(seed)


def default_twin_frames_per_step(recording_frames_per_step: int, n_steps: int) -> int:
    """Frames per activation step of the twin when not given: ``TWIN_FACTOR`` x the recording's
    (largest) step, but no more than ``TWIN_MAX_FRAMES`` in all unless that would give fewer than
    ``TWIN_MIN_FACTOR`` x; always a whole multiple of the recording's step, so that the twin
    splits into recording-length pseudo-recordings."""
    per = max(1, int(recording_frames_per_step))
    cap = TWIN_MAX_FRAMES // max(1, int(n_steps))
    factor = max(TWIN_MIN_FACTOR, min(TWIN_FACTOR, cap // per))
    return int(factor * per)


def twin_layout(session: Any, frames_per_step: int | None = None, *, n_frames: int | None = None) -> Any:
    """The twin's layout (:func:`radarlab.sim.layouts.layout_from_session`): with
    ``frames_per_step`` every activation step of the plan, in order, gets that many frames
    (the twin estimates each step's expectation, so it runs longer than the recording);
    else ``n_frames`` frames with the plan as recorded."""
    from dataclasses import replace

    from radarlab.sim.layouts import layout_from_session

    layout = layout_from_session(session)
    if frames_per_step is None:
        return layout if n_frames is None else layout.with_frames(n_frames)
    n = int(frames_per_step)
    if n < 1:
        raise InputError(f"twin frames per step must be >= 1, got {frames_per_step!r}")
    if not layout.activation:
        return layout.with_frames(n)
    plan = tuple((j * n, ids) for j, (_, ids) in enumerate(layout.activation))
    return replace(layout, activation=plan, n_frames=n * len(plan))


def simulate_twin(
    session: Any,
    *,
    seed: int | Sequence[int],
    detections: bool = False,
    noise: bool = True,
    n_frames: int | None = None,
    frames_per_step: int | None = None,
    chain_config: Any = None,
) -> xr.Dataset:
    """The simulated twin of a session: the same waveform, receiver, targets, interferers and
    activation plan (:func:`twin_layout`; ``frames_per_step`` frames in every step, else
    ``n_frames`` or the recording's), the scene and every frame drawn from
    ``numpy.random.default_rng(seed)``. ``detections`` runs it through the chain's detector
    (``chain_config``, default CA-CFAR) and returns a detection dataset, as a detection-level
    radar logs it; ``noise=False`` leaves the thermal noise out (the fixture generator adds its
    own)."""
    from radarlab.sim.ifsim import simulate_adc, simulate_detections
    from radarlab.sim.layouts import build_scene

    layout = twin_layout(session, frames_per_step, n_frames=n_frames)
    rng = np.random.default_rng(seed)
    scene = build_scene(layout, rng)
    if detections:
        from radarlab.chain.pipeline import ChainConfig

        return simulate_detections(
            layout.host,
            scene,
            n_frames=layout.n_frames,
            rng=rng,
            config=chain_config or ChainConfig(detector="ca_cfar"),
        )
    return simulate_adc(layout.host, scene, n_frames=layout.n_frames, rng=rng, noise=noise)


#: Frames the twin simulates at a time (bounded memory however long the twin is).
TWIN_CHUNK_FRAMES = 200


def _concat_frames(parts: list[Any]) -> Any:
    return xr.concat(parts, dim="frame", coords="minimal", compat="override", combine_attrs="override")


def twin_curves(
    session: Any,
    *,
    seed: int,
    frames_per_step: int,
    detections: bool,
    cfg: AnalysisConfig,
    chain_cfg: Any,
    chunk_frames: int | None = None,
    progress: Callable[[Iterable[Any], int], Iterable[Any]] | None = None,
) -> tuple[xr.Dataset, list[str]]:
    """The twin's curves: every activation step simulated as ``frames_per_step`` frames, in
    chunks of ``chunk_frames`` (the recording's frames per step; at most
    :data:`TWIN_CHUNK_FRAMES`), each chunk with its own scene (interferer timing, drift and, for
    preset-type waveforms, the waveform draw) and frames from
    ``numpy.random.default_rng([seed, step, chunk])``: each chunk is a pseudo-recording of the
    step. Each chunk goes through the chain (ADC sessions) or the chain's detector and the
    target association (detection sessions) and only the per-frame results are kept, so memory
    stays bounded.

    Errors: frames of one chunk share a timing draw, so the twin's standard errors
    (``noise_rise_se_db``, ``snr_loss_se_db``; intervals = value +- 1.96 SE) come from the spread
    of the chunk means (:func:`analyses.uncertainty.chunk_errors`), and
    ``*_recording_sd_db`` says how far one recording of the chunk's length scatters around the
    expectation."""
    from dataclasses import replace

    from radarlab.sim.ifsim import simulate_adc, simulate_detections
    from radarlab.sim.layouts import build_scene

    layout = twin_layout(session, frames_per_step)
    plan = layout.activation or ((0, frozenset(p.id for p in layout.interferers)),)
    n = int(frames_per_step)
    size = max(1, min(TWIN_CHUNK_FRAMES, int(chunk_frames or TWIN_CHUNK_FRAMES), n))
    chunks = [(j, ids, c0) for j, (_, ids) in enumerate(plan) for c0 in range(0, n, size)]
    ranges = [t.range_m for t in session.targets] or None
    per: list[Any] = []
    chunk_of: list[np.ndarray] = []
    offset = 0
    for k, (j, ids, c0) in enumerate(chunks):
        m = min(size, n - c0)
        chunk_of.append(np.full(m, k))
        rng = np.random.default_rng([int(seed), j, c0])
        scene = replace(build_scene(layout, rng), activation=((0, frozenset(ids)),))
        frames = np.arange(offset, offset + m)
        if detections:
            from radarlab.chain.pipeline import ChainConfig

            det = simulate_detections(
                layout.host, scene, n_frames=m, rng=rng, config=chain_cfg or ChainConfig(detector="ca_cfar")
            )
            d, snr, n_false, noise = _association(det, session, cfg)
            part = [
                x.assign_coords(frame=frames) if x is not None else None for x in (d, snr, n_false, noise)
            ]
        else:
            from radarlab.chain.pipeline import process

            adc = simulate_adc(layout.host, scene, n_frames=m, rng=rng)
            proc = process(adc, chain_cfg, target_ranges_m=ranges)
            keep = [v for v in ("noise_floor_db", "reference_snr_db", "range_doppler") if v in proc]
            part = proc[keep].assign_coords(frame=frames).load()
        per.append(part)
        offset += m
    chunk = np.concatenate(chunk_of)
    if detections:
        from analyses.snr import target_snr_from_log

        cols = list(zip(*per))
        joined = [None if col[0] is None else _concat_frames(list(col)) for col in cols]
        curves, warns = detection_curves(joined[0], joined[1], joined[2], session, cfg, noise_db=joined[3])
        floor, snr = joined[3], target_snr_from_log(joined[0], joined[1])
    else:
        proc = _concat_frames(per)
        curves, warns = adc_curves(proc, session, cfg)
        floor = proc["noise_floor_db"]
        snr = proc["reference_snr_db"] if "reference_snr_db" in proc else None
        if snr is not None:
            snr = snr.assign_coords(target=curves["target"].values)
    return _chunk_errors(curves, chunk, floor, snr, cfg), warns


def _chunk_errors(
    curves: xr.Dataset, chunk: np.ndarray, floor: xr.DataArray | None, snr: xr.DataArray | None, cfg: Any
) -> xr.Dataset:
    """Replace the twin's frame-bootstrap errors by the chunk-based ones (see :func:`twin_curves`)."""
    from analyses.uncertainty import chunk_errors

    ref = int(curves.attrs["baseline_n_active"])
    z = 1.959963984540054
    for name, values, how in (
        ("noise_rise", floor, cfg.noise_averaging),
        ("snr_loss", snr, cfg.snr_averaging),
    ):
        if values is None or f"{name}_db" not in curves:
            continue
        err = chunk_errors(values.transpose("frame", ...), chunk, how=how, baseline_n_active=ref, name=name)
        for var in (f"{name}_se_db", f"{name}_recording_sd_db"):
            curves[var] = err[var].assign_coords(step=curves["step"]).drop_vars(["n_active", "n_frames"])
        value, se = curves[f"{name}_db"], curves[f"{name}_se_db"]
        curves[f"{name}_lo_db"] = (value - z * se).assign_attrs(units="dB", long_name="value - 1.96 SE")
        curves[f"{name}_hi_db"] = (value + z * se).assign_attrs(units="dB", long_name="value + 1.96 SE")
    curves.attrs["twin_chunk_frames"] = int(np.bincount(chunk).max())
    return curves


def expected_rise_db(session: Any, counts: Any, *, seed: int) -> list[float]:
    """Closed-form expected noise-floor rise (dB) of a session's twin
    (:func:`radarlab.sim.interference.expected_noise_rise_db`: the expectation over interferer
    timing and carriers that a long recording averages to) with the interferers of the
    activation step that has ``n`` on, for each ``n`` in ``counts`` (NaN where no step has
    that many)."""
    from radarlab.sim.interference import expected_noise_rise_db
    from radarlab.sim.layouts import build_scene, layout_from_session

    layout = layout_from_session(session)
    scene = build_scene(layout, np.random.default_rng(int(seed)))
    by_id = {itf.id: itf for itf in scene.interferers}
    sets: dict[int, frozenset[int]] = {}
    for step in session.activation:
        sets.setdefault(len(step.active), frozenset(step.active))
    out = []
    for n in counts:
        ids = sets.get(int(n))
        out.append(
            float("nan")
            if ids is None
            else expected_noise_rise_db(layout.host, [by_id[i] for i in ids if i in by_id])
        )
    return out


def _curve_parts(curves: xr.Dataset, name: str) -> dict[str, xr.DataArray | None]:
    """The curve ``name`` ("noise_rise_db" or "snr_loss_db[target]") of a curves dataset with its
    standard error and interval (None where absent)."""
    if name == "noise_rise_db":
        if "noise_rise_db" not in curves:
            return {}
        pick = lambda v: curves[v] if v in curves else None  # noqa: E731
        return {
            "curve": curves["noise_rise_db"],
            "se": pick("noise_rise_se_db"),
            "lo": pick("noise_rise_lo_db"),
            "hi": pick("noise_rise_hi_db"),
            "expected": pick("noise_rise_expected_db"),
            "recording_sd": pick("noise_rise_recording_sd_db"),
        }
    tname = name[len("snr_loss_db[") : -1]
    if "snr_loss_db" not in curves or tname not in curves["target"].values:
        return {}

    def pick_t(v: str) -> xr.DataArray | None:
        return curves[v].sel(target=tname, drop=True) if v in curves else None

    return {
        "curve": pick_t("snr_loss_db"),
        "se": pick_t("snr_loss_se_db"),
        "lo": pick_t("snr_loss_lo_db"),
        "hi": pick_t("snr_loss_hi_db"),
        "expected": None,
        "recording_sd": pick_t("snr_loss_recording_sd_db"),
    }


def _agreement_of(
    name: str, measured: xr.Dataset, simulated: xr.Dataset, tolerance_db: float
) -> Agreement | None:
    m, s = _curve_parts(measured, name), _curve_parts(simulated, name)
    if not m or not s:
        return None
    interval = (m["lo"], m["hi"]) if m["lo"] is not None and m["hi"] is not None else None
    try:
        return agreement(
            m["curve"],
            s["curve"],
            tolerance_db=tolerance_db,
            name=name,
            measured_se_db=m["se"],
            simulated_se_db=s["se"],
            measured_interval_db=interval,
            expected_db=s["expected"],
            recording_sd_db=s["recording_sd"],
        )
    except ValueError:
        return None  # the target was never seen in one of the two: nothing to compare


def _agreements(measured: xr.Dataset, simulated: xr.Dataset, tolerance_db: float) -> list[Agreement]:
    names = []
    prim = primary_loss(measured)
    if prim is not None:
        names.append(prim[0])
    if "snr_loss_db" in measured:
        names += [f"snr_loss_db[{t}]" for t in measured["target"].values if f"snr_loss_db[{t}]" not in names]
    out = [_agreement_of(n, measured, simulated, tolerance_db) for n in names]
    return [a for a in out if a is not None]


def _headline(curves: xr.Dataset) -> dict[str, Any]:
    last = -1
    out: dict[str, Any] = {"max_n_active": int(curves["n_active"].values[last])}
    if "noise_rise_db" in curves:
        out["noise_rise_at_max_db"] = float(curves["noise_rise_db"].values[last])
    if "max_range_predicted_m" in curves:
        r = curves["max_range_predicted_m"].values
        out["range_loss_at_max_fraction"] = float(1 - r[last] / r[0]) if np.isfinite(r[0]) and r[0] else None
    if "max_range_measured_m" in curves:
        out["max_range_clean_m"] = float(curves["max_range_measured_m"].values[0])
        out["max_range_at_max_m"] = float(curves["max_range_measured_m"].values[last])
    if "snr_db" in curves:
        for t in curves["target"].values:
            out[f"snr_clean_db[{t}]"] = float(curves["snr_db"].sel(target=t).values[0])
            out[f"snr_loss_at_max_db[{t}]"] = float(curves["snr_loss_db"].sel(target=t).values[last])
    if "degraded_from_n_active" in curves:
        for t in curves["target"].values:
            out[f"degraded_from_n_active[{t}]"] = int(curves["degraded_from_n_active"].sel(target=t))
            out[f"lost_from_n_active[{t}]"] = int(curves["lost_from_n_active"].sel(target=t))
    if "det_false_per_frame" in curves:
        for d in curves["detector"].values:
            fa = curves["det_false_per_frame"].sel(detector=d).values
            out[f"false_per_frame_clean[{d}]"] = float(fa[0])
            out[f"false_per_frame_at_max[{d}]"] = float(fa[last])
    if "mean_extra_loss_db" in curves.attrs:
        out["first_similar_n_active"] = int(curves.attrs["first_similar_n_active"])
        out["mean_extra_loss_similar_db"] = float(curves.attrs["mean_extra_loss_db"])
    return out


def _compare_frames(ds: xr.Dataset, measured: xr.Dataset) -> tuple[int | None, int | None]:
    """Positions of the clean frame (no interferer, every chirp received) and of the interfered
    frame with the highest noise floor (else the first with the most interferers on)."""
    act = np.asarray(ds["active_interferers"].values)
    ok = np.asarray(ds["valid"].values).all(axis=1) if "valid" in ds.coords else np.ones(act.size, bool)
    clean = np.flatnonzero((act == 0) & ok)
    if clean.size == 0:
        clean = np.flatnonzero(act == 0)
    hit = np.flatnonzero(act > 0)
    if clean.size == 0 or hit.size == 0:
        return None, None
    if "frame_noise_floor_db" in measured:
        floor = np.asarray(measured["frame_noise_floor_db"].values, dtype=float)
        if floor.size == act.size:
            return int(clean[0]), int(hit[np.nanargmax(floor[hit])])
    return int(clean[0]), int(hit[np.argmax(act[hit])])


def _figures(
    session: Any,
    ds: xr.Dataset,
    measured: xr.Dataset,
    simulated: xr.Dataset | None,
    chain_cfg: Any,
    extra_warnings: list[str],
    mitig: xr.Dataset | None = None,
) -> list[ReportFigure]:
    figs: list[ReportFigure] = []
    if "noise_rise_db" in measured:
        figs.append(
            ReportFigure(
                "fig-noise-floor",
                "Left: noise-floor rise per activation step, the recording (blue, bars: bootstrap interval "
                "over its frames) against the simulated twin (red, bars: Monte Carlo interval) and the "
                "simulator's closed-form expectation (black). Right: the recording's floor frame by frame "
                "with each step's mean (blue) and the twin's (red dashed).",
                figure_png_base64(noise_rise_figure(measured, simulated)),
            )
        )
    if "snr_db" in measured:
        figs.append(
            ReportFigure(
                "fig-snr",
                "Reference-target SNR loss per activation step against the clean step, the recording "
                "(bootstrap interval) against the twin (Monte Carlo interval).",
                figure_png_base64(snr_figure(measured, simulated)),
            )
        )
    if "max_range_measured_m" in measured or "max_range_predicted_m" in measured:
        figs.append(
            ReportFigure(
                "fig-range",
                "Maximum detection range: radar equation from the loss, and the "
                "farthest reference target detected in enough frames.",
                figure_png_base64(range_figure(measured, simulated)),
            )
        )
    if "det_false_per_frame" in measured:
        figs.append(
            ReportFigure(
                "fig-detectors",
                "Detector comparison on the measured maps: CA-CFAR against a "
                "fixed threshold calibrated on the interference-free frames.",
                figure_png_base64(detector_figure(measured)),
            )
        )
    if mitig is not None:
        figs.append(
            ReportFigure(
                "fig-mitigation",
                "Noise-floor rise and reference-target SNR loss of the recording per activation step, "
                "without mitigation and with each mitigation, against the unmitigated clean step.",
                figure_png_base64(mitigation_figure(mitig)),
            )
        )
    from radarlab.viz import figures as vizfig

    if is_adc(ds):
        clean, hit = _compare_frames(ds, measured)
        if clean is not None and hit is not None:
            fig = vizfig.signal_maps_figure(
                ds,
                ds,
                config=chain_cfg,
                clean_frame=clean,
                interfered_frame=hit,
                target_ranges_m=[t.range_m for t in session.targets] or None,
            )
            figs.append(
                ReportFigure(
                    "fig-signal-maps",
                    "Signal maps of one interference-free and one interfered "
                    "frame: after sampling, after the range FFT, after the Doppler FFT.",
                    figure_png_base64(fig),
                )
            )
        else:
            extra_warnings.append("no pair of interference-free and interfered frames: signal maps left out")
    figs.append(
        ReportFigure(
            "fig-setup",
            "The session's set-up seen from above (host at the origin).",
            figure_png_base64(vizfig.top_view_figure(session)),
        )
    )
    return figs


def _mitigation_eval(
    ds: xr.Dataset, session: Any, cfg: AnalysisConfig, cache: Cache, files: list[Path], texts: list[str]
) -> xr.Dataset | None:
    """Noise-floor rise and reference-target SNR per step with and without every mitigation
    (:func:`analyses.mitigation_eval.evaluate_mitigation`) on the measured ADC data, cached."""
    from analyses.mitigation_eval import EVAL_METHODS, evaluate_mitigation

    if not is_adc(ds) or not session.targets:
        return None
    key = cache.key(
        "mitigation-eval", files=files, texts=texts, params={"methods": list(EVAL_METHODS), "v": 1}
    )
    stored = cache.get_dataset(key)
    if stored is not None:
        cache.hits += 1
        return stored
    cache.misses += 1
    out = evaluate_mitigation(
        ds,
        target_ranges_m=[t.range_m for t in session.targets],
        methods=EVAL_METHODS,
        baseline=cfg.baseline if cfg.baseline in ("clean", "lowest") else "lowest",
        frames_per_block=16,
    )
    out = out.assign_coords(target=[t.name for t in session.targets])
    if cache.enabled:
        cache.put_dataset(key, out)
    return out


def mitigation_to_json(ev: xr.Dataset) -> dict[str, Any]:
    """The mitigation evaluation as plain lists: per method the rise, its reduction and per
    target the SNR loss and the peak's range, over ``n_active``."""
    out: dict[str, Any] = {"n_active": [int(v) for v in ev["n_active"].values], "methods": {}}
    for m in ev["mitigation"].values:
        e = ev.sel(mitigation=m)
        out["methods"][str(m)] = {
            "noise_rise_db": [float(v) for v in e["noise_rise_db"].values],
            "rise_reduction_db": [float(v) for v in e["rise_reduction_db"].values],
            "snr_loss_db": {
                str(t): [float(v) for v in e["snr_loss_db"].sel(target=t).values] for t in ev["target"].values
            },
            "peak_range_m": {
                str(t): [float(v) for v in e["peak_range_m"].sel(target=t).values]
                for t in ev["target"].values
            },
            "hit_fraction": [float(v) for v in e["hit_fraction"].values],
        }
    return out


def run_comparison(
    session_path: str | Path,
    *,
    out_dir: str | Path | None = None,
    simulate: bool = True,
    seed: int | None = None,
    tolerance_db: float = DEFAULT_TOLERANCE_DB,
    mitigate: str | None = None,
    twin_frames_per_step: int | None = None,
    evaluate_mitigations: bool = True,
    rerun: bool = False,
    cache: Cache | None = None,
    step: Progress | None = None,
    frame_progress: Callable[[Iterable[Any], int], Iterable[Any]] | None = None,
) -> ComparisonResult:
    """Run the comparison of one session and (with ``out_dir``) write the report folder:
    ``report.html``, ``metrics.json``, ``curves_measured.nc`` / ``curves_simulated.nc`` and,
    with ``rerun``, ``session.rrd``. ``step(label)`` is called as each stage starts.

    The twin is drawn from ``seed`` (default :data:`DEFAULT_TWIN_SEED`) with
    ``twin_frames_per_step`` frames in every activation step (default
    :func:`default_twin_frames_per_step`); its per-step Monte Carlo errors and the recording's
    bootstrap errors decide the verdicts (:mod:`analyses.compare`). ``evaluate_mitigations``
    adds, for ADC sessions with reference targets, the rise and SNR loss with each mitigation."""
    from ingest.recording import open_session
    from ingest.session import load_session

    if mitigate is not None:
        from radarlab.chain.mitigation import check_method

        check_method(mitigate)
    if twin_frames_per_step is not None and int(twin_frames_per_step) < 1:
        raise InputError(f"twin frames per step must be >= 1, got {twin_frames_per_step!r}")
    note = step or (lambda label: None)
    cache = cache if cache is not None else Cache()
    note("ingest")
    session = load_session(session_path)
    seed = twin_seed(session, seed)
    with pywarnings.catch_warnings(record=True) as caught:
        pywarnings.simplefilter("always")
        ds = open_session(session)
    warns = [str(w.message) for w in caught]
    if "seed" in dict(session.simulation or {}):
        warns.append(
            f"[simulation] seed = {session.simulation['seed']} in the manifest is not used: the twin draws "
            f"its own interference timing from --seed (here {seed})"
        )
    cfg = _analysis_config(session)
    chain_cfg = _chain_config(session, mitigate)
    manifest_text = session.manifest.read_text(encoding="utf-8")
    files = list(session.recording.files) if session.recording else []
    if session.recording and session.recording.waveform_file:
        files.append(session.recording.waveform_file)
    params = {"analysis": cfg.to_dict(), "chain": chain_cfg.to_json(), "format": CURVES_FORMAT}

    note("measured curves")
    key_m = cache.key("curves-measured", files=files, texts=[manifest_text], params=params)
    measured, w_m = _cached_curves(
        cache, key_m, lambda: _curves_of(ds, session, cfg, chain_cfg, frame_progress)
    )
    warns += w_m
    simulated = None
    agreements: list[Agreement] = []
    twin_fps = None
    if simulate:
        note("simulated twin")
        n_steps = int(measured.sizes["step"])
        rec_fps = int(measured["n_frames"].max())
        twin_fps = int(twin_frames_per_step or default_twin_frames_per_step(rec_fps, n_steps))
        wf_files = (
            [session.recording.waveform_file] if session.recording and session.recording.waveform_file else []
        )
        key_s = cache.key(
            "curves-simulated",
            files=wf_files,
            texts=[manifest_text],
            params={**params, "seed": int(seed), "frames_per_step": twin_fps, "chunk": rec_fps},
        )

        def make_sim() -> tuple[xr.Dataset, list[str]]:
            return twin_curves(
                session,
                seed=seed,
                frames_per_step=twin_fps,
                detections=not is_adc(ds),
                cfg=cfg,
                chain_cfg=chain_cfg,
                chunk_frames=rec_fps,
            )

        simulated, w_s = _cached_curves(cache, key_s, make_sim)
        if "noise_rise_db" in simulated and session.activation and is_adc(ds):
            simulated["noise_rise_expected_db"] = xr.DataArray(
                expected_rise_db(session, simulated["n_active"].values, seed=seed),
                dims="step",
                attrs={"units": "dB", "long_name": "closed-form expected noise-floor rise"},
            )
        warns += [f"simulation: {w}" for w in w_s]
        note("compare")
        agreements = _agreements(measured, simulated, tolerance_db)
        if not agreements:
            warns.append("the measured and simulated curves share no step: nothing to compare")
    else:
        note("compare")
    mitig = None
    note("mitigation")
    if evaluate_mitigations and is_adc(ds):
        try:
            mitig = _mitigation_eval(ds, session, cfg, cache, files, [manifest_text])
        except InputError as err:
            warns.append(f"mitigation evaluation left out: {err}")
    primary = agreements[0] if agreements else None
    metrics: dict[str, Any] = {
        "session": {
            "name": session.name,
            "environment": session.environment,
            "radar": session.radar,
            "manifest": str(session.manifest),
            "kind": "adc" if is_adc(ds) else "detections",
            "format": session.recording.format if session.recording else "",
            "n_frames": int(ds.sizes["frame"]),
        },
        "radarlab_version": __version__,
        "seed": int(seed) if simulate else None,
        "tolerance_db": float(tolerance_db),
        "analysis": cfg.to_dict(),
        "mitigation": mitigate,
        "primary_curve": primary.name if primary else None,
        "passed": primary.passed if primary else None,
        "verdict": primary.verdict if primary else None,
        "twin_frames_per_step": twin_fps,
        "max_abs_difference_db": primary.max_abs_difference_db if primary else None,
        "mean_difference_db": primary.mean_difference_db if primary else None,
        "agreement": [a.summary() for a in agreements],
        "measured": curves_to_json(measured),
        "simulated": curves_to_json(simulated) if simulated is not None else None,
        "headline": {
            "measured": _headline(measured),
            **({"simulated": _headline(simulated)} if simulated is not None else {}),
        },
        "mitigation_eval": mitigation_to_json(mitig) if mitig is not None else None,
        "warnings": warns,
        "method": (
            f"Frames grouped by the number of active interferers; noise floor per frame "
            f"{measured.attrs.get('averaging', 'power')}-averaged within a step, reference-target SNR "
            f"{measured.attrs.get('snr_averaging', 'db')}-averaged over the frames where the target was "
            f"seen; rises and losses relative to the step with {measured.attrs.get('baseline_n_active')} "
            f"active; a target counts as detected in a step when seen in at least "
            f"{cfg.detect_fraction:.0%} of its frames; errors: bootstrap over the frames of each step "
            f"and of the reference step ({cfg.n_boot} resamples, seed {cfg.bootstrap_seed}, "
            f"{cfg.confidence:.0%} intervals); the twin (seed {seed}) simulates {twin_fps} frames per "
            f"step, so its bootstrap error is its Monte Carlo error; agreement = measured minus "
            f"simulated per step, judged on the {primary.name if primary else 'primary'} curve: pass "
            f"when within {tolerance_db:g} dB, fail when beyond {tolerance_db:g} dB + 2 combined "
            f"standard errors, else inconclusive."
        ),
    }
    result = ComparisonResult(
        metrics=metrics,
        curves={
            "measured": measured,
            **({"simulated": simulated} if simulated is not None else {}),
            **({"mitigation": mitig} if mitig is not None else {}),
        },
        agreements=agreements,
    )
    if out_dir is None:
        note("figures")
        note("report")
        return result
    note("figures")
    figs = _figures(session, ds, measured, simulated, chain_cfg, warns, mitig)
    note("report")
    written = write_report(
        out_dir, metrics, figs, title=f"radarlab compare: {session.name}", curves=result.curves
    )
    result.files = {
        "html": written.html,
        "metrics": written.metrics,
        **{f"curves_{k}": v for k, v in written.curves.items()},
    }
    if rerun:
        from radarlab.viz.rerun import ViewOptions, write_rrd

        result.files["rrd"] = Path(out_dir) / f"{session.name}.rrd"
        write_rrd(ds, result.files["rrd"], session=session, options=ViewOptions(config=chain_cfg))
    return result
