"""Known answers for the simulator's fast paths: every one gives the numbers of the plain path.

* :class:`radarlab.sim.targets.TargetEchoes` (static reflectors computed once) equals
  :func:`synthesize_targets` bit for bit, and both equal the echo formula written out here;
* :func:`radarlab.sim.ifsim.simulate_adc_runs` (several runs in one dataset) equals the runs
  simulated one by one, bit for bit;
* the band-reach bound of :func:`radarlab.sim.interference.interference_bursts` skips only
  interferers whose bursts are empty: the dense reference gives them exactly zero;
* :func:`analyses.twin_curves.twin_curves` batched equals one chunk per call.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from radarlab.physics import SPEED_OF_LIGHT_M_PER_S
from radarlab.sim.dense import synthesize_interference_dense
from radarlab.sim.host import Host
from radarlab.sim.ifsim import Scene, simulate_adc, simulate_adc_runs
from radarlab.sim.interference import ReceivedInterferer, interference_bursts, synthesize_interference
from radarlab.sim.targets import PointTarget, TargetEchoes, synthesize_targets, target_power_w
from radarlab.waveform import Waveform

FIXTURES = Path(__file__).resolve().parents[2] / "fixtures"


def _waveform(**kw) -> Waveform:
    base = dict(
        carrier_hz=77e9,
        slope_hz_per_s=20e12,
        sample_rate_hz=10e6,
        n_samples=64,
        chirp_duration_s=8e-6,
        pri_s=10e-6,
        n_chirps=16,
        frame_rate_hz=100.0,
        n_rx=2,
        n_tx=1,
    )
    base.update(kw)
    return Waveform(**base)


TARGETS = (
    PointTarget(20.0, 10.0, 5.0),
    PointTarget(35.0, 5.0, -10.0, velocity_mps=3.0),
    PointTarget(50.0, 0.0, 0.0),
)


@pytest.mark.parametrize("step_hz", [0.0, 0.5e6])
@pytest.mark.parametrize("order", [(0, 1, 2), (1, 0, 2), (0, 2)])
def test_cached_echoes_equal_the_plain_synthesis_bit_for_bit(step_hz, order):
    host = Host(_waveform(), carrier_step_hz=step_hz)
    targets = [TARGETS[i] for i in order]
    echoes = TargetEchoes(host, targets, dtype=np.complex64)
    for frame in (0, 3, 11):
        t0 = host.frame_start_s(frame)
        plain = synthesize_targets(host, targets, frame_start_s=t0, dtype=np.complex64)
        assert np.array_equal(echoes(t0), plain)


@pytest.mark.parametrize("step_hz", [0.0, 0.5e6])
def test_echo_equals_the_formula(step_hz):
    """A static and a moving reflector against A exp(j 2 pi (f_k tau + alpha u tau - alpha tau^2/2))."""
    host = Host(_waveform(), carrier_step_hz=step_hz)
    w = host.waveform
    t0 = host.frame_start_s(5)
    got = TargetEchoes(host, TARGETS[:2])(t0)
    u = host.fast_time_s()[None, :]
    chirp_t = host.chirp_starts_s(t0)[:, None]
    f_k = host.chirp_carriers_hz()[:, None]
    want = np.zeros_like(got)
    for tgt in TARGETS[:2]:
        tau = 2.0 * (tgt.range_m + tgt.velocity_mps * (chirp_t + u)) / SPEED_OF_LIGHT_M_PER_S
        amp = math.sqrt(target_power_w(host, tgt) * host.receive_gain)
        x = amp * np.exp(
            2j * np.pi * (f_k * tau + w.slope_hz_per_s * tau * u - 0.5 * w.slope_hz_per_s * tau**2)
        )
        steer = host.virtual_steering(tgt.azimuth_deg)[host.chirp_tx()]
        want += x[:, None, :] * steer[:, :, None]
    assert np.allclose(got, want, rtol=0, atol=1e-6 * np.abs(want).max())


def _interferers(host: Host, rng: np.random.Generator) -> tuple[ReceivedInterferer, ...]:
    out = []
    for i, carrier in enumerate((76.95e9, 77.05e9, 79.5e9)):  # the last one never reaches the band
        wf = _waveform(carrier_hz=carrier, slope_hz_per_s=float(rng.uniform(5e12, 40e12)), pri_s=11e-6)
        out.append(ReceivedInterferer(wf, 1e-9, float(rng.uniform(0, 1e-3)), 3.0, id=i, azimuth_deg=10.0 * i))
    return tuple(out)


def test_runs_in_one_dataset_equal_the_runs_one_by_one():
    host = Host(_waveform())
    itfs = _interferers(host, np.random.default_rng(1))
    scenes = [
        Scene(TARGETS, itfs, activation=((0, frozenset()),)),
        Scene(TARGETS, itfs, activation=((0, frozenset({0, 1, 2})),)),
        Scene(TARGETS[:1], itfs[:2], activation=((0, frozenset({1})), (2, frozenset({0, 1})))),
    ]
    sizes = (3, 2, 4)
    batched = simulate_adc_runs(
        host,
        [(s, n, np.random.default_rng(10 + i)) for i, (s, n) in enumerate(zip(scenes, sizes))],
        first_frame=7,
    )
    assert batched["frame"].values.tolist() == list(range(7, 7 + sum(sizes)))
    a = 0
    for i, (scene, n) in enumerate(zip(scenes, sizes)):
        one = simulate_adc(host, scene, n_frames=n, rng=np.random.default_rng(10 + i))
        assert np.array_equal(batched["adc"].values[a : a + n], one["adc"].values)
        assert np.array_equal(
            batched["active_interferers"].values[a : a + n], one["active_interferers"].values
        )
        a += n


def test_an_interferer_that_cannot_reach_the_band_is_skipped_and_gives_nothing():
    host = Host(_waveform())
    itfs = _interferers(host, np.random.default_rng(2))
    far = itfs[2]
    t0 = 0.0
    dense = synthesize_interference_dense(host, [far], frame_start_s=t0)
    assert not np.any(dense)  # the reference agrees that it gives nothing
    # with or without the far one, the bursts and samples are identical
    near = [itfs[0], itfs[1]]
    with_far = [itfs[0], far, itfs[1]]
    b_near = interference_bursts(host, near, frame_start_s=t0)
    b_all = interference_bursts(host, with_far, frame_start_s=t0)
    assert len(b_near) > 0
    assert np.array_equal(b_near.chirp, b_all.chirp) and np.array_equal(b_near.first, b_all.first)
    x_near = synthesize_interference(host, near, frame_start_s=t0)
    x_all = synthesize_interference(host, with_far, frame_start_s=t0)
    assert np.array_equal(x_near, x_all)
    # an interferer whose sweep does cross the host's is kept: its samples match the dense model
    for itf in near:
        sparse = synthesize_interference(host, [itf], frame_start_s=t0)
        ref = synthesize_interference_dense(host, [itf], frame_start_s=t0)
        assert np.allclose(sparse, ref, atol=1e-9 * max(np.abs(ref).max(), 1e-30))
    assert np.any(synthesize_interference(host, near, frame_start_s=t0))


def test_steps_with_common_noise_equal_each_step_simulated_alone():
    """simulate_steps == simulate_adc of every step from a generator in the same state, and a
    frame whose in-band interferers repeat another step's is stored once."""
    from radarlab.sim.stepsim import simulate_steps

    host = Host(_waveform(), carrier_step_hz=0.25e6)
    itfs = _interferers(host, np.random.default_rng(4))
    scene = Scene(TARGETS, itfs)
    sets = [frozenset(), frozenset({2}), frozenset({0, 2}), frozenset({0, 1, 2})]
    out = simulate_steps(host, scene, sets, n_frames=5, rng=np.random.default_rng(9))
    for s, ids in enumerate(sets):
        alone = simulate_adc(
            host, replace(scene, activation=((0, ids),)), n_frames=5, rng=np.random.default_rng(9)
        )["adc"].values
        assert np.array_equal(out.cube[out.index[s]], alone), s
    # interferer 2 never reaches the band: step 1 is step 0, frame by frame
    assert np.array_equal(out.index[1], out.index[0])
    assert out.cube.shape[0] < len(sets) * 5
    assert out.n_active.tolist() == [0, 1, 2, 3]


