"""What produced a result: radarlab's version and a fingerprint of its source code, so that
caches of intermediate results miss after any change to the code that computed them."""

from __future__ import annotations

import functools
import hashlib
from pathlib import Path

from radarlab import __version__

__all__ = ["code_fingerprint", "provenance"]

_PACKAGES = ("radarlab", "ingest", "analyses")


@functools.lru_cache(maxsize=1)
def code_fingerprint() -> str:
    """SHA-256 (16 hex digits) over the source of radarlab's three import packages."""
    import importlib.util

    digest = hashlib.sha256(__version__.encode())
    for name in _PACKAGES:
        spec = importlib.util.find_spec(name)
        if spec is None or spec.origin is None:
            continue
        root = Path(spec.origin).parent
        for path in sorted(root.rglob("*.py")):
            digest.update(str(path.relative_to(root.parent)).encode())
            digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


def provenance() -> dict[str, str]:
    """``{"radarlab_version": ..., "code_fingerprint": ...}`` for output attributes and cache keys."""
    return {"radarlab_version": __version__, "code_fingerprint": code_fingerprint()}
