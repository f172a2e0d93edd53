"""A real full disk (ENOSPC), not a file-size limit (issue 16: "a full disk during ingest gives
two lines naming the temporary file, then a segmentation fault").

Each test mounts a small tmpfs (root or CAP_SYS_ADMIN needed; skipped with the reason
otherwise, unmounted in the fixture's teardown) and runs ``ingest``, ``process``,
``simulate -o`` and ``compare -o`` onto it in a subprocess, two ways:

- ``precheck``: the disk is too full from the start; radarlab refuses before writing (for
  ``compare``, its first netCDF file of the report is refused).
- ``during``: the free-space check is switched off in the child (as if another program filled
  the disk after the check), so the write itself meets ENOSPC inside HDF5 (or the report's
  writers) and the error path is exercised.

Every run must exit 1 (never a signal), print exactly one ``Error:`` line naming the output
(not a temporary file) that says the disk is full and what to do, no traceback, leave nothing
in the output folder and leave the session's files untouched.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
import uuid
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
SESSION = REPO / "fixtures" / "field-radar-a"

#: the child: switch off the free-space check, then run the command line
_DURING = (
    "import sys, radarlab.io as io, radarlab.chain.result as result\n"
    "io.require_free_space = result.require_free_space = lambda *a, **k: None\n"
    "from radarlab.cli import main\n"
    "sys.exit(main(sys.argv[1:]))\n"
)


def _mount_tmpfs(path: Path, size: str) -> str | None:
    """Mount a tmpfs of ``size`` on ``path``; the reason it cannot, or None."""
    if shutil.which("mount") is None:
        return "no mount command"
    proc = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", f"size={size},mode=0777", "tmpfs", str(path)],
        capture_output=True,
        text=True,
        check=False,
    )
    if proc.returncode != 0:
        return (
            f"mount -t tmpfs is not permitted (needs root or CAP_SYS_ADMIN; uid {os.geteuid()}): "
            f"{proc.stderr.strip() or proc.returncode}"
        )
    return None


@pytest.fixture
def small_disk(tmp_path):
    """A 4 MB tmpfs, mounted for the test and always unmounted after it."""
    mnt = tmp_path / f"disk-{uuid.uuid4().hex[:6]}"
    mnt.mkdir()
    reason = _mount_tmpfs(mnt, "4m")
    if reason is not None:
        pytest.skip(reason)
    try:
        yield mnt
    finally:
        subprocess.run(["umount", "-l", str(mnt)], check=False)


def _fill(disk: Path, leave_bytes: int) -> None:
    """Fill ``disk`` with a hidden filler file until ``leave_bytes`` are free."""
    free = shutil.disk_usage(disk).free
    with open(disk / ".filler", "wb") as fh:
        fh.write(b"\0" * max(0, free - leave_bytes))


def _digests(folder: Path) -> dict[str, str]:
    return {
        p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(folder.iterdir()) if p.is_file()
    }


COMMANDS = {
    "ingest": lambda out: ["ingest", str(SESSION), "-o", str(out / "a.nc")],
    "process": lambda out: ["process", str(SESSION), "-o", str(out / "p.nc")],
    "simulate": lambda out: [
        "simulate",
        str(SESSION),
        "-o",
        str(out / "s.nc"),
        "--frames",
        "40",
        "--realisations",
        "2",
        "--frames-per-step",
        "2",
    ],
    "compare": lambda out: ["compare", str(SESSION), "-o", str(out / "report"), "--no-sim"],
}
OUTPUT_NAME = {"ingest": "a.nc", "process": "p.nc", "simulate": "s.nc", "compare": "report"}


def _run(command: str, disk: Path, mode: str, cache: Path) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=str(REPO), RADARLAB_CACHE_DIR=str(cache))
    env.pop("RADARLAB_DEBUG", None)
    head = ["-c", _DURING] if mode == "during" else ["-m", "radarlab.cli"]
    return subprocess.run(
        [sys.executable, *head, *COMMANDS[command](disk)],
        cwd=REPO,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
    )


@pytest.mark.parametrize("mode", ["precheck", "during"])
@pytest.mark.parametrize("command", list(COMMANDS))
def test_a_full_disk_is_one_error_line_and_leaves_nothing(command, mode, small_disk, tmp_path):
    before = _digests(SESSION)
    # 'precheck': 100 kB free, less than any of the outputs; 'during': 300 kB free, the write
    # itself fills the disk (every output here is larger)
    _fill(small_disk, 100_000 if mode == "precheck" else 300_000)
    proc = _run(command, small_disk, mode, tmp_path / "cache")
    assert proc.returncode == 1, (proc.returncode, proc.stderr[-2000:])  # not -11 (SIGSEGV)
    errors = [line for line in proc.stderr.splitlines() if line.startswith("Error")]
    assert len(errors) == 1, proc.stderr[-2000:]
    line = errors[0]
    out = small_disk / OUTPUT_NAME[command]
    assert line.startswith(f"Error: {out}"), line  # the output, not a temporary file in it
    assert ".part" not in line and ".pid" not in line, line
    assert "disk is full" in line and "free disk space, or write to another disk with -o" in line, line
    assert "Traceback" not in proc.stderr and "Exception ignored" not in proc.stderr, proc.stderr[-2000:]
    assert "HDF5-DIAG" not in proc.stderr, proc.stderr[-2000:]
    assert sorted(p.name for p in small_disk.iterdir()) == [".filler"]  # no output, no temporary
    assert _digests(SESSION) == before
