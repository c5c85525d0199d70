"""The sander's orbit speed as a linear function of normal force (thesis 5.2, Fig. 5.4).

Fitted from a force/rpm log by :func:`robosand.identification.fit_rpm`, inverted by the MRR law
(:class:`robosand.control.MrrLaw`); the twin's sander builds its own from the twin's truth.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .units import RPM


@dataclass(frozen=True)
class RpmModel:
    """Linear orbit speed against normal force: ``rpm = intercept_rpm + slope_rpm_per_n * f``.

    The slope is negative for a sander that slows under load. This is the model
    that ``identify rpm`` fits (5.2) and that the MRR force law inverts (6.2).
    """

    intercept_rpm: float
    slope_rpm_per_n: float

    def rpm(self, force):
        """Orbit speed (rpm) at normal force ``force`` (N)."""
        return self.intercept_rpm + self.slope_rpm_per_n * np.asarray(force, dtype=float)

    def omega(self, force):
        """Orbit speed (rad/s) at normal force ``force`` (N)."""
        return self.rpm(force) * RPM
