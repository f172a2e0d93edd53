"""Run many radarlab command lines, each in a forked child under a memory, file-size and time
limit, after importing radarlab once (a fresh interpreter per case costs about a second).

Usage: ``python _fuzz_driver.py CASES.json RESULTS.json``. ``CASES.json`` is a list of
``{"id": str, "argv": [str], "cwd": str}``; each result adds ``rc`` (exit code, or ``-SIGNAL``),
``stdout``, ``stderr``, ``timed_out``, ``rss_growth_mb`` (peak RSS above the RSS at fork, MB),
``cpu_s`` (CPU time, user + system, s) and ``elapsed_s`` (wall time, s). Limits (environment):
``FUZZ_AS_MB`` address space above the parent's at fork (MB, default 1536), ``FUZZ_FSIZE_MB``
largest file a case may write (MB, default 64; a case may set ``fsize_mb``), ``FUZZ_CPU_S`` CPU
time per case (s, default 20; SIGXCPU beyond) and ``FUZZ_TIMEOUT_S`` wall time per case (s,
default 120, a guard against hangs on a machine shared with other jobs).
"""

from __future__ import annotations

import json
import os
import resource
import signal
import sys
import tempfile
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MALLOC_ARENA_MAX", "2")
os.environ.setdefault("MPLBACKEND", "Agg")
os.environ.setdefault("RERUN", "off")


def _status_kb(key: str) -> int:
    """A ``VmXXX`` field of /proc/self/status, in kB."""
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith(key + ":"):
                return int(line.split()[1])
    return 0


def _preload() -> None:
    """Import what the readers use, so that each case pays only for its own work."""
    import radarlab.cli  # noqa: F401
    import radarlab.commands.ingest_cmd  # noqa: F401

    for name in (
        "ingest.dca1000",
        "ingest.pcap",
        "ingest.mmwcas",
        "ingest.npycube",
        "ingest.hdf5",
        "ingest.h5table",
        "ingest.csvlog",
        "ingest.mdf4",
        "ingest.rosbag",
        "ingest.matlog",
        "ingest.tiprofile",
        "h5netcdf",
        "asammdf",
        "rosbags.rosbag1",
        "scipy.io",
    ):
        try:
            __import__(name)
        except ImportError:
            pass


def _run_child(case: dict, out_path: str, err_path: str, info_path: str) -> None:
    as_mb = int(os.environ.get("FUZZ_AS_MB", "1536"))
    fsize_mb = int(case.get("fsize_mb") or os.environ.get("FUZZ_FSIZE_MB", "64"))
    limit = _status_kb("VmSize") * 1024 + as_mb * (1 << 20)
    resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
    resource.setrlimit(resource.RLIMIT_FSIZE, (fsize_mb << 20, fsize_mb << 20))
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a write past the limit fails with EFBIG
    cpu_s = int(os.environ.get("FUZZ_CPU_S", "20"))
    resource.setrlimit(resource.RLIMIT_CPU, (cpu_s, cpu_s + 5))
    signal.signal(signal.SIGALRM, signal.SIG_DFL)
    signal.alarm(int(os.environ.get("FUZZ_TIMEOUT_S", "120")))
    out = os.open(out_path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    err = os.open(err_path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    os.dup2(out, 1)
    os.dup2(err, 2)
    sys.stdout = os.fdopen(1, "w", closefd=False)
    sys.stderr = os.fdopen(2, "w", closefd=False)
    os.chdir(case.get("cwd") or os.getcwd())
    rss0 = _status_kb("VmRSS")
    use0 = resource.getrusage(resource.RUSAGE_SELF)
    cpu0 = use0.ru_utime + use0.ru_stime
    t0 = time.perf_counter()
    rc = 1
    try:
        from radarlab.cli import main

        rc = main(list(case["argv"]))
    except SystemExit as exc:  # pragma: no cover - main returns
        rc = int(exc.code or 0)
    except BaseException as exc:  # escaped main(): the test reports it
        sys.stderr.write(f"Traceback (escaped main): {type(exc).__name__}: {exc}\n")
        rc = 99
    finally:
        try:
            sys.stdout.flush()
            sys.stderr.flush()
            with open(info_path, "w") as fh:
                growth = (_status_kb("VmHWM") - rss0) / 1024
                use = resource.getrusage(resource.RUSAGE_SELF)
                cpu = use.ru_utime + use.ru_stime - cpu0
                json.dump({"rss_growth_mb": growth, "cpu_s": cpu, "elapsed_s": time.perf_counter() - t0}, fh)
        finally:
            os._exit(int(rc) & 0xFF)


def main(cases_path: str, results_path: str) -> int:
    _preload()
    cases = json.loads(open(cases_path).read())
    results = []
    with tempfile.TemporaryDirectory(prefix="fuzz-io-") as tmp:
        for i, case in enumerate(cases):
            out_p, err_p, info_p = (os.path.join(tmp, f"{i}.{k}") for k in ("out", "err", "info"))
            pid = os.fork()
            if pid == 0:
                _run_child(case, out_p, err_p, info_p)
            _, status = os.waitpid(pid, 0)
            if os.WIFSIGNALED(status):
                rc = -os.WTERMSIG(status)
            else:
                rc = os.WEXITSTATUS(status)

            def read(p: str) -> str:
                try:
                    with open(p, errors="replace") as fh:
                        return fh.read()
                except FileNotFoundError:
                    return ""

            info = json.loads(read(info_p) or "{}")
            results.append(
                {
                    **case,
                    "rc": rc,
                    "stdout": read(out_p)[-4000:],
                    "stderr": read(err_p)[-4000:],
                    "timed_out": rc in (-signal.SIGALRM, -signal.SIGXCPU),
                    **info,
                }
            )
    with open(results_path, "w") as fh:
        json.dump(results, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1], sys.argv[2]))
