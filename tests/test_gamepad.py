"""The gamepad and keyboard drivers through SDL's real input path, without hardware.

SDL virtual joysticks (SDL_JoystickAttachVirtual, through ctypes on the SDL
library that pygame bundles) of type game controller get SDL's Xbox mapping;
setting their axes and buttons produces the same SDL events a USB pad does.
"""

from __future__ import annotations

import ctypes
import glob
import os

import pytest

pygame = pytest.importorskip("pygame")

from robosand.devices.gamepad import Gamepad, radial_deadband, trigger_deadband  # noqa: E402
from robosand.devices.keyboard import Keyboard  # noqa: E402
from robosand.ports import InputDevice  # noqa: E402

SDL_JOYSTICK_TYPE_GAMECONTROLLER = 1
# SDL_GameControllerAxis / SDL_GameControllerButton order (the virtual pad's mapping follows it)
LEFTX, LEFTY, RIGHTX, RIGHTY, TRIGGERLEFT, TRIGGERRIGHT = range(6)
A, B, X, Y, BACK, GUIDE, START = range(7)


def _sdl():
    base = os.path.dirname(pygame.__file__)
    cands = glob.glob(os.path.join(base, "..", "pygame.libs", "libSDL2-2*.so*")) + \
        glob.glob(os.path.join(base, ".dylibs", "libSDL2*.dylib")) + glob.glob(os.path.join(base, "SDL2.dll"))
    if not cands:
        pytest.skip("pygame's bundled SDL library not found")
    lib = ctypes.CDLL(cands[0])
    lib.SDL_JoystickAttachVirtual.argtypes = [ctypes.c_int] * 4
    lib.SDL_JoystickDetachVirtual.argtypes = [ctypes.c_int]
    lib.SDL_JoystickOpen.argtypes = [ctypes.c_int]
    lib.SDL_JoystickOpen.restype = ctypes.c_void_p
    lib.SDL_JoystickClose.argtypes = [ctypes.c_void_p]
    lib.SDL_JoystickSetVirtualAxis.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_int16]
    lib.SDL_JoystickSetVirtualButton.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_uint8]
    lib.SDL_JoystickInstanceID.argtypes = [ctypes.c_void_p]
    lib.SDL_JoystickGetDeviceInstanceID.argtypes = [ctypes.c_int]
    lib.SDL_NumJoysticks.restype = ctypes.c_int
    lib.SDL_GetError.restype = ctypes.c_char_p
    return lib


class VirtualPad:
    """An SDL virtual game controller (Xbox layout: 6 axes, 15 buttons)."""

    def __init__(self, sdl):
        self.sdl = sdl
        idx = sdl.SDL_JoystickAttachVirtual(SDL_JOYSTICK_TYPE_GAMECONTROLLER, 6, 15, 0)
        if idx < 0:
            pytest.skip(f"SDL virtual joystick unavailable: {sdl.SDL_GetError()}")
        self.js = sdl.SDL_JoystickOpen(idx)
        self.instance = sdl.SDL_JoystickInstanceID(self.js)
        self.attached = True

    def axis(self, a, v):
        assert self.sdl.SDL_JoystickSetVirtualAxis(self.js, a, int(v)) == 0

    def button(self, b, down=True):
        assert self.sdl.SDL_JoystickSetVirtualButton(self.js, b, 1 if down else 0) == 0

    def detach(self):
        if self.attached:
            # the device index of our instance, as SDL counts now
            for i in range(self.sdl.SDL_NumJoysticks()):
                if self.sdl.SDL_JoystickGetDeviceInstanceID(i) == self.instance:
                    self.sdl.SDL_JoystickClose(self.js)
                    assert self.sdl.SDL_JoystickDetachVirtual(i) == 0
                    break
            self.attached = False


@pytest.fixture
def sdl():
    import pygame._sdl2.controller as gc

    pygame.display.init()
    gc.init()
    lib = _sdl()
    yield lib
    pygame.event.clear()


def test_deadbands():
    assert radial_deadband(0.1, 0.05, 0.12) == (0.0, 0.0)
    x, y = radial_deadband(1.0, 0.0, 0.12)
    assert (x, y) == (1.0, 0.0)
    x, y = radial_deadband(0.56, 0.0, 0.12)  # halfway between the deadband and the rim
    assert x == pytest.approx(0.5)
    x, y = radial_deadband(1.0, 1.0, 0.12)  # a square pad's corner stays on the unit disk
    assert x * x + y * y == pytest.approx(1.0)
    assert trigger_deadband(0.02, 0.03) == 0.0 and trigger_deadband(1.0, 0.03) == 1.0


