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
from collections.abc import Callable, Iterable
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
CURVES_FORMAT = 2
#: Steps of the job, for the progress bar.
STAGES = ("ingest", "measured curves", "simulated twin", "compare", "figures", "report")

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


def check_manifest(session: Any, ds: xr.Dataset) -> None:
    """Raise :class:`InputError` where the manifest contradicts its files: a ``[waveform]``
    table that disagrees with the recording's waveform file, or a ``[simulation] n_frames``
    that is not the recording's frame count."""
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


def twin_seed(session: Any, seed: int | None) -> int:
    """The twin's seed: ``seed`` if given, else the session's ``[simulation] seed``, else 1."""
    if seed is not None:
        return int(seed)
    return int(dict(session.simulation or {}).get("seed", 1))


def simulate_twin(
    session: Any,
    *,
    seed: int,
    detections: bool = False,
    noise: bool = True,
    n_frames: int | None = None,
    chain_config: Any = None,
) -> xr.Dataset:
    """The simulated twin of a session: the same waveform, receiver, targets, interferers and
    activation plan (:func:`radarlab.sim.layouts.layout_from_session`), the scene and every
    frame drawn from ``numpy.random.default_rng(seed)``. ``detections`` runs it through the
    chain's detector (``chain_config``, default CA-CFAR) and returns a detection dataset, as a
    detection-level radar logs it; ``noise=False`` leaves the thermal noise out (the fixture
    generator adds its own)."""
    from radarlab.sim.ifsim import simulate_adc, simulate_detections
    from radarlab.sim.layouts import build_scene, layout_from_session

    layout = layout_from_session(session)
    if n_frames is not None:
        layout = layout.with_frames(n_frames)
    rng = np.random.default_rng(int(seed))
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


def _agreements(measured: xr.Dataset, simulated: xr.Dataset, tolerance_db: float) -> list[Agreement]:
    out = []
    prim = primary_loss(measured)
    if prim is not None:
        name, curve = prim
        sim_curve = (
            simulated["noise_rise_db"] if name == "noise_rise_db" and "noise_rise_db" in simulated else None
        )
        if sim_curve is None and name.startswith("snr_loss_db[") and "snr_loss_db" in simulated:
            tname = name[len("snr_loss_db[") : -1]
            if tname in simulated["target"].values:
                sim_curve = simulated["snr_loss_db"].sel(target=tname, drop=True)
        if sim_curve is not None:
            out.append(agreement(curve, sim_curve, tolerance_db=tolerance_db, name=name))
    if "snr_loss_db" in measured and "snr_loss_db" in simulated:
        for tname in measured["target"].values:
            label = f"snr_loss_db[{tname}]"
            if any(a.name == label for a in out) or tname not in simulated["target"].values:
                continue
            try:
                out.append(
                    agreement(
                        measured["snr_loss_db"].sel(target=tname, drop=True),
                        simulated["snr_loss_db"].sel(target=tname, drop=True),
                        tolerance_db=tolerance_db,
                        name=label,
                    )
                )
            except ValueError:
                continue  # the target was never seen in one of the two: nothing to compare
    return out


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
) -> list[ReportFigure]:
    figs: list[ReportFigure] = []
    if "noise_rise_db" in measured:
        figs.append(
            ReportFigure(
                "fig-noise-floor",
                "Noise-floor rise and absolute floor per activation step, "
                "measured (blue) against simulated (red); bars: 1-sigma spread of the frames.",
                figure_png_base64(noise_rise_figure(measured, simulated)),
            )
        )
    if "snr_db" in measured:
        figs.append(
            ReportFigure(
                "fig-snr",
                "Reference-target SNR per activation step, measured against simulated.",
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


def run_comparison(
    session_path: str | Path,
    *,
    out_dir: str | Path | None = None,
    simulate: bool = True,
    seed: int | None = None,
    tolerance_db: float = DEFAULT_TOLERANCE_DB,
    mitigate: str | None = None,
    rerun: bool = False,
    cache: Cache | None = None,
    step: Progress | None = None,
    frame_progress: Callable[[Iterable[Any], int], Iterable[Any]] | None = None,
) -> ComparisonResult:
    """Run the comparison of one session and (with ``out_dir``) write the report folder:
    ``report.html``, ``metrics.json``, ``curves_measured.nc`` / ``curves_simulated.nc`` and,
    with ``rerun``, ``session.rrd``. ``step(label)`` is called as each stage starts."""
    from ingest.recording import open_session
    from ingest.session import load_session

    note = step or (lambda label: None)
    cache = cache if cache is not None else Cache()
    note("ingest")
    session = load_session(session_path)
    seed = twin_seed(session, seed)
    with pywarnings.catch_warnings(record=True) as caught:
        pywarnings.simplefilter("always")
        ds = open_session(session)
    warns = [str(w.message) for w in caught]
    check_manifest(session, ds)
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
    if simulate:
        note("simulated twin")
        wf_files = (
            [session.recording.waveform_file] if session.recording and session.recording.waveform_file else []
        )
        key_s = cache.key(
            "curves-simulated",
            files=wf_files,
            texts=[manifest_text],
            params={**params, "seed": int(seed), "n_frames": int(ds.sizes["frame"])},
        )

        def make_sim() -> tuple[xr.Dataset, list[str]]:
            twin = simulate_twin(
                session,
                seed=seed,
                detections=not is_adc(ds),
                n_frames=int(ds.sizes["frame"]),
                chain_config=chain_cfg,
            )
            return _curves_of(twin, session, cfg, chain_cfg, frame_progress)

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
        "max_abs_difference_db": primary.max_abs_difference_db if primary else None,
        "mean_difference_db": primary.mean_difference_db if primary else None,
        "agreement": [a.summary() for a in agreements],
        "measured": curves_to_json(measured),
        "simulated": curves_to_json(simulated) if simulated is not None else None,
        "headline": {
            "measured": _headline(measured),
            **({"simulated": _headline(simulated)} if simulated is not None else {}),
        },
        "warnings": warns,
        "method": (
            f"Frames grouped by the number of active interferers; noise floor per frame "
            f"{measured.attrs.get('averaging', 'power')}-averaged within a step, reference-target SNR "
            f"{measured.attrs.get('snr_averaging', 'db')}-averaged over the frames where the target was "
            f"seen; rises and losses relative to the step with {measured.attrs.get('baseline_n_active')} "
            f"active; a target counts as detected in a step when seen in at least "
            f"{cfg.detect_fraction:.0%} of its frames; agreement = measured minus simulated per step, "
            f"judged on the {primary.name if primary else 'primary'} curve against {tolerance_db:g} dB."
        ),
    }
    result = ComparisonResult(
        metrics=metrics,
        curves={"measured": measured, **({"simulated": simulated} if simulated is not None else {})},
        agreements=agreements,
    )
    if out_dir is None:
        note("figures")
        note("report")
        return result
    note("figures")
    figs = _figures(session, ds, measured, simulated, chain_cfg, warns)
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
        from radarlab.viz.rerun import write_rrd

        result.files["rrd"] = Path(out_dir) / f"{session.name}.rrd"
        write_rrd(ds, result.files["rrd"], session=session)
    return result
