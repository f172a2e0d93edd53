"""A content-addressed cache of intermediate results (processed maps, per-step curves).

An entry's key is the SHA-256 of everything its value depends on: the input files (their
content hash for files up to :data:`HASH_LIMIT_BYTES`, size and modification time above that),
the session manifest's text, the parameters of the step that made it, a ``kind`` label, the
radarlab version and a fingerprint of radarlab's source (:mod:`radarlab.provenance`). A changed
input, parameter or code therefore misses; the same inputs hit
and give back the very numbers that were stored. Entries are netCDF files (datasets) or JSON
files (plain values) written atomically (:mod:`radarlab.io`), so a crash never leaves a torn
entry behind.

Every entry has a SHA-256 checksum beside it (``KEY.nc.sha256``), written after the entry and
checked on every read: an entry whose bytes changed (a truncated file, a float changed in
place), that has no checksum or cannot be read is a miss -- it is deleted, a warning names it,
and the value is computed again. A damaged cache therefore never reaches a report.

The cache folder is ``$RADARLAB_CACHE_DIR`` if set, else ``$XDG_CACHE_HOME/radarlab`` or
``~/.cache/radarlab``.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import warnings
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any

import xarray as xr

from radarlab import __version__
from radarlab.io import atomic_path, read_netcdf, write_json, write_netcdf
from radarlab.jsonsafe import json_safe
from radarlab.provenance import code_fingerprint

__all__ = ["HASH_LIMIT_BYTES", "Cache", "CacheWarning", "default_cache_dir", "file_fingerprint"]


class CacheWarning(UserWarning):
    """A cache entry that failed its checksum (or could not be read) and was recomputed."""


#: Files up to this size are keyed by their content hash, bigger ones by size + mtime.
HASH_LIMIT_BYTES = 64 * 1024 * 1024


def default_cache_dir() -> Path:
    """``$RADARLAB_CACHE_DIR``, else ``$XDG_CACHE_HOME/radarlab``, else ``~/.cache/radarlab``."""
    env = os.environ.get("RADARLAB_CACHE_DIR")
    if env:
        return Path(env)
    xdg = os.environ.get("XDG_CACHE_HOME")
    return (Path(xdg) if xdg else Path.home() / ".cache") / "radarlab"


def file_fingerprint(path: str | Path) -> dict[str, Any]:
    """What identifies a file's content: its name, size and SHA-256 (or mtime for big files)."""
    p = Path(path)
    st = p.stat()
    out: dict[str, Any] = {"name": p.name, "size": st.st_size}
    if st.st_size <= HASH_LIMIT_BYTES:
        h = hashlib.sha256()
        with p.open("rb") as fh:
            for block in iter(lambda: fh.read(1 << 20), b""):
                h.update(block)
        out["sha256"] = h.hexdigest()
    else:
        out["mtime_ns"] = st.st_mtime_ns
    return out


