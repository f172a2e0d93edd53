"""The comparison job of ``radarlab compare``: ingest a session, process it, analyse it,
simulate its twin (:mod:`radarlab.sim.twin`, curves by :mod:`analyses.twin_curves`), compare,
and write the report folder (figures by :mod:`analyses.compare_figures`, numbers in the
:class:`analyses.metrics.Metrics` contract).

The measured chain is streamed block by block to a temporary netCDF file, so the recording is
never processed whole in memory. The intermediate results (the per-step curves of each source,
with their warnings, and the rendered figures) are kept in the content-addressed
:class:`analyses.cache.Cache`, keyed on the session's files and manifest, the analysis and
chain settings, the twin's seed and the radarlab version; a second run with the same inputs
reads them back, renders no figure and reports the same numbers.

A campaign (:func:`compare_campaign`) compares several sessions, here in turn or one task per
session on a dask cluster.

What is judged (``passed``, ``--check``): the *primary* curve (:func:`analyses.curves.primary_loss`:
the noise-floor rise for ADC sessions, the SNR loss of the reference target seen most often
for detection logs), measured against simulated, within the tolerance. The SNR loss of every
other reference target is compared and reported too, for information.
"""

from __future__ import annotations

import contextlib
import warnings as pywarnings
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from analyses.agreement import DEFAULT_TOLERANCE_DB, Agreement, agreement
from analyses.cache import Cache
from analyses.curves import AnalysisConfig, adc_curves, detection_curves, detection_statistics, primary_loss
from analyses.metrics import Metrics, SessionInfo, build_metrics
from radarlab.datasets import is_adc
from radarlab.errors import InputError
from radarlab.session import Session
from radarlab.sim.twin import default_twin_frames_per_step, expected_rise_db, twin_chain_config, twin_seed

__all__ = [
    "STAGES",
    "CampaignEntry",
    "ComparisonResult",
    "compare_campaign",
    "compare_one",
    "cached_curves",
    "cached_figures",
    "run_comparison",
    "twin_units",
]

#: Version of the cached curve datasets' layout; part of every cache key (bump when it changes).
CURVES_FORMAT = 6
#: Version of the cached figures (their layout or captions); part of their cache key.
FIGURES_FORMAT = 1
#: Bytes of complex64 ADC cube per block of the mitigation evaluation: every step of it works
#: frame by frame (same numbers for any block), and blocks of a few MiB spend least time per
#: frame (16-frame blocks took 1.7 times as long on field-radar-a, whole recordings longer too).
MITIGATION_BLOCK_BYTES = 8 * 2**20
#: Steps of the job, for the progress bar.
STAGES = ("ingest", "measured curves", "simulated twin", "compare", "mitigation", "figures", "report")

Progress = Callable[[str], None]


@dataclass
class ComparisonResult:
    """What one comparison produced: the metrics (everything in the report), the curves of each
    source, the agreements and the written files."""

    metrics: Metrics
    curves: dict[str, xr.Dataset]
    agreements: list[Agreement]
    files: dict[str, Path] = field(default_factory=dict)

    @property
    def passed(self) -> bool | None:
        """The verdict on the primary curve (None without a simulation)."""
        return self.metrics.get("passed")


def _streamed_adc_curves(
    ds: xr.Dataset,
    session: Session,
    cfg: AnalysisConfig,
    chain_cfg: Any,
    progress: Callable[[Iterable[Any], int], Iterable[Any]] | None,
    scratch: Path | None,
) -> tuple[xr.Dataset, list[str]]:
    """The curves of an ADC recording, its chain streamed block by block
    (:func:`radarlab.chain.pipeline.process_to_netcdf`) into a temporary netCDF file under
    ``scratch`` (default: the system's temporary folder), deleted afterwards.

    Only the per-frame results (floor, reference SNR, counts) are read into memory; the
    range-Doppler map stays in the file, opened lazily, for the analyses to read. Same numbers
    as :func:`radarlab.chain.pipeline.process` (the streamed file is the in-memory result)."""
    import tempfile

    from radarlab.chain.pipeline import process_to_netcdf

    ranges = [t.range_m for t in session.targets] or None
    if scratch is not None:
        scratch.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="radarlab-compare-", dir=scratch) as tmp:
        tree = process_to_netcdf(
            ds, Path(tmp) / "measured.nc", chain_cfg, target_ranges_m=ranges, progress=progress
        )
        try:
            maps = tree["maps"].to_dataset()
            small = [n for n, v in maps.data_vars.items() if "range" not in v.dims]
            maps = maps.assign({n: maps[n].load() for n in small})
            curves, warns = adc_curves(maps, session, cfg)
            curves = curves.load()
        finally:
            tree.close()
    return curves, warns


