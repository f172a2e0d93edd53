"""The Radar B field twin (the bundled ``field-radar-b`` session: stepped FM, the paper's 30
interferers, reflectors from 20 to 200 m): as interferers are switched on, the far, faint
reflectors lose detection before the near ones, as the paper's field experiment shows."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ingest.manifest import load_session
from radarlab.sim.scenes import host_of
from radarlab.sim.twin import twin_detection_rates

SESSION = Path(__file__).resolve().parents[2] / "fixtures" / "field-radar-b"


def test_radar_b_is_stepped_fm():
    host = host_of(load_session(SESSION))
    carriers = host.chirp_carriers_hz()
    assert host.stepped and np.allclose(np.diff(carriers), 0.5e6)


def test_far_targets_lose_detection_before_near_ones():
    session = load_session(SESSION)
    out = twin_detection_rates(session, seed=3, realisations=24, frames_per_step=2, counts=(0, 30))
    names = out["targets"]
    rate, per = out["rate"], out["rate_by_realisation"]
    print({int(n): dict(zip(names, np.round(r, 2))) for n, r in zip(out["n_active"], rate)})
    # without interference every reflector is detected in (nearly) every frame
    assert np.all(rate[0] >= 0.9)
    # with all 30 on, the near reflectors (20, 60 m) keep more of their detections than the far
    # ones (180, 200 m): the per-realisation difference, at least 3 standard errors
    near = per[:, 1, [names.index("cr20"), names.index("cr60")]].mean(axis=1)
    far = per[:, 1, [names.index("cr180"), names.index("cr200")]].mean(axis=1)
    diff = near - far
    se = diff.std(ddof=1) / np.sqrt(diff.size)
    assert diff.mean() > 3 * max(se, 0.02), (diff.mean(), se)
