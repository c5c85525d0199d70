"""The force dynamics seen by a force law, behind one small protocol.

A force law commands a reference ``f_ref`` every tick; the pad then presses with
the force the loop actually delivers and the sander orbits at the speed that
force allows. :class:`ForceLoop` is that interface: ``step(f_ref) -> (force,
omega_m)``, one call per tick. Three loops implement it:

* :class:`IdealForceLoop`: the force exactly as commanded, the orbit speed constant
  (``--ideal``);
* :class:`ClosedForceLoop`: a closed force loop (FF + PI controller on a cell's
  series-elastic plant, thesis 6.1, Fig. 6.6), stepping the one-sided contact of
  :mod:`robosand.lti` that the twin backend and the closed-loop simulation step too;
  :meth:`ClosedForceLoop.from_knowledge` is the stack's model of its own loop;
* :class:`FirstOrderForceLoop`: an APPROXIMATION of a closed force loop's bandwidth
  as a first-order lag ``tau df/dt = f_ref - f`` (exact zero-order-hold
  discretization), with the orbit speed a function of the actual force (e.g. the
  linear rpm model of 5.2): no overshoot, no integral action, no plant resonance,
  no saturation; a loop of another shape for the tests.

A force law needs to know what the loop can follow: :func:`measure_response`
steps a copy of any loop through a full step up, a full step down and a ramp and
returns its :class:`LoopResponse` (ramp lag, and the fastest rise and fall at each
force level). On the default loop the rates are set by the push-depth limits acting
through the plant's slow pole (about ``(K d_max - f) / tau_1`` up and
``(f - K d_min) / tau_1`` down), far below what the loop's small-signal settling
time suggests.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from typing import Callable, Protocol, runtime_checkable

import numpy as np

__all__ = ["ForceLoop", "IdealForceLoop", "FirstOrderForceLoop", "ClosedForceLoop", "LoopResponse", "measure_response"]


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

    An approximation of a closed force loop's bandwidth (:class:`ClosedForceLoop` is a
    closed loop itself). The force returned is the force at the end of the tick (held
    over the next interval, like a sampled measurement).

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


class ClosedForceLoop:
    """A closed force loop as a :class:`ForceLoop`: the blocks of Fig. 6.6.

    A FF + PI controller (6.1, a :class:`~robosand.control.design.Design`) steps a cell's
    series-elastic contact (5.1, :class:`~robosand.closedloop.CellModel`: one-sided, the pad
    cannot pull) at the controller's rate (``controller.rate``, 1 kHz) with the cell's F/T noise
    on the measured force; the orbit speed comes from the cell's rpm line (5.2).
    :meth:`from_knowledge` is the stack's model of its own loop (the profile's plant,
    controller and rpm model, or the thesis's values, and the stack's F/T noise figure):
    what the map-aware law measures. One :meth:`step` is one tick of the law (``dt``): the
    reference ramps from the last tick's to the new one over its control steps (a first-order
    hold, so the controller's rate feed-forward sees the law's rate, not a step), and the force
    returned is the mean over them (what the pad removed with). With ``rate_feedforward`` (the
    default, as in the operator loop) the controller feeds forward through the designed-on
    plant's slow pole (``ForceController.tau_ff``). What the loop can follow (ramp lag, rise
    and fall rates) is measured by :func:`measure_response`.
    """

    def __init__(self, cfg, design, cell, dt: float = 0.01, seed: int = 0, rate_feedforward: bool = True):
        import numpy as np

        if not dt > 0:
            raise ValueError(f"dt must be positive, got {dt!r}")
        ctrl_dt = 1.0 / cfg.controller.rate
        self.substeps = max(1, int(round(dt / ctrl_dt)))
        ctrl_dt = dt / self.substeps
        self.dt = float(dt)
        self.design, self.cell = design, cell
        self.controller = design.controller(ctrl_dt, d_min=cfg.controller.d_min, d_max=cfg.controller.d_max,
                                            tau_ff=design.slowest_time_constant if rate_feedforward else 0.0)
        self.contact = cell.contact(ctrl_dt)  # the arm on the part (5.1)
        self.rpm = cell.rpm
        self._sigma = cell.ft_noise
        self._rng = np.random.default_rng(seed)
        self._noise: list = []
        self._left = 0
        self._ref = 0.0
        self._ramp = [(k + 1) / self.substeps for k in range(self.substeps)]

    @classmethod
    def from_knowledge(cls, cfg, know=None, dt: float = 0.01, seed: int = 0,
                       rate_feedforward: bool = True) -> "ClosedForceLoop":
        """The stack's model of its loop: ``know`` (a :class:`~robosand.profile.CellKnowledge`; default
        the thesis's values) for the plant, the controller and the rpm model."""
        from ..closedloop import _know, knowledge_cell, knowledge_design

        know = _know(cfg, know)
        return cls(cfg, knowledge_design(know, cfg), knowledge_cell(know, cfg), dt, seed, rate_feedforward)

    @property
    def f(self) -> float:
        """The force (N) at the end of the last tick."""
        return self.contact.force

    def reset(self) -> None:
        self.controller.reset()
        self.contact.reset()
        self._ref = 0.0

    def step(self, f_ref: float) -> tuple[float, float]:
        n = self.substeps
        if self._left < n:
            self._noise = (self._sigma * self._rng.standard_normal(4096)).tolist()
            self._left = len(self._noise)
        i = self._left
        self._left = i - n
        r0 = self._ref
        dr = float(f_ref) - r0
        self._ref = float(f_ref)
        # the reference ramps over the control steps (a first-order hold); the force returned is the mean
        # of the forces held over them (what the pad removed with)
        f, _, _ = self.contact.drive(self.controller.step, [r0 + s * dr for s in self._ramp],
                                     self._noise[i - n:i][::-1])
        fm = sum(f) / n
        return fm, float(self.rpm.omega(fm))

