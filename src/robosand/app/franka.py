"""The Franka FR3 in a sanding cell: the goal pose of 2.2.2, the IK and the workspace, in the part frame.

The operator loop works in the part frame (the scan's frame, where the SurfaceMap and the
removal map live) and asks its robot for ``pose_for_contact`` (the surface point pushed
``d`` along ``-normal``, the sander's axis along the normal: thesis 2.2.2), ``ik``,
``in_workspace``, ``lift_joints`` and ``fk`` -- the same interface as the gantry cell's
part-frame robot. :class:`FrankaPartRobot` answers them for an FR3 carrying the F/T sensor
and the sander (:mod:`robosand.devices.franka.model`), with the part at ``panel_at`` in the
arm's base frame. The joint targets it returns go to
:class:`~robosand.devices.franka.arm.FrankaArm` (``Manipulator.command``); the robot's joint
impedance turns the push depth into force (thesis 8.1).
"""

from __future__ import annotations

import threading

import numpy as np

#: Where the part frame sits in the arm's base frame by default: its origin 0.57 m in front of the
#: arm and 0.05 m above the base's mounting plane (m), its x axis turned 90 degrees about the
#: base's z (the fourth number), so the scripted stroke (part x +-0.22 m, y +-0.1 m) runs across
#: the arm. The pad then stays 0.47-0.67 m out from the base: the arm's shoulder turns (joint 1)
#: and the elbow barely moves. Along the arm (yaw 0) the same stroke spans 0.35-0.79 m out, near
#: the FR3's reach at the far end, where joint 4 needs 1.3 rad/s at the stroke's 0.18 m/s.
DEFAULT_PANEL_AT = (0.57, 0.0, 0.05, 90.0)

#: The FR3's reach (m): shoulder (joint 2, 0.333 m above the base) to the wrist centre.
FR3_REACH_M = 0.855


class FrankaPartRobot:
    """The FR3 + mount seen from the part frame (see the module docstring)."""

    def __init__(self, kinematics=None, panel_at=DEFAULT_PANEL_AT, *, mount=None, min_height_m: float = 0.02):
        from ..devices.franka.model import FLANGE_OFFSET_M, HOME_Q, Mount, fr3_kinematics

        self.mount = mount or Mount()
        self.robot = kinematics if kinematics is not None else fr3_kinematics(self.mount)
        self.robot.q_rest = np.array(HOME_Q, dtype=float)  # the IK's posture term pulls toward home
        # the IK keeps to the range the command stream reaches (JointTargetFilter clips targets that far
        # inside the limits): a solution beyond it would be commanded short of the goal pose
        from ..devices.franka.model import FR3

        margin = 0.05
        self.robot.lower = np.maximum(self.robot.lower, np.array(FR3.q_min) + margin)
        self.robot.upper = np.minimum(self.robot.upper, np.array(FR3.q_max) - margin)
        at = tuple(float(v) for v in panel_at)
        self.origin = np.asarray(at[:3], dtype=float)
        yaw = np.radians(at[3] if len(at) > 3 else 0.0)
        c, s_ = float(np.cos(yaw)), float(np.sin(yaw))
        self.rot = np.array([[c, -s_, 0.0], [s_, c, 0.0], [0.0, 0.0, 1.0]])  # part frame -> base frame
        self.joint_names = self.robot.joint_names
        self.q_home = np.array(HOME_Q, dtype=float)
        self.min_height_m = float(min_height_m)
        # the wrist centre (joints 5-7 meet 0.107 m above the flange... the 0.088 offset aside)
        self._tool_m = self.mount.pad_offset_m + FLANGE_OFFSET_M
        # the lift has its own kinematics: the loop's watchdog computes it in its own thread while the
        # loop's thread may be inside an IK (pinocchio's work data and the IK's work arrays are per instance)
        self._lift_kin = self.robot.clone()
        self._lift_lock = threading.Lock()
        self._lift_key, self._lift_q = None, None

    def pose_for_contact(self, point, normal, push_depth, offsets=(0.0, 0.0)):
        pos, axis = self.robot.pose_for_contact(point, normal, push_depth, offsets)
        return self.rot @ np.asarray(pos, dtype=float) + self.origin, self.rot @ np.asarray(axis, dtype=float)

    def ik(self, position, axis, q0):
        return self.robot.ik(position, axis, q0)

    def in_workspace(self, position, axis=(0.0, 0.0, 1.0)) -> bool:
        """Whether a pad position (base frame) is reachable: the flange behind it (along the
        sander's axis) within the FR3's reach of the shoulder, and the pad above the base plane."""
        p = np.asarray(position, dtype=float)
        a = np.asarray(axis, dtype=float)
        a = a / np.linalg.norm(a)
        wrist = p + a * self._tool_m
        shoulder = np.array([0.0, 0.0, 0.333])
        return bool(p[2] >= self.min_height_m and np.linalg.norm(wrist - shoulder) <= FR3_REACH_M)

    def lift_joints(self, q, dz: float):
        """``q`` with the pad raised ``dz`` along the base's z, its axis kept (IK from ``q``)."""
        q = np.asarray(q, dtype=float)
        key = (q.tobytes(), float(dz))
        with self._lift_lock:
            if key != self._lift_key:  # a retract holds the same joints tick after tick: solved once
                kin = self._lift_kin
                p, R = kin.fk(q)
                res = kin.ik(p + np.array([0.0, 0.0, float(dz)]), R[:, 2], q)
                self._lift_key, self._lift_q = key, (res.q if res.ok else q.copy())
            return self._lift_q.copy()

    def fk(self, q):
        """Pad position in the part frame and orientation."""
        p, R = self.robot.fk(q)
        return self.rot.T @ (p - self.origin), self.rot.T @ R


