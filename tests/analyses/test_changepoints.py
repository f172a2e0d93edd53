"""Change points of the noise floor: known answers on synthetic floors with 1 dB steps (the
bundled sessions' plans included), no false steps on noise or isolated interfered frames, and
on the bundled recordings themselves no step proposed before the first interferer is on."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

from analyses.changepoints import detect_steps, robust_sigma_db
from ingest.manifest import load_session
from ingest.recording import open_recording
from radarlab.chain.pipeline import process

ROOT = Path(__file__).resolve().parents[2]


def _floor(n, starts, rng, *, step_db=1.0, sigma_db=0.15, spikes=()):
    x = 22.0 + rng.normal(0.0, sigma_db, n)
    for s in starts:
        x[s:] += step_db
    for s in spikes:
        x[s] += 12.0  # one frame hit hard by a passing interferer
    return x


def test_known_answer_one_db_steps(rng):
    starts = [20, 40, 60, 80, 100]
    x = _floor(120, starts, rng, spikes=[7, 33, 71])
    found = detect_steps(x)
    assert [s.start_frame for s in found] == starts
    assert all(abs(s.delta_db - 1.0) < 0.15 for s in found)


@pytest.mark.parametrize("name", ["field-radar-a", "anechoic-radar-a"])
def test_bundled_plans_on_a_one_db_floor_are_recovered_within_one_frame(name, rng):
    from ingest.recording import recording_frames

    s = load_session(ROOT / "fixtures" / name)
    n_frames = recording_frames(s)
    starts = [st.start_frame for st in s.activation if st.active]
    x = _floor(n_frames, starts, rng)
    found = [st.start_frame for st in detect_steps(x)]
    assert len(found) == len(starts)
    assert max(abs(a - b) for a, b in zip(found, starts)) <= 1


def test_falls_and_missing_frames(rng):
    x = _floor(90, [30], rng)
    x[60:] -= 1.0
    x[[10, 45, 46]] = np.nan
    found = detect_steps(x)
    assert [s.start_frame for s in found] == [30, 60]
    assert found[1].delta_db < 0


def test_no_false_steps_on_noise_or_isolated_hits(rng):
    assert detect_steps(_floor(600, [], rng, spikes=range(5, 600, 37))) == []
    # a change smaller than min_step_db (0.5 dB) is not an activation step
    assert detect_steps(_floor(200, [100], rng, step_db=0.3)) == []


def test_robust_sigma_ignores_steps_and_spikes(rng):
    x = _floor(400, [100, 200, 300], rng, sigma_db=0.2, spikes=[50, 150])
    assert abs(robust_sigma_db(x) - 0.2) < 0.03


@pytest.mark.parametrize("name", ["field-radar-a", "anechoic-radar-a"])
def test_bundled_recordings_no_step_before_the_first_interferer(name):
    """The bundled sessions' interference is sparse (0-4 of the 17-19 frames of a step are
    hit, the first 1-6 frames after the step starts), so the floor's level does not follow the
    plan and the plan cannot be placed to the frame from the floor; what must hold is that
    nothing is proposed while every interferer is off."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ds = open_recording(ROOT / "fixtures" / name)
    floor = process(ds)["maps"]["noise_floor_db"].values
    first_on = min(st.start_frame for st in load_session(ROOT / "fixtures" / name).activation if st.active)
    found = detect_steps(floor)
    assert all(s.start_frame >= first_on for s in found)
    assert detect_steps(floor[:first_on]) == []
