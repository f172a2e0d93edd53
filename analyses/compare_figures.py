"""The figures of the compare report, chosen by what the session's curves hold: noise-floor
rise, reference-target SNR loss, maximum range, detector comparison, mitigation, signal maps of
the clean and the most interfered frame (:func:`radarlab.viz.maps.pick_compare_frames`, the
same pick as the rerun viewer's) and the set-up seen from above."""

from __future__ import annotations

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
from radarlab.datasets import is_adc
from radarlab.session import Session
from radarlab.viz.maps import complete_frames, pick_compare_frames

__all__ = ["compare_figures"]


def compare_figures(
    session: Session,
    ds: xr.Dataset,
    measured: xr.Dataset,
    simulated: xr.Dataset | None,
    chain_cfg: Any,
    extra_warnings: list[str],
    mitig: xr.Dataset | None = None,
) -> list[ReportFigure]:
    """The report's figures; a note goes to ``extra_warnings`` for each one left out."""
    figs: list[ReportFigure] = []
    if "noise_rise_db" in measured:
        figs.append(
            ReportFigure(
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
        figs.append(
            ReportFigure(
                "fig-snr",
                "Reference-target SNR loss per activation step, dB re the clean-step SNR, the recording "
                "(bootstrap interval) against the twin (Monte Carlo interval).",
                figure_png_base64(snr_figure(measured, simulated)),
            )
        )
    if "detection_rate" in measured:
        figs.append(
            ReportFigure(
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
        figs.append(
            ReportFigure(
                "fig-range",
                "Maximum detection range, m: the radar equation (lines; "
                + (f"from the {basis}; " if basis else "")
                + "band ±1 SE) and the farthest reference target detected in at least half the frames "
                "(markers, 95 % bootstrap interval; the recording's hollow markers are drawn on top of "
                "the twin's).",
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
        floor = measured["frame_noise_floor_db"].values if "frame_noise_floor_db" in measured else None
        act = ds["active_interferers"].values
        if floor is not None and np.asarray(floor).size != act.size:
            floor = None
        clean, hit = pick_compare_frames(act, floor, complete_frames(ds))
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
