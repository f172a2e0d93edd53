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


def _read_one(path: Path, opts: ColumnOptions, partial: bool) -> dict[str, Any]:
    """The used columns of one file. Every column is tokenized (not only the used ones) so that
    a line with too many fields is noticed rather than silently cut."""
    kw = _read_kwargs(path, opts, partial)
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