def _curves_of(
    ds: xr.Dataset,
    session: Session,
    cfg: AnalysisConfig,
    chain_cfg: Any,
    progress: Callable[[Iterable[Any], int], Iterable[Any]] | None,
    scratch: Path | None = None,
) -> tuple[xr.Dataset, list[str]]:
    if is_adc(ds):
        return _streamed_adc_curves(ds, session, cfg, chain_cfg, progress, scratch)
    if not session.targets:
        raise InputError(
            "a detection log can only be analysed against reference targets, and the session lists none",
            path=session.manifest,
            fix="add [[targets]] to the manifest",
        )
    from analyses.association import frame_association

    detected, snr, n_false, noise = frame_association(ds, session.targets, range_tol_m=cfg.gate_m)
    return detection_curves(detected, snr, n_false, session, cfg, noise_db=noise)


def twin_units(simulated: xr.Dataset, cfg: AnalysisConfig) -> xr.Dataset:
    """The twin's curves with its independent units made explicit: coordinate ``n_units`` (step,
    chunks) and the detection errors (rate, farthest target, degraded / lost steps) recomputed
    over chunks rather than frames.

    Frames of one twin chunk share one scene draw (:func:`radarlab.sim.twin.twin_chunks`: each
    step's frames in consecutive chunks of ``twin_chunk_frames``), so a chunk, not a frame, is
    an independent unit. A ``chunk`` coordinate already on ``frame_detected`` is used as given.
    The errors still taken over frames (they may understate) are listed in the attribute
    ``frame_based_errors``."""
    size = simulated.attrs.get("twin_chunk_frames")
    if size is None:
        return simulated
    size = int(size)
    n_frames = simulated["n_frames"].values
    out = simulated.assign_coords(
        n_units=(
            "step",
            -(-n_frames // size),
            {"units": "1", "long_name": "independent chunks (twin scene draws)"},
        )
    )
    out.attrs["detection_units"] = "chunk"
    frame_based = [
        v
        for v in ("noise_floor_se_db", "snr_se_db", "seen_fraction_se", "false_per_frame_se")
        + ("det_false_per_frame_se", "det_detection_rate_se")
        if v in out
    ]
    if frame_based:  # the rises', losses' and detection errors are over chunks; these are not
        out.attrs["frame_based_errors"] = ",".join(frame_based)
    if "frame_detected" not in out:
        return out
    flags = out["frame_detected"]
    if "chunk" not in flags.coords:
        act = flags["active_interferers"].values
        run = np.r_[0, np.cumsum(act[1:] != act[:-1])]
        starts = np.r_[0, np.flatnonzero(act[1:] != act[:-1]) + 1]
        within = np.arange(act.size) - starts[run]
        per_run = -(-np.bincount(run) // size)
        first = np.r_[0, np.cumsum(per_run)[:-1]]
        flags = flags.assign_coords(chunk=("frame", first[run] + within // size))
    return detection_statistics(out.drop_vars("frame_detected"), flags.astype(bool), cfg)


def cached_curves(
    cache: Cache, key: str, make: Callable[[], tuple[xr.Dataset, list[str]]]
) -> tuple[xr.Dataset, list[str]]:
    """Curves and warnings under ``key``: read back from the cache, else made and stored."""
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


def _figures(*args: Any, **kwargs: Any) -> list[Any]:
    from analyses.compare_figures import compare_figures

    return compare_figures(*args, **kwargs)


def cached_figures(
    cache: Cache, key: str, make: Callable[[list[str]], list[Any]], warns: list[str]
) -> list[Any]:
    """The report's figures under ``key`` (a JSON entry: id, caption and PNG of each, and the
    notes the figure choice added to ``warns``): read back from the cache, else rendered with
    ``make(notes)`` and stored. ``key`` is made from the keys of the curves the figures are
    drawn from, so unchanged inputs reuse the rendered PNGs and a changed one renders again."""
    from analyses.report import ReportFigure

    stored = cache.get_json(key)
    if stored is not None:
        cache.hits += 1
        warns += list(stored["warnings"])
        return [ReportFigure(f["id"], f["caption"], f["png_base64"]) for f in stored["figures"]]
    cache.misses += 1
    notes: list[str] = []
    figs = make(notes)
    warns += notes
    cache.put_json(
        key,
        {
            "figures": [{"id": f.id, "caption": f.caption, "png_base64": f.png_base64} for f in figs],
            "warnings": notes,
        },
    )
    return figs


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


def _mitigation_key(cache: Cache, files: list[Path], texts: list[str]) -> str:
    from analyses.mitigation_eval import EVAL_METHODS

    params = {"methods": list(EVAL_METHODS), "v": 1}
    return cache.key("mitigation-eval", files=files, texts=texts, params=params)


def _mitigation_job(ds: xr.Dataset, session: Session, cfg: AnalysisConfig) -> Callable[[], xr.Dataset]:
    """The mitigation evaluation of the recording as a function of no argument (run here or
    in a child, :class:`radarlab.children.BackgroundJobs`)."""

    def job() -> xr.Dataset:
        from analyses.mitigation_eval import EVAL_METHODS, evaluate_mitigation

        frame_bytes = 8 * int(np.prod([ds["adc"].sizes[d] for d in ("chirp", "channel", "sample")]))
        out = evaluate_mitigation(
            ds,
            target_ranges_m=[t.range_m for t in session.targets],
            methods=EVAL_METHODS,
            baseline=cfg.baseline if cfg.baseline in ("clean", "lowest") else "lowest",
            frames_per_block=max(1, MITIGATION_BLOCK_BYTES // frame_bytes),
        )
        return out.assign_coords(target=[t.name for t in session.targets])

    return job


def _mitigation_eval(
    ds: xr.Dataset,
    session: Session,
    cfg: AnalysisConfig,
    cache: Cache,
    files: list[Path],
    texts: list[str],
    pending: Any = None,
    key: str | None = None,
) -> xr.Dataset | None:
    """Noise-floor rise and reference-target SNR per step with and without every mitigation
    (:func:`analyses.mitigation_eval.evaluate_mitigation`) on the measured ADC data, cached.
    ``pending``: the evaluation already started (a :class:`radarlab.children.BackgroundJobs`
    of :func:`_mitigation_job`); None: computed here. ``key``: its cache key, if already made."""
    if not is_adc(ds) or not session.targets:
        return None
    key = key or _mitigation_key(cache, files, texts)
    stored = cache.get_dataset(key)
    if stored is not None:
        cache.hits += 1
        return stored
    cache.misses += 1
    out = pending.result()[0] if pending is not None else _mitigation_job(ds, session, cfg)()
    if cache.enabled:
        cache.put_dataset(key, out)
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
    background: bool = True,
) -> ComparisonResult:
    """Run the comparison of one session and (with ``out_dir``) write the report folder:
    ``report.html``, ``metrics.json``, ``curves_measured.nc`` / ``curves_simulated.nc`` and,
    with ``rerun``, ``session.rrd``. ``step(label)`` is called as each stage starts.

    The twin is drawn from ``seed`` (default :data:`DEFAULT_TWIN_SEED`) with
    ``twin_frames_per_step`` frames in every activation step (default
    :func:`default_twin_frames_per_step`); its per-step Monte Carlo errors and the recording's
    bootstrap errors decide the verdicts (:mod:`analyses.agreement`). ``evaluate_mitigations``
    adds, for ADC sessions with reference targets, the rise and SNR loss with each mitigation.
    ``background``: evaluate the mitigations and draw the figures that need only the
    recording in child processes while the curves and the twin are made, and draw half of the
    other figures in a child beside this process (:class:`radarlab.children.BackgroundJobs`;
    the same results, and where no child can be used everything is done here)."""
    with contextlib.ExitStack() as stack:
        return _run_comparison(
            session_path,
            out_dir=out_dir,
            simulate=simulate,
            seed=seed,
            tolerance_db=tolerance_db,
            mitigate=mitigate,
            twin_frames_per_step=twin_frames_per_step,
            evaluate_mitigations=evaluate_mitigations,
            rerun=rerun,
            cache=cache,
            step=step,
            frame_progress=frame_progress,
            background=background,
            stack=stack,
        )


def _figures_key(cache: Cache, key_m: str, key_s: str | None, mitigation: bool) -> str:
    """Cache key of the report's figures: the keys of the curves they are drawn from."""
    params = {"measured": key_m, "simulated": key_s, "mitigation": mitigation, "format": FIGURES_FORMAT}
    return cache.key("compare-figures", params=params)


def _run_comparison(
    session_path: str | Path,
    *,
    out_dir: str | Path | None,
    simulate: bool,
    seed: int | None,
    tolerance_db: float,
    mitigate: str | None,
    twin_frames_per_step: int | None,
    evaluate_mitigations: bool,
    rerun: bool,
    cache: Cache | None,
    step: Progress | None,
    frame_progress: Callable[[Iterable[Any], int], Iterable[Any]] | None,
    background: bool,
    stack: contextlib.ExitStack,
) -> ComparisonResult:
    """:func:`run_comparison`; a child process it starts is ended by ``stack``'s close."""
    from ingest.manifest import load_session
    from ingest.recording import open_session

    if mitigate is not None:
        from radarlab.chain.mitigation import check_method

        check_method(mitigate)
    if twin_frames_per_step is not None and int(twin_frames_per_step) < 1:
        raise InputError(f"twin frames per step must be >= 1, got {twin_frames_per_step!r}")
    note = step or (lambda label: None)
    cache = cache if cache is not None else Cache()
    note("ingest")
    session = load_session(session_path)
    seed = twin_seed(seed)
    with pywarnings.catch_warnings(record=True) as caught:
        pywarnings.simplefilter("always")
        ds = open_session(session)
    warns = [str(w.message) for w in caught]
    if "seed" in dict(session.simulation or {}):
        warns.append(
            f"[simulation] seed = {session.simulation['seed']} in the manifest is not used: the twin draws "
            f"its own interference timing from --seed (here {seed})"
        )
    cfg = AnalysisConfig.from_mapping({k: v for k, v in dict(session.analysis).items() if k != "chain"})
    chain_cfg = twin_chain_config(session, mitigate)
    manifest_text = session.manifest.read_text(encoding="utf-8")
    files = list(session.recording.files) if session.recording else []
    if session.recording and session.recording.waveform_file:
        files.append(session.recording.waveform_file)
    params = {"analysis": cfg.to_dict(), "chain": chain_cfg.to_json(), "format": CURVES_FORMAT}
    pending_mitig = None
    wants_mitig = evaluate_mitigations and is_adc(ds) and bool(session.targets)
    key_mitig = _mitigation_key(cache, files, [manifest_text]) if wants_mitig else None
    if key_mitig is not None and background and not cache.has_dataset(key_mitig):
        # it needs only the recording: evaluate it in a child beside the curves and the twin
        from radarlab.children import BackgroundJobs

        pending_mitig = stack.enter_context(BackgroundJobs([_mitigation_job(ds, session, cfg)]))

    note("measured curves")
    scratch = cache.root / "tmp" if cache.enabled else None
    key_m = cache.key("curves-measured", files=files, texts=[manifest_text], params=params)
    measured, w_m = cached_curves(
        cache, key_m, lambda: _curves_of(ds, session, cfg, chain_cfg, frame_progress, scratch)
    )
    warns += w_m
    simulated = None
    key_s = None
    agreements: list[Agreement] = []
    twin_fps = None
    early = None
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
            from analyses.twin_curves import twin_curves

            return twin_curves(
                session,
                seed=seed,
                frames_per_step=twin_fps,
                detections=not is_adc(ds),
                cfg=cfg,
                chain_cfg=chain_cfg,
                chunk_frames=rec_fps,
            )

        if out_dir is not None and not any(
            cache.has_json(_figures_key(cache, key_m, key_s, m)) for m in (True, False)
        ):
            # the figures will be rendered: start those of the recording alone beside the twin
            from analyses.compare_figures import BackgroundFigures, measured_figure_jobs

            early_notes: list[str] = []
            jobs = measured_figure_jobs(session, ds, measured, chain_cfg, early_notes)
            early = stack.enter_context(BackgroundFigures(jobs, early_notes, background=background))
        simulated, w_s = cached_curves(cache, key_s, make_sim)
        simulated = twin_units(simulated, cfg)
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
            texts = [manifest_text]
            mitig = _mitigation_eval(ds, session, cfg, cache, files, texts, pending_mitig, key_mitig)
        except InputError as err:
            warns.append(f"mitigation evaluation left out: {err}")
    metrics = build_metrics(
        session_info=SessionInfo(
            name=session.name,
            environment=session.environment,
            radar=session.radar,
            manifest=str(session.manifest),
            kind="adc" if is_adc(ds) else "detections",
            format=session.recording.format if session.recording else "",
            n_frames=int(ds.sizes["frame"]),
        ),
        seed=int(seed) if simulate else None,
        tolerance_db=tolerance_db,
        cfg=cfg,
        mitigate=mitigate,
        agreements=agreements,
        measured=measured,
        simulated=simulated,
        mitigation_eval=mitig,
        twin_frames_per_step=twin_fps,
        warnings=warns,
    )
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
    key_f = _figures_key(cache, key_m, key_s if simulated is not None else None, mitig is not None)
    figs = cached_figures(
        cache,
        key_f,
        lambda notes: _figures(
            session, ds, measured, simulated, chain_cfg, notes, mitig, early, background=background
        ),
        warns,
    )
    note("report")
    from analyses.report import write_report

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


@dataclass
class CampaignEntry:
    """One session of a campaign: its metrics, written files (paths as text) and the cache
    hits and misses of its run."""

    session: str
    metrics: Metrics
    files: dict[str, str]
    hits: int
    misses: int


def compare_one(
    session_path: str, out_dir: str, cache_root: str | None, cache_enabled: bool, options: dict[str, Any]
) -> CampaignEntry:
    """One session's comparison (:func:`run_comparison` with ``options``) written to
    ``out_dir``, as a campaign runs it: a module-level function of plain arguments, so that a
    dask worker can run it; only the metrics and the file names come back."""
    cache = Cache(cache_root, enabled=cache_enabled)
    result = run_comparison(session_path, out_dir=out_dir, cache=cache, **options)
    return CampaignEntry(
        session=result.metrics["session"]["name"],
        metrics=result.metrics,
        files={k: str(v) for k, v in result.files.items()},
        hits=cache.hits,
        misses=cache.misses,
    )


def compare_campaign(
    jobs: Sequence[tuple[str | Path, str | Path]],
    *,
    cache_root: str | Path | None = None,
    cache_enabled: bool = True,
    client: Any = None,
    done: Callable[[CampaignEntry], None] | None = None,
    **options: Any,
) -> list[CampaignEntry]:
    """Compare several sessions, each ``(session, out_dir)`` of ``jobs`` with the same
    ``options`` (keywords of :func:`run_comparison`), and return their entries in the order
    of ``jobs``. ``done(entry)`` is called as each one finishes.

    Locally the sessions run one after the other. With ``client`` (a
    ``dask.distributed.Client``) each session is one task on the cluster, and no more tasks are
    in flight than the cluster has workers, so a worker holds one comparison's memory (with
    one thread per worker: never two at once);
    the cache folder must be reachable from the workers (a loopback or shared-filesystem
    cluster). The numbers are those of the local run: each task is the same
    :func:`compare_one` call."""
    root = None if cache_root is None else str(cache_root)
    args = [(str(s), str(o), root, bool(cache_enabled), dict(options)) for s, o in jobs]
    note = done or (lambda entry: None)
    if client is None:
        out = []
        for a in args:
            out.append(compare_one(*a))
            note(out[-1])
        return out
    from distributed import as_completed

    n_workers = max(1, len(client.scheduler_info(n_workers=-1).get("workers", {})))
    entries: dict[int, CampaignEntry] = {}
    queue = iter(enumerate(args))
    index: dict[Any, int] = {}
    running = as_completed()
    for i, a in queue:
        fut = client.submit(compare_one, *a, pure=False)
        index[fut.key] = i
        running.add(fut)
        if len(index) - len(entries) >= n_workers:
            break
    for fut in running:
        entries[index[fut.key]] = entry = fut.result()
        note(entry)
        nxt = next(queue, None)
        if nxt is not None:
            i, a = nxt
            new = client.submit(compare_one, *a, pure=False)
            index[new.key] = i
            running.add(new)
    return [entries[i] for i in range(len(args))]
