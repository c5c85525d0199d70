"""The force dynamics seen by a force law, behind one small protocol.

A force law commands a reference ``f_ref`` every tick; the pad then presses with
the force the loop actually delivers and the sander orbits at the speed that
force allows. :class:`ForceLoop` is that interface: ``step(f_ref) -> (force,
omega_m)``, one call per tick. Two stand-ins live here until the digital twin's
closed force loop (FF + PI controller on the series-elastic plant, thesis 6.1,
Fig. 6.6) is plugged in through the same protocol:

* :class:`IdealForceLoop`: the force exactly as commanded, the orbit speed constant
  (``--ideal``);
* :class:`FirstOrderForceLoop`: an APPROXIMATION of a closed force loop's bandwidth
  as a first-order lag ``tau df/dt = f_ref - f`` (exact zero-order-hold
  discretization), with the orbit speed a function of the actual force (e.g. the
  linear rpm model of 5.2). The thesis's loop settles in about 0.25 s (6.1), i.e.
  ``tau`` = 0.25 s / 4. It has no overshoot, no integral action and no plant
  resonance: replace it with the real loop when that is available.
"""

from __future__ import annotations

import math
from typing import Callable, Protocol, runtime_checkable

__all__ = ["ForceLoop", "IdealForceLoop", "FirstOrderForceLoop"]


@runtime_checkable
class ForceLoop(Protocol):
    """Force dynamics stepped once per tick of the loop."""

    def reset(self) -> None:
        """Back to rest (pad off the surface)."""

    def step(self, f_ref: float) -> tuple[float, float]:
        """Apply ``f_ref`` (N) for one tick; returns (actual force N, orbit speed rad/s) over it."""


class IdealForceLoop:
    """Force exactly as commanded (never negative), orbit speed constant ``omega``."""

    tau = 0.0

    def __init__(self, omega: float):
        self.omega = float(omega)

    def reset(self) -> None:
        pass

    def step(self, f_ref: float) -> tuple[float, float]:
        return max(float(f_ref), 0.0), self.omega


class FirstOrderForceLoop:
    """First-order lag ``tau df/dt = f_ref - f`` sampled every ``dt``; ``omega = omega_fn(f)``.

    An approximation of a closed force loop's bandwidth, used only until the twin's
    closed loop is plugged in. The force returned is the force at the end of the
    tick (held over the next interval, like a sampled measurement).

    Parameters
    ----------
    tau : float
        Time constant (s); 0 gives the ideal loop with ``omega_fn``.
    omega_fn : callable
        Orbit speed (rad/s) at a force (N), e.g. ``RpmModel.omega``.
    dt : float
        Tick period (s).
    """

    def __init__(self, tau: float, omega_fn: Callable[[float], float], dt: float = 0.01):
        if not (tau >= 0 and math.isfinite(tau)):
            raise ValueError(f"tau must be >= 0, got {tau!r}")
        if not dt > 0:
            raise ValueError(f"dt must be positive, got {dt!r}")
        self.tau = float(tau)
        self.omega_fn = omega_fn
        self.dt = float(dt)
        self._a = math.exp(-self.dt / self.tau) if self.tau > 0 else 0.0
        self.f = 0.0

    def reset(self) -> None:
        self.f = 0.0

    def step(self, f_ref: float) -> tuple[float, float]:
        self.f = self._a * self.f + (1.0 - self._a) * float(f_ref)  # ZOH-exact first-order lag
        f = max(self.f, 0.0)
        return f, float(self.omega_fn(f))