class TwinContactAtArm:
    """The twin's world (panel, contact, plant G, F/T noise, sander, removal) evaluated at the
    arm's *measured* joints: each tick the twin's pad is where the FR3's forward kinematics of
    the robot state puts it, so the loop runs against the real protocol with a virtual part.

    ``backend`` is a :class:`~robosand.twin.backend.TwinBackend` built on a
    :class:`FrankaPartRobot`; it is also the run's ``SanderDevice`` (and, with ``--ft twin``,
    its ``ForceSensor``). It implements :class:`robosand.ports.World`.
    """

    def __init__(self, backend, arm):
        self.backend, self.arm = backend, arm
        self.grid = backend.grid
        self.removal = backend.removal

    @property
    def force_true(self) -> float:
        return self.backend.force_true

    def step(self, dt: float | None = None) -> None:
        self.backend.q = np.array(self.arm.joints(), dtype=float)
        self.backend.step(dt)

    def depth_preview(self, factor: int):
        return self.backend.depth_preview(factor)

    def depth_map(self):
        return self.backend.depth_map()

    def close(self) -> None:
        """The twin's maps stay readable after the run."""


class ArmWrenchSensor:
    """``--ft franka``: the arm's estimated external wrench (libfranka's ``O_F_ext_hat_K``, base
    frame, from the joint torque sensors and the robot's model) expressed in the pad's frame,
    whose z is the sander's axis (pointing back at the arm, along the part's normal): ``force[2]``
    is the contact force pressing the pad. :meth:`tare` takes the reading at hover as zero (the
    payload model's error); a :class:`robosand.ports.ForceSensor`.
    """

    def __init__(self, arm, kinematics, clock=None):
        import time

        self.arm, self.kin = arm, kinematics
        self.clock = clock or time.monotonic
        self.bias = np.zeros(6)
        self.seq = 0
        self._last_t = None

    def _raw(self):
        st = self.arm.read()
        _, R = self.kin.fk(st.q)
        w = np.asarray(st.wrench_ext, dtype=float)
        return st.time_s, np.concatenate([R.T @ w[:3], R.T @ w[3:]])

    def tare(self, n: int = 50) -> None:
        import time

        acc = []
        for _ in range(n):
            acc.append(self._raw()[1])
            time.sleep(0.002)
        self.bias = np.mean(acc, axis=0)

    def use_clock(self, clock) -> None:
        import time

        self.clock = clock or time.monotonic

    def read(self):
        from ..ports import Wrench

        t_robot, v = self._raw()
        v = v - self.bias
        fresh = t_robot != self._last_t
        self._last_t = t_robot
        self.seq += 1
        return Wrench(self.clock(), v[:3], v[3:], self.seq, fresh, 0)

    def close(self) -> None:
        pass


class FlangeNetFT:
    """``--ft netft:HOST[:PORT]``: an ATI Net F/T (:class:`robosand.devices.netft.NetFT`) bolted to
    the flange, its z along the flange's z (toward the tool). ATI reports the load on the tool
    plate, so the part pressing the pad back toward the arm reads ``-Fz``; the wrench is returned
    in the pad's frame (x, -y, -z of the sensor's: a half turn about x), ``force[2]`` the contact
    force. :meth:`tare` biases the sensor at hover (the sander's weight in that pose).
    """

    def __init__(self, sensor):
        self.sensor = sensor

    def tare(self) -> None:
        self.sensor.tare()

    def use_clock(self, clock) -> None:
        import time

        self.sensor.clock = clock or time.monotonic

    def read(self):
        from ..ports import Wrench

        w = self.sensor.read()
        flip = np.array([1.0, -1.0, -1.0])
        return Wrench(w.t, w.force * flip, w.torque * flip, w.seq, w.fresh, w.status)

    def close(self) -> None:
        self.sensor.close()


