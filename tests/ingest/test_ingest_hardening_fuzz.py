"""Issue 16: no bad input claims unbounded memory or time, escapes as a traceback, or is
written out as wrong data.

Every reader gets mutated copies of the bundled sessions and the real recordings (see
``_fuzz_cases.py``: truncations at random offsets, corrupted header fields, claimed sizes up to
2**63, non-finite and impossible values, symlink loops, outputs pointed at inputs). Each case
runs ``radarlab info`` / ``ingest`` in a forked child of one driver process (``_fuzz_driver.py``)
under an address-space limit of 1.5 GB above the imported interpreter, a 64 MB file-size limit
(1 MB for the full-disk case), 20 s of CPU time and a 120 s wall-clock guard. A case passes
with a correct read (exit 0) or a refusal in exactly one ``Error:`` line of at most 300
characters; never a signal, a traceback, an "internal error" or a timeout. The explicit
resource bound of the issue is asserted too: peak RSS growth under 200 MB and under 10 s per
case -- CPU seconds, as the test machine is shared (wall time is reported beside it).

The in-process property tests (hypothesis) cover the pure pieces: packet reassembly bounds,
the Lua evaluator, the SDK profile parser and the error-line cap.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from radarlab.errors import MAX_ERROR_CHARS, InputError, one_line

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
sys.path.insert(0, str(HERE))

from _fuzz_cases import REALDATA, build_cases  # noqa: E402

#: the bound issue 16 states for tiny corrupted inputs: RSS growth (MB) and wall time (s)
MAX_RSS_GROWTH_MB = 200
MAX_SECONDS = 10


@pytest.fixture(scope="module")
def results(tmp_path_factory) -> list[dict]:
    """Run every case once (about 40 s for some 200 cases) and return the driver's results."""
    root = tmp_path_factory.mktemp("fuzz")
    cases = build_cases(root / "cases")
    cases_file, results_file = root / "cases.json", root / "results.json"
    cases_file.write_text(json.dumps(cases))
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    proc = subprocess.run(
        [sys.executable, str(HERE / "_fuzz_driver.py"), str(cases_file), str(results_file)],
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    return json.loads(results_file.read_text())


def _problems(r: dict) -> list[str]:
    lines = [ln for ln in r["stderr"].splitlines() if ln.strip()]
    errors = [ln for ln in lines if not ln.startswith("Warning:")]
    out = []
    if r["rc"] < 0:
        out.append(f"killed by signal {-r['rc']}" + (" (timeout)" if r["timed_out"] else ""))
    if "Traceback" in r["stderr"]:
        out.append("traceback")
    if "internal error" in r["stderr"]:
        out.append("internal error")
    if r["rc"] > 0 and (len(errors) != 1 or not errors[0].startswith("Error: ")):
        out.append(f"{len(errors)} error lines")
    if any(len(ln) > MAX_ERROR_CHARS for ln in lines):
        out.append("a line over the cap")
    if r["expect"] == "error" and r["rc"] == 0:
        out.append("accepted, should be refused")
    if r["expect"] == "ok" and r["rc"] != 0:
        out.append("refused, should read")
    return out


def test_every_bad_input_is_read_or_refused_in_one_line(results):
    failures = [
        f"{r['id']}: {', '.join(p)}: {r['stderr'].strip()[-300:]!r}" for r in results if (p := _problems(r))
    ]
    assert not failures, f"{len(failures)} of {len(results)} cases:\n" + "\n".join(failures)


def test_tiny_corrupted_inputs_stay_under_200_mb_and_10_s(results):
    slow = [
        f"{r['id']}: {r.get('rss_growth_mb', float('nan')):.0f} MB, {r.get('cpu_s', float('nan')):.1f} s CPU "
        f"({r.get('elapsed_s', float('nan')):.1f} s wall)"
        for r in results
        if not (r.get("rss_growth_mb", 1e9) < MAX_RSS_GROWTH_MB and r.get("cpu_s", 1e9) < MAX_SECONDS)
    ]
    assert not slow, "over the bound:\n" + "\n".join(slow)


def test_the_cases_cover_every_reader(results):
    covered = {r["id"].split()[0].lower() for r in results}
    assert {
        "dca",
        "cfg",
        "ingest",
        "lua",
        "json",
        "npy",
        "csv",
        "hdf5",
        "netcdf",
        "mdf4",
        "mat",
        "mmwcas",
    } <= covered
    if REALDATA.is_dir():
        assert {"pcap", "rosbag"} <= covered
    assert len(results) >= 150


def _result(results: list[dict], case_id: str) -> dict:
    """The result whose id is ``case_id``, else the one id that starts and ends as it does
    around a ``*`` (row numbers are drawn by the seeded RNG)."""
    head, _, tail = case_id.partition("*")
    found = [
        r
        for r in results
        if r["id"] == case_id or (tail and r["id"].startswith(head) and r["id"].endswith(tail))
    ]
    assert len(found) == 1, (case_id, [r["id"] for r in found])
    return found[0]


def test_the_issue_examples_say_why(results):
    """The examples of issue 16, one by one: the error names the cause."""
    want = {
        "dca ingest byte count 1099511627776": "claims byte count 1099511627776",
        "cfg bomb chirpCfg 0 1000000000 0 0 0 0 0 1": "0..511",
        "setup.json cycle": "point at each other",
        "npy string dtype": "not numbers",
        "npy zero-length": "empty",
        "hdf5 tagged radarlab without coords": "radarlab_coords",
        "hdf5 declares a 600 M-element coordinate": "declares 600000000 elements",
        "mat zero-length": "empty",
        "ingest -o session.toml": "would overwrite the input session.toml",
        "mmwcas repeated frame offsets": "repeats frame 0",
        "ingest onto a full disk": "could not write the output",
        "OpenRadar complex .txt cube": "complex numbers written as text",
        "dca unrelated _Raw_1.bin, no packet headers": "not this recording's continuation",
        "hdf5 table claiming 1e12 rows": "declares 1000000000000 values",
        "csv last frame number 2e9 with all_frames": "all_frames would make",
        "waveform misfit channelCfg 15 1 0": "1 RX channels instead of 4",
    }
    if not REALDATA.is_dir():
        want.pop("OpenRadar complex .txt cube")
    for case_id, text in want.items():
        r = _result(results, case_id)
        assert r["rc"] == 1 and text in r["stderr"], (case_id, r["stderr"])
    assert "ends inside a line" in _result(results, "csv cut inside its last line")["stderr"]
    nan = _result(results, "netCDF ADC with NaN samples")
    assert "5 NaN or Inf ADC samples" in nan["stderr"], nan["stderr"]
    assert "NaN or Inf ADC samples" in _result(results, "npy non-finite samples")["stderr"]
    cells = _result(results, "mat cell array per frame with a header row")
    assert cells["rc"] == 0, cells["stderr"]
    assert "impossible values" in _result(results, "csv row * range = -50")["stderr"]
    assert "inf" in _result(results, "csv row * range = inf")["stderr"]


# --------------------------------------------------------------------- in-process properties


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    st.lists(
        st.tuples(st.integers(0, 2**32 - 1), st.integers(0, 2**47 - 1), st.integers(2, 4096)),
        min_size=1,
        max_size=40,
    )
)
def test_packet_reassembly_never_claims_more_than_a_bounded_multiple(packets):
    from ingest.stream import MAX_HOLE_FACTOR, stream_from_packets

    seq = np.array([p[0] for p in packets], np.int64)
    bc = np.array([p[1] - p[1] % 2 for p in packets], np.int64)
    length = np.array([p[2] for p in packets], np.int64)
    zeros = np.zeros(len(packets), np.int64)
    try:
        stream, report = stream_from_packets(["/nonexistent"], seq, bc, length, zeros, zeros)
    except InputError as err:
        assert "claims byte count" in str(err)
        return
    received = int(stream.lengths.sum())
    assert stream.size - int(bc.min()) <= (1 + MAX_HOLE_FACTOR) * received
    assert report["packets"] == len(packets)