def test_steps_with_a_hopping_interferer_give_every_step_its_own_frames():
    from radarlab.sim.stepsim import simulate_steps

    host = Host(_waveform())
    itfs = list(_interferers(host, np.random.default_rng(5)))
    itfs[1] = replace(itfs[1], carrier_policy="hopping", carrier_band_hz=(76.9e9, 77.1e9))
    scene = Scene(TARGETS, tuple(itfs))
    sets = [frozenset(), frozenset({1}), frozenset({0, 1})]
    out = simulate_steps(host, scene, sets, n_frames=3, rng=np.random.default_rng(8))
    assert out.cube.shape[0] == len(sets) * 3
    for s, ids in enumerate(sets):
        alone = simulate_adc(
            host, replace(scene, activation=((0, ids),)), n_frames=3, rng=np.random.default_rng(8)
        )["adc"].values
        assert np.array_equal(out.cube[out.index[s]], alone), s


@pytest.mark.parametrize("common_noise", [False, True])
@pytest.mark.parametrize("name", ["field-radar-b", "anechoic-radar-a"])
def test_batched_twin_curves_equal_one_chunk_per_call(name, common_noise):
    from analyses.curves import AnalysisConfig
    from analyses.twin_curves import twin_curves
    from ingest.manifest import load_session
    from radarlab.sim.twin import twin_chain_config

    session = load_session(FIXTURES / name)
    if len(session.activation) > 3:  # keep the test short: the first and last two steps
        session = replace(session, activation=(session.activation[0], *session.activation[-2:]))
    cfg = AnalysisConfig.from_mapping({k: v for k, v in dict(session.analysis).items() if k != "chain"})
    kw = dict(
        seed=5,
        frames_per_step=4,
        detections=session.radar == "B",
        cfg=cfg,
        chain_cfg=twin_chain_config(session),
        chunk_frames=2,
        common_noise=common_noise,
    )
    one, w1 = twin_curves(session, batch_bytes=1, **kw)
    many, w2 = twin_curves(session, **kw)
    assert w1 == w2
    assert set(one.data_vars) == set(many.data_vars)
    for v in one.data_vars:
        x, y = one[v].values, many[v].values
        if x.dtype.kind in "fc":
            assert np.allclose(x, y, rtol=1e-6, atol=1e-9, equal_nan=True), v
        else:
            assert np.array_equal(x, y), v
