"""The sanding material removal rate model of thesis chapter 3 (Eqs. 3.1-3.19).

Every equation of the model is written here once and used by calibration,
control, the removal-map simulator and the digital twin. All functions are
vectorized: numpy arrays (or scalars) in, arrays out, broadcasting as numpy does.
SI units: m, s, N, Pa, rad/s; ``k_p`` in m s^2/kg (= 1/Pa).

Symbols (thesis 3.1): ``E`` orbit eccentricity, ``omega_m`` orbit speed,
``omega_p`` pad spin relative to the body, ``v_l`` linear (path) speed,
``R`` pad radius, ``k_p`` Preston's constant.

Examples
--------
>>> from robosand.model import mean_velocity, mean_velocity_simple
>>> E = 0.1875 * 0.0254                        # 3/16 in
>>> exact = mean_velocity(600.0, 0.18, E)      # Eq. 3.8
>>> simple = mean_velocity_simple(600.0, E)    # Eq. 3.17
>>> round(100 * (exact - simple) / exact, 3)   # Fig. 3.2: about 0.1 %
0.099
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike
from scipy.special import ellipe

__all__ = [
    "orbital_velocity",
    "mean_velocity",
    "mean_velocity_simple",
    "removal_rate",
    "mean_dwell_time",
    "pad_area",
    "depth_per_pass",
    "force_for_depth",
    "simple_velocity_error",
]


def orbital_velocity(r: ArrayLike, t: ArrayLike, omega_p: ArrayLike, omega_m: ArrayLike, E: ArrayLike) -> np.ndarray:
    """Speed of a point of the pad at radius ``r`` and time ``t`` (Eq. 3.2).

    ``sqrt(r^2 w_p^2 + E^2 w_m^2 + 2 r E w_p w_m cos((w_p - w_m) t))``.
    With ``omega_p = 0`` it reduces to Eq. 3.3, ``E * omega_m``.
    """
    r, t, wp, wm, E = (np.asarray(a, dtype=float) for a in (r, t, omega_p, omega_m, E))
    sq = r**2 * wp**2 + E**2 * wm**2 + 2.0 * r * E * wp * wm * np.cos((wp - wm) * t)
    return np.sqrt(np.maximum(sq, 0.0))


def mean_velocity(omega_m: ArrayLike, v_l: ArrayLike, E: ArrayLike) -> np.ndarray:
    """Mean abrasive speed of an orbiting pad translating at ``v_l`` (Eq. 3.8).

    Eq. 3.7 (the mean of Eq. 3.6 over one orbit) in the closed form of Eq. 3.8,

        v = ( |v_l - w E| E(-4 w E v_l / (v_l - w E)^2)
            + |w E + v_l| E( 4 w E v_l / (w E + v_l)^2) ) / pi,

    with ``E(m)`` the complete elliptic integral of the second kind in the
    parameter ``m = k^2`` (scipy's ``ellipe``). The speeds are magnitudes, so
    ``|omega_m|`` and ``|v_l|`` are used.

    The closed form has ``0 * inf`` at ``v_l = omega_m E`` (first term); there the
    limit of ``|a - b| E(-4ab/(a-b)^2)`` is ``2 sqrt(ab)``, since
    ``E(m) ~ sqrt(-m)`` as ``m -> -inf``. At ``v_l = 0`` both terms are
    ``omega_m E / 2`` and the result is ``omega_m E`` (Eq. 3.17 is then exact).
    """
    if isinstance(omega_m, (float, int)) and isinstance(v_l, (float, int)) and isinstance(E, (float, int)):
        return _eq_3_8(abs(float(omega_m)) * abs(float(E)), abs(float(v_l)), _SCALAR)  # a loop's tick: ~2 us
    wm = np.abs(np.asarray(omega_m, dtype=float))
    vl = np.abs(np.asarray(v_l, dtype=float))
    a = wm * np.abs(np.asarray(E, dtype=float))  # orbit speed E w_m
    a, vl = np.broadcast_arrays(a, vl)
    with np.errstate(over="ignore", invalid="ignore"):
        out = _eq_3_8(a, vl, _ARRAY)
    return out if out.ndim else out[()]


class _ArrayOps:
    where, sqrt, clip, ellipe = staticmethod(np.where), staticmethod(np.sqrt), staticmethod(np.clip), ellipe


class _ScalarOps:  # the same operations on plain floats, without numpy's per-call cost
    @staticmethod
    def where(c, x, y):
        return x if c else y

    @staticmethod
    def clip(x, lo, hi):
        return min(max(x, lo), hi)

    sqrt = staticmethod(math.sqrt)

    @staticmethod
    def ellipe(m):
        return float(ellipe(m))


_ARRAY, _SCALAR = _ArrayOps(), _ScalarOps()


def _eq_3_8(a, vl, ops):
    """Eq. 3.8 for the orbit speed ``a = |w_m E|`` and ``vl = |v_l|``, written once for arrays and floats."""
    diff = abs(vl - a)
    tot = a + vl
    # Within 1e-12 (relative) of v_l = omega_m E the first term is replaced by its limit 2 sqrt(ab)
    # (its next correction is O(d^2 log d), far below double precision there).
    singular = diff <= 1e-12 * tot
    safe_d = ops.where(singular, 1.0, diff)
    safe_t = ops.where(tot > 0.0, tot, 1.0)
    m1 = ops.where(singular, 0.0, -4.0 * (a / safe_d) * (vl / safe_d))  # no underflow of diff**2
    m2 = ops.where(tot > 0.0, 4.0 * (a / safe_t) * (vl / safe_t), 0.0)
    term1 = ops.where(singular, 2.0 * ops.sqrt(a * vl), diff * ops.ellipe(m1))
    term2 = tot * ops.ellipe(ops.clip(m2, 0.0, 1.0))
    return (term1 + term2) / math.pi


def mean_velocity_simple(omega_m: ArrayLike, E: ArrayLike) -> np.ndarray:
    """Simplified mean abrasive speed ``E * omega_m`` (Eq. 3.17, = Eq. 3.3)."""
    out = np.abs(np.asarray(omega_m, dtype=float)) * np.abs(np.asarray(E, dtype=float))
    return out if out.ndim else out[()]


def simple_velocity_error(omega_m: ArrayLike, v_l: ArrayLike, E: ArrayLike) -> np.ndarray:
    """Relative error of Eq. 3.17 against Eq. 3.8, ``(v_3.8 - v_3.17) / v_3.8`` (Fig. 3.2)."""
    exact = mean_velocity(omega_m, v_l, E)
    simple = mean_velocity_simple(omega_m, E)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(exact > 0, (exact - simple) / np.where(exact > 0, exact, 1.0), 0.0)


def removal_rate(k_p: ArrayLike, pressure: ArrayLike, velocity: ArrayLike) -> np.ndarray:
    """Preston's equation ``h_dot = k_p p v`` (Eq. 3.1; Eq. 3.9 with v from Eq. 3.8).

    Volume removed per unit area per unit time (m/s).
    """
    out = np.asarray(k_p, dtype=float) * np.asarray(pressure, dtype=float) * np.asarray(velocity, dtype=float)
    return out if out.ndim else out[()]


def mean_dwell_time(R: ArrayLike, v_l: ArrayLike) -> np.ndarray:
    """Average sanding duration on a line crossed by the pad, ``pi R / (2 v_l)`` (Eq. 3.15).

    Infinite at ``v_l = 0`` (a pad that does not move dwells forever).
    """
    R = np.asarray(R, dtype=float)
    vl = np.abs(np.asarray(v_l, dtype=float))
    with np.errstate(divide="ignore"):
        out = np.pi * R / (2.0 * vl)
    return out if out.ndim else out[()]


def pad_area(R: ArrayLike) -> np.ndarray:
    """Contact area of a flat circular pad, ``pi R^2`` (pressure = force / area, 3.8)."""
    out = np.pi * np.asarray(R, dtype=float) ** 2
    return out if out.ndim else out[()]


def _velocity(omega_m, v_l, E, exact: bool):
    return mean_velocity(omega_m, v_l, E) if exact else mean_velocity_simple(omega_m, E)


def depth_per_pass(force: ArrayLike, v_l: ArrayLike, omega_m: ArrayLike, k_p: ArrayLike,
                   R: ArrayLike, E: ArrayLike, exact: bool = True) -> np.ndarray:
    """Depth removed per pass, averaged across the pad's path (Eq. 3.16 / 3.18).

    ``h = k_p p v pi R / (2 v_l)`` with ``p = force / (pi R^2)`` and ``v`` from
    Eq. 3.8 (``exact=True``, Eq. 3.16) or Eq. 3.17 (``exact=False``, Eq. 3.18).
    Infinite where ``v_l = 0`` and the force is positive.
    """
    p = np.asarray(force, dtype=float) / pad_area(R)
    hdot = removal_rate(k_p, p, _velocity(omega_m, v_l, E, exact))  # Eq. 3.9
    with np.errstate(invalid="ignore"):
        out = np.where(np.asarray(hdot) == 0.0, 0.0, hdot * mean_dwell_time(R, v_l))  # Eq. 3.16
    return out if out.ndim else out[()]


def force_for_depth(depth: ArrayLike, v_l: ArrayLike, omega_m: ArrayLike, k_p: ArrayLike,
                    R: ArrayLike, E: ArrayLike, exact: bool = True) -> np.ndarray:
    """Normal force for a depth per pass ``depth`` at path speed ``v_l`` (Eq. 3.19 x pad area).

    Eq. 3.19, ``p = 2 h v_l / (pi k_p v R)``, with ``v = E omega_m`` (``exact=False``)
    or, as the exact inverse of Eq. 3.16, ``v`` from Eq. 3.8 (``exact=True``);
    force = ``p * pi R^2``. Zero at ``v_l = 0``: a pad at rest removes material without
    bound, so no force keeps the depth per pass.
    """
    h = np.asarray(depth, dtype=float)
    vl = np.abs(np.asarray(v_l, dtype=float))
    R = np.asarray(R, dtype=float)
    v = _velocity(omega_m, vl, E, exact)
    kp = np.asarray(k_p, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        p = 2.0 * h * vl / (np.pi * kp * v * R)  # Eq. 3.19
    p = np.where(vl == 0.0, 0.0, p)
    out = p * pad_area(R)
    return out if out.ndim else out[()]