def parse_ft(spec: str) -> tuple[str, str | None]:
    """``twin`` | ``franka`` | ``netft:HOST[:PORT]`` -> (kind, address); a bad one is an InputError."""
    from ..errors import InputError

    if spec in ("twin", "franka"):
        return spec, None
    if spec.startswith("netft:") and len(spec) > len("netft:"):
        return "netft", spec[len("netft:"):]
    raise InputError(f"--ft: expected twin, franka or netft:HOST[:PORT], got {spec!r}")


def parse_panel_at(text: str | None) -> tuple[float, ...]:
    """``X,Y,Z[,YAW]`` (m in the arm's base frame; the part's turn about the base's z in degrees,
    default 0) -> a tuple; None -> :data:`DEFAULT_PANEL_AT`."""
    import math

    from ..errors import InputError

    if text is None:
        return DEFAULT_PANEL_AT
    try:
        v = tuple(float(x) for x in text.split(","))
    except ValueError:
        v = ()
    if len(v) not in (3, 4) or not all(math.isfinite(x) for x in v):
        raise InputError(f"--panel-at: expected X,Y,Z in metres (and a yaw in degrees), got {text!r}")
    return v


def _ik_converged(robot, pos, axis, q0, what: str):
    q = np.array(q0, dtype=float)
    res = None
    for _ in range(50):
        res = robot.ik(pos, axis, q)
        q = res.q
        if res.ok:
            return q
    from ..errors import InputError

    raise InputError(f"{what}: out of the arm's reach")


def build_franka_run(cfg, arm, *, panel_at=DEFAULT_PANEL_AT, mode: str = "constant-mrr",
                     input_spec: str = "script:stroke", rate: float | None = None, seed: int = 0, logger=None,
                     force_sensor=None, **kwargs):
    """An operator-loop run on the arm: the twin cell's scan, surface map, controller design and
    input (:func:`robosand.app.session.build_twin_run`), with the FR3 as the manipulator
    (:class:`FrankaPartRobot` for the goal pose and IK) and the twin's part evaluated at the
    arm's measured pose (:class:`TwinContactAtArm`: the world, the sander and the removal map).
    ``force_sensor`` None is ``--ft twin`` (the twin's contact force and F/T noise at the measured
    pose); otherwise the sensor the loop controls on (:class:`ArmWrenchSensor`, :class:`FlangeNetFT`).

    Returns ``(run, q_hover)``: move the arm to ``q_hover`` (the hover pose over the start
    point) before ``run.loop.run``; ``arm`` must be started by then. The loop closes the arm
    and the sensor at its end; it closes neither the logger nor anything it was not given.
    """
    from .session import TwinRun, build_twin_run
    from ..twin.backend import TwinBackend

    twin = build_twin_run(cfg, mode=mode, input_spec=input_spec, rate=rate, seed=seed, logger=logger, **kwargs)
    loop = twin.loop
    robot = FrankaPartRobot(panel_at=panel_at)
    backend = TwinBackend(cfg, twin.panel, robot, 1.0 / loop.s.rate, np.random.default_rng(seed),
                          grid_dx=cfg.teleop.removal_cell)
    world = TwinContactAtArm(backend, arm)
    # what the virtual part's first contact would do in a tick, done now, before the arm streams and at the caller's
    # priority (the run's clock does it again, at no cost): the tilted pad's partial-contact sorts, the map's pages
    if backend.deflection.enabled:
        backend.removal.tilted.warm()
    backend.removal.touch()
    x0, y0 = loop.start_xy
    px, py, pz, nx, ny, nz, _ = twin.surface.query1(x0, y0)
    pos, axis = robot.pose_for_contact((px, py, pz), (nx, ny, nz), -loop.s.hover_gap)
    q = _ik_converged(robot, pos, axis, robot.q_home,
                      f"--panel-at {','.join(f'{float(v):g}' for v in panel_at)}: the start point")
    backend.q = q.copy()
    backend.step()
    sensor = backend if force_sensor is None else force_sensor
    # the loop's devices as they are now (OperatorLoop: manipulator, force_sensor, sander, world; clocked
    # devices stamp on the loop's clock; devices are closed once at the run's end)
    loop.robot, loop.manipulator, loop.force_sensor, loop.sander, loop.world = robot, arm, sensor, backend, world
    loop.clocked = tuple(d for d in (backend, force_sensor) if d is not None and hasattr(d, "use_clock")) + _law_clocks(loop)
    loop.devices = tuple(d for d in (twin.script, sensor if sensor is not backend else None, arm) if d is not None)
    return TwinRun(loop, backend, twin.surface, twin.panel, twin.scan_points, twin.scan_normals, twin.design,
                   script=twin.script, map_law=twin.map_law), q


