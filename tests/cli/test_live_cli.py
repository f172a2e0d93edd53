"""``radarlab live`` / ``replay`` / ``steps`` from the command line: a live run in its own
process receives a replay and ends with a session; SIGTERM mid-stream ends it with the
session finalised and the process gone; replay refuses a non-loopback destination; steps
prints the proposals beside the session's plan."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from dataclasses import replace
from pathlib import Path

import pytest
from _procs import free_udp_port

from ingest.replay import load_replay_source
from ingest.replay import replay as send
from radarlab.cli import main

ROOT = Path(__file__).resolve().parents[2]
FIELD = ROOT / "fixtures" / "field-radar-a"


def _fixture_facts() -> tuple[int, int, int, list[int]]:
    """(packets, lost packets, frames, plan start frames) of the bundled capture."""
    import warnings

    from ingest.manifest import load_session
    from ingest.recording import open_recording

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ds = open_recording(FIELD)
    starts = [st.start_frame for st in load_session(FIELD).activation]
    return int(ds.attrs["packets"]), int(ds.attrs["lost_packets"]), int(ds.sizes["frame"]), starts


def _start_live(out: Path, port: int, *extra: str) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    cmd = [sys.executable, "-m", "radarlab.cli", "live", "--config", str(FIELD / "profile.cfg"), "-o", str(out),
           "--port", str(port), "--setup", str(FIELD / "session.toml"), "--no-keys", "--json", *extra]  # fmt: skip
    proc = subprocess.Popen(
        cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, stdin=subprocess.DEVNULL, env=env
    )
    # wait (bounded) for the line saying it listens
    lines: list[str] = []

    def read():
        for raw in proc.stderr:
            lines.append(raw.decode())

    threading.Thread(target=read, daemon=True).start()
    deadline = time.monotonic() + 60
    while not any("receiving on udp" in ln for ln in lines):
        if proc.poll() is not None or time.monotonic() > deadline:
            proc.kill()
            raise AssertionError("radarlab live did not start: " + "".join(lines))
        time.sleep(0.05)
    proc.lines = lines  # type: ignore[attr-defined]
    return proc


def _finish(proc: subprocess.Popen, timeout_s: float = 60) -> dict:
    out, _ = proc.communicate(timeout=timeout_s)
    assert proc.returncode == 0, "".join(proc.lines)  # type: ignore[attr-defined]
    return json.loads(out.decode().strip().splitlines()[-1])


def test_live_command_receives_a_replay_into_a_session(tmp_path):
    port = free_udp_port()
    proc = _start_live(tmp_path / "s", port, "--idle-stop", "1.0")
    try:
        rep = send(load_replay_source(FIELD), ("127.0.0.1", port), rate=4.0)
        result = _finish(proc)
    finally:
        if proc.poll() is None:
            proc.kill()
    packets, lost, frames, _ = _fixture_facts()
    assert rep.sent == packets
    assert result["packets"] == packets and result["lost_packets"] == lost  # the fixture's own losses
    assert result["frames_received"] == frames and result["stopped_by"] == "idle"
    assert (tmp_path / "s" / "session.toml").is_file()


@pytest.mark.parametrize(("sig", "reason"), [(signal.SIGTERM, "SIGTERM"), (signal.SIGINT, "Ctrl-C")])
def test_a_signal_midstream_finalises_the_session_and_exits(tmp_path, sig, reason):
    port = free_udp_port()
    proc = _start_live(tmp_path / "s", port)
    try:
        src = load_replay_source(FIELD)
        part = replace(src, seq=src.seq[:800], byte_count=src.byte_count[:800], payloads=src.payloads[:800])
        send(part, ("127.0.0.1", port), rate=4.0)
        proc.send_signal(sig)
        result = _finish(proc)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert result["stopped_by"].startswith(reason) and result["packets"] == 800
    side = json.loads((tmp_path / "s" / "adc_data_Raw_0.lost.json").read_text())
    assert side["stream_bytes"] == (tmp_path / "s" / "adc_data_Raw_0.bin").stat().st_size
    assert (tmp_path / "s" / "session.toml").is_file()


def test_replay_refuses_a_remote_destination(capsys):
    assert main(["replay", str(FIELD), "--to", "10.0.0.1:4098"]) == 1
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "not a loopback address" in err


@pytest.mark.parametrize("rate", ["fast", "x0"])
def test_replay_rate_must_be_a_factor_or_max(capsys, rate):
    assert main(["replay", str(FIELD), "--rate", rate]) == 1
    assert "--rate" in capsys.readouterr().err


def test_steps_prints_proposals_beside_the_plan(capsys):
    assert main(["steps", str(FIELD), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    starts = _fixture_facts()[3]
    assert [p["start_frame"] for p in doc["plan"]] == starts
    # every proposal is a frame where interference already is on (none in the clean first step)
    assert all(p["start_frame"] >= starts[1] for p in doc["detected"])
