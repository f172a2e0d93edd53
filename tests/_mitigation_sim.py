"""Simulated sessions for the mitigation tests, built with the project simulator
(:mod:`radarlab.sim.ifsim`): Radar A with fewer chirps per frame, a 10 dBsm corner reflector
and USRR interferers whose ramps start just above the host's (so they hit it), with a
ground-truth burst mask from the same run with noise and targets off."""

from __future__ import annotations

import numpy as np
import xarray as xr

from analyses.mitigation_eval import simulated_truth_mask
from radarlab.sim.host import Host
from radarlab.sim.ifsim import Scene, simulate_adc
from radarlab.sim.interference import ReceivedInterferer, draw_timing
from radarlab.sim.targets import PointTarget
from radarlab.waveform import RADAR_A, draw_waveform

TARGET_RANGE_M = 7.0


def small_host(n_chirps: int = 128) -> Host:
    """Radar A (472 samples, 4 RX) with ``n_chirps`` chirps per frame."""
    return Host(RADAR_A.replace(n_chirps=n_chirps))


def usrr_interferers(
    host: Host,
    slopes_hz_per_s,
    *,
    inr_db: float = 30.0,
    seed: int = 7,
    carrier_hz: float = 77.0e9,
    carrier_step_hz: float = 40e6,
) -> tuple[ReceivedInterferer, ...]:
    """USRR interferers with the given slopes, ramps starting at ``carrier_hz`` (+ a step per
    interferer), each received ``inr_db`` above the noise per sample."""
    rng = np.random.default_rng(seed)
    out = []
    for i, slope in enumerate(slopes_hz_per_s):
        w = draw_waveform("USRR", rng, carrier_hz=carrier_hz + i * carrier_step_hz).replace(
            slope_hz_per_s=float(slope)
        )
        start, drift = draw_timing(w, rng)
        power = 10.0 ** (inr_db / 10.0) * host.noise_power_w / host.receive_gain
        out.append(
            ReceivedInterferer(
                w, power_w=power, start_s=start, drift_ppm=drift, id=i + 1, azimuth_deg=5.0 * i
            )
        )
    return tuple(out)


def scene(interferers, *, clean_frames: int = 2, target_range_m: float = TARGET_RANGE_M) -> Scene:
    """The corner reflector plus ``interferers``, all off for ``clean_frames`` frames, then on."""
    ids = frozenset(itf.id for itf in interferers)
    return Scene(
        targets=(PointTarget(target_range_m, 10.0, name="cr"),),
        interferers=tuple(interferers),
        activation=((0, frozenset()), (clean_frames, ids)),
        name="mitigation-test",
    )


def simulate(host: Host, sc: Scene, *, n_frames: int, seed: int = 1) -> tuple[xr.Dataset, xr.DataArray]:
    """The run and its ground-truth mask (interference above the noise power per sample)."""
    ds = simulate_adc(host, sc, n_frames=n_frames, rng=np.random.default_rng(seed))
    return ds, simulated_truth_mask(host, sc, n_frames=n_frames, rng=np.random.default_rng(seed))
