"""The sander's normalization angle offsets, linear in force, and the tilt they command (thesis 6.3, Fig. 6.9).

The series elastic actuators deflect under load and tilt the sander off the surface normal; the
offsets ``(angle_x, angle_y)`` about world x then world y undo it. :class:`NormalizationFit` holds
the two lines (fitted by :func:`robosand.identification.normalization.fit_normalization`),
:func:`tilt_axis` the rotation: the goal pose's axis (:meth:`robosand.kinematics.Robot.pose_for_contact`)
one way, the twin arm's deflection the other. Plain floats and numpy, no pinocchio.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["NormalizationFit", "tilt_axis"]


@dataclass(frozen=True)
class NormalizationFit:
    """Sander normalization angle offsets, linear in the applied normal force (thesis 6.3, Fig. 6.9).

    The series elastic actuators deflect under load and tilt the sander off the surface
    normal; the thesis normalized the sander by hand at a range of forces and fitted a line to
    each angle offset. ``angle_x = slope_x * f + intercept_x`` (rotation about world x, rad)
    and likewise for y. The default is zero offsets (no correction). The one class for these
    offsets: :func:`robosand.identification.normalization.fit_normalization` returns it with the
    fits' ``r2_x`` / ``r2_y`` (NaN when the offsets were not fitted).

    Parameters
    ----------
    slope_x, slope_y : float
        rad per N.
    intercept_x, intercept_y : float
        rad.
    r2_x, r2_y : float
        Coefficients of determination of the two line fits.
    """

    slope_x: float = 0.0
    intercept_x: float = 0.0
    slope_y: float = 0.0
    intercept_y: float = 0.0
    r2_x: float = math.nan
    r2_y: float = math.nan

    def offsets(self, force):
        """Angle offsets ``(angle_x_rad, angle_y_rad)`` at normal force ``force`` (N; scalar or array)."""
        return (self.slope_x * force + self.intercept_x, self.slope_y * force + self.intercept_y)

    def to_json(self) -> dict:
        return {"x": {"slope_rad_per_n": self.slope_x, "intercept_rad": self.intercept_x, "r2": self.r2_x},
                "y": {"slope_rad_per_n": self.slope_y, "intercept_rad": self.intercept_y, "r2": self.r2_y}}


def tilt_axis(axis, angle_x: float, angle_y: float, *, inverse: bool = False) -> np.ndarray:
    """Rotate a direction by ``angle_x`` about world x, then by ``angle_y`` about world y.

    ``R_y(angle_y) @ R_x(angle_x) @ axis``: the normalization offsets of thesis 6.3. With ``inverse``
    the inverse rotation, ``R_x(-angle_x) @ R_y(-angle_y) @ axis`` (the deflection the offsets undo).
    """
    ax, ay, az = float(axis[0]), float(axis[1]), float(axis[2])
    cx, sx = math.cos(angle_x), math.sin(angle_x)
    cy, sy = math.cos(angle_y), math.sin(angle_y)
    if inverse:
        # R_y(-angle_y): (x cy - z sy, y, x sy + z cy)
        x1 = ax * cy - az * sy
        z1 = ax * sy + az * cy
        # R_x(-angle_x): (x, y cx + z sx, -y sx + z cx)
        return np.array([x1, ay * cx + z1 * sx, -ay * sx + z1 * cx])
    # R_x: (x, y cx - z sx, y sx + z cx)
    y1 = ay * cx - az * sx
    z1 = ay * sx + az * cx
    # R_y: (x cy + z sy, y, -x sy + z cy)
    return np.array([ax * cy + z1 * sy, y1, -ax * sy + z1 * cy])
