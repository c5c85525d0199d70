"""Keyboard input for a laptop without a controller (pygame key events).

==================  ==================================================
W A S D / arrows    path velocity command (``stick_x``, ``stick_y``: full scale)
Space (held)        trigger at the current level
[ and ]             trigger level down / up by 0.1 (starts at 0.5)
X / Y               mode buttons (``"x"``, ``"y"``)
Esc or B            E-stop (``"b"`` and ``"estop"``)
Enter / Q           start (``"start"``) / stop (``"back"`` and ``"stop"``)
==================  ==================================================

Opens a small window (so the keys have somewhere to go); closing it makes
``poll`` return ``connected=False``, the loop's input-disconnect fault.
Only keyboard and window events are taken from SDL's queue.
"""

from __future__ import annotations

from ..ports import TeleopInput
from . import DeviceError
from .gamepad import ALIASES

__all__ = ["Keyboard", "KEY_MAP"]

KEY_MAP = ("keys: W A S D / arrows move, Space (held) sands at the trigger level, [ ] level -/+ 0.1, "
           "X / Y mode, Enter arms, Q ends the run, Esc or B E-stop")
"""The key map in one line, printed when the keyboard input starts (the table above)."""


class Keyboard:
    """Keyboard as an :class:`~robosand.ports.InputDevice`.

    Parameters
    ----------
    window : bool
        Open a small pygame window to receive the keys (needed on a desktop).
    level : float
        Initial trigger level for Space.
    """

    def __init__(self, *, window: bool = True, level: float = 0.5):
        import os

        try:
            import pygame
        except ImportError as exc:  # pragma: no cover
            raise DeviceError(f"keyboard: pygame is not available ({exc})") from None
        self._pg = pg = pygame
        try:
            if not pg.display.get_init():
                pg.display.init()
            if window:
                pg.display.set_mode((360, 120))
                pg.display.set_caption("robosand teleop: WASD move, Space sand, Esc E-stop")
        except pg.error as exc:
            hint = "" if os.environ.get("SDL_VIDEODRIVER") else " (headless? set SDL_VIDEODRIVER=dummy)"
            raise DeviceError(f"keyboard: SDL cannot start ({exc}){hint}") from None
        self.level = min(max(float(level), 0.0), 1.0)
        self._down: set[int] = set()
        self._open = True
        k = pg
        self._x = {k.K_a: -1.0, k.K_LEFT: -1.0, k.K_d: 1.0, k.K_RIGHT: 1.0}
        self._y = {k.K_w: 1.0, k.K_UP: 1.0, k.K_s: -1.0, k.K_DOWN: -1.0}
        self._buttons = {k.K_x: "x", k.K_y: "y", k.K_ESCAPE: "b", k.K_b: "b", k.K_RETURN: "start",
                         k.K_KP_ENTER: "start", k.K_q: "back"}
        self._events = [k.KEYDOWN, k.KEYUP, k.QUIT, k.WINDOWCLOSE]

    def poll(self, t: float) -> TeleopInput:
        pg = self._pg
        for ev in pg.event.get(self._events, pump=True):
            if ev.type in (pg.QUIT, pg.WINDOWCLOSE):
                self._open = False
            elif ev.type == pg.KEYDOWN:
                self._down.add(ev.key)
                if ev.key == pg.K_RIGHTBRACKET:
                    self.level = min(1.0, round(self.level + 0.1, 6))
                elif ev.key == pg.K_LEFTBRACKET:
                    self.level = max(0.0, round(self.level - 0.1, 6))
            elif ev.type == pg.KEYUP:
                self._down.discard(ev.key)
        if not self._open:
            return TeleopInput(t, connected=False)
        x = sum(v for k, v in self._x.items() if k in self._down)
        y = sum(v for k, v in self._y.items() if k in self._down)
        x, y = max(-1.0, min(1.0, x)), max(-1.0, min(1.0, y))
        n = (x * x + y * y) ** 0.5
        if n > 1.0:  # diagonal: keep inside the unit disk like a stick
            x, y = x / n, y / n
        pressed = {name for k, name in self._buttons.items() if k in self._down}
        pressed |= {ALIASES[b] for b in pressed if b in ALIASES}
        trig = self.level if pg.K_SPACE in self._down else 0.0
        return TeleopInput(t, stick_x=x, stick_y=y, trigger=trig, buttons=frozenset(pressed), connected=True)

    def close(self) -> None:
        self._down.clear()
