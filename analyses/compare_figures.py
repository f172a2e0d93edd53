"""The figures of the compare report, chosen by what the session's curves hold: noise-floor
rise, reference-target SNR loss, maximum range, detector comparison, mitigation, signal maps of
the clean and the most interfered frame (:func:`radarlab.viz.maps.pick_compare_frames`, the
same pick as the rerun viewer's) and the set-up seen from above.

Rendering them (matplotlib's layout and PNG encoding) is a large part of a cold compare, so the
figures that need only the recording (:func:`measured_figure_jobs`: detectors, signal maps,
set-up) can be drawn by :class:`BackgroundFigures` in a forked child process while the twin is
simulated: the same code on the same inputs, so the same PNGs; where a child cannot be used
(no ``fork``, other Python threads running, the child failed) they are drawn in this process.
:class:`radarlab.children.BackgroundJobs` is that mechanism for any job with a picklable result
(compare runs its mitigation evaluation with it too).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import xarray as xr

from analyses.report import (
    ReportFigure,
    detection_rate_figure,
    detector_figure,
    figure_png_base64,
    mitigation_figure,
    noise_rise_figure,
    range_figure,
    snr_figure,
)
from radarlab.children import BackgroundJobs
from radarlab.datasets import is_adc
from radarlab.session import Session
from radarlab.viz.maps import complete_frames, pick_compare_frames

__all__ = ["compare_figures"]


#: The report's figures in page order (a figure the curves do not support is left out).
FIGURE_ORDER = (
    "fig-noise-floor",
    "fig-snr",
    "fig-detection-rate",
    "fig-range",
    "fig-detectors",
    "fig-mitigation",
    "fig-signal-maps",
    "fig-setup",
)

Job = Callable[[], ReportFigure]


def twin_figure_jobs(
    measured: xr.Dataset, simulated: xr.Dataset | None, mitig: xr.Dataset | None = None
) -> list[Job]:
    """The figures drawn from the curves of both sources and from the mitigation evaluation:
    one function per figure, each returning its :class:`ReportFigure` when called."""
    jobs: list[Job] = []
    if "noise_rise_db" in measured:
        jobs.append(
            lambda: ReportFigure(
                "fig-noise-floor",
                "Left: noise-floor rise per activation step in dB re the clean-step floor, the recording "
                "(blue, bars: bootstrap interval "
                "over its frames) against the simulated twin (red, bars: Monte Carlo interval) and the "
                "simulator's closed-form expectation (black). Right: the recording's floor frame by frame "
                "with each step's mean (blue) and the twin's (red dashed).",
                figure_png_base64(noise_rise_figure(measured, simulated)),
            )
        )
    if "snr_db" in measured:
        jobs.append(
            lambda: ReportFigure(
                "fig-snr",
                "Reference-target SNR loss per activation step, dB re the clean-step SNR, the recording "
                "(bootstrap interval) against the twin (Monte Carlo interval).",
                figure_png_base64(snr_figure(measured, simulated)),
            )
        )
    if "detection_rate" in measured:
        jobs.append(
            lambda: ReportFigure(
                "fig-detection-rate",
                "Detection rate of each reference target per activation step, the recording (hollow blue, "
                "95 % Wilson interval over its frames) against the twin (red, interval over its chunks); "
                "dotted: the degraded threshold, dashed: the lost threshold.",
                figure_png_base64(detection_rate_figure(measured, simulated)),
            )
        )
    if "max_range_measured_m" in measured or "max_range_predicted_m" in measured:
        basis = (
            measured["max_range_predicted_m"].attrs.get("basis")
            if "max_range_predicted_m" in measured
            else None
        )
        jobs.append(
            lambda: ReportFigure(
                "fig-range",
                "Maximum detection range, m: the radar equation (lines; "
                + (f"from the {basis}; " if basis else "")
                + "band ±1 SE) and the farthest reference target detected in at least half the frames "
                "(markers, 95 % bootstrap interval; the recording's hollow markers are drawn on top of "
                "the twin's).",
                figure_png_base64(range_figure(measured, simulated)),
            )
        )
    if mitig is not None:
        jobs.append(
            lambda: ReportFigure(
                "fig-mitigation",
                "Noise-floor rise and reference-target SNR loss of the recording per activation step, "
                "without mitigation and with each mitigation, against the unmitigated clean step.",
                figure_png_base64(mitigation_figure(mitig)),
            )
        )
    return jobs


def measured_figure_jobs(
    session: Session, ds: xr.Dataset, measured: xr.Dataset, chain_cfg: Any, extra_warnings: list[str]
) -> list[Job]:
    """The figures that need only the recording (detector comparison, signal maps of the clean
    and the most interfered frame, set-up): one function per figure. The two frames' maps are
    computed here, so the functions read nothing from the recording's files; a note goes to
    ``extra_warnings`` for a figure left out."""
    from radarlab.viz import figures as vizfig
    from radarlab.viz.maps import frame_maps

    jobs: list[Job] = []
    if "det_false_per_frame" in measured:
        jobs.append(
            lambda: ReportFigure(
                "fig-detectors",
                "Detector comparison on the measured maps: CA-CFAR against a "
                "fixed threshold calibrated on the interference-free frames.",
                figure_png_base64(detector_figure(measured)),
            )
        )
    if is_adc(ds):
        floor = measured["frame_noise_floor_db"].values if "frame_noise_floor_db" in measured else None
        act = ds["active_interferers"].values
        if floor is not None and np.asarray(floor).size != act.size:
            floor = None
        clean, hit = pick_compare_frames(act, floor, complete_frames(ds))
        if clean is not None and hit is not None:
            ranges = [t.range_m for t in session.targets] or None
            # what signal_maps_figure computes from an ADC dataset and a frame position
            maps = [
                frame_maps(ds.isel(frame=[f]), chain_cfg, channel=0, target_ranges_m=ranges)[0]
                for f in (clean, hit)
            ]
            jobs.append(
                lambda: ReportFigure(
                    "fig-signal-maps",
                    "Signal maps of one interference-free and one interfered "
                    "frame: after sampling, after the range FFT, after the Doppler FFT.",
                    figure_png_base64(
                        vizfig.signal_maps_figure(
                            maps[0],
                            maps[1],
                            config=chain_cfg,
                            clean_frame=clean,
                            interfered_frame=hit,
                            target_ranges_m=ranges,
                        )
                    ),
                )
            )
        else:
            extra_warnings.append("no pair of interference-free and interfered frames: signal maps left out")
    jobs.append(
        lambda: ReportFigure(
            "fig-setup",
            "The session's set-up seen from above (host at the origin).",
            figure_png_base64(vizfig.top_view_figure(session)),
        )
    )
    return jobs


def _in_order(figs: list[ReportFigure]) -> list[ReportFigure]:
    return sorted(figs, key=lambda f: FIGURE_ORDER.index(f.id))


class BackgroundFigures(BackgroundJobs):
    """Figures rendered by ``jobs`` (see :func:`measured_figure_jobs`) in a forked child
    (:class:`BackgroundJobs`), with the ``notes`` their choice gave."""

    def __init__(self, jobs: list[Job], notes: list[str], *, background: bool = True):
        self.notes = list(notes)
        super().__init__(list(jobs), background=background)

    def _prepare(self) -> None:
        # matplotlib imported once, here: every child (and this process, which draws figures
        # too) shares that import instead of paying for its own
        import matplotlib.backends.backend_agg  # noqa: F401
        import matplotlib.figure  # noqa: F401

    def _valid(self, value: Any) -> bool:
        return isinstance(value, ReportFigure)


def compare_figures(
    session: Session,
    ds: xr.Dataset,
    measured: xr.Dataset,
    simulated: xr.Dataset | None,
    chain_cfg: Any,
    extra_warnings: list[str],
    mitig: xr.Dataset | None = None,
    measured_part: BackgroundFigures | None = None,
    *,
    background: bool = False,
) -> list[ReportFigure]:
    """The report's figures in page order; a note goes to ``extra_warnings`` for each one left
    out. ``measured_part``: the recording-only figures, already started
    (:class:`BackgroundFigures` of :func:`measured_figure_jobs`); None: drawn here.
    ``background``: every second figure of both sources is drawn by a child process
    while this one draws the others (same figures)."""
    if measured_part is None:
        notes: list[str] = []
        jobs = measured_figure_jobs(session, ds, measured, chain_cfg, notes)
        measured_part = BackgroundFigures(jobs, notes, background=False)
    jobs = twin_figure_jobs(measured, simulated, mitig)
    with BackgroundFigures(jobs[1::2], [], background=background) as half:
        figs = [job() for job in jobs[0::2]]
        figs += half.result()
    figs += measured_part.result()
    extra_warnings += measured_part.notes
    return _in_order(figs)
