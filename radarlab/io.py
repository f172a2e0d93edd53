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
import io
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
    "no_distributed_probe",
    "public_path",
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
    try:
        fd, tmp = tempfile.mkstemp(
            prefix=_part_prefix(target), suffix=suffix or _PART_MARK, dir=target.parent
        )
    except OSError as err:  # no room even for an empty file: name the output, not the temporary
        full = disk_full_error(err, target)
        if full is not None:
            raise full from None
        raise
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
    the data variables are gzip-compressed (level 4, shuffled). Uncompressed, the free space
    is checked first (:func:`require_free_space`); a disk that fills anyway is reported as one
    :class:`~radarlab.errors.InputError` line and nothing is left behind
    (:func:`guarded_h5_file`).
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
    else:  # compressed, the size is not known before writing: the guard alone holds
        require_free_space(target, int(out.nbytes) + H5_OVERHEAD_BYTES)
    with (
        atomic_path(target, suffix=".nc.part") as tmp,
        guarded_h5_file(tmp, target) as fileobj,
        no_distributed_probe(),
    ):
        out.to_netcdf(fileobj, engine="h5netcdf", encoding=encoding or None)
    return target


@contextlib.contextmanager
def no_distributed_probe() -> Iterator[None]:
    """While xarray writes: answer an import of ``distributed`` with ImportError, unless it is
    imported already. xarray's ``to_netcdf`` of dask-backed data imports dask.distributed only
    to ask whether a distributed Client is running (about 1 s at start-up); none can be unless
    the package is loaded, so the answer "no" is the same, without the import. A run that uses
    a cluster (``process --scheduler``) has imported it; its writes, too, are computed here on
    threads, never shipped to the cluster's workers. dask's own
    ``compute`` asks the same question unless a scheduler is configured, so the threaded
    scheduler (dask's default for arrays when no Client runs) is configured meanwhile."""
    import sys

    import dask

    if "distributed" in sys.modules:
        # a cluster run (or a task on a worker): the write still runs here, on threads; on the
        # cluster, dask would have to pickle the HDF5 file object the chunks are stored into
        with dask.config.set(scheduler="threads"):
            yield
        return

    sys.modules["distributed"] = None  # type: ignore[assignment]  # import -> ImportError
    try:
        with dask.config.set(scheduler="threads"):
            yield
    finally:
        if "distributed" in sys.modules and sys.modules["distributed"] is None:
            del sys.modules["distributed"]


#: bytes an HDF5 / netCDF-4 file holds beyond its arrays' (headers, attributes, B-trees), at most
H5_OVERHEAD_BYTES = 1 << 20


def human_bytes(n_bytes: float) -> str:
    """``n_bytes`` as a short binary size: ``"812 bytes"``, ``"15.6 MiB"``, ``"2.1 GiB"``."""
    n = float(n_bytes)
    for unit in ("bytes", "KiB", "MiB", "GiB"):
        if abs(n) < 1024:
            return f"{n:.0f} {unit}" if unit == "bytes" else f"{n:.1f} {unit}"
        n /= 1024
    return f"{n:.1f} TiB"


_DISK_FULL_FIX = "free disk space, or write to another disk with -o"


def require_free_space(target: str | Path, n_bytes: int, *, fix: str = _DISK_FULL_FIX) -> None:
    """Refuse (one :class:`~radarlab.errors.InputError` line naming ``target``) to start a write
    of about ``n_bytes`` bytes into ``target``'s folder when the disk has less free (as the
    writing user sees it), before a byte is written. The nearest existing folder above
    ``target`` is asked, so a folder still to be created is no obstacle."""
    from radarlab.errors import InputError

    folder = Path(target).absolute().parent
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    try:
        free = shutil.disk_usage(folder).free
    except OSError:
        return  # the write itself will say what is wrong
    if n_bytes > free:
        raise InputError(
            f"the disk is full for this output: it needs about {human_bytes(n_bytes)}, "
            f"{human_bytes(free)} are free; nothing was written",
            path=public_path(target),
            fix=fix,
        )


def disk_full_error(err: BaseException, target: str | Path) -> Exception | None:
    """The one-line :class:`~radarlab.errors.InputError` for a write of ``target`` that failed
    for lack of space (``ENOSPC``, ``EDQUOT``, ``EFBIG``, also as HDF5 reports them inside its
    message), or ``None`` when ``err`` is another failure."""
    import errno

    from radarlab.errors import InputError

    code = getattr(err, "errno", None)
    text = str(err)
    for known in (errno.ENOSPC, errno.EDQUOT, errno.EFBIG):
        if f"errno = {known}," in text or f"[Errno {known}]" in text:
            code = code if code in (errno.ENOSPC, errno.EDQUOT, errno.EFBIG) else known
    if code == errno.ENOSPC:
        message = "the disk is full (No space left on device)"
    elif code == errno.EDQUOT:
        message = "the disk quota is exceeded (Disk quota exceeded)"
    elif code == errno.EFBIG:
        message = "the file grew beyond what this file system or the file-size limit allows (File too large)"
    else:
        return None
    return InputError(
        f"could not write the output: {message}; nothing was written",
        path=public_path(target),
        fix=_DISK_FULL_FIX,
    )


