"""The twin's random-orbit sander: orbit speed falling with force, not quite linearly (thesis 5.2).

``omega_m(f) = free_rpm - rpm_drop_per_n f - rpm_curvature f^2`` (rpm, config section
``[twin.sander]``; the stack fits the line of 5.2 to it), plus tachometer noise, occasional
large spikes, and readings pinned at 6e7 rpm at start-up (the artefacts that
thesis 4.3 and 5.2 clean with median filters). The intercept and slope are
illustrative (the thesis gives Fig. 5.4's fit only as a plot): they keep
omega_m above about 600 rad/s up to the trials' 6 lbf, as 3.7 reports. The small square term is the
motor's torque-speed curve bending: the twin is not in the stack's linear model class.
"""

from __future__ import annotations

import numpy as np

from ..config import RPM, Config


class SanderTwin:
    """Measured rpm of the twin's sander for a sequence of true forces."""

    def __init__(self, cfg: Config, rng: np.random.Generator):
        self.cfg = cfg
        s = cfg.twin.sander
        self.free_rpm, self.drop, self.curv = float(s.free_rpm), float(s.rpm_drop_per_n), float(s.rpm_curvature)
        self.rng = rng

    def true_omega(self, force) -> np.ndarray:
        """The physical orbit speed (rad/s), never below zero."""
        f = np.maximum(force, 0.0)
        return np.maximum((self.free_rpm - self.drop * f - self.curv * f * f) * RPM, 0.0)

    def omega(self, force) -> np.ndarray:
        """The true orbit speed as a cell's rpm model (``omega(force)``, as :class:`~robosand.rpm.RpmModel`)."""
        return self.true_omega(force)

    def true_omega1(self, force: float) -> float:
        """:meth:`true_omega` for one float (the twin backend's per-tick call)."""
        f = force if force > 0.0 else 0.0
        w = (self.free_rpm - self.drop * f - self.curv * f * f) * RPM
        return w if w > 0.0 else 0.0

    def measure_rpm(self, force, *, pinned_start: bool = True) -> np.ndarray:
        """Tachometer readings (rpm) for true forces: noise, spikes and start-up pins."""
        s = self.cfg.twin_sander
        f = np.asarray(force, dtype=float)
        rpm = self.true_omega(f) / RPM + s.rpm_noise * self.rng.standard_normal(f.shape)
        n = f.size
        spikes = self.rng.random(n) < s.spike_probability
        rpm = np.where(spikes, rpm * self.rng.uniform(0.0, 3.0, n), rpm)
        if pinned_start and n:
            k = int(self.rng.integers(0, s.max_pinned_start + 1))
            rpm[:k] = self.cfg.trials.rpm_pinned
        return rpm