class Cache:
    """Intermediate results stored under ``root`` by content key. ``enabled=False`` turns
    every lookup into a miss and stores nothing."""

    def __init__(self, root: str | Path | None = None, *, enabled: bool = True):
        self.root = Path(root) if root is not None else default_cache_dir()
        self.enabled = enabled
        self.hits = 0
        self.misses = 0

    def key(
        self,
        kind: str,
        *,
        files: Iterable[str | Path] = (),
        texts: Iterable[str] = (),
        params: Mapping[str, Any] | None = None,
    ) -> str:
        """The content key of a result of ``kind`` made from ``files``, ``texts`` (e.g. the
        manifest) and ``params``."""
        doc = {
            "kind": kind,
            "radarlab_version": __version__,
            "code": code_fingerprint(),
            "files": [file_fingerprint(f) for f in files],
            "texts": [hashlib.sha256(t.encode("utf-8")).hexdigest() for t in texts],
            "params": json_safe(dict(params or {}), sort_keys=True),
        }
        blob = json.dumps(doc, sort_keys=True, separators=(",", ":"), default=repr).encode("utf-8")
        return hashlib.sha256(blob).hexdigest()

    def _path(self, key: str, suffix: str) -> Path:
        return self.root / key[:2] / f"{key}{suffix}"

    @staticmethod
    def _sum_path(path: Path) -> Path:
        return path.with_name(path.name + ".sha256")

    @staticmethod
    def _digest(path: Path) -> str:
        h = hashlib.sha256()
        with path.open("rb") as fh:
            for block in iter(lambda: fh.read(1 << 20), b""):
                h.update(block)
        return h.hexdigest()

    def _seal(self, path: Path) -> Path:
        """Write the checksum of the entry ``path`` beside it (atomically, after the entry)."""
        with atomic_path(self._sum_path(path), suffix=".sha256.part") as tmp:
            tmp.write_text(self._digest(path) + "\n")
        return path

    def _discard(self, path: Path, why: str) -> None:
        """Delete a damaged entry and its checksum, and say so (one warning naming it)."""
        for p in (path, self._sum_path(path)):
            with contextlib.suppress(FileNotFoundError):
                p.unlink()
        warnings.warn(
            f"{path}: cache entry {why}; deleted it and computing the value again", CacheWarning, stacklevel=3
        )

    def _verified(self, path: Path) -> bool:
        """True if ``path`` exists and matches its stored checksum; a damaged entry is
        discarded (:meth:`_discard`) and False returned."""
        if not self.enabled or not path.is_file():
            return False
        try:
            stored = self._sum_path(path).read_text(encoding="ascii").strip()
        except (OSError, UnicodeDecodeError):
            self._discard(path, "has no readable checksum")
            return False
        try:
            actual = self._digest(path)
        except OSError as err:
            self._discard(path, f"cannot be read ({err.strerror or err})")
            return False
        if actual != stored:
            self._discard(path, "does not match its checksum (changed or cut short)")
            return False
        return True

    def get_dataset(self, key: str) -> xr.Dataset | None:
        """The stored dataset (loaded into memory), or None (also for a damaged entry, which
        is deleted with a :class:`CacheWarning`)."""
        path = self._path(key, ".nc")
        if not self._verified(path):
            return None
        try:
            with read_netcdf(path) as ds:
                return ds.load()
        except (OSError, ValueError, KeyError, RuntimeError, TypeError) as err:
            self._discard(path, f"cannot be read ({type(err).__name__}: {err})")
            return None

    def has_dataset(self, key: str) -> bool:
        """Whether a dataset entry is stored under ``key`` (not checked; see :meth:`has_json`)."""
        return self.enabled and self._path(key, ".nc").is_file()

    def put_dataset(self, key: str, ds: xr.Dataset) -> Path | None:
        """Store ``ds`` under ``key`` (atomically), then its checksum."""
        if not self.enabled:
            return None
        return self._seal(write_netcdf(ds, self._path(key, ".nc")))

    def get_json(self, key: str) -> Any:
        """The stored JSON value, or None (also for a damaged entry, which is deleted with a
        :class:`CacheWarning`)."""
        path = self._path(key, ".json")
        if not self._verified(path):
            return None
        try:
            return json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError) as err:
            self._discard(path, f"cannot be read ({type(err).__name__}: {err})")
            return None

    def has_json(self, key: str) -> bool:
        """Whether a JSON entry is stored under ``key`` (its checksum is not checked: a cheap
        look, e.g. to decide early whether a value will be computed; :meth:`get_json` decides)."""
        return self.enabled and self._path(key, ".json").is_file()

    def put_json(self, key: str, value: Any) -> Path | None:
        """Store a JSON-serialisable value under ``key`` (atomically), then its checksum."""
        if not self.enabled:
            return None
        return self._seal(write_json(value, self._path(key, ".json")))

    def dataset(self, key: str, compute: Callable[[], xr.Dataset]) -> xr.Dataset:
        """The dataset stored under ``key``; computed with ``compute()`` and stored on a miss.
        The returned dataset is the stored one read back, so a hit and a miss give identical
        numbers."""
        ds = self.get_dataset(key)
        if ds is not None:
            self.hits += 1
            return ds
        self.misses += 1
        computed = compute()
        if not self.enabled:
            return computed
        self.put_dataset(key, computed)
        stored = self.get_dataset(key)
        return computed if stored is None else stored
