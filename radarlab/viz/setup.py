"""The experiment set-up as the top views draw it, from a session manifest
(:class:`ingest.session.Session`) or a simulator layout (:class:`radarlab.sim.layouts.Layout`).

Positions are host polar coordinates (range m, azimuth deg); the top views turn them into x
along the boresight and y to the left (positive azimuth to the left, as
:class:`ingest.session.Target` states).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["Setup", "SetupInterferer", "SetupTarget", "setup_from_attrs", "setup_of"]


@dataclass(frozen=True)
class SetupTarget:
    """A reference reflector."""

    name: str
    range_m: float
    azimuth_deg: float


@dataclass(frozen=True)
class SetupInterferer:
    """An interferer where it stands, and (field set-ups) the far range it emulates."""

    id: int
    array: int
    range_m: float
    azimuth_deg: float
    emulated_range_m: float | None = None


@dataclass(frozen=True)
class Setup:
    """What a top view shows; ``steps`` is the activation plan as ``(start_frame, ids)``
    (``None``: unknown; every interferer drawn idle)."""

    name: str
    environment: str
    targets: tuple[SetupTarget, ...]
    interferers: tuple[SetupInterferer, ...]
    steps: tuple[tuple[int, frozenset[int]], ...] | None = None
    session: Any = None

    def active_sets(
        self, frame: Sequence[int], frame_time_s: Sequence[float] | None = None
    ) -> list[frozenset[int]] | None:
        """The active interferer ids of each frame, or None where the plan is unknown."""
        if self.session is not None and self.session.activation:
            return [frozenset(s) for s in self.session.active_sets(frame, frame_time_s)]
        if self.steps is None:
            return None
        frames = np.asarray(frame)
        out = [frozenset()] * frames.size
        for start, ids in sorted(self.steps, key=lambda s: s[0]):
            for i in np.flatnonzero(frames >= start):
                out[i] = frozenset(ids)
        return out


def _emulated(value: Any) -> float | None:
    if value is None:
        return None
    if hasattr(value, "range_m"):
        return float(value.range_m)
    return float(value[0])  # a layout's (range_m, eirp_dbm)


def setup_of(obj: Any) -> Setup | None:
    """The :class:`Setup` of a Session, a Layout, a Setup (returned as is) or None."""
    if obj is None or isinstance(obj, Setup):
        return obj
    targets = tuple(
        SetupTarget(
            str(getattr(t, "name", "") or f"target{k}"),
            float(t.range_m),
            float(getattr(t, "azimuth_deg", 0.0)),
        )
        for k, t in enumerate(obj.targets)
    )
    interferers = tuple(
        SetupInterferer(
            int(i.id),
            int(getattr(i, "array", 0)),
            float(i.range_m),
            float(getattr(i, "azimuth_deg", 0.0)),
            _emulated(getattr(i, "emulates", None)),
        )
        for i in obj.interferers
    )
    is_session = hasattr(obj, "active_sets")
    steps = None
    if not is_session and getattr(obj, "activation", None) is not None:
        steps = tuple((int(s), frozenset(int(i) for i in ids)) for s, ids in obj.activation)
    elif not is_session and interferers:
        steps = ((0, frozenset(i.id for i in interferers)),)  # a layout without a plan: all on
    return Setup(
        name=str(obj.name),
        environment=str(getattr(obj, "environment", "")),
        targets=targets,
        interferers=interferers,
        steps=steps,
        session=obj if is_session else None,
    )


def setup_from_attrs(attrs: Mapping[str, Any]) -> Any:
    """The layout or session a simulated dataset was made from, found through its ``layout``
    and ``layout_source`` attributes (a preset name, or the session manifest's path); ``None``
    where the dataset does not say or the source is gone."""
    name, source = attrs.get("layout"), attrs.get("layout_source")
    if not name or not source:
        return None
    if source == "preset":
        from radarlab.sim.layouts import PRESETS, preset_layout

        return preset_layout(str(name)) if str(name).lower() in PRESETS else None
    from ingest.session import is_session, load_session

    return load_session(source) if is_session(source) else None
