"""The paper's noise-floor rises next to radarlab's, with one physically argued parameter set
(radarlab.sim.presets and radarlab.sim.scenes: NF 14 dB, 14 dBi receive gain toward the interferers, USRR EIRP 16.5 dBm,
carriers redrawn per frame, 20 ppm drift) and no per-case fitting.

Paper (Radar A): anechoic 5 / 15 / 30 active -> 2.5 / 5 / 8 dB; field-a 15 active -> 6.5 dB.
Agreement asked: within 1.5 dB, the paper's own simulation-vs-measurement figure. Asserted on
the simulator's expected rise (the closed form of the same model, exact for the drawn scene) and,
for the Monte Carlo run itself, within 1.5 dB plus two standard errors (per-frame carrier redraws
over 77-81 GHz hit the host's 0.49 GHz sweep in about one frame in ten, so 2400 frames
leave a Monte Carlo error of ~0.35 dB); the run must also agree with the closed form within 3 SE.

The host runs 8-chirp, 1-RX frames here: the rise is a mean power ratio, independent of the
number of chirps and channels, and the per-frame carrier redraws (the Monte Carlo variable) need
many frames, not long ones. The closed form is the same model's exact expectation.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from radarlab.sim.presets import preset_session
from radarlab.sim.rise import noise_floors_db, rise_by_step
from radarlab.sim.scenes import build_scene, host_of

PAPER = {("anechoic", 5): 2.5, ("anechoic", 15): 5.0, ("anechoic", 30): 8.0, ("field-a", 15): 6.5}
TOLERANCE_DB = 1.5
FRAMES_PER_STEP = 2400


def _rises(name: str, counts: tuple[int, ...]) -> dict[int, tuple[float, float, float]]:
    layout = preset_session(name)
    scene = build_scene(layout, np.random.default_rng(2026))  # the preset's drawn waveforms and timing
    full = host_of(layout)
    wf = full.waveform.replace(n_chirps=8, n_rx=1)
    host = replace(full, waveform=wf, rx_positions_m=None, tx_positions_m=None)
    order = [p.id for p in layout.interferers]  # the preset's activation order
    plan = tuple((j * FRAMES_PER_STEP, frozenset(order[:c])) for j, c in enumerate(counts))
    scene = replace(scene, activation=plan)  # the rise is measured against the same-seed noise-only twin
    n_frames = FRAMES_PER_STEP * len(counts)
    floor, base, _ = noise_floors_db(
        host, scene, n_frames=n_frames, rng=np.random.default_rng(7), block_frames=250
    )
    out = {}
    for step in rise_by_step(host, scene, floor, base):
        sl = slice(step["start_frame"], step["stop_frame"])
        ratio = 10 ** ((floor[sl] - base[sl]) / 10)
        se = 10 / math.log(10) * ratio.std(ddof=1) / math.sqrt(ratio.size) / ratio.mean()
        out[step["n_active"]] = (step["rise_db"], se, step["closed_form_rise_db"])
    return out


def test_paper_noise_floor_rises_side_by_side():
    results = {("anechoic", n): v for n, v in _rises("anechoic", (5, 15, 30)).items()}
    results.update({("field-a", n): v for n, v in _rises("field-a", (15,)).items()})
    lines = ["layout     active  paper dB  simulated dB (+-MC)  closed form dB"]
    for key, paper in PAPER.items():
        sim, se, closed = results[key]
        lines.append(
            f"{key[0]:<10} {key[1]:>6}  {paper:>8.1f}  {sim:>8.2f} (+-{se:.2f})       {closed:>8.2f}"
        )
    print("\n" + "\n".join(lines))
    for key, paper in PAPER.items():
        sim, se, closed = results[key]
        assert abs(closed - paper) <= TOLERANCE_DB, (key, closed, paper)
        assert abs(sim - paper) <= TOLERANCE_DB + 2 * se, (key, sim, se, paper)
        assert abs(sim - closed) <= 3 * se + 0.1, (key, sim, closed, se)
    # the rise grows with the number of active interferers
    assert results[("anechoic", 5)][0] < results[("anechoic", 15)][0] < results[("anechoic", 30)][0]
