"""Writing radarlab datasets safely: netCDF (h5netcdf) through a temporary file in the target
folder and an atomic rename, so an interrupted run never leaves a half-written output.

Also: :func:`atomic_folder` (a folder of outputs written under a temporary name and swapped in
with one rename), :func:`check_output` (refuse an output that would overwrite an input or a
file radarlab did not write) and :func:`remove_stale_parts` (temporary files of killed runs).
Every temporary file or folder carries its writer's process id in its name, so a stale one
(its writer dead) is told from one a concurrent run is writing.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import tempfile
import warnings
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

__all__ = [
    "atomic_folder",
    "atomic_path",
    "check_output",
    "input_paths",
    "is_radarlab_output",
    "json_default",
    "read_netcdf",
    "remove_stale_parts",
    "write_json",
    "write_netcdf",
]

#: marks a temporary file or folder of an unfinished write (``.NAME.XXXX.part`` / ``.part-``)
_PART_MARK = ".part"


def _part_prefix(target: Path) -> str:
    """The name prefix of ``target``'s temporary files: hidden, with this process's id."""
    return f".{target.name}.pid{os.getpid()}."


def _writer_alive(name: str) -> bool | None:
    """Whether the process named in a temporary file's name (``pidNNN``) still runs; ``None``
    where the name carries no process id."""
    for part in name.split("."):
        if part.startswith("pid") and part[3:].isdigit():
            try:
                os.kill(int(part[3:]), 0)
            except ProcessLookupError:
                return False
            except PermissionError:
                return True
            return True
    return None


#: a temporary file without a process id in its name is stale after this long (s)
STALE_AFTER_S = 6 * 3600


def remove_stale_parts(folder: str | Path) -> list[Path]:
    """Delete the hidden temporary files and folders (``.NAME.pidN.*.part``) that killed runs
    left in ``folder``: those whose writing process no longer runs (or, for names without a
    process id, older than :data:`STALE_AFTER_S`). Ones a live run is writing are kept. Warns
    once naming what was removed and the bytes freed; returns the removed paths."""
    import time

    root = Path(folder)
    removed: list[Path] = []
    freed = 0
    try:
        entries = list(root.iterdir())
    except OSError:
        return removed
    now = time.time()
    for entry in entries:
        if not (entry.name.startswith(".") and _PART_MARK in entry.name) or entry.is_symlink():
            continue
        alive = _writer_alive(entry.name)
        try:
            if alive or (alive is None and now - entry.stat().st_mtime < STALE_AFTER_S):
                continue
            if entry.is_dir():
                size = sum(f.stat().st_size for f in entry.rglob("*") if f.is_file() and not f.is_symlink())
                shutil.rmtree(entry)
            else:
                size = entry.stat().st_size
                entry.unlink()
        except OSError:
            continue
        removed.append(entry)
        freed += size
    if removed:
        names = ", ".join(p.name for p in removed[:3]) + (" ..." if len(removed) > 3 else "")
        warnings.warn(
            f"{root}: removed {len(removed)} temporary file(s) of interrupted runs ({freed} bytes): {names}",
            stacklevel=2,
        )
    return removed


@contextlib.contextmanager
def atomic_path(path: str | Path, suffix: str | None = None) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success rename it onto ``path``, on failure
    delete it. The parent folder is created if needed; stale temporary files of killed runs
    in it are removed first (:func:`remove_stale_parts`)."""
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    remove_stale_parts(target.parent)
    fd, tmp = tempfile.mkstemp(prefix=_part_prefix(target), suffix=suffix or _PART_MARK, dir=target.parent)
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        # mkstemp creates 0600; give the output the permissions a plain open() would have
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp_path, 0o666 & ~umask)
        os.replace(tmp_path, target)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp_path.unlink()
        raise


def _exchange(a: Path, b: Path) -> bool:
    """Swap ``a`` and ``b`` atomically (Linux ``renameat2(RENAME_EXCHANGE)``); False where the
    system cannot."""
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        fn = libc.renameat2
    except (OSError, AttributeError):
        return False
    at_fdcwd, rename_exchange = -100, 2
    rc = fn(at_fdcwd, os.fsencode(a), at_fdcwd, os.fsencode(b), rename_exchange)
    return rc == 0


