"""The comparison report: one self-contained ``report.html`` (figures embedded as base64 PNG,
no external file, script or font, so it reads offline) and the figures of the per-step curves.

The page holds, in order: the verdict and the warnings, the agreement table, the noise-floor,
SNR and range curves measured against simulated, the detector comparison, the signal maps of
one clean and one interfered frame and the session's set-up seen from above, then every
headline number. Every number in the page comes from the ``metrics`` mapping that is also
written as ``metrics.json``, and every table cell that shows one carries its JSON path in a
``data-key`` attribute, so a reader (or a test) can check one against the other.

Curves are the per-step datasets of :mod:`analyses.curves` (dim ``step`` with coordinate
``n_active``; ``target`` and ``detector`` dims where they apply).

Over 500 lines because the report's figures and its HTML are kept together so labels and
numbers agree.
"""

from __future__ import annotations

import base64
import html
import io
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import xarray as xr

if TYPE_CHECKING:
    from matplotlib.figure import Figure

from analyses.agreement import inconclusive_reason
from radarlab.io import atomic_path
from radarlab.jsonsafe import json_safe

__all__ = [
    "ReportFigure",
    "curve_figure",
    "curve_label",
    "detection_rate_figure",
    "detector_figure",
    "figure_png_base64",
    "mitigation_figure",
    "noise_rise_figure",
    "range_figure",
    "render_html",
    "snr_figure",
    "write_report",
]

_MEAS = {"color": "tab:blue", "marker": "o", "ls": "-"}
_SIM = {"color": "tab:red", "marker": "s", "ls": "--"}


@dataclass(frozen=True)
class ReportFigure:
    """One figure of the report: an element id, a caption and the PNG as base64 text."""

    id: str
    caption: str
    png_base64: str


def _new_figure(**kw: Any) -> Figure:
    """A matplotlib Figure (imported here: rendering HTML from cached figures needs no matplotlib)."""
    from matplotlib.figure import Figure

    return Figure(**kw)


def figure_png_base64(fig: Figure, *, dpi: int = 90) -> str:
    """The figure as PNG, base64-encoded (ASCII text)."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    return base64.b64encode(buf.getvalue()).decode("ascii")


def _shade_similar(ax: Any, curves: xr.Dataset) -> None:
    if "n_similar_active" not in curves:
        return
    on = np.asarray(curves["n_similar_active"].values) > 0
    if on.any():
        n = np.asarray(curves["n_active"].values, dtype=float)
        ax.axvspan(
            n[on].min() - 0.5, n[on].max() + 0.5, color="gold", alpha=0.2, label="similar waveforms on"
        )


def curve_figure(
    measured: xr.DataArray | None,
    simulated: xr.DataArray | None,
    *,
    ylabel: str,
    title: str,
    spread: tuple[Any, Any] = (None, None),
    ax: Any = None,
    labels: tuple[str, str] = ("measured", "simulated"),
) -> Figure:
    """One per-step curve (dim ``step``, coordinate ``n_active``), measured against simulated,
    with optional error bars: a symmetric error (DataArray) or an interval ``(low, high)`` of
    DataArrays in the curve's units."""
    if ax is None:
        fig = _new_figure(figsize=(6.4, 4.0), layout="constrained")
        ax = fig.subplots()
    else:
        fig = ax.figure
    for label, curve, err, style in (
        (labels[0], measured, spread[0], _MEAS),
        (labels[1], simulated, spread[1], _SIM),
    ):
        if curve is None:
            continue
        yerr = None
        if isinstance(err, tuple):
            lo, hi = (np.asarray(e.values, dtype=float) for e in err)
            v = np.asarray(curve.values, dtype=float)
            yerr = np.vstack([np.clip(v - lo, 0, None), np.clip(hi - v, 0, None)])
            yerr = np.nan_to_num(yerr)
        elif err is not None:
            yerr = np.nan_to_num(np.asarray(err.values, dtype=float))
        ax.errorbar(
            curve["n_active"].values,
            curve.values,
            yerr=yerr,
            label=label,
            capsize=3,
            lw=1.5,
            ms=5,
            **style,
        )
    ax.set_xlabel("active interferers")
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=11)
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    return fig


def _interval(curves: xr.Dataset | None, name: str, target: str | None = None) -> tuple[Any, Any] | None:
    if curves is None or f"{name}_lo_db" not in curves:
        return None
    lo, hi = curves[f"{name}_lo_db"], curves[f"{name}_hi_db"]
    if target is not None:
        lo, hi = lo.sel(target=target), hi.sel(target=target)
    return lo, hi


def _labels(measured: xr.Dataset, simulated: xr.Dataset | None) -> tuple[str, str]:
    conf = f"{float(measured.attrs.get('confidence', 0.95)):.0%}"
    n_twin = ""
    if simulated is not None and "n_frames" in simulated.coords:
        n_twin = f", {int(simulated['n_frames'].max())} frames/step"
    n_meas = f", {int(measured['n_frames'].max())} frames/step" if "n_frames" in measured.coords else ""
    return (f"measured{n_meas} ({conf} bootstrap)", f"simulated twin{n_twin} ({conf} Monte Carlo)")


