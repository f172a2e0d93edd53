"""Change points of the noise floor and of the collision rate: known answers on synthetic
floors with 1 dB steps (the bundled sessions' plans included), on sparse collisions (onset at
the first hit, bursts seen where the floor is not, a change between two rates, continuous
interference), no false steps on noise, isolated hits or stationary collisions; the rule of
which planned steps change the data; and on the bundled recordings every planned step that
changes the data found within one frame of its first evidence, the others reported."""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from analyses.changepoints import (
    detect_steps,
    excursions,
    plan_visibility,
    recording_evidence,
    robust_sigma_db,
    steps_of_recording,
)
from ingest.manifest import load_session
from ingest.recording import open_recording
from radarlab.cli import main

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


def _collisions(n, start, p, rng, *, rise_db=(1.0, 12.0)):
    """A quiet floor, and from ``start`` on each frame hit with probability ``p`` (floor raised
    by a uniform draw from ``rise_db``); returns (floor, hit flags)."""
    x = 22.0 + rng.normal(0.0, 0.15, n)
    hit = np.zeros(n, bool)
    hit[start:] = rng.random(n - start) < p
    x[hit] += rng.uniform(*rise_db, hit.sum())
    return x, hit


def test_known_answer_collision_onset_is_the_first_hit(rng):
    """Sparse collisions do not move the floor's level; the step is the rise of the hit rate,
    placed at the first hit (the earliest frame the data show it), its rate the drawn one."""
    x, hit = _collisions(300, 150, 0.2, rng)
    first = 150 + int(np.flatnonzero(hit[150:])[0])
    found = detect_steps(x, bursts=hit)
    assert [(s.start_frame, s.kind) for s in found] == [(first, "collisions")]
    m = 300 - first
    assert abs(found[0].hit_fraction - 0.2) < 3 * np.sqrt(0.2 * 0.8 / m)
    assert found[0].delta_db > 0


def test_bursts_see_a_collision_the_floor_does_not(rng):
    """Collisions that raise the floor by 0.05-0.3 dB (under 4 sigma: no excursion) are found
    from the burst flags alone, at the first hit; the floor alone proposes nothing."""
    x, hit = _collisions(300, 150, 0.3, rng, rise_db=(0.05, 0.3))
    first = 150 + int(np.flatnonzero(hit[150:])[0])
    assert detect_steps(x) == []
    assert [s.start_frame for s in detect_steps(x, bursts=hit)] == [first]
    assert not excursions(x).any()


def test_no_false_steps_on_stationary_collisions(rng):
    x, hit = _collisions(600, 0, 0.2, rng)
    assert detect_steps(x, bursts=hit) == []
    assert detect_steps(x) == []  # the excursions alone (4 sigma above the local median)


def test_a_change_between_two_collision_rates(rng):
    """0.1 -> 0.6 of frames hit at frame 150: one step, placed to within the gap between hits
    of the sparse side (1 / 0.1 = 10 frames), with both rates within 3 SE of the drawn ones."""
    n, s = 300, 150
    x = 22.0 + rng.normal(0.0, 0.15, n)
    hit = rng.random(n) < np.where(np.arange(n) < s, 0.1, 0.6)
    x[hit] += rng.uniform(1.0, 12.0, hit.sum())
    found = detect_steps(x, bursts=hit)
    assert len(found) == 1 and found[0].kind == "collisions"
    c = found[0].start_frame
    assert abs(c - s) <= 10
    assert abs(hit[:c].mean() - 0.1) < 3 * np.sqrt(0.1 * 0.9 / c)
    assert abs(found[0].hit_fraction - 0.6) < 3 * np.sqrt(0.6 * 0.4 / (n - c))


def test_continuous_interference_rising_in_one_db_steps(rng):
    """Every frame hit from frame 20 on (an interferer overlapping in every frame), its floor
    rising 1 dB at 40, 60, 80, 100: the onset as a collision step, the rest as level steps."""
    x = _floor(120, [20, 40, 60, 80, 100], rng)
    hit = np.arange(120) >= 20
    found = detect_steps(x, bursts=hit)
    assert [(s.start_frame, s.kind) for s in found] == [
        (20, "collisions"), (40, "level"), (60, "level"), (80, "level"), (100, "level")
    ]  # fmt: skip
    assert all(abs(s.delta_db - 1.0) < 0.15 for s in found[1:])


