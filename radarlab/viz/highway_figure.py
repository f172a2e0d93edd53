"""The paper's five-panel figure: PD against radar penetration, one panel per technique, one
curve per configuration (colour = host radar type, line style = installation topology,
marker = scenario density)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import xarray as xr

from radarlab.io import atomic_path

__all__ = ["PANEL_TITLES", "highway_figure", "save_highway_figure"]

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


def save_highway_figure(ds: xr.Dataset, path: str | Path, *, dpi: int = 120) -> Path:
    """Draw :func:`highway_figure` and write it to ``path`` (PNG) atomically."""
    import matplotlib.pyplot as plt

    fig = highway_figure(ds)
    target = Path(path)
    try:
        with atomic_path(target, suffix=".png.part") as tmp:
            fig.savefig(tmp, dpi=dpi, format="png")
    finally:
        plt.close(fig)
    return target


def pd_summary(ds: xr.Dataset) -> dict[str, object]:
    """Headline numbers: PD per technique at the highest penetration (mean over configs) and
    per scenario / topology for the unmitigated case."""
    top = float(ds["penetration"].max())
    at = ds["pd"].sel(penetration=top)
    out: dict[str, object] = {
        "penetration": top,
        "pd_by_technique": {
            str(t): float(np.nanmean(at.sel(technique=t).values)) for t in ds["technique"].values
        },
    }
    if "none" in ds["technique"].values:
        none = at.sel(technique="none")
        out["pd_none_by_scenario"] = {
            s: float(np.nanmean(none.values[ds["scenario"].values == s]))
            for s in dict.fromkeys(ds["scenario"].values.tolist())
        }
        out["pd_none_by_topology"] = {
            s: float(np.nanmean(none.values[ds["topology"].values == s]))
            for s in dict.fromkeys(ds["topology"].values.tolist())
        }
    return out