def noise_rise_figure(measured: xr.Dataset, simulated: xr.Dataset | None) -> Figure:
    """Noise-floor rise per step (left: measured with its bootstrap interval, the simulated twin
    with its Monte Carlo interval and, where known, the simulator's closed-form expectation)
    and the recording's floor frame by frame (right), dB."""
    fig = _new_figure(figsize=(12, 4.4), layout="constrained")
    ax_rise, ax_frame = fig.subplots(1, 2, width_ratios=(1.0, 1.25))
    how = measured.attrs.get("averaging", "power")
    sim = simulated if simulated is not None and "noise_rise_db" in simulated else None
    curve_figure(
        measured["noise_rise_db"],
        None if sim is None else sim["noise_rise_db"],
        ylabel="noise-floor rise (dB re the clean-step floor)",
        title=f"noise-floor rise ({how}-averaged over each step's frames)",
        spread=(_interval(measured, "noise_rise"), _interval(sim, "noise_rise")),
        ax=ax_rise,
        labels=_labels(measured, sim),
    )
    if sim is not None and "noise_rise_expected_db" in sim:
        ax_rise.plot(
            sim["n_active"].values,
            sim["noise_rise_expected_db"].values,
            color="black",
            ls=":",
            lw=1.5,
            marker="x",
            label="closed-form expectation",
        )
        ax_rise.legend(loc="upper left", fontsize=8)
    if measured.sizes["step"] <= 16:
        ax_rise.set_xticks(measured["n_active"].values)
    _shade_similar(ax_rise, measured)
    if "frame_noise_floor_db" in measured:
        per_frame = measured["frame_noise_floor_db"]
        ref = float(measured["noise_floor_db"].isel(step=0))
        y = per_frame.values - ref
        x = per_frame["frame"].values
        act = per_frame["active_interferers"].values if "active_interferers" in per_frame.coords else None
        ax_frame.plot(
            x, y, color=_MEAS["color"], marker=".", ms=3, ls="-", lw=0.6, label="measured, per frame"
        )
        if act is not None:
            levels = np.unique(act[act >= 0])
            every = 1 if levels.size <= 16 else 5
            for i, n in enumerate(levels):
                sel = act == n
                x0, x1 = x[sel].min(), x[sel].max()
                if i % 2:
                    ax_frame.axvspan(x0 - 0.5, x1 + 0.5, color="0.92", zorder=0)
                if i % every == 0:
                    ax_frame.text(
                        (x0 + x1) / 2,
                        1.0,
                        f"{int(n)}",
                        transform=ax_frame.get_xaxis_transform(),
                        ha="center",
                        va="bottom",
                        fontsize=8,
                    )
                k = int(np.flatnonzero(measured["n_active"].values == n)[0])
                ax_frame.hlines(
                    float(measured["noise_rise_db"].values[k]), x0, x1, color=_MEAS["color"], lw=2
                )
                if sim is not None and n in sim["n_active"].values:
                    ks = int(np.flatnonzero(sim["n_active"].values == n)[0])
                    ax_frame.hlines(
                        float(sim["noise_rise_db"].values[ks]),
                        x0,
                        x1,
                        color=_SIM["color"],
                        lw=2,
                        ls="--",
                        label="twin, step mean" if k == 0 else None,
                    )
        ax_frame.set_title(
            "recording's floor frame by frame (top labels: active interferers)", fontsize=10, pad=14
        )
    ax_frame.set_xlabel("frame (bands: activation steps)")
    ax_frame.set_ylabel("floor (dB re the clean-step floor)")
    ax_frame.grid(alpha=0.3)
    if ax_frame.lines:
        ax_frame.legend(loc="upper left", fontsize=8)
    return fig


def snr_figure(measured: xr.Dataset, simulated: xr.Dataset | None) -> Figure:
    """Reference-target SNR loss per step, one panel per target, measured (bootstrap interval)
    against the simulated twin (Monte Carlo interval); the clean SNR in each title."""
    targets = list(measured["target"].values)
    ncol = min(3, len(targets))
    nrow = int(np.ceil(len(targets) / ncol))
    fig = _new_figure(figsize=(4.6 * ncol, 3.7 * nrow), layout="constrained")
    axes = np.atleast_1d(fig.subplots(nrow, ncol, squeeze=False)).ravel()
    for ax, name in zip(axes, targets):
        meas = measured["snr_loss_db"].sel(target=name)
        sim = None
        if simulated is not None and "snr_loss_db" in simulated and name in simulated["target"].values:
            sim = simulated["snr_loss_db"].sel(target=name)
        rng = np.nan
        if "target_range_m" in measured.coords:
            rng = float(measured["target_range_m"].sel(target=name))
        clean = float(measured["snr_db"].sel(target=name).isel(step=0))
        clean_s = ""
        if simulated is not None and sim is not None:
            clean_s = f", twin {float(simulated['snr_db'].sel(target=name).isel(step=0)):.1f}"
        curve_figure(
            meas,
            sim,
            ylabel="SNR loss (dB re the clean-step SNR)",
            title=f"{name} at {rng:.0f} m (clean SNR {clean:.1f}{clean_s} dB re floor)",
            spread=(
                _interval(measured, "snr_loss", name),
                _interval(simulated, "snr_loss", name) if sim is not None else None,
            ),
            ax=ax,
            labels=_labels(measured, simulated),
        )
        ax.legend(loc="upper left", fontsize=7)
        _shade_similar(ax, measured)
    for ax in axes[len(targets) :]:
        ax.set_visible(False)
    fig.suptitle(
        "reference-target SNR loss against the clean step "
        f"({measured.attrs.get('snr_averaging', 'db')}-averaged "
        "over the frames where the target was seen)"
    )
    return fig