@dataclass(frozen=True)
class LoopResponse:
    """What a force loop can follow, measured on a copy of it (:func:`measure_response`).

    ``lag``: the delay (s) of the actual force behind a ramp reference. ``levels``
    (N, ascending) with ``rise`` and ``fall`` (N/s, positive): the fastest the actual
    force rises through / falls through each level for a full-range step of the
    reference (``inf`` where the loop follows a step within one tick).
    """

    lag: float
    levels: np.ndarray
    rise: np.ndarray
    fall: np.ndarray

    def __post_init__(self):
        if np.isfinite(self.fall).all():  # time from the top level down to each level, fastest fall
            inv = 1.0 / np.maximum(self.fall, 1e-9)
            seg = 0.5 * (inv[1:] + inv[:-1]) * np.diff(self.levels)
            t = np.concatenate(([0.0], np.cumsum(seg[::-1])))[::-1]
        else:
            t = np.zeros(self.levels.size)
        object.__setattr__(self, "_tf", t)

    @property
    def limited(self) -> bool:
        """True if the loop cannot follow a full step within a tick somewhere."""
        return bool(np.isfinite(self.rise).all() and np.isfinite(self.fall).all())

    def rise_rate(self, f):
        return np.interp(f, self.levels, self.rise)

    def fall_rate(self, f):
        return np.interp(f, self.levels, self.fall)

    def fall_time(self, f):
        """Time (s) the fastest fall takes from the top level down to ``f`` (0 at the top)."""
        return np.interp(f, self.levels, self._tf)

    def fall_level(self, t):
        """The level (N) the fastest fall from the top reaches after ``t`` s (the top for t <= 0)."""
        return np.interp(-np.asarray(t, dtype=float), -self._tf, self.levels)


def ideal_response(f_max: float) -> LoopResponse:
    """The response of a loop that follows any reference at once."""
    lv = np.array([0.0, float(f_max)])
    return LoopResponse(0.0, lv, np.full(2, math.inf), np.full(2, math.inf))


def measure_response(loop: ForceLoop, f_max: float, dt: float, *, settle: float = 6.0,
                     levels: int = 64) -> LoopResponse:
    """Step a deep copy of ``loop`` (ticks of ``dt``) and measure its :class:`LoopResponse`.

    A step from rest to ``f_max`` and back (each held ``settle`` s or until within
    0.1 % of the end) gives the fastest rise and fall through each level (the largest
    rate seen at or above a level for the rise, at or below it for the fall, so the
    first ticks' lag is not read as a slew limit); a ramp over the middle half of the
    range at a quarter of the slowest rate gives the lag. A rate above ``f_max / dt``
    (a step followed within one tick) counts as unlimited.
    """
    if not (f_max > 0 and dt > 0):
        raise ValueError(f"need f_max > 0 and dt > 0, got {f_max!r}, {dt!r}")
    L = copy.deepcopy(loop)

    def run(f0, f1):
        L.reset()
        for _ in range(int(round(settle / dt))):
            f, _ = L.step(f0)
        out = [f]
        for _ in range(int(round(settle / dt))):
            f, _ = L.step(f1)
            out.append(f)
            if abs(f - f1) <= 1e-3 * f_max:
                break
        return np.clip(np.asarray(out), 0.0, f_max)

    up = np.maximum.accumulate(run(0.0, f_max))
    down = np.minimum.accumulate(run(f_max, 0.0))
    lv = np.linspace(0.0, f_max, levels)
    unlimited = f_max / dt * (1.0 - 1e-9)

    def rates(curve, rising):
        r = np.abs(np.diff(curve)) / dt
        mid = 0.5 * (curve[1:] + curve[:-1])
        out = np.zeros(lv.size)
        for i, level in enumerate(lv):
            sel = mid >= level if rising else mid <= level
            out[i] = r[sel].max() if np.any(sel) else (r.max() if r.size else math.inf)
        out[out >= unlimited] = math.inf
        if rising:
            out[-1] = out[-2] if lv.size > 1 else out[-1]
        else:
            out[0] = out[1] if lv.size > 1 else out[0]
        return np.maximum(out, 1e-6)

    rise, fall = rates(up, True), rates(down, False)
    if not (np.isfinite(rise).all() and np.isfinite(fall).all()):
        return LoopResponse(0.0, lv, np.full(lv.size, math.inf), np.full(lv.size, math.inf))
    rate = 0.25 * float(min(rise.min(), fall.min()))
    n = max(2, int(round(0.5 * f_max / rate / dt)))
    ramp = 0.25 * f_max + rate * dt * np.arange(n)
    L.reset()
    for _ in range(int(round(settle / dt))):
        L.step(ramp[0])
    got = np.array([L.step(r)[0] for r in ramp])
    half = n // 2
    lag = float(np.mean(ramp[half:] - got[half:])) / rate
    return LoopResponse(max(lag, 0.0), lv, rise, fall)
