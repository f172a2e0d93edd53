"""Waveform similarity of the interferers to the host, and the extra loss it causes.

Two LFM-CW radars whose slopes are close produce a dechirped beat that sweeps slowly
(alpha_m = alpha_host - alpha_interferer) and so stays inside the host's IF band for a long
part of the chirp (``docs/physics.md``). The *similarity* of an interferer is that
in-band fraction of the host chirp, min(1, B_IF / (|alpha_m| T_c)), set to 0 when the two
sweeps share no RF band. An interferer whose similarity reaches ``threshold`` (default 0.5)
counts as *similar*. For a preset radar type (drawn at random within the paper's ranges) the
slope in the type's range closest to the host's is used (the worst case), times the chance
that a ramp starting anywhere in the type's carrier range overlaps the host's sweep.

:func:`similarity_steps` marks the steps with similar interferers on; :func:`extra_loss` fits
the loss of the steps without them with 10 log10(1 + c n) (independent interferers add their
interference power) and reports how much more the steps with similar interferers lose.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import xarray as xr

from radarlab.waveform import RADAR_TYPES, Waveform

__all__ = [
    "extra_loss",
    "interferer_similarity",
    "similarity_steps",
    "waveform_similarity",
]


def waveform_similarity(
    host: Waveform, slope_hz_per_s: float, band_hz: tuple[float, float] | None = None
) -> float:
    """In-band fraction of the host chirp for an interferer of slope ``slope_hz_per_s`` (1).

    ``band_hz`` is the interferer's RF sweep (start, stop); when given and disjoint from the
    host's sweep the similarity is 0.
    """
    if band_hz is not None:
        h_lo = host.carrier_hz
        h_hi = host.carrier_hz + host.slope_hz_per_s * host.chirp_duration_s
        lo, hi = sorted(band_hz)
        if hi < min(h_lo, h_hi) or lo > max(h_lo, h_hi):
            return 0.0
    d_alpha = abs(host.slope_hz_per_s - float(slope_hz_per_s))
    if d_alpha == 0:
        return 1.0
    return float(min(1.0, host.if_bandwidth_hz / (d_alpha * host.chirp_duration_s)))


def _overlap_probability(host: Waveform, sweep_hz: float, carrier_range_hz: tuple[float, float]) -> float:
    """Chance that a sweep of ``sweep_hz`` starting uniformly in ``carrier_range_hz`` (kept
    inside it) overlaps the host's sweep in RF."""
    lo, hi = carrier_range_hz[0], carrier_range_hz[1] - sweep_hz
    h_lo = min(host.carrier_hz, host.carrier_hz + host.slope_hz_per_s * host.chirp_duration_s)
    h_hi = max(host.carrier_hz, host.carrier_hz + host.slope_hz_per_s * host.chirp_duration_s)
    if hi <= lo:
        return 1.0 if lo <= h_hi and lo + sweep_hz >= h_lo else 0.0
    # start s overlaps when h_lo - sweep <= s <= h_hi
    a, b = max(lo, h_lo - sweep_hz), min(hi, h_hi)
    return float(max(0.0, b - a) / (hi - lo))


def _interferer_similarity(
    waveform: str | Mapping[str, Any], host: Waveform, carrier_band_hz: tuple[float, float] | None = None
) -> float:
    if isinstance(waveform, str):
        try:
            spec = RADAR_TYPES[waveform.upper()]
        except KeyError:
            raise ValueError(
                f"unknown interferer waveform preset {waveform!r}; expected one of {sorted(RADAR_TYPES)}"
            ) from None
        lo, hi = spec.slope_range_hz_per_s
        slope = float(np.clip(host.slope_hz_per_s, lo, hi))
        sweep = slope * float(np.mean(spec.chirp_duration_range_s))
        band = tuple(carrier_band_hz) if carrier_band_hz is not None else spec.carrier_range_hz
        return waveform_similarity(host, slope) * _overlap_probability(host, sweep, band)
    slope = float(waveform["slope_hz_per_s"])
    band = None
    if "carrier_hz" in waveform and "chirp_duration_s" in waveform:
        start = float(waveform["carrier_hz"])
        band = (start, start + slope * float(waveform["chirp_duration_s"]))
    return waveform_similarity(host, slope, band)


