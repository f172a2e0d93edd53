"""``radarlab compare DIR/*/ -o OUT``: a campaign of sessions, each into OUT/<session name>/,
here in turn or with ``--scheduler`` on a loopback dask cluster, one task per session, with the
numbers of the local run."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
from click.testing import CliRunner

from radarlab.cli import cli

ROOT = Path(__file__).resolve().parents[2]
FIXTURES = ROOT / "fixtures"
#: two quick sessions of both kinds (a detection log and an ADC capture); a small twin keeps it fast
SESSIONS = ["anechoic-radar-b", "field-radar-a"]
TWIN = ["--twin-frames-per-step", "8"]


def _numbers(metrics: dict) -> dict:
    """metrics.json without what names the machine's paths (manifest, written files)."""
    out = json.loads(json.dumps(metrics))
    out["session"].pop("manifest", None)
    out.pop("files", None)
    return out


def _campaign(out: Path, cache: Path, *extra: str):
    args = ["compare", *[str(FIXTURES / s) for s in SESSIONS], "-o", str(out), "--cache-dir", str(cache)]
    return CliRunner().invoke(cli, [*args, *TWIN, "--json", *extra])


@pytest.fixture(scope="module")
def local(tmp_path_factory):
    base = tmp_path_factory.mktemp("campaign")
    res = _campaign(base / "out", base / "cache")
    assert res.exit_code == 0, res.output
    return base / "out", json.loads(res.stdout.strip().splitlines()[-1])


def test_campaign_writes_one_report_folder_per_session(local):
    out, printed = local
    assert sorted(p.name for p in out.iterdir()) == SESSIONS
    assert [s["session"] for s in printed["sessions"]] == SESSIONS
    for name, entry in zip(SESSIONS, printed["sessions"]):
        assert entry["report"] == str(out / name / "report.html")
        metrics = json.loads((out / name / "metrics.json").read_text())
        assert metrics["session"]["name"] == name
        assert metrics["twin_frames_per_step"] == 8
        assert entry["verdict"] == metrics["verdict"]


def test_scheduler_gives_the_numbers_of_the_local_run(local, loopback_cluster, tmp_path):
    from distributed import Client

    out, printed = local
    # a cache of its own: every number is computed again, on the workers
    res = _campaign(tmp_path / "out", tmp_path / "cache", "--scheduler", loopback_cluster.scheduler_address)
    assert res.exit_code == 0, res.output
    remote = json.loads(res.stdout.strip().splitlines()[-1])
    assert [s["session"] for s in remote["sessions"]] == SESSIONS
    assert all(s["cache"]["misses"] > 0 and s["cache"]["hits"] == 0 for s in remote["sessions"])
    for name in SESSIONS:
        here = json.loads((out / name / "metrics.json").read_text())
        there = json.loads((tmp_path / "out" / name / "metrics.json").read_text())
        assert _numbers(there) == _numbers(here)
    with Client(loopback_cluster.scheduler_address) as client:  # the comparisons ran on the workers
        ran = client.run(lambda: __import__("sys").modules.get("analyses.comparison") is not None)
    assert any(ran.values())


def test_one_session_on_the_scheduler_writes_its_own_folder(local, loopback_cluster, tmp_path):
    out, _ = local
    res = CliRunner().invoke(
        cli,
        [
            "compare",
            str(FIXTURES / SESSIONS[0]),
            "-o",
            str(tmp_path / "one"),
            "--cache-dir",
            str(tmp_path / "c"),
        ]
        + [*TWIN, "--scheduler", loopback_cluster.scheduler_address],
    )
    assert res.exit_code == 0, res.output
    here = json.loads((out / SESSIONS[0] / "metrics.json").read_text())
    assert _numbers(json.loads((tmp_path / "one" / "metrics.json").read_text())) == _numbers(here)


def test_two_sessions_of_one_name_are_refused(tmp_path):
    for d in ("a", "b"):
        shutil.copytree(FIXTURES / SESSIONS[0], tmp_path / d)
    res = CliRunner().invoke(
        cli, ["compare", str(tmp_path / "a"), str(tmp_path / "b"), "-o", str(tmp_path / "out"), "--no-sim"]
    )
    assert res.exit_code != 0
    assert "both named 'anechoic-radar-b'" in str(res.exception or res.output)
    assert not (tmp_path / "out").exists()


def test_unreachable_scheduler_is_named(tmp_path):
    res = CliRunner().invoke(
        cli,
        ["compare", str(FIXTURES / SESSIONS[0]), "-o", str(tmp_path / "o"), "--no-sim"]
        + ["--scheduler", "tcp://127.0.0.1:9"],
    )
    assert res.exit_code != 0
    assert "no dask scheduler answers at tcp://127.0.0.1:9" in str(res.exception or res.output)