def test_virtual_pad_sticks_trigger_buttons_and_unplug(sdl):
    pad = VirtualPad(sdl)
    try:
        gp = Gamepad(deadband=0.12, trigger_deadband=0.03)
        assert isinstance(gp, InputDevice)
        inp = gp.poll(0.0)
        assert inp.connected and inp.stick_x == 0.0 and inp.trigger == 0.0 and inp.buttons == frozenset()
        pad.axis(LEFTX, 32767)
        pad.axis(LEFTY, -32767)  # stick pushed up: SDL reports negative y
        pad.axis(TRIGGERRIGHT, 0)  # a virtual axis spans -32768..32767; SDL maps it to a half-pulled trigger
        pad.button(B)
        pad.button(X)
        inp = gp.poll(0.01)
        assert inp.t == 0.01
        # full deflection on both axes: clipped to the unit disk, up = +y
        assert inp.stick_x == pytest.approx(2 ** -0.5, abs=1e-3)
        assert inp.stick_y == pytest.approx(2 ** -0.5, abs=1e-3)
        assert inp.trigger == pytest.approx((16384 / 32767 - 0.03) / 0.97, abs=2e-3)
        assert inp.buttons == frozenset({"b", "estop", "x"})
        pad.axis(LEFTX, 2000)  # inside the deadband
        pad.axis(LEFTY, 0)
        pad.button(B, False)
        pad.button(X, False)
        pad.button(BACK)
        inp = gp.poll(0.02)
        assert inp.stick_x == 0.0 and inp.buttons == frozenset({"back", "stop"})
        # unplugging the pad is the loop's input-disconnect fault
        pad.detach()
        inp = gp.poll(0.03)
        assert inp.connected is False and gp.disconnects == 1
        assert gp.poll(0.04).connected is False
        # hot-plug: a new pad is picked up on the next poll
        pad2 = VirtualPad(sdl)
        try:
            pad2.button(START)
            inp = gp.poll(0.05)
            if inp.connected and "start" not in inp.buttons:
                inp = gp.poll(0.06)  # the state arrives with the next SDL update
            assert inp.connected and "start" in inp.buttons
        finally:
            pad2.detach()
        gp.close()
    finally:
        pad.detach()


def test_no_controller_is_disconnected(sdl):
    gp = Gamepad()
    assert gp.poll(1.0).connected is False
    gp.close()


def test_keyboard_with_posted_events(sdl):
    kb = Keyboard(window=True)
    assert isinstance(kb, InputDevice)
    post = lambda t, k: pygame.event.post(pygame.event.Event(t, key=k, mod=0, unicode="", scancode=0))  # noqa: E731
    post(pygame.KEYDOWN, pygame.K_w)
    post(pygame.KEYDOWN, pygame.K_d)
    post(pygame.KEYDOWN, pygame.K_SPACE)
    post(pygame.KEYDOWN, pygame.K_RIGHTBRACKET)  # level 0.5 -> 0.6
    inp = kb.poll(0.0)
    assert inp.stick_x == pytest.approx(2 ** -0.5) and inp.stick_y == pytest.approx(2 ** -0.5)
    assert inp.trigger == pytest.approx(0.6)
    post(pygame.KEYUP, pygame.K_w)
    post(pygame.KEYUP, pygame.K_SPACE)
    post(pygame.KEYDOWN, pygame.K_ESCAPE)
    inp = kb.poll(0.1)
    assert (inp.stick_x, inp.stick_y, inp.trigger) == (1.0, 0.0, 0.0)
    assert "estop" in inp.buttons and inp.connected
    pygame.event.post(pygame.event.Event(pygame.QUIT))
    assert kb.poll(0.2).connected is False
    kb.close()


def test_gamepad_input_with_no_controller_says_so(tmp_path):
    """`teleop --input gamepad --json` with no controller: exit 1 with "no game controller found" at once,
    nothing on stdout (no library banner), and none of SDL's own warnings on stderr."""
    import os
    import subprocess
    import sys
    import time

    env = dict(os.environ, SDL_VIDEODRIVER="dummy", SDL_AUDIODRIVER="dummy")
    env.pop("PYGAME_HIDE_SUPPORT_PROMPT", None)
    env.pop("XDG_RUNTIME_DIR", None)  # SDL warns about it on stderr when unset
    t0 = time.perf_counter()
    out = subprocess.run([sys.executable, "-m", "robosand.cli", "teleop", "--input", "gamepad", "--fast",
                          "--duration", "1", "--json"], capture_output=True, text=True, env=env, timeout=120)
    assert out.returncode == 1, out.stderr
    assert "no game controller found" in out.stderr and out.stdout == ""
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "XDG_RUNTIME_DIR" not in out.stderr and "pygame" not in out.stderr.lower()
    # the answer comes at once, before any run (the twin's build and a 1 s run take longer on this machine)
    assert time.perf_counter() - t0 < 60.0