def mitigation_figure(ev: xr.Dataset) -> Figure:
    """Noise-floor rise (left) and reference-target SNR loss (right, mean over the targets) per
    activation step for each mitigation, both against the unmitigated clean step, dB."""
    fig = _new_figure(figsize=(12, 4.2), layout="constrained")
    ax_r, ax_s = fig.subplots(1, 2)
    n = ev["n_active"].values
    styles = {
        "none": ("black", "o", "-"),
        "zero": ("tab:orange", "s", "--"),
        "taper": ("tab:green", "^", "-."),
        "ar": ("tab:purple", "D", ":"),
    }
    for m in ev["mitigation"].values:
        colour, marker, ls = styles.get(str(m), ("tab:gray", ".", "-"))
        e = ev.sel(mitigation=m)
        label = "no mitigation" if m == "none" else str(m)
        ax_r.plot(n, e["noise_rise_db"].values, color=colour, marker=marker, ls=ls, label=label)
        ax_s.plot(n, e["snr_loss_db"].mean("target").values, color=colour, marker=marker, ls=ls, label=label)
    ax_r.set_ylabel("noise-floor rise (dB re the unmitigated clean floor)")
    ax_s.set_ylabel("SNR loss, mean over targets (dB re the clean SNR)")
    for ax, title in ((ax_r, "noise floor with each mitigation"), (ax_s, "reference-target SNR")):
        ax.set_xlabel("active interferers")
        ax.set_xticks(n)
        ax.set_title(title)
        ax.grid(alpha=0.3)
        ax.axhline(0.0, color="0.5", lw=0.8)
        ax.legend(loc="upper left", fontsize=8)
    return fig


def range_figure(measured: xr.Dataset, simulated: xr.Dataset | None) -> Figure:
    """Maximum detection range per step, m: predicted from the radar equation (lines, band: ±1
    SE from the loss's error) and measured (the farthest target detected in enough frames,
    markers with their 95 % bootstrap interval), for both sources. The twin is drawn first
    and the recording's hollow markers on top, larger, so neither hides the other."""
    fig = _new_figure(figsize=(11.5, 4.6), layout="constrained")
    ax = fig.subplots()
    layers = (
        ("simulated twin", simulated, _SIM, 2, 6, 0.15),
        ("measured", measured, _MEAS, 4, 9, 0.15),
    )
    for label, curves, style, z, ms, shift in layers:
        if curves is None:
            continue
        n = np.asarray(curves["n_active"].values, dtype=float)
        if "max_range_predicted_m" in curves:
            pred = np.asarray(curves["max_range_predicted_m"].values, dtype=float)
            basis = curves["max_range_predicted_m"].attrs.get("basis", "loss")
            ax.plot(
                n,
                pred,
                label=f"{label}: radar equation ({basis})",
                color=style["color"],
                ls=style["ls"],
                lw=1.5,
                zorder=z,
            )
            if "max_range_predicted_se_m" in curves:
                se = np.nan_to_num(np.asarray(curves["max_range_predicted_se_m"].values, dtype=float))
                ax.fill_between(n, pred - se, pred + se, color=style["color"], alpha=0.12, lw=0, zorder=z - 1)
        if "max_range_measured_m" in curves:
            x = n + (shift if label == "measured" else -shift)
            y = np.asarray(curves["max_range_measured_m"].values, dtype=float)
            yerr = None
            if "max_range_measured_lo_m" in curves:
                lo = np.asarray(curves["max_range_measured_lo_m"].values, dtype=float)
                hi = np.asarray(curves["max_range_measured_hi_m"].values, dtype=float)
                yerr = np.nan_to_num(np.vstack([np.clip(y - lo, 0, None), np.clip(hi - y, 0, None)]))
            hollow = label == "measured"
            ax.errorbar(
                x,
                y,
                yerr=yerr,
                label=f"{label}: farthest target detected (95 % interval)",
                color=style["color"],
                marker=style["marker"],
                ms=ms,
                mfc="white" if hollow else style["color"],
                mew=1.8 if hollow else 1.0,
                ls="none",
                capsize=2,
                elinewidth=1,
                zorder=z + 1,
            )
    _shade_similar(ax, measured)
    if "target_range_m" in measured.coords:
        for r in np.asarray(measured["target_range_m"].values, dtype=float):
            ax.axhline(r, color="0.8", lw=0.6, zorder=0)
    ax.set_xlabel("active interferers")
    ax.set_ylabel("maximum detection range (m)")
    ax.set_title("maximum detection range (grey lines: reference targets)")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7, borderaxespad=0)
    return fig


