"""Highway study figures: the paper's five-panel figure (PD against radar penetration, one
panel per technique, one curve per configuration; colour = host radar type, line style =
installation topology, marker = density) with drop-level 95 % intervals, and a compact summary
(PD at the highest penetration by density, topology, host type and technique, with intervals
that treat drops as the independent unit, :mod:`radarlab.sim.highway.stats`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import xarray as xr

from radarlab.io import atomic_path

__all__ = [
    "PANEL_TITLES",
    "highway_figure",
    "margin_figure",
    "pd_summary",
    "save_figure",
    "save_highway_figure",
    "save_summary_figure",
    "summary_figure",
]

#: half-width of the plotted intervals in standard errors (95 % normal interval)
Z95 = 1.96

PANEL_TITLES = {
    "none": "CA-CFAR (no mitigation)",
    "predefined_frequency": "Predefined frequency",
    "predefined_polarization": "Predefined polarization",
    "time_dithering": "Time dithering",
    "time_frequency_coding": "Time-frequency coding",
}
_COLOURS = {"SBZA": "tab:blue", "SRR": "tab:orange", "LRR": "tab:green"}
_STYLES = {"front": ":", "partial": "--", "full": "-"}
_MARKERS = {"low": "o", "medium": "s", "high": "^"}


def highway_figure(ds: xr.Dataset):
    """A matplotlib Figure with one panel per technique of ``ds["pd"]`` (dims config,
    technique, penetration), PD in percent against penetration in percent."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    if "pd" not in ds or set(ds["pd"].dims) != {"config", "technique", "penetration"}:
        raise ValueError("highway_figure needs a dataset with pd (config, technique, penetration)")
    techs = [str(t) for t in ds["technique"].values]
    fig, axes = plt.subplots(1, len(techs), figsize=(3.6 * len(techs), 3.6), sharey=True, squeeze=False)
    pen = 100 * ds["penetration"].values
    for ax, tech in zip(axes[0], techs):
        pd = ds["pd"].sel(technique=tech)
        for i in range(ds.sizes["config"]):
            host = str(ds["host_radar"].values[i])
            topo = str(ds["topology"].values[i])
            scen = str(ds["scenario"].values[i])
            if "pd_se" in ds and np.isfinite(ds["pd_se"].sel(technique=tech).values[i]).any():
                half = Z95 * 100 * ds["pd_se"].sel(technique=tech).values[i]
                ax.fill_between(
                    pen,
                    100 * pd.values[i] - half,
                    100 * pd.values[i] + half,
                    color=_COLOURS.get(host, "k"),
                    alpha=0.06,
                    lw=0,
                )
            ax.plot(
                pen,
                100 * pd.values[i],
                color=_COLOURS.get(host, "k"),
                ls=_STYLES.get(topo, "-"),
                marker=_MARKERS.get(scen, "."),
                ms=3,
                lw=1,
                label=f"{int(ds['config'].values[i])}: {scen}/{topo}/{host}",
            )
        ax.set_title(PANEL_TITLES.get(tech, tech), fontsize=9)
        ax.set_xlabel("penetration rate (%)")
        ax.grid(alpha=0.3)
        ax.set_ylim(-2, 102)
    axes[0][0].set_ylabel("PD (%)")
    handles, labels = axes[0][0].get_legend_handles_labels()
    if len(handles) <= 27:
        fig.legend(handles, labels, loc="lower center", ncol=min(9, len(handles)), fontsize=6, frameon=False)
    fig.tight_layout(rect=(0, 0.18 if len(handles) > 9 else 0.1, 1, 1))
    return fig


def save_figure(fig, path: str | Path, *, dpi: int = 120) -> Path:
    """Write a matplotlib figure to ``path`` (PNG) atomically and close it."""
    import matplotlib.pyplot as plt

    target = Path(path)
    try:
        with atomic_path(target, suffix=".png.part") as tmp:
            fig.savefig(tmp, dpi=dpi, format="png")
    finally:
        plt.close(fig)
    return target