@contextlib.contextmanager
def atomic_folder(path: str | Path, *, owned: Sequence[str] = ("*",)) -> Iterator[Path]:
    """Yield a temporary folder beside ``path`` to write a set of outputs into; on success it
    replaces ``path`` as a unit (one ``rename``; an existing folder is swapped out with one
    ``renameat2(RENAME_EXCHANGE)`` where the system has it, and then deleted), on failure it
    is deleted. Readers never see new files beside old ones.

    ``owned`` are glob patterns of the names the writer produces (default: everything). Files
    of the existing folder that match none of them (the user's own) are carried over into the
    new folder (hard links, else copies) before the swap; old files that match are dropped, so
    no output of an earlier run survives beside the new ones. Stale temporary folders of
    killed runs beside ``path`` are removed first (:func:`remove_stale_parts`)."""
    import fnmatch

    target = Path(path)
    if target.exists() and not target.is_dir():
        from radarlab.errors import InputError

        raise InputError("the output folder is a file", path=target, fix="choose another output folder")
    target.parent.mkdir(parents=True, exist_ok=True)
    remove_stale_parts(target.parent)
    tmp = Path(tempfile.mkdtemp(prefix=_part_prefix(target), suffix=_PART_MARK, dir=target.parent))
    try:
        yield tmp
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o777 & ~umask)
        if target.is_dir():
            for old in target.iterdir():
                if any(fnmatch.fnmatch(old.name, pat) for pat in owned) or (tmp / old.name).exists():
                    continue
                if old.is_dir() and not old.is_symlink():
                    shutil.copytree(old, tmp / old.name, symlinks=True)
                    continue
                try:
                    os.link(old, tmp / old.name, follow_symlinks=False)
                except OSError:
                    shutil.copy2(old, tmp / old.name, follow_symlinks=False)
            if _exchange(tmp, target):
                shutil.rmtree(tmp, ignore_errors=True)  # tmp now holds the old folder
                return
            old_dir = Path(
                tempfile.mkdtemp(prefix=_part_prefix(target) + "old.", suffix=_PART_MARK, dir=target.parent)
            )
            os.rmdir(old_dir)
            os.rename(target, old_dir)
            os.rename(tmp, target)
            shutil.rmtree(old_dir, ignore_errors=True)
        else:
            os.rename(tmp, target)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


_HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"


def is_radarlab_output(path: str | Path) -> bool:
    """True if the existing file ``path`` looks like one radarlab writes and may replace: an
    HDF5 / netCDF-4 file, a JSON document, a rerun recording, an HTML, Markdown or PNG report
    file, or an empty file."""
    p = Path(path)
    try:
        with open(p, "rb") as fh:
            head = fh.read(1 << 11)
    except OSError:
        return False
    if not head:
        return True
    if any(head[k : k + 8] == _HDF5_SIGNATURE for k in (0, 512, 1024)):
        return True
    suffix = p.suffix.lower()
    if suffix == ".json":
        return head.lstrip()[:1] in (b"{", b"[")
    if suffix == ".rrd":
        return head[:4] in (b"RRF2", b"RRF0", b"RRF1")
    if suffix in (".html", ".htm"):
        return b"<html" in head.lower() or b"<!doctype html" in head.lower()
    if suffix == ".png":
        return head[:8] == b"\x89PNG\r\n\x1a\n"
    if suffix == ".md":
        return b"radarlab" in head.lower()
    return False


def input_paths(path: str | Path) -> list[Path]:
    """What an output must never replace for an input ``path``: the path itself and, for a
    session folder, its ``session.toml`` (for :func:`check_output`'s ``protected``)."""
    p = Path(path)
    return [p, p / "session.toml"] if p.is_dir() else [p]


def check_output(
    output: str | Path, *, protected: list[str | Path] | tuple[str | Path, ...] = (), folder: bool = False
) -> Path:
    """Refuse an output path that would destroy something the user owns: one that resolves to
    a ``protected`` path (the input's files, its manifest, its configuration, the input folder),
    a folder (or, with ``folder``, a file), a symlink loop, or an existing file that is not
    one of radarlab's outputs (:func:`is_radarlab_output`). Returns the output path."""
    from radarlab.errors import InputError

    out = Path(output)
    try:
        resolved = out.resolve()
    except (RuntimeError, OSError) as err:
        raise InputError(f"the output path cannot be resolved ({err})", path=out) from None
    if os.path.islink(out) and not out.exists():
        raise InputError(
            "the output path is a dangling or looping symlink", path=out, fix="choose another -o"
        )
    for p in protected:
        if not p:
            continue
        try:
            same = Path(p).resolve() == resolved
        except (RuntimeError, OSError):
            continue
        if same:
            raise InputError(
                f"the output would overwrite the input {Path(p).name}", path=out, fix="choose another -o"
            )
    if folder:
        for p in protected:
            if not p:
                continue
            with contextlib.suppress(RuntimeError, OSError):
                if resolved in Path(p).resolve().parents:
                    raise InputError(
                        f"the output folder holds the input {Path(p).name}; it is replaced as a unit",
                        path=out,
                        fix="choose an output folder outside the session",
                    )
        if out.exists() and not out.is_dir():
            raise InputError("the output folder is an existing file", path=out, fix="choose another -o")
        return out
    if out.is_dir():
        raise InputError("the output is a folder; name a file", path=out, fix="choose another -o")
    if out.exists() and not is_radarlab_output(out):
        raise InputError(
            "the output exists and is not a file radarlab wrote; refusing to replace it",
            path=out,
            fix="delete it first, or choose another -o",
        )
    return out