def test_plan_visibility_known_answer(rng):
    """A plan of four steps: +1 dB level at 50, nothing at 100, collisions (0 -> 0.3) from 150,
    nothing more at 200: the first and third change the data (level; collisions from their
    first hit) and are found; the others are reported as no change and nothing is found."""
    n = 250
    x = _floor(n, [50], rng)
    hit = np.zeros(n, bool)
    hit[150:] = rng.random(100) < 0.3
    x[hit] += rng.uniform(1.0, 12.0, hit.sum())
    floor = xr.DataArray(x, dims="frame", coords={"frame": np.arange(n)})
    found = steps_of_recording(floor, hit)
    got = plan_visibility(floor, [0, 50, 100, 150, 200], bursts=hit, detected=found)
    first = 150 + int(np.flatnonzero(hit[150:])[0])
    assert [g["visible"] for g in got] == [True, False, True, False]
    assert [g["evidence"] for g in got] == ["level", None, "collisions", None]
    assert [g["evidence_frame"] for g in got] == [50, None, first, None]
    assert [g["found_within_one_frame"] for g in got] == [True, False, True, False]
    assert [g["found_frame"] for g in got] == [50, None, first, None]
    assert abs(got[0]["level_delta_db"] - 1.0) < 0.15 and got[0]["level_z"] > 3
    assert got[2]["g"] >= 9 and got[3]["g"] < 9
    assert sorted(f["start_frame"] for f in found) == [50, first]


def _steps_json(name, capsys):
    assert main(["steps", str(ROOT / "fixtures" / name), "--json"]) == 0
    return json.loads(capsys.readouterr().out)


@pytest.mark.parametrize("name", ["field-radar-a", "anechoic-radar-a"])
def test_bundled_plans_every_step_that_changes_the_data_is_found(name, capsys):
    """On the bundled recordings: every planned step that changes the data (by the rule of
    plan_visibility, from the recording alone) is found within one frame of the first frame
    the data show it, and within one frame of the plan where that is the plan's own frame or
    the next; the steps that change nothing are reported as such; nothing else is proposed.
    (field-radar-a: 1 of 5 planned steps changes the data, its first collision 3 frames after
    the plan; anechoic-radar-a: 1 of 3, 1 frame after. The other steps add interferers whose
    chirps never cross the host's IF band in these recordings, or, at field frame 225, raise
    the fraction of frames hit from 7/45 to 15/45, G = 3.9: under 3 sigma.)"""
    doc = _steps_json(name, capsys)
    checked = doc["plan_steps"]
    assert [c["start_frame"] for c in checked] == [p["start_frame"] for p in doc["plan"]][1:]
    visible = [c for c in checked if c["visible"]]
    assert doc["plan_steps_visible"] == len(visible) >= 1
    for c in visible:
        assert c["found_within_one_frame"], c
        assert c["evidence_frame"] >= c["start_frame"]
        if c["evidence_frame"] - c["start_frame"] <= 1:
            assert abs(c["lag_frames"]) <= 1, c
    for c in checked:
        if not c["visible"]:
            assert c["found_frame"] is None and c["evidence"] is None and c["g"] < 9
    assert sorted(d["start_frame"] for d in doc["detected"]) == sorted(c["found_frame"] for c in visible)
    assert main(["steps", str(ROOT / "fixtures" / name)]) == 0
    text = capsys.readouterr().out
    assert f"{len(visible)} change the data" in text


@pytest.mark.parametrize("name", ["field-radar-b", "anechoic-radar-b"])
def test_bundled_detection_logs_have_no_floor_to_detect_from(name, capsys):
    assert main(["steps", str(ROOT / "fixtures" / name)]) == 1
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "steps needs ADC data" in err and name in err


@pytest.mark.parametrize("name", ["field-radar-a", "anechoic-radar-a"])
def test_bundled_recordings_no_step_before_the_first_interferer(name):
    """Nothing is proposed while every interferer is off, from the floor alone or with the
    bursts."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ds = open_recording(ROOT / "fixtures" / name)
    floor, bursts = recording_evidence(ds)
    first_on = min(st.start_frame for st in load_session(ROOT / "fixtures" / name).activation if st.active)
    for b in (None, bursts):
        found = steps_of_recording(floor, b)
        assert all(s["start_frame"] >= first_on for s in found)
        assert (
            steps_of_recording(floor.isel(frame=slice(0, first_on)), None if b is None else b[:first_on])
            == []
        )
