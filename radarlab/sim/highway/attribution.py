"""Which interferer masked the reference target: for every missed dwell of one highway
configuration, the interferer path that put the most energy into the host's frame.

A record per missed dwell (dimension ``miss``): the ``drop`` and host ``frame``,
the path's source (``mount`` name, ``radar_type``, ``same_direction`` as the host), the
``path`` (direct, left_wall, right_wall), its length ``length_m`` and the source vehicle's
position ``x_m``, ``y_m`` in the host frame at that dwell (m), the path's interference-to-noise
ratio ``inr_db`` (mean interference power over the frame's samples / thermal noise power per
sample, dB) and that of all paths together ``total_inr_db``, and ``n_paths``. A missed dwell
with no interferer path (a noise miss) has an empty ``mount`` and ``inr_db = -inf``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import xarray as xr

from radarlab.sim.highway.dwell import MISS_FIELDS, simulate_batch
from radarlab.sim.highway.study import CONFIGS, StudySettings

__all__ = ["explain_misses"]

_UNITS = {"length_m": "m", "x_m": "m", "y_m": "m", "inr_db": "dB", "total_inr_db": "dB"}


def explain_misses(
    config_index: int,
    technique: str,
    penetration: float,
    settings: StudySettings,
    *,
    batches: Sequence[int] | None = None,
) -> xr.Dataset:
    """The missed dwells of one (configuration, technique, penetration) over ``batches``
    (default: every batch of ``settings``), each with its dominant interferer path; the dwells
    are exactly those :func:`radarlab.sim.highway.dwell.simulate_batch` runs for the sweep."""
    cfg = CONFIGS[config_index]
    rows: list[dict[str, object]] = []
    n_dwells = 0
    for batch in range(settings.n_batches) if batches is None else batches:
        result = simulate_batch(config_index, technique, penetration, int(batch), settings, attribute=True)
        n_dwells += int(result["n_dwells"])
        rows += [dict(record, drop=result["drop"]) for record in result["misses"]]
    data = {
        name: ("miss", np.array([r[name] for r in rows]) if rows else np.empty(0))
        for name in ("drop", *MISS_FIELDS)
    }
    ds = xr.Dataset(data)
    for name, unit in _UNITS.items():
        ds[name].attrs["units"] = unit
    ds.attrs.update(
        config=config_index,
        scenario=cfg.scenario,
        topology=cfg.topology,
        host_radar=cfg.host_radar,
        technique=technique,
        penetration=float(penetration),
        n_dwells=n_dwells,
        pd=1.0 - len(rows) / max(n_dwells, 1),
    )
    return ds
