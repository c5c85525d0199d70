"""Operator command shaping (thesis 2.2.2): stick -> path velocity -> location on the surface.

Pure functions on floats, called once per tick by the loop.
"""

from __future__ import annotations

import math


def stick_velocity(sx: float, sy: float, max_speed: float) -> tuple[float, float]:
    """Desired path velocity from the stick: linear, full deflection (radius 1) is ``max_speed``.

    Deadbands belong to the physical controllers (``devices.stick_deadband``), which rescale
    past their deadband, so scripted sticks are taken exactly as given.
    """
    r = math.hypot(sx, sy)
    if r > 1.0:
        sx, sy = sx / r, sy / r
    return sx * max_speed, sy * max_speed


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