def test_keyboard_key_map_names_every_key_of_the_table():
    # the one-line key map printed at start names each key of the module's table
    import robosand.devices.keyboard as K

    for key in ("W A S D", "Space", "[ ]", "X / Y", "Enter", "Q", "Esc or B"):
        assert key in K.KEY_MAP
    for key in ("W A S D", "Space", "X / Y", "Esc or B", "Enter"):
        assert key in K.__doc__


def test_open_input_takes_the_deadbands_from_config(sdl):
    """`--input gamepad` builds the pad with config's devices.stick_deadband / trigger_deadband (not the
    defaults, 0.12 and 0.03); what the deadbands do to the axes is test_deadbands' and the virtual pad's.
    A controller must be connected (none: 'no game controller found'), so a virtual one is attached."""
    from robosand.app.session import open_input
    from robosand.config import Config

    pad = VirtualPad(sdl)
    try:
        cfg = Config().replace("devices", stick_deadband=0.3, trigger_deadband=0.2)
        gp = open_input("gamepad", cfg=cfg)
        try:
            assert (gp.deadband, gp.trigger_db) == (0.3, 0.2)
        finally:
            gp.close()
        gp = open_input("gamepad")
        try:
            assert (gp.deadband, gp.trigger_db) == (Config().devices.stick_deadband, Config().devices.trigger_deadband)
        finally:
            gp.close()
    finally:
        pad.detach()


def test_wait_input_waits_past_2s_and_ends_on_ctrl_c():
    """`teleop --input gamepad --wait-input` with no controller: the prompt on stderr, still waiting well past
    the 2 s in which the no-wait path has answered, and Ctrl-C (SIGINT) ends it with the CLI's interrupt
    status, 130, and one line; nothing on stdout, none of SDL's warnings."""
    import os
    import select
    import signal
    import subprocess
    import sys
    import time

    env = dict(os.environ, SDL_VIDEODRIVER="dummy", SDL_AUDIODRIVER="dummy")
    env.pop("XDG_RUNTIME_DIR", None)
    p = subprocess.Popen([sys.executable, "-m", "robosand.cli", "teleop", "--input", "gamepad", "--wait-input",
                          "--fast", "--duration", "1", "--json"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         text=True, env=env,
                         # a shell's background job starts with SIGINT ignored, and Python then keeps it
                         # ignored: the child gets the default disposition, as a terminal's foreground run
                         preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        ready, _, _ = select.select([p.stderr], [], [], 60.0)
        assert ready, "no prompt within 60 s"
        prompt = p.stderr.readline()
        assert prompt.startswith("waiting for a game controller..."), prompt
        t0 = time.monotonic()
        while time.monotonic() - t0 < 2.5:
            assert p.poll() is None, p.communicate()
            time.sleep(0.1)
        p.send_signal(signal.SIGINT)
        out, err = p.communicate(timeout=30)
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
    assert p.returncode == 130, err
    # the CLI's interrupt lines (click turns Ctrl-C into its Abort: "aborted"; elsewhere "interrupted")
    lines = err.strip().splitlines()
    assert out == "" and len(lines) == 1 and lines[0] in ("robosand: aborted", "robosand: interrupted"), err
    assert "XDG_RUNTIME_DIR" not in prompt + err


def test_wait_for_controller_sees_one_plugged_in_while_waiting(sdl):
    """The wait returns once SDL reports a controller (a virtual one, attached after the prompt: the hot-plug
    event path); with none it waits, here until its timeout, and says so once."""
    import time

    said = []
    t0 = time.monotonic()
    assert Gamepad.wait_for_controller(say=said.append, poll_s=0.05, timeout=0.5) is False
    assert 0.5 <= time.monotonic() - t0 < 5.0 and len(said) == 1 and said[0].startswith("waiting for a game")
    pads = []
    try:
        t0 = time.monotonic()
        assert Gamepad.wait_for_controller(say=lambda m: pads.append(VirtualPad(sdl)), poll_s=0.05, timeout=10.0)
        assert time.monotonic() - t0 < 5.0 and len(pads) == 1
        # connected from the start: no prompt, at once
        said.clear()
        assert Gamepad.wait_for_controller(say=said.append, timeout=0.0) is True and said == []
    finally:
        for pad in pads:
            pad.detach()


def test_wait_input_is_for_the_gamepad_only(run_cli):
    code, out, err = run_cli("teleop", "--input", "keyboard", "--wait-input", "--fast")
    assert code == 2 and err.strip().splitlines() == [
        "robosand: error: --wait-input: only with --input gamepad (got --input keyboard)"]