def save_highway_figure(ds: xr.Dataset, path: str | Path, *, dpi: int = 120) -> Path:
    """Draw :func:`highway_figure` and write it to ``path`` (PNG) atomically."""
    return save_figure(highway_figure(ds), path, dpi=dpi)


def summary_figure(ds: xr.Dataset):
    """PD at the highest penetration with 95 % drop-level intervals: without mitigation by
    density, topology and host type, and by technique (mean over the dataset's configurations)."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    from radarlab.sim.highway.stats import drop_mean

    top = float(ds["penetration"].max())
    techs = [str(t) for t in ds["technique"].values]
    base = "none" if "none" in techs else techs[0]
    panels = [(coord, base) for coord in ("scenario", "topology", "host_radar")] + [("technique", None)]
    fig, axes = plt.subplots(1, 4, figsize=(13, 3.2), sharey=True)
    for ax, (coord, tech) in zip(axes, panels):
        if coord == "technique":
            names = techs
            est = [drop_mean(ds, t, top) for t in techs]
            title = "by technique"
        else:
            names = list(dict.fromkeys(ds[coord].values.tolist()))
            est = [drop_mean(ds, tech, top, **{coord: n}) for n in names]
            title = f"{PANEL_TITLES.get(tech, tech)}, by {coord.replace('_', ' ')}"
        x = np.arange(len(names))
        mean = np.array([100 * e.mean for e in est])
        half = np.array([Z95 * 100 * e.se if np.isfinite(e.se) else 0.0 for e in est])
        ax.errorbar(x, mean, yerr=half, fmt="o", capsize=4, color="k")
        ax.set_xticks(x, [n.replace("_", "\n") for n in names], fontsize=7)
        ax.set_title(title, fontsize=8)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel(f"PD at {100 * top:.0f} % penetration (%)")
    n = int(ds.sizes.get("drop", 1))
    fig.suptitle(f"mean over configurations, 95 % intervals over {n} drops", fontsize=8)
    fig.tight_layout()
    return fig


def save_summary_figure(ds: xr.Dataset, path: str | Path, *, dpi: int = 120) -> Path:
    """Draw :func:`summary_figure` and write it to ``path`` (PNG) atomically."""
    return save_figure(summary_figure(ds), path, dpi=dpi)


def margin_figure(rows: list[dict[str, object]]):
    """PD against the target's clean margin over the CFAR threshold, one line per density with
    95 % intervals; ``rows``: dicts with ``margin_db``, ``scenario``, ``mean``, ``se``."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5, 3.4))
    for scen in dict.fromkeys(str(r["scenario"]) for r in rows):
        sel = [r for r in rows if r["scenario"] == scen]
        m = np.array([float(r["margin_db"]) for r in sel])
        y = np.array([100 * float(r["mean"]) for r in sel])
        e = np.array([Z95 * 100 * float(r["se"]) for r in sel])
        ax.errorbar(m, y, yerr=e, marker=_MARKERS.get(scen, "o"), capsize=3, label=scen)
    ax.set_xlabel("target margin over the CFAR threshold (dB)")
    ax.set_ylabel("PD, no mitigation, full penetration (%)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def pd_summary(ds: xr.Dataset) -> dict[str, object]:
    """Headline numbers at the highest penetration, each a dict (mean, se, n_drops) over drops:
    PD per technique (mean over the configurations) and, without mitigation, per density and
    per topology."""
    from radarlab.sim.highway.stats import drop_mean

    top = float(ds["penetration"].max())
    out: dict[str, object] = {
        "penetration": top,
        "pd_by_technique": {str(t): drop_mean(ds, str(t), top).as_dict() for t in ds["technique"].values},
    }
    if "none" in ds["technique"].values:
        for coord, key in (("scenario", "pd_none_by_scenario"), ("topology", "pd_none_by_topology")):
            out[key] = {
                str(v): drop_mean(ds, "none", top, **{coord: v}).as_dict()
                for v in dict.fromkeys(ds[coord].values.tolist())
            }
    return out