def detection_rate_figure(measured: xr.Dataset, simulated: xr.Dataset | None) -> Figure:
    """Detection rate of every reference target per step (fraction of the step's frames), one
    panel per target: the recording (95 % Wilson interval over its frames) against the twin
    (interval over its chunks), with the degraded (dotted) and lost (dashed) thresholds."""
    targets = list(measured["target"].values)
    ncol = min(3, len(targets))
    nrow = int(np.ceil(len(targets) / ncol))
    fig = _new_figure(figsize=(4.6 * ncol, 3.3 * nrow), layout="constrained")
    axes = np.atleast_1d(fig.subplots(nrow, ncol, squeeze=False)).ravel()
    for ax, name in zip(axes, targets):
        for label, curves, style in (("twin", simulated, _SIM), ("measured", measured, _MEAS)):
            if curves is None or "detection_rate" not in curves or name not in curves["target"].values:
                continue
            rate = curves["detection_rate"].sel(target=name)
            spread = None
            if "detection_rate_lo" in curves:
                spread = (
                    curves["detection_rate_lo"].sel(target=name),
                    curves["detection_rate_hi"].sel(target=name),
                )
            v = np.asarray(rate.values, dtype=float)
            yerr = None
            if spread is not None:
                lo, hi = (np.asarray(e.values, dtype=float) for e in spread)
                yerr = np.nan_to_num(np.vstack([np.clip(v - lo, 0, None), np.clip(hi - v, 0, None)]))
            hollow = label == "measured"
            ax.errorbar(
                rate["n_active"].values,
                100 * v,
                yerr=None if yerr is None else 100 * yerr,
                label=label,
                color=style["color"],
                marker=style["marker"],
                ms=6 if hollow else 4,
                mfc="white" if hollow else style["color"],
                ls=style["ls"],
                lw=1,
                capsize=2,
                zorder=4 if hollow else 2,
            )
        ax.axhline(100 * float(measured.attrs.get("degraded_fraction", 0.9)), color="0.4", ls=":", lw=1)
        ax.axhline(100 * float(measured.attrs.get("detect_fraction", 0.5)), color="0.4", ls="--", lw=1)
        rng = float(measured["target_range_m"].sel(target=name))
        ax.set_title(f"{name} at {rng:g} m", fontsize=10)
        ax.set_ylim(-5, 105)
        ax.set_xlabel("active interferers")
        ax.set_ylabel("detected in % of frames")
        ax.grid(alpha=0.3)
        ax.legend(loc="lower left", fontsize=7)
    for ax in axes[len(targets) :]:
        ax.set_visible(False)
    fig.suptitle("reference-target detection rate per step (dotted: degraded below, dashed: lost below)")
    return fig


