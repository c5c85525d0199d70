"""The force laws behind one protocol: what the operator loop and ``simulate target`` call each tick.

A law turns the pad's state at the start of a tick into a force reference; after the tick the
loop tells it what the force loop actually did (``record``), which a law with memory (the
map-aware law of :mod:`robosand.depthmap.law`) books into its removal map. Constant force
(``trigger x full force``) and constant MRR (Eq. 3.19 x pad area at the rpm model's orbit
speed, :class:`~robosand.control.mrr.MrrLaw`) are memoryless. Every consumer builds its laws
here (or, for the map-aware law, with ``MapAwareLaw.from_config``), so a mode means the same
law everywhere.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

__all__ = ["MODES", "CONSTANT_MODES", "MODE_BUTTONS", "LawInput", "ForceLaw", "RateLimiter", "ConstantForceLaw", "ConstantMrrLaw",
           "mode_for_buttons"]

#: The force laws, by the name the CLI, the config and the run log use.
MODES = ("constant-force", "constant-mrr", "map-aware")

#: The laws without memory (no target map needed): the modes of ``simulate stroke``.
CONSTANT_MODES = MODES[:2]

#: The operator's buttons (2.2.2: an Xbox controller) that switch the law on the fly.
MODE_BUTTONS = {"x": "constant-force", "y": "constant-mrr", "a": "map-aware"}


def mode_for_buttons(pressed, mode: str, available=MODES) -> str:
    """The law after the buttons ``pressed`` this tick (``mode`` when none of them picks an available law)."""
    for button, m in MODE_BUTTONS.items():
        if button in pressed and m in available:
            return m
    return mode


@dataclass(slots=True)
class LawInput:
    """The pad's state at the start of a tick, as a law sees it (SI).

    ``x, y`` the pad centre on the part (m), ``vx, vy`` its velocity (m/s), ``v_l`` the linear
    speed along the surface (m/s), ``trigger`` the operator's trigger in [0, 1], ``force`` the
    measured normal force (N, finite and >= 0), ``omega`` the orbit speed now (rad/s: measured, or
    the stack's rpm model at ``force``), ``engaged`` whether the operator asks to sand.
    """

    t: float = 0.0
    dt: float = 0.01
    x: float = 0.0
    y: float = 0.0
    vx: float = 0.0
    vy: float = 0.0
    v_l: float = 0.0
    trigger: float = 1.0
    force: float = 0.0
    omega: float = 0.0
    engaged: bool = True


@runtime_checkable
class ForceLaw(Protocol):
    """A force law (see the module docstring)."""

    name: str

    def command(self, s: LawInput) -> float:
        """The force reference (N) for the coming tick; the supervisor clamps it further."""
        ...

    def record(self, s: LawInput, force: float, omega: float) -> None:
        """The force (N) and orbit speed (rad/s) the loop delivered over the tick that ``s`` began."""
        ...

    def follow_from(self, force: float) -> None:
        """First contact: the loop's force is ``force`` now (a law whose reference ran ahead in the air
        restarts from there)."""
        ...

    def reset(self) -> None:
        """Forget the run so far."""
        ...


class RateLimiter:
    """The reference moves no faster than ``rate`` N/s (and, when given, per-level rise and fall rates)."""

    __slots__ = ("rate", "prev")

    def __init__(self, rate: float = math.inf, start: float = 0.0):
        self.rate = float(rate)
        self.prev = float(start)

    def __call__(self, f: float, dt: float, up: float = math.inf, down: float = math.inf) -> float:
        """``f`` limited to ``prev +- rate dt`` (``up``/``down``: further caps of this step's rise/fall, N)."""
        step = self.rate * dt
        lo = self.prev - min(step, down)
        hi = self.prev + min(step, up)
        f = hi if f > hi else lo if f < lo else f
        self.prev = f
        return f

    def reset(self, start: float = 0.0) -> None:
        self.prev = float(start)


class _Memoryless:
    """record / follow_from / reset of a law that keeps nothing but its rate limiter."""

    name = ""

    def __init__(self, max_force: float, force_rate: float):
        self.max_force = float(max_force)
        self.limiter = RateLimiter(force_rate)

    def record(self, s: LawInput, force: float, omega: float) -> None:
        return None

    def follow_from(self, force: float) -> None:
        return None

    def reset(self) -> None:
        self.limiter.reset()

    def _finish(self, f: float, dt: float) -> float:
        f = 0.0 if not f > 0.0 else self.max_force if f > self.max_force else f
        return self.limiter(f, dt)


class ConstantForceLaw(_Memoryless):
    """Constant force: ``trigger x full_force`` (N), within ``[0, max_force]`` and the rate limit."""

    name = "constant-force"

    def __init__(self, full_force: float, *, max_force: float = math.inf, force_rate: float = math.inf):
        super().__init__(max_force, force_rate)
        self.full_force = float(full_force)

    def command(self, s: LawInput) -> float:
        return self._finish(s.trigger * self.full_force, s.dt)


class ConstantMrrLaw(_Memoryless):
    """Constant MRR: the force of Eq. 3.19 x pad area for ``trigger x full_depth`` per pass at ``v_l``,
    at the orbit speed the rpm model gives at that force (:class:`~robosand.control.mrr.MrrLaw`).

    An ``mrr`` that knows the part's shape (``at(depth, v_l, x, y, vx, vy)``, as
    :class:`~robosand.contact.mrr.SurfaceMrrLaw`) is asked where the pad is and where it moves: the
    contact-aware depth per pass (C.1) on a curved part."""

    name = "constant-mrr"

    def __init__(self, mrr, full_depth: float, *, max_force: float = math.inf, force_rate: float = math.inf):
        super().__init__(max_force, force_rate)
        self.mrr = mrr
        self._at = getattr(mrr, "at", None)
        self.full_depth = float(full_depth)

    def command(self, s: LawInput) -> float:
        if self._at is not None:
            return self._finish(self._at(s.trigger * self.full_depth, s.v_l, s.x, s.y, s.vx, s.vy), s.dt)
        return self._finish(self.mrr(s.trigger * self.full_depth, s.v_l), s.dt)