def _clean_attrs(attrs: dict[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in attrs.items():
        if isinstance(value, bool | np.bool_):
            out[key] = int(value)
        elif isinstance(value, list | tuple) and len(value) == 0:
            out[key] = [""]
        elif isinstance(value, dict):
            out[key] = json.dumps(value)
        elif value is None:
            out[key] = ""
        else:
            out[key] = value
    return out


def write_netcdf(ds: xr.Dataset, path: str | Path, *, compress: bool = False) -> Path:
    """Write ``ds`` to netCDF-4 (h5netcdf engine; complex64 is kept exactly) atomically.

    Lazy (dask-backed) variables are computed chunk by chunk while writing. With ``compress``
    the data variables are gzip-compressed (level 4, shuffled).
    """
    target = Path(path)
    out = ds.copy()
    out.attrs = _clean_attrs(dict(ds.attrs))
    for name in out.variables:
        out[name].attrs = _clean_attrs(dict(out[name].attrs))
        if out[name].dtype == bool:
            out[name] = out[name].astype(np.uint8).assign_attrs(out[name].attrs, radarlab_dtype="bool")
    encoding: dict[str, dict[str, Any]] = {}
    if compress:
        for name, var in out.data_vars.items():
            if var.ndim:
                encoding[name] = {"compression": "gzip", "compression_opts": 4, "shuffle": True}
    with atomic_path(target, suffix=".nc.part") as tmp:
        try:
            out.to_netcdf(tmp, engine="h5netcdf", encoding=encoding or None)
        except BaseException as err:
            _forget_failed_h5netcdf(tmp)
            _raise_if_disk_full(err, target)
            raise
    return target


def _raise_if_disk_full(err: BaseException, target: Path) -> None:
    """Re-raise a write that failed for lack of space as one :class:`InputError` line."""
    import errno

    code = getattr(err, "errno", None)
    text = str(err)
    if (
        code not in (errno.ENOSPC, errno.EFBIG, errno.EDQUOT)
        and "errno = 28" not in text
        and "errno = 27" not in text
    ):
        return
    from radarlab.errors import InputError

    reason = os.strerror(code) if code else "no space left"
    raise InputError(
        f"could not write the output ({reason}); nothing was written",
        path=target,
        fix="free disk space, or write to another disk with -o",
    ) from None


def _forget_failed_h5netcdf(path: Path) -> None:
    """Mark the h5netcdf files open on ``path`` as closed after a failed write (a full disk).

    When h5py fails to close a file whose last write failed, h5netcdf's ``close`` raises before
    it records the file as closed, and its ``__del__`` then flushes the half-closed file again:
    a segmentation fault. Marking it closed leaves the file to h5py's own cleanup."""
    import gc

    try:
        import h5netcdf
    except ImportError:  # pragma: no cover - h5netcdf is a dependency
        return
    name = str(path)
    for obj in gc.get_objects():
        if isinstance(obj, h5netcdf.File) and str(getattr(obj, "_filename", "")) == name:
            obj._closed = True


def read_netcdf(path: str | Path, *, chunks: dict[str, int] | None = None) -> xr.Dataset:
    """Open a radarlab netCDF file (lazily with ``chunks``) and restore boolean variables."""
    ds = xr.open_dataset(path, engine="h5netcdf", chunks=chunks)
    for name in list(ds.variables):
        if ds[name].attrs.get("radarlab_dtype") == "bool":
            attrs = {k: v for k, v in ds[name].attrs.items() if k != "radarlab_dtype"}
            ds[name] = ds[name].astype(bool).assign_attrs(attrs)
    for key in ("source_files",):
        value = ds.attrs.get(key)
        if isinstance(value, str):
            ds.attrs[key] = [value]
        elif isinstance(value, np.ndarray):
            ds.attrs[key] = [str(v) for v in value]
    return ds


def json_default(o: Any) -> Any:
    """``json.dumps(default=...)`` for numpy scalars and arrays and paths."""
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def write_json(obj: Any, path: str | Path) -> Path:
    """Write ``obj`` as indented JSON atomically (numpy scalars and arrays converted)."""
    target = Path(path)
    with atomic_path(target, suffix=".json.part") as tmp:
        tmp.write_text(json.dumps(obj, indent=2, default=json_default, allow_nan=True) + "\n")
    return target
