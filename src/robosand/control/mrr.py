"""The MRR force law (thesis 3.8, 6.2): the force for a constant depth per pass at the model's rpm.

Eq. 3.19 x pad area with the simplified speed ``E omega_m`` (Eq. 3.17) is
``f = c / omega_m`` with ``c`` proportional to the depth per pass and to ``v_l``. The orbit
speed itself falls with the force (thesis 5.2): ``omega_m(f) = a + b f``. The consistent
force is the fixed point ``f (a + b f) = c``, a quadratic; the physical root is the one that
tends to ``c / a`` as ``b -> 0``, ``f = 2 c / (a + sqrt(a^2 + 4 b c))`` (no cancellation).
Without a real root (the sander would stall before the depth is reached) the force is
``f_max``. At ``v_l = 0``, ``c = 0`` and ``f = 0``: a pad at rest keeps no depth per pass.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..units import RPM
from ..model import force_for_depth


class MrrLaw:
    """Force reference for a depth per pass, at the orbit speed of an rpm model (Eqs. 3.19, 5.2).

    Parameters
    ----------
    rpm_model : RpmModel
        Linear rpm(f) (``intercept_rpm``, ``slope_rpm_per_n``).
    k_p, R, E : float
        Preston's constant, pad radius, orbit eccentricity (SI).
    f_max : float
        Ceiling of the force reference (N).
    """

    def __init__(self, rpm_model, k_p: float, R: float, E: float, f_max: float = math.inf):
        self.rpm_model = rpm_model
        self.k_p, self.R, self.E = float(k_p), float(R), float(E)
        self.f_max = float(f_max)
        # Eq. 3.19 x area with v = E omega (exact=False) is linear in depth * v_l / omega:
        # its value at unit depth, unit speed and 1 rad/s is the law's one constant.
        self._unit = float(force_for_depth(1.0, 1.0, 1.0, self.k_p, self.R, self.E, exact=False))
        self._a = float(rpm_model.intercept_rpm) * RPM
        self._b = float(rpm_model.slope_rpm_per_n) * RPM

    def __call__(self, depth: float, v_l: float) -> float:
        """Scalar force (N) for ``depth`` (m per pass) at path speed ``v_l`` (m/s); plain floats."""
        c = self._unit * depth * abs(v_l)
        if c <= 0.0:
            return 0.0
        a, b = self._a, self._b
        disc = a * a + 4.0 * b * c
        if disc < 0.0 or a + math.sqrt(disc) <= 0.0:
            return self.f_max
        f = 2.0 * c / (a + math.sqrt(disc))
        return f if f < self.f_max else self.f_max

    def force(self, depth, v_l) -> np.ndarray:
        """Vectorized :meth:`__call__` (numpy broadcasting)."""
        c = self._unit * np.asarray(depth, dtype=float) * np.abs(np.asarray(v_l, dtype=float))
        a, b = self._a, self._b
        disc = a * a + 4.0 * b * c
        root = np.sqrt(np.maximum(disc, 0.0))
        den = a + root
        ok = (disc >= 0.0) & (den > 0.0)
        with np.errstate(divide="ignore", invalid="ignore"):
            f = np.where(ok, 2.0 * c / np.where(ok, den, 1.0), self.f_max)
        f = np.where(c <= 0.0, 0.0, np.minimum(f, self.f_max))
        return f if f.ndim else f[()]

    def omega(self, force) -> np.ndarray:
        """Orbit speed (rad/s) the rpm model gives at ``force``."""
        return self.rpm_model.omega(force)


def _params(cfg_or_params: Any) -> tuple[float, float, float]:
    if hasattr(cfg_or_params, "sander") and hasattr(cfg_or_params, "material"):
        return cfg_or_params.material.k_p, cfg_or_params.sander.pad_radius, cfg_or_params.sander.eccentricity
    if isinstance(cfg_or_params, dict):
        return cfg_or_params["k_p"], cfg_or_params["R"], cfg_or_params["E"]
    k_p, R, E = cfg_or_params
    return k_p, R, E


def mrr_force(depth, v_l, rpm_model, cfg_or_params, f_max: float = math.inf):
    """Force reference (N) for a constant depth per pass ``depth`` at path speed ``v_l`` (thesis 6.2).

    Eq. 3.19 x pad area at ``omega_m = rpm_model(f)``, solved in closed form, clamped to
    ``[0, f_max]``. ``cfg_or_params`` is a :class:`~robosand.config.Config` or ``(k_p, R, E)``
    (or a dict with those keys). Scalars in, float out; arrays in, array out.
    """
    law = MrrLaw(rpm_model, *_params(cfg_or_params), f_max=f_max)
    if np.ndim(depth) == 0 and np.ndim(v_l) == 0:
        return law(float(depth), float(v_l))
    return law.force(depth, v_l)
