"""Sander normalization offsets against force (thesis 6.3, Fig. 6.9).

The series elastic arm deflects under load and tilts the sander; the thesis normalized it
by hand at a range of forces and used a linear fit of the angle offsets to normalize at any
force (replacing a slow integral torque controller).
"""

from __future__ import annotations

import numpy as np

from ..normalization import NormalizationFit

__all__ = ["NormalizationFit", "fit_normalization"]


def _line(x, y):
    slope, intercept = np.polyfit(x, y, 1)
    pred = intercept + slope * x
    ss = float(np.sum((y - y.mean()) ** 2))
    r2 = 1.0 - float(np.sum((y - pred) ** 2)) / ss if ss > 0 else float("nan")
    return float(slope), float(intercept), r2


def fit_normalization(force, angle_x, angle_y) -> NormalizationFit:
    """Least-squares lines of the manual normalization angles against force (6.3)."""
    f = np.asarray(force, dtype=float)
    if f.size < 2 or np.ptp(f) == 0.0:
        raise ValueError("need at least two different forces")
    sx, ix, rx = _line(f, np.asarray(angle_x, dtype=float))
    sy, iy, ry = _line(f, np.asarray(angle_y, dtype=float))
    return NormalizationFit(sx, ix, sy, iy, r2_x=rx, r2_y=ry)
