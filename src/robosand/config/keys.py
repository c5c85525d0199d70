"""A configuration field: its default (SI), dimension, source and plausible range."""

from __future__ import annotations

from dataclasses import field
from typing import Any

from ..units import plausible_range

INCH = 0.0254


def q(default: Any, dimension: str | None, source: str, *, positive: bool = True,
      lo: float | None = None, hi: float | None = None, unit: str | None = None) -> Any:
    """A config field: default (SI), dimension for unit parsing, where it comes from, and its plausible
    range (the dimension's, :data:`robosand.units.PLAUSIBLE`, narrowed by ``lo`` / ``hi``). ``unit``
    names the unit of a value with no dimension to parse (``Pa/m``, ``rpm``; shown by ``config show``)."""
    rng = plausible_range(dimension, lo, hi) if dimension not in (None, "count") else None
    if rng is not None and positive and rng[0] < 0:
        rng = (0.0, rng[1])
    kw: dict[str, Any] = {"metadata": {"dimension": dimension, "source": source, "positive": positive,
                                       "range": rng, "unit": unit}}
    if isinstance(default, (list, tuple)):
        kw["default_factory"] = lambda d=tuple(default): tuple(d)
    else:
        kw["default"] = default
    return field(**kw)