def detector_figure(curves: xr.Dataset) -> Figure:
    """False detections per frame (left) and reference-target detection rate (right) per step
    for each detector (CA-CFAR, fixed threshold)."""
    fig = _new_figure(figsize=(12, 4.2), layout="constrained")
    ax_fa, ax_pd = fig.subplots(1, 2)
    n = curves["n_active"].values
    for k, det in enumerate(curves["detector"].values):
        colour = ("tab:green", "tab:purple", "tab:orange")[k % 3]
        ax_fa.plot(
            n, curves["det_false_per_frame"].sel(detector=det).values, "o-", color=colour, label=str(det)
        )
        ax_pd.plot(
            n,
            curves["det_detection_rate"].sel(detector=det).mean("target").values,
            "o-",
            color=colour,
            label=str(det),
        )
    ax_fa.set_yscale("symlog", linthresh=1.0)
    ax_fa.set_ylabel("false detections per frame")
    ax_pd.set_ylabel("reference-target detection rate (mean over targets)")
    ax_pd.set_ylim(-0.05, 1.05)
    for ax, title in ((ax_fa, "false detections"), (ax_pd, "target detection")):
        ax.set_xlabel("active interferers")
        ax.set_title(title)
        ax.grid(alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    return fig


# --- HTML --------------------------------------------------------------------------------

_CSS = """
body{font-family:system-ui,-apple-system,'Segoe UI',sans-serif;max-width:1200px;margin:2em auto;
padding:0 1em;color:#222;line-height:1.45}
h1{margin-bottom:.2em} h2{border-bottom:1px solid #ccc;padding-bottom:.2em;margin-top:1.6em}
table{border-collapse:collapse;margin:.6em 0;font-size:.92em} th,td{border:1px solid #bbb;padding:.25em .6em}
th{background:#f0f0f0} td.num{text-align:right;font-variant-numeric:tabular-nums;white-space:nowrap}
th[scope=row]{text-align:left;font-weight:600;background:#f7f7f7}
.pass{color:#0a6b22;font-weight:bold} .fail{color:#b00020;font-weight:bold}
.inconclusive{color:#8a5a00;font-weight:bold}
.warn{background:#fff4d6;border-left:4px solid #e0a000;padding:.5em 1em;margin:.5em 0}
figure{margin:1em 0} figure img{max-width:100%;border:1px solid #ddd} figcaption{font-size:.9em;color:#555}
code{background:#f4f4f4;padding:0 .2em}
"""


def _fmt(value: Any, digits: int = 2) -> str:
    if value is None:
        return "–"
    if isinstance(value, bool | np.bool_):
        return "pass" if value else "fail"
    if isinstance(value, int | np.integer):
        return str(int(value))
    if isinstance(value, float | np.floating):
        return "–" if not np.isfinite(value) else f"{float(value):.{digits}f}"
    return html.escape(str(value))


def _cell(value: Any, key: str | None = None, digits: int = 2) -> str:
    attr = f' data-key="{html.escape(key)}"' if key else ""
    cls = ' class="num"' if isinstance(value, int | float | np.number) and not isinstance(value, bool) else ""
    if isinstance(value, bool | np.bool_):
        cls = ' class="pass"' if value else ' class="fail"'
    return f"<td{cls}{attr}>{_fmt(value, digits)}</td>"


def _verdict_cell(verdict: str, key: str | None = None) -> str:
    attr = f' data-key="{html.escape(key)}"' if key else ""
    return f'<td class="{html.escape(verdict)}"{attr}>{html.escape(verdict)}</td>'


def _agreement_table(agreements: Sequence[Mapping[str, Any]]) -> str:
    head = (
        "<tr><th>curve (dB re the clean step)</th><th>steps</th><th>max |measured − simulated| (dB)</th>"
        "<th>mean difference (dB)</th><th>mean |difference| (dB)</th><th>tolerance (dB)</th>"
        "<th>steps pass / inconclusive / fail</th><th>verdict</th></tr>"
    )
    rows = []
    for i, a in enumerate(agreements):
        k = f"agreement.{i}"
        rows.append(
            "<tr>"
            + _cell(curve_label(str(a["name"])))
            + _cell(len(a["steps"]))
            + _cell(a["max_abs_difference_db"], f"{k}.max_abs_difference_db")
            + _cell(a["mean_difference_db"], f"{k}.mean_difference_db")
            + _cell(a["mean_abs_difference_db"], f"{k}.mean_abs_difference_db")
            + _cell(a["tolerance_db"], f"{k}.tolerance_db")
            + "<td>"
            + " / ".join(
                str(sum(st["verdict"] == v for st in a["steps"])) for v in ("pass", "inconclusive", "fail")
            )
            + "</td>"
            + _verdict_cell(str(a["verdict"]), f"{k}.verdict")
            + "</tr>"
        )
    return f'<table id="agreement">{head}{"".join(rows)}</table>'


_STEP_COLUMNS = (
    ("measured_db", "measured (dB)"),
    ("measured_se_db", "± SE"),
    ("measured_lo_db", "interval low"),
    ("measured_hi_db", "interval high"),
    ("recording_sd_db", "twin: scatter of a recording this long"),
    ("simulated_db", "twin (dB)"),
    ("simulated_se_db", "± MC SE"),
    ("expected_db", "closed form (dB)"),
    ("difference_db", "difference (dB)"),
    ("combined_se_db", "combined SE (dB)"),
)


def _step_table(agreements: Sequence[Mapping[str, Any]]) -> str:
    """Per-step values of every compared curve: measured with its standard error and bootstrap
    interval, the twin with its Monte Carlo error, the closed form where there is one, the
    difference, the combined error and the step's verdict. The primary curve is open."""
    if not agreements:
        return ""
    blocks = []
    for i, a in enumerate(agreements):
        cols = [(k, label) for k, label in _STEP_COLUMNS if a["steps"] and k in a["steps"][0]]
        rows = "".join(
            "<tr>"
            + _cell(int(s["n_active"]), f"agreement.{i}.steps.{j}.n_active")
            + "".join(_cell(s[k], f"agreement.{i}.steps.{j}.{k}") for k, _ in cols)
            + _verdict_cell(str(s["verdict"]), f"agreement.{i}.steps.{j}.verdict")
            + "</tr>"
            for j, s in enumerate(a["steps"])
        )
        head = (
            "<tr><th>active</th>"
            + "".join(f"<th>{html.escape(lbl)}</th>" for _, lbl in cols)
            + "<th>verdict</th></tr>"
        )
        blocks.append(
            f"<details{' open' if i == 0 else ''}><summary>{html.escape(curve_label(str(a['name'])))}: "
            "per-step values</summary>"
            f'<table class="steps">{head}{rows}</table></details>'
        )
    return "".join(blocks)


def _mitigation_table(ev: Mapping[str, Any]) -> str:
    """Per step, the rise and the mean SNR loss with each mitigation (dB)."""
    methods = list(ev["methods"])
    head = (
        "<tr><th>active</th>"
        + "".join(f"<th>rise, {html.escape(m)} (dB)</th>" for m in methods)
        + "".join(
            f"<th>SNR loss {html.escape(t)}, {html.escape(m)} (dB)</th>"
            for t in ev["methods"][methods[0]]["snr_loss_db"]
            for m in methods
        )
        + "</tr>"
    )
    rows = []
    for j, n in enumerate(ev["n_active"]):
        cells = [_cell(int(n), f"mitigation_eval.n_active.{j}")]
        cells += [
            _cell(ev["methods"][m]["noise_rise_db"][j], f"mitigation_eval.methods.{m}.noise_rise_db.{j}")
            for m in methods
        ]
        for t in ev["methods"][methods[0]]["snr_loss_db"]:
            cells += [
                _cell(
                    ev["methods"][m]["snr_loss_db"][t][j], f"mitigation_eval.methods.{m}.snr_loss_db.{t}.{j}"
                )
                for m in methods
            ]
        rows.append("<tr>" + "".join(cells) + "</tr>")
    return f'<table id="mitigation">{head}{"".join(rows)}</table>'


def _findings_table(rows: Sequence[Mapping[str, Any]]) -> str:
    """The headline: one named row per finding, its unit, the recording's and the twin's value
    (± standard error, units counted: frames; twin: chunks) and one sentence."""
    head = (
        "<tr><th>quantity</th><th>unit</th><th>recording (± SE, units)</th>"
        "<th>simulated twin (± SE, units)</th><th>finding</th></tr>"
    )
    body = []
    for i, f in enumerate(rows):
        if f.get("kind") == "degradation":
            continue  # one table row per target: _degradation_table
        k = f"findings.{i}"
        body.append(
            "<tr>"
            + f'<th scope="row" data-key="{k}.quantity">{html.escape(str(f["quantity"]))}</th>'
            + f'<td data-key="{k}.unit">{html.escape(str(f["unit"]))}</td>'
            + f'<td class="num" data-key="{k}.measured_text">{html.escape(str(f["measured_text"]))}</td>'
            + f'<td class="num" data-key="{k}.simulated_text">{html.escape(str(f["simulated_text"]))}</td>'
            + f'<td data-key="{k}.sentence">{html.escape(str(f["sentence"]))}</td>'
            + "</tr>"
        )
    return f'<table id="headline">{head}{"".join(body)}</table>'


def _pct(rate: Any, se: Any) -> str:
    if rate is None:
        return "–"
    return f"{100 * rate:.0f} %" + ("" if se is None else f" ± {100 * se:.0f}")


def _step_label(v: Any, top: int) -> str:
    return f"never (up to {top})" if v is None else str(int(v))


def curve_label(name: str) -> str:
    """A reader's name for a compared curve: "noise-floor rise", "SNR loss of cr60"."""
    if name == "noise_rise_db":
        return "noise-floor rise"
    if name.startswith("snr_loss_db[") and name.endswith("]"):
        return f"SNR loss of {name[len('snr_loss_db[') : -1]}"
    return name


def _interval_label(src: Mapping[str, Any], name: str, t: str, top: int) -> str:
    v = src.get(name, {}).get(t)
    text = _step_label(v, top)
    lo, hi = src.get(f"{name}_lo", {}).get(t, v), src.get(f"{name}_hi", {}).get(t, v)
    if lo != v or hi != v:
        ends = ["never" if e is None else str(e) for e in (lo, hi)]
        text += f" [{ends[0]}–{ends[1]}]"
    return text


def _detection_tables(metrics: Mapping[str, Any]) -> str:
    """Per step and target: the detection rate ± binomial SE, recording against twin, with the
    units behind it (frames; the twin's chunks)."""
    m = metrics.get("measured") or {}
    if "detection_rate" not in m:
        return ""
    s = metrics.get("simulated") or {}
    targets = list(m["detection_rate"])
    unit_m = {"chunk": "chunks"}.get(str(m.get("attrs", {}).get("detection_units")), "frames")
    unit_s = {"chunk": "chunks"}.get(str(s.get("attrs", {}).get("detection_units")), "frames")
    head = (
        "<tr><th>active</th>"
        + "".join(f"<th>{html.escape(t)}: recording</th><th>{html.escape(t)}: twin</th>" for t in targets)
        + f"<th>units: recording ({unit_m})</th><th>units: twin ({unit_s})</th></tr>"
    )
    body = []
    for j, n in enumerate(m["n_active"]):
        cells = [f"<td class='num'>{int(n)}</td>"]
        k_s = s["n_active"].index(n) if n in s.get("n_active", []) else None
        for t in targets:
            se = m.get("detection_rate_se", {}).get(t, [None] * (j + 1))[j]
            cells.append(f"<td class='num'>{_pct(m['detection_rate'][t][j], se)}</td>")
            if k_s is not None and "detection_rate" in s and t in s["detection_rate"]:
                se_s = s.get("detection_rate_se", {}).get(t, [None] * (k_s + 1))[k_s]
                cells.append(f"<td class='num'>{_pct(s['detection_rate'][t][k_s], se_s)}</td>")
            else:
                cells.append("<td>–</td>")
        units = m.get("n_units", m["n_frames"])[j]
        cells.append(f"<td class='num'>{int(units)}</td>")
        twin_units = "–" if k_s is None else str(int(s.get("n_units", s.get("n_frames"))[k_s]))
        cells.append(f"<td class='num'>{twin_units}</td>")
        body.append("<tr>" + "".join(cells) + "</tr>")
    per_step = (
        "<details><summary>detection rate per step and target (± binomial standard error; the twin's "
        "over its chunks)</summary>"
        f"<table id='detection-rate'>{head}{''.join(body)}</table></details>"
    )
    return per_step


def _degradation_sentence(m: Mapping[str, Any], s: Mapping[str, Any], t: str, top: int) -> str:
    """One sentence per target: "Degraded from 7 active (twin: 23); never lost up to 30 (twin: never)."."""

    def part(name: str, verb: str) -> str:
        v = m.get(name, {}).get(t)
        text = f"never {verb} up to {top} active" if v is None else f"{verb} from {v} active"
        if name in s:
            tv = s[name].get(t)
            text += f" (twin: {'never' if tv is None else tv})"
        return text

    first = part("degraded_from_n_active", "degraded")
    return f"{first[0].upper()}{first[1:]}; {part('lost_from_n_active', 'lost')}."


def _degradation_table(metrics: Mapping[str, Any]) -> str:
    """Per reference target: from which step it is degraded and from which it is lost, the
    recording against the twin (the findings of kind "degradation"), in one sentence each."""
    m = metrics.get("measured") or {}
    if "degraded_from_n_active" not in m:
        return ""
    s = metrics.get("simulated") or {}
    top = int(m["n_active"][-1])
    deg = float(m.get("attrs", {}).get("degraded_fraction", 0.9))
    lost = float(m.get("attrs", {}).get("detect_fraction", 0.5))
    rows = []
    for t in m["degraded_from_n_active"]:
        rng = m.get("targets", {}).get(t)
        cells = [
            f"<th scope='row'>{html.escape(t)}</th>",
            f"<td class='num'>{'–' if rng is None else f'{rng:g}'}</td>",
        ]
        for name in ("degraded_from_n_active", "lost_from_n_active"):
            cells.append(f"<td class='num'>{html.escape(_interval_label(m, name, t, top))}</td>")
            twin = _interval_label(s, name, t, top) if name in s else "–"
            cells.append(f"<td class='num'>{html.escape(twin)}</td>")
        cells.append(f"<td>{html.escape(_degradation_sentence(m, s, t, top))}</td>")
        rows.append("<tr>" + "".join(cells) + "</tr>")
    return (
        f"<p>A reference target is <em>degraded</em> from the first step in which it is detected in fewer "
        f"than {deg:.0%} of the frames, and <em>lost</em> from the step after which it stays below "
        f"{lost:.0%}. In brackets: the 95 % bootstrap interval over the independent units (the "
        "recording's frames, the twin's chunks) where it spans more than one step.</p>"
        "<table id='degradation'><tr><th>target</th><th>range (m)</th>"
        "<th>degraded from, recording (active interferers)</th><th>degraded from, twin</th>"
        "<th>lost from, recording (active interferers)</th><th>lost from, twin</th><th>finding</th></tr>"
        + "".join(rows)
        + "</table>"
    )


def _kv_table(table_id: str, items: Sequence[tuple[str, Any, str | None]]) -> str:
    rows = "".join(
        f"<tr><th>{html.escape(label)}</th>{_cell(value, key)}</tr>" for label, value, key in items
    )
    return f'<table id="{table_id}">{rows}</table>'


def _flatten(prefix: str, value: Any, out: list[tuple[str, Any, str | None]]) -> None:
    if isinstance(value, Mapping):
        for k, v in value.items():
            _flatten(f"{prefix}.{k}" if prefix else str(k), v, out)
    elif isinstance(value, int | float | np.number | bool | str) or value is None:
        out.append((prefix, value, prefix))


def render_html(metrics: Mapping[str, Any], figures: Sequence[ReportFigure], *, title: str) -> str:
    """The report page as one HTML string (self-contained)."""
    parts = [
        f"<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><title>{html.escape(title)}</title>"
        f"<style>{_CSS}</style></head><body>",
        f"<h1>{html.escape(title)}</h1>",
    ]
    session = metrics.get("session", {})
    parts.append(
        "<p>"
        + html.escape(
            f"{session.get('environment', '')} session, radar {session.get('radar', '')}, "
            f"{session.get('kind', '')} data, format {session.get('format', '')}; "
            f"simulated twin seed {metrics.get('seed')}, "
            f"radarlab {metrics.get('radarlab_version')}"
        )
        + "</p>"
    )
    verdict = metrics.get("verdict")
    if verdict is None:
        parts.append("<p>No simulation (run without <code>--no-sim</code> to compare).</p>")
    else:
        primary = html.escape(curve_label(str(metrics.get("primary_curve"))))
        parts.append(
            f'<p id="verdict">Agreement on the {primary}: '
            f'<span class="{html.escape(verdict)}" data-key="verdict">{html.escape(verdict)}</span> (largest '
            f"difference {_fmt(metrics.get('max_abs_difference_db'))} dB, tolerance "
            f"{_fmt(metrics.get('tolerance_db'))} dB; twin of "
            f"{metrics.get('twin_frames_per_step')} frames per step). "
            "A step passes within the tolerance, fails beyond the tolerance plus two combined standard "
            "errors of measurement and twin, and is <em>inconclusive</em> in between: this recording "
            "cannot tell.</p>"
        )
        for a in metrics.get("agreement", []):
            reason = inconclusive_reason(a)
            if reason:
                parts.append(
                    f'<p class="why">{html.escape(curve_label(str(a["name"])))}: {html.escape(reason)}</p>'
                )
    for w in metrics.get("warnings", []):
        parts.append(f'<div class="warn">⚠ {html.escape(str(w))}</div>')
    if metrics.get("findings"):
        parts.append("<h2>Headline numbers</h2>")
        parts.append(_findings_table(metrics["findings"]))
        parts.append(_degradation_table(metrics))
    if metrics.get("agreement"):
        parts.append("<h2>Agreement, measured against simulated</h2>")
        parts.append(_agreement_table(metrics["agreement"]))
        parts.append(_step_table(metrics["agreement"]))
    parts.append("<h2>Figures</h2>")
    for f in [f for f in figures if f.id != "fig-mitigation"]:
        parts.append(
            f'<figure id="{html.escape(f.id)}"><img alt="{html.escape(f.caption)}" '
            f'src="data:image/png;base64,{f.png_base64}"><figcaption>{html.escape(f.caption)}'
            "</figcaption></figure>"
        )
    detection = _detection_tables(metrics)
    if detection:
        parts.append("<h2>Reference-target detection, frame by frame</h2>")
        parts.append(detection)
    mitig = [f for f in figures if f.id == "fig-mitigation"]
    if metrics.get("mitigation_eval"):
        parts.append("<h2>Mitigation</h2>")
        parts.append(
            "<p>The measured recording processed with each signal-level mitigation "
            "(<code>radarlab.chain.mitigation</code>: burst detection then zeroing, tapered zeroing or "
            "autoregressive reconstruction of the hit samples); rises and losses against the "
            "<em>unmitigated</em> clean step.</p>"
        )
        for f in mitig:
            parts.append(
                f'<figure id="{html.escape(f.id)}"><img alt="{html.escape(f.caption)}" '
                f'src="data:image/png;base64,{f.png_base64}"><figcaption>{html.escape(f.caption)}'
                "</figcaption></figure>"
            )
        parts.append(_mitigation_table(metrics["mitigation_eval"]))
    parts.append("<h2>Method</h2><p>" + html.escape(str(metrics.get("method", ""))) + "</p>")
    parts.append(
        "<p>Every number on this page is in <code>metrics.json</code> beside it; the per-step "
        "curves are in <code>curves_measured.nc</code> and <code>curves_simulated.nc</code>.</p>"
    )
    parts.append("</body></html>\n")
    return "".join(parts)


@dataclass
class ReportFiles:
    """The paths written by :func:`write_report`."""

    html: Path
    metrics: Path
    curves: dict[str, Path] = field(default_factory=dict)


def write_report(
    out_dir: str | Path,
    metrics: Mapping[str, Any],
    figures: Sequence[ReportFigure],
    *,
    title: str,
    curves: Mapping[str, xr.Dataset] | None = None,
) -> ReportFiles:
    """Write ``report.html``, ``metrics.json`` and ``curves_<label>.nc`` into ``out_dir``
    (every file atomically)."""
    from radarlab.io import atomic_folder, write_json, write_netcdf

    out = Path(out_dir)
    page = render_html(metrics, figures, title=title)
    # the folder is written under a temporary name and swapped in as a unit
    with atomic_folder(out, owned=("report.html", "metrics.json", "curves_*.nc")) as tmp:
        with atomic_path(tmp / "report.html", suffix=".html.part") as part:
            part.write_text(page, encoding="utf-8")
        write_json(json_safe(metrics), tmp / "metrics.json")
        for label, ds in (curves or {}).items():
            write_netcdf(ds, tmp / f"curves_{label}.nc")
    written = {label: out / f"curves_{label}.nc" for label in (curves or {})}
    return ReportFiles(html=out / "report.html", metrics=out / "metrics.json", curves=written)
