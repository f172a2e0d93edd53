"""Child processes that never outlive radarlab.

* :func:`die_with_parent`: from inside a child (or as a ``subprocess`` ``preexec_fn``), have
  Linux send it a signal when its parent dies (``prctl(PR_SET_PDEATHSIG)``), and exit at once
  if the parent is already gone; elsewhere a no-op.
* :class:`BackgroundJobs`: functions computed in a forked child while this process goes on,
  their results back through a pipe (pickled), or computed here where no child can be used.
"""

from __future__ import annotations

import contextlib
import os
import pickle
import signal
import threading
from collections.abc import Callable
from typing import Any

__all__ = ["BackgroundJobs", "can_fork", "die_with_parent"]

_PR_SET_PDEATHSIG = 1  # linux/prctl.h


def die_with_parent(parent_pid: int, sig: int = signal.SIGTERM) -> None:
    """Make this process receive ``sig`` when its parent dies (Linux), and exit at once if the
    parent ``parent_pid`` is already gone (it died before the request took effect)."""
    with contextlib.suppress(Exception):  # not Linux: the signal handlers and atexit remain
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, int(sig), 0, 0, 0)
    if os.getppid() != parent_pid:
        os._exit(1)


def can_fork() -> bool:
    """True where a forked child can compute safely: POSIX ``fork`` and no Python thread but
    this one (a thread holding a lock at the fork would leave the child stuck)."""
    return (
        hasattr(os, "fork")
        and threading.current_thread() is threading.main_thread()
        and threading.active_count() == 1
    )


class BackgroundJobs:
    """The results of ``jobs`` (functions of no argument returning picklable values) computed in
    a forked child while this process goes on; :meth:`result` collects them. Where no child
    can be used (:func:`can_fork` false, ``background=False``, the fork, the child or its reply
    failed) :meth:`result` computes them here: the same results either way (a job that raises
    raises here). :meth:`close` (or the ``with`` block) ends and reaps a child whose results
    were never collected."""

    def __init__(self, jobs: list[Callable[[], Any]], *, background: bool = True):
        self.jobs = jobs
        self._pid: int | None = None
        self._fd: int | None = None
        if background and jobs and can_fork():
            self._prepare()
            self._start()

    def _prepare(self) -> None:
        """Work done here, before the fork, that the child then shares (nothing by default)."""

    def _valid(self, value: Any) -> bool:
        """Whether one result from the child is of the expected kind (any by default)."""
        return True

    def _start(self) -> None:
        read_fd, write_fd = os.pipe()
        parent = os.getpid()
        try:
            pid = os.fork()
        except OSError:
            os.close(read_fd)
            os.close(write_fd)
            return
        if pid == 0:  # the child: compute, send the results, leave without cleaning up after the parent
            code = 1
            try:
                os.close(read_fd)
                die_with_parent(parent, signal.SIGKILL)
                payload = pickle.dumps([job() for job in self.jobs], protocol=pickle.HIGHEST_PROTOCOL)
                with os.fdopen(write_fd, "wb") as pipe:
                    pipe.write(payload)
                code = 0
            finally:
                os._exit(code)
        os.close(write_fd)
        self._pid, self._fd = pid, read_fd

    @property
    def in_background(self) -> bool:
        """Whether a child process is computing the results."""
        return self._pid is not None

    def _collect(self) -> list[Any] | None:
        chunks = []
        assert self._fd is not None and self._pid is not None
        with os.fdopen(self._fd, "rb") as pipe:
            self._fd = None
            for block in iter(lambda: pipe.read(1 << 20), b""):
                chunks.append(block)
        _, status = os.waitpid(self._pid, 0)
        self._pid = None
        if not os.WIFEXITED(status) or os.WEXITSTATUS(status) != 0:
            return None
        try:
            values = pickle.loads(b"".join(chunks))
        except Exception:
            return None
        ok = isinstance(values, list) and len(values) == len(self.jobs)
        return values if ok and all(self._valid(v) for v in values) else None

    def result(self) -> list[Any]:
        """The results, in the order of the jobs (from the child, else computed here)."""
        values = self._collect() if self.in_background else None
        return values if values is not None else [job() for job in self.jobs]

    def close(self) -> None:
        """End and reap the child if its results were not collected."""
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None
        if self._pid is not None:
            with contextlib.suppress(OSError):
                os.kill(self._pid, 9)
                os.waitpid(self._pid, 0)
            self._pid = None

    def __enter__(self) -> BackgroundJobs:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
