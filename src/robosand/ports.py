"""The small interfaces that the operator loop talks to (thesis Fig. 2.1).

The twin backend and the hardware drivers implement the same protocols, so the
simulated loop and the real loop are the same blocks. Everything is SI; times
are seconds on the loop's clock (monotonic on hardware, simulated on the twin).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np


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
    def read(self) -> Wrench: ...

    def tare(self) -> None: ...


@runtime_checkable
class SanderDevice(Protocol):
    def rpm(self) -> float: ...


@runtime_checkable
class Manipulator(Protocol):
    def command(self, q: np.ndarray) -> None: ...

    def joints(self) -> np.ndarray: ...


@runtime_checkable
class InputDevice(Protocol):
    def poll(self, t: float) -> TeleopInput: ...

    def close(self) -> None: ...
