"""Operator command shaping (thesis 2.2.2): stick -> path velocity -> location on the surface.

Pure functions on floats, called once per tick by the loop.
"""

from __future__ import annotations

import math


def stick_velocity(sx: float, sy: float, max_speed: float, deadband: float) -> tuple[float, float]:
    """Desired path velocity from the stick: a radial deadband, rescaled so full stick is ``max_speed``.

    Inside the deadband the command is zero; outside, the magnitude ramps from 0 at the
    deadband's edge to ``max_speed`` at full deflection (so there is no jump at the edge).
    """
    r = math.hypot(sx, sy)
    if r <= deadband or r == 0.0:
        return 0.0, 0.0
    mag = min((r - deadband) / (1.0 - deadband), 1.0) * max_speed
    return sx / r * mag, sy / r * mag


def limit_acceleration(vx: float, vy: float, vx_des: float, vy_des: float, max_accel: float,
                       dt: float) -> tuple[float, float]:
    """Move the velocity toward the desired one by at most ``max_accel * dt``."""
    dvx, dvy = vx_des - vx, vy_des - vy
    dv = math.hypot(dvx, dvy)
    lim = max_accel * dt
    if dv <= lim:
        return vx_des, vy_des
    s = lim / dv
    return vx + dvx * s, vy + dvy * s


def surface_speed(vx: float, vy: float, nx: float, ny: float, nz: float) -> float:
    """Speed along a surface with unit normal n of a point moving at (vx, vy) in plan.

    The surface's vertical rate is ``vz = -(nx vx + ny vy) / nz``; the linear speed v_l of
    Eq. 3.19 is the length of (vx, vy, vz). ``nz`` near 0 (a vertical wall) is capped.
    """
    nz = max(abs(nz), 0.2)
    vz = -(nx * vx + ny * vy) / nz
    return math.sqrt(vx * vx + vy * vy + vz * vz)