def interferer_similarity(
    host: Waveform, interferers: Sequence[Any], *, carrier_band_hz: tuple[float, float] | None = None
) -> dict[int, float]:
    """Similarity (see :func:`waveform_similarity`) of every interferer, keyed by its ``id``.

    ``interferers``: objects with ``id`` and ``waveform`` (a preset name or a mapping of
    waveform keys), e.g. :class:`radarlab.session.Interferer`. ``carrier_band_hz``: where the
    ramps of preset-type interferers start (a session's ``[simulation] carrier_band_hz``;
    default the type's own range, 77-81 GHz).
    """
    out: dict[int, float] = {}
    for itf in interferers:
        out[int(itf.id)] = _interferer_similarity(itf.waveform, host, carrier_band_hz)
    return out


def similarity_steps(
    n_active: Sequence[int],
    active_sets: Mapping[int, Sequence[int]],
    similarity: Mapping[int, float],
    *,
    threshold: float = 0.5,
) -> xr.Dataset:
    """Per step: how many of the active interferers are similar to the host.

    ``n_active``: the steps' interferer counts; ``active_sets``: for each count the ids that are
    on (e.g. from :meth:`radarlab.session.Session.active_sets`); ``similarity``: per id.
    Returns ``n_similar_active`` and ``similar_on`` (bool: a similar interferer is on) with dim
    ``step``, and the attribute ``first_similar_n_active`` (-1 if never).
    """
    counts = np.asarray(n_active, dtype=np.int64)
    n_sim = np.array(
        [sum(similarity.get(int(i), 0.0) >= threshold for i in active_sets.get(int(n), ())) for n in counts],
        dtype=np.int64,
    )
    first = int(counts[np.argmax(n_sim > 0)]) if np.any(n_sim > 0) else -1
    return xr.Dataset(
        {
            "n_similar_active": ("step", n_sim, {"units": "1", "long_name": "similar interferers on"}),
            "similar_on": ("step", n_sim > 0, {"units": "1"}),
        },
        coords={"step": np.arange(counts.size), "n_active": ("step", counts, {"units": "1"})},
        attrs={"similarity_threshold": threshold, "first_similar_n_active": first},
    )


def extra_loss(loss_db: xr.DataArray, n_similar_active: xr.DataArray) -> xr.Dataset:
    """Extra loss of the steps with similar interferers on, dB.

    ``loss_db`` (step; noise-floor rise or SNR loss, coord ``n_active``) of the steps without
    similar interferers is fitted by L(n) = 10 log10(1 + c n) (least squares on 10^(L/10) - 1);
    the steps with similar interferers are then predicted from their *dissimilar* count
    n_active - n_similar, and ``extra_loss_db`` is measured minus predicted (NaN where no
    similar interferer is on). Attributes: ``inr_per_interferer`` (c, linear) and
    ``mean_extra_loss_db``.
    """
    n = np.asarray(loss_db["n_active"].values, dtype=float)
    m = np.asarray(n_similar_active.values, dtype=float)
    y = 10.0 ** (np.asarray(loss_db.values, dtype=float) / 10.0) - 1.0
    base = (m == 0) & np.isfinite(y)
    if not np.any(base & (n > 0)):
        c = 0.0
    else:
        c = float(np.sum(n[base] * y[base]) / np.sum(n[base] ** 2))
    predicted = 10.0 * np.log10(1.0 + max(c, 0.0) * (n - m))
    extra = np.where(m > 0, np.asarray(loss_db.values, dtype=float) - predicted, np.nan)
    mean_extra = float(np.nanmean(extra)) if np.any(m > 0) else float("nan")
    return xr.Dataset(
        {
            "predicted_loss_db": (
                "step",
                predicted,
                {"units": "dB", "long_name": "loss expected from the dissimilar interferers"},
            ),
            "extra_loss_db": (
                "step",
                extra,
                {"units": "dB", "long_name": "extra loss of similar interferers"},
            ),
        },
        coords={"step": loss_db["step"].values, "n_active": ("step", n.astype(np.int64), {"units": "1"})},
        attrs={"inr_per_interferer": c, "mean_extra_loss_db": mean_extra},
    )
