"""The small interfaces that the operator loop talks to (thesis Fig. 2.1).

The twin backend and the hardware drivers implement the same protocols, so the
simulated loop and the real loop are the same blocks. Everything is SI; times
are seconds on the loop's clock (monotonic on hardware, simulated on the twin).

The loop knows its devices only through these protocols: it never asks an object
what it can do (no ``hasattr``). What a simulated world offers beyond the devices
(the true force, the removal map) is the :class:`World` protocol; a device that
stamps its samples on the loop's clock takes it through :class:`Clocked`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Protocol, runtime_checkable

import numpy as np

#: The loop's clock: seconds since the run started (monotonic in real time, simulated on the twin). The loop's own
#: clock (:class:`robosand.runtime.pacing.LoopClock`) also says which: its ``realtime`` attribute.
Clock = Callable[[], float]


@dataclass
class Wrench:
    """One force/torque sample in the sensor frame: N and N m.

    ``fresh`` is False when the device had no new sample since the last read;
    ``seq`` is the device's sequence number (gaps mean dropped samples).
    """

    t: float
    force: np.ndarray  # (3,) fx, fy, fz
    torque: np.ndarray  # (3,) tx, ty, tz
    seq: int = 0
    fresh: bool = True
    status: int = 0


@dataclass
class TeleopInput:
    """One reading of the operator's controller, normalized.

    ``stick_x, stick_y`` in [-1, 1] (path velocity command), ``trigger`` in [0, 1]
    (force or depth command), ``buttons`` the set of pressed button names
    (``"a"``, ``"b"``, ``"x"``, ``"y"``, ``"start"``, ``"back"``, ``"estop"``, ...).
    ``connected`` is False once the device is gone.
    """

    t: float
    stick_x: float = 0.0
    stick_y: float = 0.0
    trigger: float = 0.0
    buttons: frozenset = field(default_factory=frozenset)
    connected: bool = True


@runtime_checkable
class ForceSensor(Protocol):
    """The F/T sensor at the pad (an ATI Net F/T on the cell, the twin's sensor model in simulation)."""

    def read(self) -> Wrench:
        """The newest sample, at once (never blocks for long): ``fresh=False`` when nothing new arrived.

        ``Wrench.force[2]`` is the normal force, compression positive; ``Wrench.t`` the sample's
        time on the loop's clock (its age is the loop's time minus it).
        """
        ...

    def tare(self) -> None:
        """Zero the sensor at the current load (the pad off the part)."""
        ...

    def close(self) -> None:
        """Stop streaming and release the device; safe to call once the run is over, whatever happened."""
        ...


@runtime_checkable
class SanderDevice(Protocol):
    """The random-orbit sander's tachometer."""

    def rpm(self) -> float:
        """The orbit speed now, in rpm as the tachometer reports it (a pinned reading is 6e7, thesis 4.3)."""
        ...

    def close(self) -> None:
        """Release the device (stop the sander on hardware)."""
        ...


@runtime_checkable
class Manipulator(Protocol):
    """The arm or gantry that carries the sander, in joint space."""

    def command(self, q: np.ndarray) -> None:
        """Send the joint command ``q`` (rad or m per joint, in the robot model's joint order)."""
        ...

    def joints(self) -> np.ndarray:
        """The joints' positions now (the loop starts its IK from them)."""
        ...

    def close(self) -> None:
        """Release the arm (hold or brake on hardware); called once when the run ends."""
        ...


@runtime_checkable
class InputDevice(Protocol):
    """The operator's controller (gamepad, keyboard, or a script)."""

    def poll(self, t: float) -> TeleopInput:
        """The controller's state at loop time ``t`` (``connected=False`` once the device is gone)."""
        ...

    def close(self) -> None:
        """Release the device (window, joystick handle, file); called once when the run ends."""
        ...


@runtime_checkable
class RobotModel(Protocol):
    """The robot's kinematics in the part's frame: what the loop needs to turn a contact into joints."""

    joint_names: tuple

    def pose_for_contact(self, point, normal, push_depth: float, offsets=(0.0, 0.0)):
        """Pad position and tool axis to touch ``point`` pushed ``push_depth`` (m) along ``normal``,
        tilted by the normalization ``offsets`` (rad, thesis 6.3)."""
        ...

    def ik(self, position, axis, q0):
        """Inverse kinematics from ``q0``: a result with ``q`` (joints) and ``ok`` (goal reached)."""
        ...

    def in_workspace(self, position) -> bool:
        """Whether the pad position lies in the robot's workspace."""
        ...

    def fk(self, q):
        """Pad position (m, part frame) and orientation (3x3) at joints ``q``."""
        ...

    def lift_joints(self, q, dz: float) -> np.ndarray:
        """``q`` with the pad raised by ``dz`` (m) in joint space: the watchdog's retract, no IK needed."""
        ...


@runtime_checkable
class Clocked(Protocol):
    """A device that stamps its samples (or times its faults) on the loop's clock."""

    def use_clock(self, clock: Clock | None) -> None:
        """From now on read the time from ``clock`` (``None``: the device's own time; the run is over). The loop
        hands its clock before the clock starts, so a device may set up there (``clock.realtime``: a real-time run)
        without making the first tick late."""
        ...


@runtime_checkable
class World(Protocol):
    """A simulated world the loop steps between ticks (the twin); hardware has none.

    It knows the truth the stack never sees: the true contact force and the depth removed.
    """

    force_true: float  # N: the true normal force now (for the record; the loop controls on the sensor's)

    def step(self, dt: float) -> None:
        """Advance the world by ``dt`` seconds under the last joint command."""
        ...

    def depth_preview(self, factor: int):
        """A coarse ``(grid, depth)`` of the removal so far, cheap enough for a live log every ~0.5 s."""
        ...

    def depth_map(self):
        """The full-resolution ``(grid, depth)`` of the removal so far (logged once, at the end)."""
        ...
