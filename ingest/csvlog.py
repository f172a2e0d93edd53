"""CSV / TSV detection logs: pandas' tokenizer reads the columns, :mod:`ingest.columns` does the
rest (column map, units, frames).

Reader options (besides :data:`ingest.columns.COMMON_OPTIONS`): ``delimiter`` (default "," for
.csv and .txt, a tab for .tsv; ``"whitespace"`` for runs of blanks), ``comment`` (a character
that starts a comment), ``decimal``, ``encoding``, ``skiprows`` (lines before the header) and
``engine`` ("c", the default, or "pyarrow"). Every line is tokenized in full, so a line with
too many fields is an error rather than silently cut. With
``partial=True`` malformed lines (a truncated last line, a row with too many fields) are
skipped with a warning instead of being an error.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import pandas as pd
import xarray as xr

from ingest.columns import (
    ColumnOptions,
    IngestWarning,
    needed_columns,
    open_log,
    table_from_mapping,
)
from radarlab.errors import InputError
from radarlab.waveform import Waveform

__all__ = ["CSV_OPTIONS", "open_csv"]

CSV_OPTIONS: dict[str, str] = {
    "delimiter": "field separator (default ',' or tab for .tsv; 'whitespace' for blanks)",
    "comment": "character that starts a comment",
    "decimal": "decimal point character",
    "encoding": "text encoding (default utf-8)",
    "skiprows": "number of lines before the header",
    "engine": "'c' (default) or 'pyarrow'",
}


def _read_kwargs(path: Path, opts: ColumnOptions, partial: bool) -> dict[str, Any]:
    r = opts.reader
    delimiter = r.get("delimiter", "\t" if path.suffix.lower() == ".tsv" else ",")
    kw: dict[str, Any] = {"skip_blank_lines": False, "encoding": r.get("encoding", "utf-8")}
    if delimiter == "whitespace":
        kw["sep"] = r"\s+"
    else:
        kw["sep"] = str(delimiter)
    for key in ("comment", "decimal"):
        if key in r:
            kw[key] = str(r[key])
    if "skiprows" in r:
        kw["skiprows"] = int(r["skiprows"])
    engine = r.get("engine", "c")
    if engine not in ("c", "pyarrow"):
        raise InputError(f"option engine must be 'c' or 'pyarrow', got {engine!r}", path=path)
    kw["engine"] = engine
    if partial:
        kw["on_bad_lines"] = "warn"
    return kw


def _looks(text: str, limit: int = 60) -> str:
    """The start of a line, cut to ``limit`` characters, for an error message."""
    text = text.strip()
    return repr(text if len(text) <= limit else text[: limit - 3] + "...")


def _sniff(path: Path, kw: Mapping[str, Any]) -> bool:
    """Refuse a file that is not a delimited text table with a header line, saying what it
    looks like; returns whether the file ends with a line break (False: cut inside a line)."""
    import re

    try:
        with open(path, "rb") as fh:
            head = fh.read(4096)
            fh.seek(0, 2)
            size = fh.tell()
            fh.seek(max(0, size - 1))
            last = fh.read(1)
    except OSError as err:
        raise InputError(f"cannot read the file ({err.strerror or err})", path=path) from None
    if b"\0" in head:
        raise InputError(
            f"binary data (NUL bytes in the first {len(head)} bytes), not a text detection log", path=path
        )
    first = head.decode(kw.get("encoding") or "utf-8", errors="replace").splitlines()[:1]
    line = first[0] if first else ""
    sep = kw.get("sep", ",")
    if line and re.fullmatch(r"[\s(]*[-+0-9.eE]+[-+][-+0-9.eE]*j[)\s]*.*", line) and "j" in line[:80]:
        raise InputError(
            f"complex numbers written as text (first line {_looks(line, 24)}), not a detection log",
            path=path,
            fix="numpy.loadtxt(..., dtype=complex), save as .npy, open that with --config",
        )
    if line and sep not in ("\\s+", r"\s+") and sep not in line and re.fullmatch(r"[-+0-9.eE\s]+", line):
        raise InputError(
            f"the first line holds only numbers and no {sep!r} separators ({_looks(line)}): not a "
            "detection log with a header line",
            path=path,
            fix="add a header line naming the columns, or set delimiter in [recording]",
        )
    return size == 0 or last in (b"\n", b"\r")


def _read_one(path: Path, opts: ColumnOptions, partial: bool) -> dict[str, Any]:
    """The used columns of one file. Every column is tokenized (not only the used ones) so that
    a line with too many fields is noticed rather than silently cut. A file that ends inside a
    line (no final line break) loses that last row, with a warning, unless ``partial``."""
    kw = _read_kwargs(path, opts, partial)
    ends_with_newline = _sniff(path, kw)
    if kw["engine"] == "pyarrow":
        kw.pop("skip_blank_lines")
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", pd.errors.ParserWarning)
            df = pd.read_csv(path, **kw)
    except pd.errors.EmptyDataError:
        raise InputError("the file is empty (no header line)", path=path) from None
    except pd.errors.ParserError as err:
        raise InputError(
            f"malformed line: {str(err).strip()}",
            path=path,
            fix="fix the log, or pass partial=True to skip malformed lines",
        ) from None
    except (ValueError, UnicodeDecodeError) as err:
        raise InputError(f"cannot parse the file: {err}", path=path) from None
    messages = [str(w.message) for w in caught if issubclass(w.category, pd.errors.ParserWarning)]
    if messages:
        n_bad = max(sum(m.count("Skipping line") for m in messages), len(messages))
        warnings.warn(
            f"{path}: skipped {n_bad} malformed line(s) (partial=True): {messages[0].strip()}",
            IngestWarning,
            stacklevel=3,
        )
    if not ends_with_newline and len(df) and not partial:
        warnings.warn(
            f"{path}: the file ends inside a line (no final line break), so its last row "
            f"({len(df)}) may be cut short; dropped it (pass --partial to keep it)",
            IngestWarning,
            stacklevel=3,
        )
        df = df.iloc[:-1]
    use = needed_columns([str(c) for c in df.columns], opts, path=path)
    return {c: df[c].to_numpy() for c in use}


def open_csv(
    paths: list[Path],
    *,
    waveform: Waveform | None = None,
    config: Path | None = None,
    options: Mapping[str, Any] | None = None,
    partial: bool = False,
) -> xr.Dataset:
    """Open CSV/TSV detection log(s) (rows appended in the order of ``paths``) as a detection
    dataset. ``config`` is not read (a detection log carries its own timing); ``waveform``, if
    given, is recorded in the attributes and gives the frame rate of logs without time stamps."""
    return open_log(
        paths,
        options,
        reader_options=CSV_OPTIONS,
        format="csv",
        waveform=waveform,
        read_one=lambda p, opts: table_from_mapping(_read_one(p, opts, partial)),
    )
