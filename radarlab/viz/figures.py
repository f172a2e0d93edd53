"""Matplotlib figures of the signal maps, the noise floor and the set-up (used by the notebook
and by the comparison report).

Every function returns a :class:`matplotlib.figure.Figure` built without pyplot, so it is safe
under the Agg backend, in worker processes and in notebooks (where it displays inline), and
leaves no global figure state behind. Map orientation follows :mod:`radarlab.viz.maps`: slow
time along x, fast time / range along y, nearest range at the bottom.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import xarray as xr
from matplotlib.figure import Figure

from radarlab.chain.pipeline import ChainConfig
from radarlab.session import Session
from radarlab.viz.maps import STAGE_TITLES, STAGES, FrameMaps, MapScales, frame_maps, map_scales

__all__ = [
    "noise_floor_figure",
    "plot_map",
    "signal_maps_figure",
    "top_view_figure",
]

_ARRAY_COLOURS = (
    "tab:red",
    "tab:orange",
    "tab:purple",
    "tab:brown",
    "tab:pink",
    "tab:olive",
    "tab:cyan",
    "tab:gray",
)


def _extent(map2d: xr.DataArray, stage: str) -> tuple[list[float], str, str]:
    """imshow extent (left, right, bottom, top) and axis labels of a (slow, fast) map."""
    if stage == "range_doppler":
        x = np.asarray(map2d["velocity_mps"].values, dtype=float)
        xlabel = "radial velocity (m/s)"
    else:
        x = np.asarray(map2d["chirp"].values, dtype=float)
        xlabel = "chirp"
    if stage == "time_chirp":
        y = np.asarray(map2d["fast_time_s"].values, dtype=float) * 1e6
        ylabel = "fast time (µs)"
    else:
        y = np.asarray(map2d["range_m"].values, dtype=float)
        ylabel = "range (m)"
    dx = (x[-1] - x[0]) / max(len(x) - 1, 1) if len(x) > 1 else 1.0
    dy = (y[-1] - y[0]) / max(len(y) - 1, 1) if len(y) > 1 else 1.0
    return [x[0] - dx / 2, x[-1] + dx / 2, y[0] - dy / 2, y[-1] + dy / 2], xlabel, ylabel


def plot_map(
    ax: Any,
    maps: FrameMaps,
    stage: str,
    scales: MapScales,
    *,
    cmap: str = "turbo",
    colorbar: bool = True,
    detections: bool = True,
) -> Any:
    """Draw one stage of ``maps`` on ``ax`` with the fixed limits of ``scales``; the chain's
    detections are marked on the range–Doppler map. Returns the AxesImage."""
    map2d = maps.stage(stage)
    extent, xlabel, ylabel = _extent(map2d, stage)
    lo, hi = scales.of(stage)
    im = ax.imshow(
        np.asarray(map2d.values).T,
        origin="lower",
        aspect="auto",
        extent=extent,
        cmap=cmap,
        vmin=lo,
        vmax=hi,
        interpolation="nearest",
    )
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if (
        detections
        and stage == "range_doppler"
        and maps.detections is not None
        and maps.detections.sizes.get("detection", 0)
    ):
        ax.scatter(
            maps.detections["velocity_mps"].values,
            maps.detections["range_m"].values,
            s=14,
            facecolors="none",
            edgecolors="white",
            linewidths=0.7,
            label="CFAR detections",
        )
    if colorbar:
        ax.figure.colorbar(im, ax=ax, label="|ADC|" if stage == "time_chirp" else "dB", shrink=0.9)
    return im


def _as_maps(
    obj: FrameMaps | xr.Dataset,
    frame: int,
    config: ChainConfig | None,
    channel: int,
    target_ranges_m: Sequence[float] | None,
) -> FrameMaps:
    if isinstance(obj, FrameMaps):
        return obj
    if not isinstance(obj, xr.Dataset):
        raise ValueError(f"expected an ADC dataset or FrameMaps, got {type(obj).__name__}")
    if "frame" not in obj.dims:
        raise ValueError("the ADC dataset has no 'frame' dim; select frames with isel(frame=[i])")
    n = obj.sizes["frame"]
    if not -n <= frame < n:
        raise ValueError(f"frame position {frame} is outside the dataset's {n} frames")
    return frame_maps(obj.isel(frame=[frame]), config, channel=channel, target_ranges_m=target_ranges_m)[0]


def signal_maps_figure(
    ds_clean_frame: FrameMaps | xr.Dataset,
    ds_interfered_frame: FrameMaps | xr.Dataset,
    *,
    config: ChainConfig | None = None,
    channel: int = 0,
    clean_frame: int = 0,
    interfered_frame: int = 0,
    scales: MapScales | None = None,
    dynamic_range_db: float = 60.0,
    cmap: str = "turbo",
    target_ranges_m: Sequence[float] | None = None,
    titles: tuple[str, str] = ("interference-free", "interfered"),
) -> Figure:
    """The six maps: time–chirp, range–chirp and range–Doppler (columns), without and with
    interference (rows).

    Each of the two inputs is an ADC dataset (the frame at position ``clean_frame`` /
    ``interfered_frame`` is used; only that frame is loaded) or already computed
    :class:`~radarlab.viz.maps.FrameMaps`. Both rows share fixed colour limits (``scales``, by
    default :func:`~radarlab.viz.maps.map_scales` of the clean frame with
    ``dynamic_range_db``), so the interference shows as added energy.
    """
    clean = _as_maps(ds_clean_frame, clean_frame, config, channel, target_ranges_m)
    hit = _as_maps(ds_interfered_frame, interfered_frame, config, channel, target_ranges_m)
    scales = scales or map_scales(clean, dynamic_range_db=dynamic_range_db)
    fig = Figure(figsize=(15, 8), layout="constrained")
    axes = fig.subplots(2, 3)
    for row, (maps, title) in enumerate(zip((clean, hit), titles)):
        for col, stage in enumerate(STAGES):
            ax = axes[row, col]
            plot_map(ax, maps, stage, scales, cmap=cmap)
            active = "" if maps.active_interferers < 0 else f", {maps.active_interferers} active"
            ax.set_title(f"{STAGE_TITLES[stage]} — {title}\nframe {maps.frame}{active}", fontsize=10)
    fig.suptitle(
        f"signal maps, channel {clean.channel}: clean frame vs interfered frame "
        f"(colour limits fixed from frame {scales.reference_frame})"
    )
    return fig


def _noise_floor_series(obj: xr.Dataset | xr.DataArray) -> xr.DataArray:
    da = obj["noise_floor_db"] if isinstance(obj, xr.Dataset) else obj
    if da.dims != ("frame",):
        raise ValueError(f"noise_floor_db must have the single dim 'frame', got {da.dims}")
    return da


def noise_floor_figure(
    results: xr.Dataset | xr.DataArray | Mapping[str, xr.Dataset | xr.DataArray],
    *,
    x: str = "frame",
    how: str = "power",
) -> Figure:
    """The noise floor per frame (left) and averaged per number of active interferers (right).

    ``results`` is the chain's output (a Dataset with ``noise_floor_db`` (frame) and the
    ``active_interferers`` coordinate), that DataArray, or a mapping ``label -> either`` to
    overlay several (e.g. ``{"measured": ..., "simulated": ...}``). ``x`` is ``"frame"`` or
    ``"time"`` (``frame_time_s``). The right panel averages power (``how="power"``, the
    project's convention) or dB values (``how="db"``) over the frames with the same count.
    """
    if x not in ("frame", "time"):
        raise ValueError(f"x must be 'frame' or 'time', got {x!r}")
    if how not in ("power", "db"):
        raise ValueError(f"how must be 'power' or 'db', got {how!r}")
    series = {"noise floor": results} if isinstance(results, xr.Dataset | xr.DataArray) else dict(results)
    fig = Figure(figsize=(12, 4.2), layout="constrained")
    ax_t, ax_n = fig.subplots(1, 2)
    any_counts = False
    for label, obj in series.items():
        nf = _noise_floor_series(obj)
        xs = nf["frame_time_s"].values if x == "time" and "frame_time_s" in nf.coords else nf["frame"].values
        ax_t.plot(xs, nf.values, label=label, lw=1.2)
        if "active_interferers" in nf.coords:
            act = np.asarray(nf["active_interferers"].values)
            keep = (act >= 0) & np.isfinite(nf.values)
            if keep.any():
                any_counts = True
                sub = nf.where(xr.DataArray(keep, dims="frame"), drop=True)
                grouped = sub.groupby("active_interferers")
                if how == "power":
                    avg = 10.0 * np.log10((10.0 ** (sub / 10.0)).groupby("active_interferers").mean())
                else:
                    avg = grouped.mean()
                ax_n.plot(avg["active_interferers"].values, avg.values, "o-", label=label)
    ax_t.set_xlabel("frame time (s)" if x == "time" else "frame")
    ax_t.set_ylabel("noise floor (dB)")
    ax_t.set_title("noise floor per frame")
    ax_t.grid(alpha=0.3)
    ax_t.legend(loc="best", fontsize=8)
    ax_n.set_xlabel("active interferers")
    ax_n.set_ylabel("average noise floor (dB)")
    ax_n.set_title(f"average noise floor ({'power' if how == 'power' else 'dB'} mean) vs active interferers")
    ax_n.grid(alpha=0.3)
    if any_counts:
        ax_n.legend(loc="best", fontsize=8)
    else:
        ax_n.text(0.5, 0.5, "activation unknown", transform=ax_n.transAxes, ha="center", va="center")
    return fig


def _xy(range_m: Any, azimuth_deg: Any) -> tuple[np.ndarray, np.ndarray]:
    """(x along boresight, y to the left) from range and azimuth, m."""
    r = np.asarray(range_m, dtype=float)
    az = np.radians(np.asarray(azimuth_deg, dtype=float))
    return r * np.cos(az), r * np.sin(az)


def top_view_figure(
    session: Session | None,
    detections: xr.Dataset | None = None,
    *,
    frames: Sequence[int] | None = None,
    snr_limits_db: tuple[float, float] | None = None,
    show_emulated: bool = False,
    ax: Any = None,
) -> Figure:
    """The set-up seen from above: the host radar at the origin looking up the page, the
    reference targets, the interferers (coloured by array; with ``show_emulated`` also the far
    position each field interferer emulates, drawn hollow) and, optionally, detections
    coloured by SNR.

    ``session`` is a :class:`radarlab.session.Session` (or ``None`` for detections only);
    ``detections`` a detection dataset (or the chain's output) with ``range_m``,
    ``azimuth_deg``, ``snr_db`` on dim ``detection``; ``frames`` restricts it to those
    ``detection_frame`` values. Horizontal axis: y (to the left, drawn leftwards), vertical
    axis: x along the boresight, both m.
    """
    if ax is None:
        fig = Figure(figsize=(7, 7), layout="constrained")
        ax = fig.subplots()
    else:
        fig = ax.figure
    ax.plot([0], [0], marker="^", ms=12, color="black", ls="none", label="host radar")
    ax.annotate("", xy=(0, 2.0), xytext=(0, 0), arrowprops={"arrowstyle": "->", "color": "black"})
    extent = [1.0]
    if session is not None:
        if session.targets:
            tx, ty = _xy([t.range_m for t in session.targets], [t.azimuth_deg for t in session.targets])
            ax.plot(ty, tx, marker="*", ms=14, color="tab:green", ls="none", label="reference targets")
            for t, xx, yy in zip(session.targets, tx, ty):
                ax.annotate(t.name, (yy, xx), textcoords="offset points", xytext=(6, 4), fontsize=8)
            extent.append(float(np.max(np.hypot(tx, ty))))
        arrays = sorted({i.array for i in session.interferers})
        for k, array in enumerate(arrays):
            members = [i for i in session.interferers if i.array == array]
            ix, iy = _xy([i.range_m for i in members], [i.azimuth_deg for i in members])
            colour = _ARRAY_COLOURS[k % len(_ARRAY_COLOURS)]
            ax.plot(iy, ix, marker="s", ms=7, color=colour, ls="none", label=f"interferers, array {array}")
            extent.append(float(np.max(np.hypot(ix, iy))))
            emu = [i for i in members if i.emulates is not None] if show_emulated else []
            if emu:
                ex, ey = _xy([i.emulates.range_m for i in emu], [i.azimuth_deg for i in emu])
                ax.plot(
                    ey,
                    ex,
                    marker="s",
                    ms=7,
                    mfc="none",
                    color=colour,
                    ls="none",
                    label=f"emulated positions, array {array}",
                )
                extent.append(float(np.max(np.hypot(ex, ey))))
    if detections is not None and detections.sizes.get("detection", 0):
        det = detections
        if frames is not None and "detection_frame" in det:
            keep = np.isin(det["detection_frame"].values, np.asarray(frames))
            det = det.isel(detection=np.flatnonzero(keep))
        if det.sizes["detection"]:
            dx, dy = _xy(det["range_m"].values, det["azimuth_deg"].values)
            snr = det["snr_db"].values
            lo, hi = snr_limits_db or (float(np.nanmin(snr)), float(np.nanmax(snr)) + 1e-6)
            sc = ax.scatter(dy, dx, c=snr, cmap="jet", vmin=lo, vmax=hi, s=10, label="detections")
            fig.colorbar(sc, ax=ax, label="SNR (dB)", shrink=0.6)
            extent.append(float(np.nanmax(np.hypot(dx, dy))))
    reach = 1.1 * max(extent)
    ax.set_xlim(reach, -reach)  # y to the left is drawn leftwards
    ax.set_ylim(-0.1 * reach, reach)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("y, to the left (m)")
    ax.set_ylabel("x, along the boresight (m)")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper right", fontsize=8, framealpha=0.8)
    title = "top view" if session is None else f"top view: {session.name} ({session.environment})"
    ax.set_title(title)
    return fig
