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


class TwinForceLoop:
    """The twin's closed force loop as a :class:`ForceLoop`: the blocks of Fig. 6.6.

    The FF + PI controller designed on the twin's plant (6.1, ``closedloop.twin_design``)
    steps the series-elastic plant (5.1) at the controller's rate (``controller.rate``,
    1 kHz) with F/T noise on the measured force; the orbit speed comes from the rpm model
    (5.2). One :meth:`step` is one tick of the law (``dt``): the reference ramps from the
    last tick's to the new one over its control steps (a first-order hold, so the
    controller's rate feed-forward sees the law's rate, not a step), and the force
    returned is the mean over them (what the pad removed with). With
    ``rate_feedforward`` (the default, as in the operator loop) the controller feeds
    forward through the plant's slow pole (``ForceController.tau_ff``). ``tau`` is the
    loop's equivalent first-order lag (a quarter of its settling time), for the law's
    lag compensation.
    """

    def __init__(self, cfg, dt: float = 0.01, seed: int = 0, rate_feedforward: bool = True):
        import numpy as np

        from ..closedloop import twin_design
        from ..twin.plant import SeaPlant
        from ..rpm import RpmModel

        if not dt > 0:
            raise ValueError(f"dt must be positive, got {dt!r}")
        design = twin_design(cfg)
        ctrl_dt = 1.0 / cfg.controller.rate
        self.substeps = max(1, int(round(dt / ctrl_dt)))
        ctrl_dt = dt / self.substeps
        self.dt = float(dt)
        self.controller = design.controller(ctrl_dt, d_min=cfg.controller.d_min, d_max=cfg.controller.d_max,
                                            tau_ff=design.slowest_time_constant if rate_feedforward else 0.0)
        self.plant = SeaPlant(cfg).discrete(ctrl_dt)
        self.rpm = RpmModel.from_config(cfg)
        self.tau = design.settling_time_s / 4.0
        self._sigma = cfg.plant.ft_noise
        self._rng = np.random.default_rng(seed)
        self._noise: list = []
        self.f = 0.0
        self._ref = 0.0

    def reset(self) -> None:
        self.controller.reset()
        self.plant.reset()
        self.f = 0.0
        self._ref = 0.0

    def step(self, f_ref: float) -> tuple[float, float]:
        if len(self._noise) < self.substeps:
            self._noise = (self._sigma * self._rng.standard_normal(4096)).tolist()
        ctrl, plant = self.controller, self.plant
        f = self.f
        acc = 0.0
        r0 = self._ref
        dr = (float(f_ref) - r0) / self.substeps
        self._ref = float(f_ref)
        for k in range(1, self.substeps + 1):
            d = ctrl.step(r0 + k * dr, f + self._noise.pop())
            y = plant.output(d)
            plant.update(d)
            if y < 0.0:  # one-sided contact: a pad pulled off the part has relaxed springs
                plant.reset()
                y = 0.0
            f = y
            acc += f
        self.f = f
        fm = acc / self.substeps
        return fm, float(self.rpm.omega(fm))
