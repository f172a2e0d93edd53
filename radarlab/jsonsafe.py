"""JSON-safe conversion, defined once: what ``metrics.json``, ``--json`` output and cache keys
hold is plain JSON (no NaN, no numpy types)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["json_safe"]


def json_safe(value: Any, *, sort_keys: bool = False) -> Any:
    """``value`` with numpy scalars and arrays turned into Python numbers and lists, tuples into
    lists, paths into strings, mapping keys into strings (sorted with ``sort_keys``) and NaN /
    +-inf into None, recursively."""
    if isinstance(value, Mapping):
        items = sorted(value.items(), key=lambda kv: str(kv[0])) if sort_keys else value.items()
        return {str(k): json_safe(v, sort_keys=sort_keys) for k, v in items}
    if isinstance(value, list | tuple):
        return [json_safe(v, sort_keys=sort_keys) for v in value]
    if isinstance(value, np.ndarray):
        return json_safe(value.tolist(), sort_keys=sort_keys)
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, Path):
        return str(value)
    return value
