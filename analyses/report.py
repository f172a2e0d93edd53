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
"""

from __future__ import annotations

import base64
import html
import io
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr
from matplotlib.figure import Figure

from radarlab.io import atomic_path

__all__ = [
    "ReportFigure",
    "curve_figure",
    "detector_figure",
    "figure_png_base64",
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
    spread: tuple[xr.DataArray | None, xr.DataArray | None] = (None, None),
    ax: Any = None,
) -> Figure:
    """One per-step curve (dim ``step``, coordinate ``n_active``), measured against simulated,
    with optional 1-sigma spreads as error bars."""
    if ax is None:
        fig = Figure(figsize=(6.4, 4.0), layout="constrained")
        ax = fig.subplots()
    else:
        fig = ax.figure
    for label, curve, err, style in (
        ("measured", measured, spread[0], _MEAS),
        ("simulated", simulated, spread[1], _SIM),
    ):
        if curve is None:
            continue
        ax.errorbar(
            curve["n_active"].values,
            curve.values,
            yerr=None if err is None else err.values,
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


def noise_rise_figure(measured: xr.Dataset, simulated: xr.Dataset | None) -> Figure:
    """Noise-floor rise per step (left: measured, simulated and, where known, the simulator's
    closed-form expectation; bars: the frames' spread) and per frame (right), dB."""
    fig = Figure(figsize=(12, 4.2), layout="constrained")
    ax_rise, ax_frame = fig.subplots(1, 2)
    how = measured.attrs.get("averaging", "power")
    sim = simulated if simulated is not None and "noise_rise_db" in simulated else None
    curve_figure(
        measured["noise_rise_db"],
        None if sim is None else sim["noise_rise_db"],
        ylabel="noise-floor rise (dB)",
        title=f"noise-floor rise ({how}-averaged per step)",
        spread=(measured["noise_floor_std_db"], None if sim is None else sim["noise_floor_std_db"]),
        ax=ax_rise,
    )
    if sim is not None and "noise_rise_expected_db" in sim:
        ax_rise.plot(
            sim["n_active"].values,
            sim["noise_rise_expected_db"].values,
            color="black",
            ls=":",
            lw=1.5,
            label="closed-form expectation",
        )
        ax_rise.legend(loc="best", fontsize=8)
    _shade_similar(ax_rise, measured)
    for label, curves, style in (("measured", measured, _MEAS), ("simulated", sim, _SIM)):
        if curves is None or "frame_noise_floor_db" not in curves:
            continue
        per_frame = curves["frame_noise_floor_db"]
        ref = float(curves["noise_floor_db"].isel(step=0))
        ax_frame.plot(
            per_frame["frame"].values,
            per_frame.values - ref,
            color=style["color"],
            marker=".",
            ls="-",
            lw=0.8,
            label=label,
        )
    ax_frame.set_xlabel("frame")
    ax_frame.set_ylabel("floor over the reference step (dB)")
    ax_frame.set_title("noise floor of every frame")
    ax_frame.grid(alpha=0.3)
    if ax_frame.lines:
        ax_frame.legend(loc="best", fontsize=8)
    return fig


def snr_figure(measured: xr.Dataset, simulated: xr.Dataset | None) -> Figure:
    """Reference-target SNR per step, one panel per target, measured against simulated."""
    targets = list(measured["target"].values)
    ncol = min(3, len(targets))
    nrow = int(np.ceil(len(targets) / ncol))
    fig = Figure(figsize=(4.6 * ncol, 3.6 * nrow), layout="constrained")
    axes = np.atleast_1d(fig.subplots(nrow, ncol, squeeze=False)).ravel()
    for ax, name in zip(axes, targets):
        meas = measured["snr_db"].sel(target=name)
        sim = None
        if simulated is not None and "snr_db" in simulated and name in simulated["target"].values:
            sim = simulated["snr_db"].sel(target=name)
        rng = np.nan
        if "target_range_m" in measured.coords:
            rng = float(measured["target_range_m"].sel(target=name))
        curve_figure(meas, sim, ylabel="SNR (dB)", title=f"{name} at {rng:.0f} m", ax=ax)
        _shade_similar(ax, measured)
    for ax in axes[len(targets) :]:
        ax.set_visible(False)
    fig.suptitle(
        f"reference-target SNR ({measured.attrs.get('snr_averaging', 'db')}-averaged over "
        "the frames where the target was seen)"
    )
    return fig


def range_figure(measured: xr.Dataset, simulated: xr.Dataset | None) -> Figure:
    """Maximum detection range per step: predicted from the radar equation and measured (the
    farthest target detected often enough), for both sources."""
    fig = Figure(figsize=(6.8, 4.2), layout="constrained")
    ax = fig.subplots()
    for label, curves, style in (("measured", measured, _MEAS), ("simulated", simulated, _SIM)):
        if curves is None:
            continue
        n = curves["n_active"].values
        if "max_range_predicted_m" in curves:
            ax.plot(
                n,
                curves["max_range_predicted_m"].values,
                label=f"{label}: radar equation",
                color=style["color"],
                ls=style["ls"],
                lw=1.5,
            )
        if "max_range_measured_m" in curves:
            ax.plot(
                n,
                curves["max_range_measured_m"].values,
                label=f"{label}: farthest target detected",
                color=style["color"],
                marker=style["marker"],
                ls=":",
                lw=1,
            )
    _shade_similar(ax, measured)
    ax.set_xlabel("active interferers")
    ax.set_ylabel("maximum detection range (m)")
    ax.set_title("maximum detection range")
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    return fig


def detector_figure(curves: xr.Dataset) -> Figure:
    """False detections per frame (left) and reference-target detection rate (right) per step
    for each detector (CA-CFAR, fixed threshold)."""
    fig = Figure(figsize=(12, 4.2), layout="constrained")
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
th{background:#f0f0f0} td.num{text-align:right;font-variant-numeric:tabular-nums}
.pass{color:#0a6b22;font-weight:bold} .fail{color:#b00020;font-weight:bold}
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


def _agreement_table(agreements: Sequence[Mapping[str, Any]]) -> str:
    head = (
        "<tr><th>curve</th><th>steps</th><th>max |measured − simulated| (dB)</th>"
        "<th>mean difference (dB)</th><th>mean |difference| (dB)</th><th>tolerance (dB)</th>"
        "<th>verdict</th></tr>"
    )
    rows = []
    for i, a in enumerate(agreements):
        k = f"agreement.{i}"
        rows.append(
            "<tr>"
            + _cell(a["name"])
            + _cell(len(a["steps"]))
            + _cell(a["max_abs_difference_db"], f"{k}.max_abs_difference_db")
            + _cell(a["mean_difference_db"], f"{k}.mean_difference_db")
            + _cell(a["mean_abs_difference_db"], f"{k}.mean_abs_difference_db")
            + _cell(a["tolerance_db"], f"{k}.tolerance_db")
            + _cell(bool(a["passed"]), f"{k}.passed")
            + "</tr>"
        )
    return f'<table id="agreement">{head}{"".join(rows)}</table>'


def _step_table(agreements: Sequence[Mapping[str, Any]]) -> str:
    """Per-step differences of every compared curve (one table, a column group per curve)."""
    if not agreements:
        return ""
    blocks = []
    for i, a in enumerate(agreements):
        rows = "".join(
            "<tr>"
            + _cell(int(s["n_active"]), f"agreement.{i}.steps.{j}.n_active")
            + _cell(s["measured_db"], f"agreement.{i}.steps.{j}.measured_db")
            + _cell(s["simulated_db"], f"agreement.{i}.steps.{j}.simulated_db")
            + _cell(s["difference_db"], f"agreement.{i}.steps.{j}.difference_db")
            + "</tr>"
            for j, s in enumerate(a["steps"])
        )
        blocks.append(
            f"<details><summary>{html.escape(a['name'])}: per-step values</summary>"
            f'<table class="steps"><tr><th>active</th><th>measured (dB)</th><th>simulated (dB)</th>'
            f"<th>difference (dB)</th></tr>{rows}</table></details>"
        )
    return "".join(blocks)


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
    verdict = metrics.get("passed")
    if verdict is None:
        parts.append("<p>No simulation (run without <code>--no-sim</code> to compare).</p>")
    else:
        cls = "pass" if verdict else "fail"
        parts.append(
            f'<p id="verdict">Agreement: <span class="{cls}" data-key="passed">'
            f"{'pass' if verdict else 'fail'}</span> (largest difference "
            f"{_fmt(metrics.get('max_abs_difference_db'))} dB, tolerance "
            f"{_fmt(metrics.get('tolerance_db'))} dB).</p>"
        )
    for w in metrics.get("warnings", []):
        parts.append(f'<div class="warn">⚠ {html.escape(str(w))}</div>')
    if metrics.get("agreement"):
        parts.append("<h2>Agreement, measured against simulated</h2>")
        parts.append(_agreement_table(metrics["agreement"]))
        parts.append(_step_table(metrics["agreement"]))
    parts.append("<h2>Figures</h2>")
    for f in figures:
        parts.append(
            f'<figure id="{html.escape(f.id)}"><img alt="{html.escape(f.caption)}" '
            f'src="data:image/png;base64,{f.png_base64}"><figcaption>{html.escape(f.caption)}'
            "</figcaption></figure>"
        )
    if metrics.get("headline"):
        parts.append("<h2>Headline numbers</h2>")
        items: list[tuple[str, Any, str | None]] = []
        _flatten("headline", metrics["headline"], items)
        parts.append(_kv_table("headline", [(k.removeprefix("headline."), v, k) for k, v, _ in items]))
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
    from radarlab.io import write_json, write_netcdf

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    page = render_html(metrics, figures, title=title)
    html_path = out / "report.html"
    with atomic_path(html_path, suffix=".html.part") as tmp:
        tmp.write_text(page, encoding="utf-8")
    metrics_path = write_json(_json_clean(metrics), out / "metrics.json")
    written: dict[str, Path] = {}
    for label, ds in (curves or {}).items():
        written[label] = write_netcdf(ds, out / f"curves_{label}.nc")
    return ReportFiles(html=html_path, metrics=metrics_path, curves=written)


def _json_clean(value: Any) -> Any:
    """NaN/inf -> None, numpy -> Python, recursively (metrics.json stays strict JSON)."""
    if isinstance(value, Mapping):
        return {str(k): _json_clean(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_json_clean(v) for v in value]
    if isinstance(value, np.ndarray):
        return _json_clean(value.tolist())
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, float | np.floating):
        return float(value) if np.isfinite(value) else None
    return value
