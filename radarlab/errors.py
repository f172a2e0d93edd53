"""Exceptions that reach the user as one clear line.

Every error raised for bad input names what was wrong (the file, the argument, the key path)
and, where one is known, the fix. The command line prints ``str(error)`` and exits non-zero.
"""

from __future__ import annotations

import os
from pathlib import Path

#: longest error line printed (characters); the rest is elided with "..."
MAX_ERROR_CHARS = 300


def cut_line(line: str, limit: int = MAX_ERROR_CHARS) -> str:
    """``line`` (no line break in it) cut to ``limit`` characters, the end elided with "..."."""
    return line if len(line) <= limit else line[: limit - 3].rstrip() + "..."


def one_line(text: str, limit: int = MAX_ERROR_CHARS) -> str:
    """``text`` folded onto one line (line breaks become "; ") and cut to ``limit`` characters."""
    return cut_line("; ".join(part.strip() for part in str(text).splitlines() if part.strip()), limit)


def error_line(err: BaseException, limit: int = MAX_ERROR_CHARS, prefix: str = "Error: ") -> str:
    """``prefix`` + ``str(err)`` on one line of at most ``limit`` characters. For an
    :class:`InputError` that does not fit, the file (relative to the working folder where
    that is shorter) and the fix are kept whole and the message between them is shortened, so
    the line still says what to do."""
    path = getattr(err, "path", None)
    fix = getattr(err, "fix", None)
    message = getattr(err, "message", None)
    if not isinstance(err, InputError) or message is None:
        return one_line(prefix + str(err), limit)
    if len(prefix) + len(str(err)) <= limit and "\n" not in str(err):
        return prefix + str(err)
    shown = str(path) if path is not None else None
    if shown is not None and os.path.isabs(shown):
        try:
            rel = os.path.relpath(shown)
        except ValueError:
            rel = shown
        if len(rel) < len(shown) and not rel.startswith(".."):
            shown = rel  # below the working folder: the shorter name leaves room for the message
    head = prefix + (f"{shown}: " if shown is not None else "")
    tail = f" ({one_line(fix, limit)})" if fix else ""
    room = limit - len(head) - len(tail)
    if room < 60:  # a long path or fix: cut the whole line instead
        return one_line(prefix + str(err), limit)
    return head + one_line(message, room) + tail


class RadarlabError(Exception):
    """Base class of every error radarlab raises on purpose."""


class InputError(RadarlabError, ValueError):
    """A file, manifest or argument that radarlab cannot use as given.

    ``path`` names the offending file (if any) and ``fix`` says what to do about it; both are
    folded into the message so that a bare ``str(err)`` is a complete, actionable line.
    """

    def __init__(self, message: str, *, path: str | Path | None = None, fix: str | None = None):
        self.path = Path(path) if path is not None else None
        self.fix = fix
        self.message = message
        text = f"{self.path}: {message}" if self.path is not None else message
        if fix:
            text = f"{text} ({fix})"
        super().__init__(text)


class SchemaError(RadarlabError, ValueError):
    """A dataset that does not follow radarlab's data model (see :mod:`radarlab.datasets`)."""


class ManifestError(InputError):
    """A session manifest with one or more problems, each given with its key path."""

    def __init__(self, path: str | Path, problems: list[str]):
        self.problems = list(problems)
        listing = "; ".join(self.problems)
        super().__init__(f"{len(self.problems)} problem(s) in the manifest: {listing}", path=path)
