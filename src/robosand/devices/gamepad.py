"""The operator's Xbox controller through SDL's game-controller API (pygame 2).

Thesis 2, 2.2.2: the operator sets the sander's path velocity with a wireless
Xbox controller. SDL's game-controller layer maps any supported pad to the
Xbox layout, so this driver reads names, not raw axis numbers:

==================  =====================================================
left stick          path velocity command (``stick_x``, ``stick_y``; up = +y)
right trigger       force or depth command (``trigger`` in [0, 1])
X / Y               mode buttons (``"x"``, ``"y"``: e.g. constant force / constant MRR)
B                   E-stop (``"b"`` and ``"estop"``)
Start / Back        start and stop (``"start"``; ``"back"`` and ``"stop"``)
A, LB, RB, ...      passed through by name (``"a"``, ``"lb"``, ``"rb"``, ``"guide"``, d-pad ``"up"``...)
==================  =====================================================

The sticks have a radial deadband (rescaled so that the output still reaches
1), the trigger a small one. Hot-plug: a controller that is plugged in is
opened on the next :meth:`Gamepad.poll`; one that is unplugged makes
``poll`` return ``TeleopInput(connected=False)`` -- the loop's
input-disconnect fault -- until a controller comes back.

pygame is imported lazily; only the SDL video (events) and game-controller
subsystems are started, and ``poll`` takes only controller events from SDL's
queue, so a keyboard device or a window can share it.
"""

from __future__ import annotations

import math

from ..config import DevicesConfig
from ..ports import TeleopInput
from . import DeviceError

__all__ = ["Gamepad", "radial_deadband", "trigger_deadband", "ALIASES"]

# Semantic names added to the raw button names (see the table above).
ALIASES = {"b": "estop", "back": "stop"}


def radial_deadband(x: float, y: float, deadband: float) -> tuple[float, float]:
    """A scaled radial deadband: 0 inside ``deadband``, then linear to 1 at the rim (clipped to the unit disk)."""
    r = math.hypot(x, y)
    if r <= deadband or r == 0.0:
        return 0.0, 0.0
    s = min((r - deadband) / (1.0 - deadband), 1.0) / r
    return x * s, y * s


def trigger_deadband(v: float, deadband: float) -> float:
    """A trigger value in [0, 1] with a deadband at rest, rescaled to reach 1."""
    if v <= deadband:
        return 0.0
    return min((v - deadband) / (1.0 - deadband), 1.0)


class _QuietStderr:
    """SDL's own warnings (e.g. about XDG_RUNTIME_DIR) go to file descriptor 2 from C: silence it while
    SDL starts, so the user's terminal shows robosand's messages only."""

    def __enter__(self):
        import os
        import sys

        try:
            sys.stderr.flush()
            self._saved = os.dup(2)
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, 2)
            os.close(devnull)
        except OSError:  # no fd 2 to redirect (embedded): leave it
            self._saved = None
        return self

    def __exit__(self, *exc):
        import os

        if self._saved is not None:
            os.dup2(self._saved, 2)
            os.close(self._saved)


def _init_sdl():
    import os

    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
    try:
        with _QuietStderr():
            import pygame
            import pygame._sdl2.controller as gc
    except ImportError as exc:  # pragma: no cover - pygame is a dependency
        raise DeviceError(f"gamepad: pygame is not available ({exc})") from None
    try:
        with _QuietStderr():
            if not pygame.display.get_init():
                pygame.display.init()  # SDL's event queue lives in the video subsystem
            gc.init()
    except pygame.error as exc:
        hint = "" if os.environ.get("SDL_VIDEODRIVER") else " (headless? set SDL_VIDEODRIVER=dummy)"
        raise DeviceError(f"gamepad: SDL cannot start ({exc}){hint}") from None
    return pygame, gc