_LUA_TOKENS = st.sampled_from(
    ["1", "0", "1000", "1e308", "2", '"x"', "X", "(", ")", "*", "/", "+", "-", "^", "..", "0/0", " "]
)


@settings(max_examples=200, deadline=None)
@given(st.lists(_LUA_TOKENS, min_size=1, max_size=40))
def test_the_lua_evaluator_takes_numbers_only(tokens):
    from ingest.tiprofile import _lua_value

    value = _lua_value("".join(tokens), {"X": 3.0})
    if isinstance(value, str):
        assert len(value) <= 500  # the text itself, never a product of strings
    else:
        assert value is None or (
            isinstance(value, int | float) and np.isfinite(value) and abs(value) <= 1e300
        )


_CFG = (ROOT / "fixtures" / "field-radar-a" / "profile.cfg").read_text()
_CFG_LINES = [ln for ln in _CFG.splitlines() if ln.split() and ln.split()[0].endswith("Cfg")]
_BAD = st.sampled_from(["nan", "inf", "-inf", "0", "-1", "1e9", str(2**63), "1e308", "x", "0x10", "", "1.5"])


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.integers(0, len(_CFG_LINES) - 1), st.integers(1, 14), _BAD)
def test_the_sdk_profile_parser_refuses_in_one_line(tmp_path, line_no, field, value):
    from ingest.tiprofile import read_waveform_config

    line = _CFG_LINES[line_no]
    parts = line.split()
    if field >= len(parts):
        parts.append(value)
    else:
        parts[field] = value
    path = tmp_path / "profile.cfg"
    path.write_text(_CFG.replace(line, " ".join(parts)))
    try:
        wf, _ = read_waveform_config(path)
    except InputError as err:
        assert "\n" not in str(err) and str(path) in str(err)
        return
    assert 0 < wf.n_chirps <= 512 * 255 and 0 < wf.n_samples <= 4096
    assert np.isfinite(wf.frame_rate_hz) and wf.frame_rate_hz > 0


@given(st.text(min_size=0, max_size=2000))
def test_one_line_caps_and_folds(text):
    line = one_line(text)
    assert len(line) <= MAX_ERROR_CHARS and "\n" not in line and "\r" not in line
