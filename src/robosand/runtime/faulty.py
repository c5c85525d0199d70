"""The devices wrapped in injected faults: stand-ins that implement the same ports.

:func:`inject` wraps each device of a run in the faults of its kind that a
:class:`~robosand.runtime.faults.FaultInjector` holds; the wrappers read the loop's clock
(:class:`robosand.ports.Clocked`), so the loop itself never checks for faults.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..ports import Clock, TeleopInput, Wrench
from .faults import FaultInjector

class _Timed:
    """A wrapper that knows the loop's time (:class:`robosand.ports.Clocked`)."""

    def __init__(self, inner, injector: FaultInjector):
        self.inner, self.injector = inner, injector
        self._clock: Clock | None = None

    def use_clock(self, clock: Clock | None) -> None:
        self._clock = clock

    def _now(self) -> float:
        return self._clock() if self._clock is not None else 0.0

    def close(self) -> None:
        self.inner.close()


class FaultySensor(_Timed):
    """A :class:`~robosand.ports.ForceSensor` with the injector's F/T faults (ft-stuck holds the last
    sample it returned before the fault began)."""

    def __init__(self, inner, injector: FaultInjector, abort_force: float):
        super().__init__(inner, injector)
        self.abort_force = float(abort_force)
        self._held: Wrench | None = None

    def read(self) -> Wrench:
        w = self.injector.apply_wrench(self._now(), self.inner.read(), self._held, self.abort_force)
        self._held = w
        return w

    def tare(self) -> None:
        self.inner.tare()


class FaultySander(_Timed):
    """A :class:`~robosand.ports.SanderDevice` whose tachometer pins (rpm-pin)."""

    def rpm(self) -> float:
        return self.injector.apply_rpm(self._now(), self.inner.rpm())


class FaultyInput:
    """An :class:`~robosand.ports.InputDevice` that disconnects or presses the E-stop (input-disconnect, estop)."""

    def __init__(self, inner, injector: FaultInjector):
        self.inner, self.injector = inner, injector

    def poll(self, t: float) -> TeleopInput:
        return self.injector.apply_input(t, self.inner.poll(t))

    def close(self) -> None:
        self.inner.close()


class FaultyRobot(_Timed):
    """A :class:`~robosand.ports.RobotModel` whose IK fails (ik-fail) or whose goals leave the workspace."""

    def __init__(self, inner, injector: FaultInjector):
        super().__init__(inner, injector)
        self.joint_names = inner.joint_names

    def pose_for_contact(self, point, normal, push_depth, offsets=(0.0, 0.0)):
        return self.inner.pose_for_contact(point, normal, push_depth, offsets)

    def ik(self, position, axis, q0):
        return self.injector.apply_ik(self._now(), self.inner.ik(position, axis, q0))

    def in_workspace(self, position) -> bool:
        return self.injector.apply_workspace(self._now(), self.inner.in_workspace(position))

    def fk(self, q):
        return self.inner.fk(q)

    def lift_joints(self, q, dz: float):
        return self.inner.lift_joints(q, dz)

    def close(self) -> None:  # a kinematic model holds nothing
        pass


@dataclass(frozen=True)
class FaultyDevices:
    """The devices with the faults wrapped around them; ``clocked`` the wrappers that need the loop's clock."""

    force_sensor: object
    sander: object
    input_device: object
    robot: object
    clocked: tuple


def inject(injector: FaultInjector, *, force_sensor, sander, input_device, robot, abort_force: float) -> FaultyDevices:
    """Wrap each device in the injector's faults of its kind (an empty injector wraps nothing)."""
    if not injector:
        return FaultyDevices(force_sensor, sander, input_device, robot, ())
    fs = FaultySensor(force_sensor, injector, abort_force)
    sd = FaultySander(sander, injector)
    rb = FaultyRobot(robot, injector)
    return FaultyDevices(fs, sd, FaultyInput(input_device, injector), rb, (fs, sd, rb))