def public_path(path: str | Path) -> Path:
    """``path`` with every temporary folder of :func:`atomic_folder` / :func:`atomic_path` in it
    (``.NAME.pidN.XXXX.part``) named as the output it becomes (``NAME``), for messages: the user
    knows the output, not its temporary name."""
    parts = []
    for part in Path(path).parts:
        if part.startswith(".") and part.endswith(_PART_MARK) and ".pid" in part:
            part = part[1 : part.rindex(".pid")] or part
        parts.append(part)
    return Path(*parts) if parts else Path(path)


class _NeverFailingFile(io.RawIOBase):
    """The file behind an HDF5 write (h5py's ``fileobj`` driver): a write the system refuses
    (full disk, quota, file size limit, I/O error) is recorded in :attr:`failure` and reported
    to HDF5 as done, so HDF5 never takes its error path.

    Why: once HDF5 fails to write, closing the file fails too, and every later touch of the
    half-closed file (h5netcdf's ``__del__``, h5py's object cleanup at exit) can crash the
    interpreter with a segmentation fault. With this file, HDF5 finishes normally on any disk,
    and :func:`guarded_h5_file` then discards the file and raises one error line. Writes go
    straight to the file (unbuffered), so each failure is seen where it happens."""

    def __init__(self, path: Path) -> None:
        super().__init__()
        self._raw = open(path, "r+b", buffering=0)  # noqa: SIM115 (closed by close())
        self.failure: OSError | None = None

    def readable(self) -> bool:
        return True

    def writable(self) -> bool:
        return True

    def seekable(self) -> bool:
        return True

    def readinto(self, buffer: Any) -> int:
        return self._raw.readinto(buffer)

    def write(self, data: Any) -> int:
        view = memoryview(data).cast("B")
        n = len(view)
        if self.failure is not None:
            return n  # the file is lost already: the rest of the write is a no-op
        done = 0
        try:
            while done < n:
                k = self._raw.write(view[done:])
                if not k:
                    raise OSError(28, os.strerror(28))
                done += k
        except OSError as err:
            self.failure = err
        except ValueError as err:  # written after close(): lost, and said so
            self.failure = OSError(f"write after close: {err}")
        return n

    def seek(self, offset: int, whence: int = 0) -> int:
        return self._raw.seek(offset, whence)

    def tell(self) -> int:
        return self._raw.tell()

    def truncate(self, size: int | None = None) -> int:
        if self.failure is None:
            try:
                return self._raw.truncate(size)
            except OSError as err:
                self.failure = err
        return self._raw.tell() if size is None else size

    def flush(self) -> None:  # unbuffered: nothing held back
        return None

    def close(self) -> None:
        if not self.closed:
            try:
                self._raw.close()
            except OSError as err:
                self.failure = self.failure or err
        super().close()


@contextlib.contextmanager
def guarded_h5_file(tmp: Path, target: str | Path) -> Iterator[Any]:
    """Yield a file object for h5netcdf / h5py / xarray to write the temporary file ``tmp``
    (of output ``target``) through, that never lets a refused write reach HDF5
    (:class:`_NeverFailingFile`). After the writer has closed the file, a refused write raises
    the one-line disk-full error naming ``target`` (:func:`disk_full_error`), whatever the
    writer raised meanwhile; :func:`atomic_path` around it deletes ``tmp``."""
    tmp = Path(tmp)
    tmp.touch()
    fileobj = _NeverFailingFile(tmp)
    try:
        yield fileobj
    except BaseException as err:
        # not closed here: should the writer still hold the HDF5 file open, its cleanup later
        # writes through ``fileobj`` (into the deleted temporary) and must not find it closed
        if not isinstance(err, Exception):  # Ctrl-C, exit: not turned into a disk error
            raise
        if fileobj.failure is not None:
            raise _failure_error(fileobj.failure, target) from None
        full = disk_full_error(err, target)
        if full is not None:
            raise full from None
        raise
    fileobj.close()
    if fileobj.failure is not None:
        raise _failure_error(fileobj.failure, target) from None


def _failure_error(failure: OSError, target: str | Path) -> Exception:
    """The one-line error of a write that the system refused with ``failure``."""
    from radarlab.errors import InputError

    full = disk_full_error(failure, target)
    if full is not None:
        return full
    return InputError(
        f"could not write the output ({failure.strerror or failure}); nothing was written",
        path=target,
        fix="check the disk and the folder's permissions, or write elsewhere with -o",
    )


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