class Gamepad:
    """An Xbox-layout controller; implements :class:`~robosand.ports.InputDevice`.

    Parameters
    ----------
    index : int, optional
        SDL device index to open; default the first game controller (or the first plugged in later).
    deadband : float
        Radial deadband of the left stick, fraction of full scale (default ``devices.stick_deadband``).
    trigger_deadband : float
        Deadband of the right trigger (default ``devices.trigger_deadband``).

    :meth:`from_config` takes both from a configuration's ``[devices]`` section.
    """

    @classmethod
    def from_config(cls, cfg, index: int | None = None) -> "Gamepad":
        """A gamepad with the deadbands of ``cfg.devices`` (``stick_deadband``, ``trigger_deadband``)."""
        return cls(index, deadband=cfg.devices.stick_deadband, trigger_deadband=cfg.devices.trigger_deadband)

    @classmethod
    def for_operator(cls, cfg=None, *, say=None) -> "Gamepad":
        """The operator's controller for a run: none connected is a :class:`DeviceError` (exit 1,
        ``no game controller found``, at once); a connected one says ``press Start to arm``."""
        pad = cls.from_config(cfg) if cfg is not None else cls()
        if not pad.connected:
            pad.close()
            raise DeviceError("gamepad: no game controller found (connect an Xbox-layout controller, or use "
                              "--input keyboard or --input script:stroke)")
        if say is not None:
            say(f"gamepad: {pad.name} connected; press Start to arm (X / Y / A: constant force / constant MRR / "
                "map-aware, right trigger: force, B: E-stop, Back: end the run)")
        return pad

    @classmethod
    def wait_for_controller(cls, cfg=None, *, say=None, poll_s: float = 0.1, timeout: float | None = None) -> bool:
        """Wait until SDL sees a game controller (``teleop --wait-input``); True once one is connected.

        None connected: ``say`` gets ``waiting for a game controller... (Ctrl-C to give up)`` once, then
        SDL's event queue is pumped every ``poll_s`` seconds, so a controller plugged in later is seen
        through SDL's hot-plug events (Ctrl-C raises KeyboardInterrupt: the CLI's exit 130). The
        controller found is released again; :meth:`for_operator` opens it for the run. ``timeout``
        (s; default: forever) returns False when it passes.
        """
        import time

        pad = cls.from_config(cfg) if cfg is not None else cls()
        try:
            if pad.connected:
                return True
            if say is not None:
                say("waiting for a game controller... (connect an Xbox-layout controller; Ctrl-C to give up)")
            t_end = None if timeout is None else time.monotonic() + float(timeout)
            while not pad.connected:
                if t_end is not None and time.monotonic() >= t_end:
                    return False
                time.sleep(poll_s)
                pad._handle_events()
            return True
        finally:
            pad.close()

    def __init__(self, index: int | None = None, *, deadband: float = DevicesConfig.stick_deadband,
                 trigger_deadband: float = DevicesConfig.trigger_deadband):
        if not 0 <= deadband < 1 or not 0 <= trigger_deadband < 1:
            raise DeviceError("gamepad: deadbands must be in [0, 1)")
        self.deadband = float(deadband)
        self.trigger_db = float(trigger_deadband)
        self._pg, self._gc = _init_sdl()
        pg = self._pg
        self._buttons = {pg.CONTROLLER_BUTTON_A: "a", pg.CONTROLLER_BUTTON_B: "b", pg.CONTROLLER_BUTTON_X: "x",
                         pg.CONTROLLER_BUTTON_Y: "y", pg.CONTROLLER_BUTTON_BACK: "back",
                         pg.CONTROLLER_BUTTON_GUIDE: "guide", pg.CONTROLLER_BUTTON_START: "start",
                         pg.CONTROLLER_BUTTON_LEFTSTICK: "ls", pg.CONTROLLER_BUTTON_RIGHTSTICK: "rs",
                         pg.CONTROLLER_BUTTON_LEFTSHOULDER: "lb", pg.CONTROLLER_BUTTON_RIGHTSHOULDER: "rb",
                         pg.CONTROLLER_BUTTON_DPAD_UP: "up", pg.CONTROLLER_BUTTON_DPAD_DOWN: "down",
                         pg.CONTROLLER_BUTTON_DPAD_LEFT: "left", pg.CONTROLLER_BUTTON_DPAD_RIGHT: "right"}
        self._events = [pg.CONTROLLERDEVICEADDED, pg.CONTROLLERDEVICEREMOVED]
        self._ctrl = None
        self._instance = None
        self.name: str | None = None
        self.disconnects = 0
        if index is not None:
            if not 0 <= index < self._gc.get_count() or not self._gc.is_controller(index):
                raise DeviceError(f"gamepad: no game controller at index {index}")
            self._open(index)
        else:
            for i in range(self._gc.get_count()):
                if self._gc.is_controller(i):
                    self._open(i)
                    break

    def _open(self, index: int) -> None:
        c = self._gc.Controller(index)
        self._ctrl = c
        self._instance = c.as_joystick().get_instance_id()
        self.name = c.name

    @property
    def connected(self) -> bool:
        return self._ctrl is not None

    def _handle_events(self) -> None:
        for ev in self._pg.event.get(self._events, pump=True):
            if ev.type == self._pg.CONTROLLERDEVICEREMOVED:
                if self._ctrl is not None and ev.instance_id == self._instance:
                    self._drop()
            elif ev.type == self._pg.CONTROLLERDEVICEADDED and self._ctrl is None:
                try:
                    self._open(ev.device_index)
                except self._pg.error:
                    pass  # gone again before we could open it

    def _drop(self) -> None:
        try:
            self._ctrl.quit()
        except Exception:
            pass
        self._ctrl = None
        self._instance = None
        self.disconnects += 1

    def poll(self, t: float) -> TeleopInput:
        """The controller's state now, normalized; ``connected=False`` without a controller."""
        self._handle_events()
        c = self._ctrl
        if c is None:
            return TeleopInput(t, connected=False)
        try:
            if not c.attached():
                self._drop()
                return TeleopInput(t, connected=False)
            pg = self._pg
            lx = c.get_axis(pg.CONTROLLER_AXIS_LEFTX) / 32767.0
            ly = -c.get_axis(pg.CONTROLLER_AXIS_LEFTY) / 32767.0  # SDL's y points down; up is +y
            rt = c.get_axis(pg.CONTROLLER_AXIS_TRIGGERRIGHT) / 32767.0
            pressed = {name for b, name in self._buttons.items() if c.get_button(b)}
        except self._pg.error:
            self._drop()
            return TeleopInput(t, connected=False)
        x, y = radial_deadband(max(-1.0, min(1.0, lx)), max(-1.0, min(1.0, ly)), self.deadband)
        pressed |= {ALIASES[b] for b in pressed if b in ALIASES}
        return TeleopInput(t, stick_x=x, stick_y=y, trigger=trigger_deadband(max(0.0, min(1.0, rt)), self.trigger_db),
                           buttons=frozenset(pressed), connected=True)

    def close(self) -> None:
        """Release the controller (SDL stays up for other users)."""
        if self._ctrl is not None:
            try:
                self._ctrl.quit()
            except Exception:
                pass
        self._ctrl = None