def _law_clocks(loop) -> tuple:
    """The laws on the loop's clock (:class:`~robosand.app.session.LawOnTheClock`: the map-aware law's re-plan in a
    worker process in real time), kept when the arm's devices replace the twin's."""
    from .session import LawOnTheClock

    return tuple(d for d in loop.clocked if isinstance(d, LawOnTheClock))


#: SCHED_FIFO priority of the operator loop's thread on the arm (below the arm's control process, 80):
#: the FCI needs the target stream on time, and a loop thread at normal priority on a shared
#: machine is preempted for milliseconds (its watchdog then retracts).
LOOP_PRIORITY = 40


class loop_priority:
    """Run the calling thread (and the threads it starts, e.g. the watchdog) under SCHED_FIFO
    ``priority`` where the kernel permits it (``realtime`` says whether it did); restored on exit."""

    def __init__(self, priority: int | None):
        self.priority, self.realtime, self._old = priority, False, None

    def __enter__(self):
        import os

        if self.priority is None or not hasattr(os, "sched_setscheduler"):
            return self
        try:
            self._old = (os.sched_getscheduler(0), os.sched_getparam(0))
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(self.priority))
            self.realtime = True
        except (OSError, PermissionError):
            self._old = None
        return self

    def __exit__(self, *exc):
        import os

        if self._old is not None:
            try:
                os.sched_setscheduler(0, self._old[0], self._old[1])
            except OSError:
                pass
        return False


def run_on_arm(cfg, host: str, *, ft: str = "twin", panel_at=DEFAULT_PANEL_AT, duration: float | None = None,
               realtime: bool = True, connect_timeout: float = 3.0, move_timeout: float = 30.0,
               arm_options: dict | None = None, **kwargs):
    """``teleop --backend franka``: connect (the control loop in its own process), build the run
    (:func:`build_franka_run`), move to the hover pose, tare the sensor there, run the loop.

    Returns ``(run, summary)``. A reflex or a lost connection while running is a DeviceError
    out of the loop (the loop stops commanding, its devices are closed; the CLI's exit 1).
    """
    from ..devices.franka.process import FrankaArmProcess

    from ..devices.franka.arm import probe

    kind, addr = parse_ft(ft)
    probe(host, connect_timeout)  # an unreachable robot: named at once, before the run is built
    arm = FrankaArmProcess(host, connect_timeout=connect_timeout, **(arm_options or {}))
    sensor = None
    try:
        run, q_hover = build_franka_run(cfg, arm, panel_at=panel_at, **kwargs)
        if kind == "netft":
            from ..devices.netft import NetFT

            sensor = FlangeNetFT(NetFT(addr))
        elif kind == "franka":
            sensor = ArmWrenchSensor(arm, run.loop.robot.robot)
        if sensor is not None:
            loop = run.loop
            loop.force_sensor = sensor
            loop.clocked = (run.backend, sensor) + _law_clocks(loop)
            loop.devices = tuple(d for d in (run.script, sensor, arm) if d is not None)
        arm.start()
        arm.move_to(q_hover, timeout=move_timeout, tol=2e-3)
        if sensor is not None:
            sensor.tare()
        if duration is None:
            duration = run.script.t_end + 1.0 if hasattr(run.script, "t_end") else 20.0
        with loop_priority(LOOP_PRIORITY if realtime else None):
            summary = run.loop.run(duration, realtime=realtime)
    except BaseException:
        arm.close()
        if sensor is not None:
            sensor.close()
        raise
    summary["arm"] = {"host": host, "ft": ft, "loop_sched_fifo": LOOP_PRIORITY if realtime else None, "cycles": arm.cycles, "missed_cycles": arm.missed_cycles,
                      "cycles_at_acceleration_bound": arm.cycles_at_bound,
                      "fault": arm.fault, "panel_at_m": [float(v) for v in panel_at],
                      "peak_command": peak_command(arm.max_command_step),
                      "world_stamps": run.backend.stamp_stats}
    return run, summary


def peak_command(peak) -> dict:
    """The command stream's largest joint velocity, acceleration and jerk over a run (its first three
    differences, which the robot checks against the FR3's limits)."""
    return {"velocity_rad_s": float(peak[0]), "acceleration_rad_s2": float(peak[1]), "jerk_rad_s3": float(peak[2])}
