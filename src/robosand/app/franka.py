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

import numpy as np

#: Where the part frame's origin sits in the arm's base frame by default (m): in front of the
#: arm, 0.50 m out and 0.10 m above the base's mounting plane, where the pad reaches a
#: horizontal panel with the sander vertical and every joint well inside its limits.
DEFAULT_PANEL_AT = (0.50, 0.0, 0.10)

#: The FR3's reach (m): shoulder (joint 2, 0.333 m above the base) to the wrist centre.
FR3_REACH_M = 0.855


class FrankaPartRobot:
    """The FR3 + mount seen from the part frame (see the module docstring)."""

    def __init__(self, kinematics=None, panel_at=DEFAULT_PANEL_AT, *, mount=None, min_height_m: float = 0.02):
        from ..devices.franka.model import FLANGE_OFFSET_M, HOME_Q, Mount, fr3_kinematics

        self.mount = mount or Mount()
        self.robot = kinematics if kinematics is not None else fr3_kinematics(self.mount)
        self.robot.q_rest = np.array(HOME_Q, dtype=float)  # the IK's posture term pulls toward home
        self.origin = np.asarray(panel_at, dtype=float).reshape(3)
        self.joint_names = self.robot.joint_names
        self.q_home = np.array(HOME_Q, dtype=float)
        self.min_height_m = float(min_height_m)
        # the wrist centre (joints 5-7 meet 0.107 m above the flange... the 0.088 offset aside)
        self._tool_m = self.mount.pad_offset_m + FLANGE_OFFSET_M

    def pose_for_contact(self, point, normal, push_depth, offsets=(0.0, 0.0)):
        pos, axis = self.robot.pose_for_contact(point, normal, push_depth, offsets)
        return pos + self.origin, axis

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
        p, R = self.robot.fk(q)
        res = self.robot.ik(p + np.array([0.0, 0.0, float(dz)]), R[:, 2], q)
        return res.q if res.ok else np.array(q, dtype=float)

    def fk(self, q):
        """Pad position in the part frame and orientation."""
        p, R = self.robot.fk(q)
        return p - self.origin, R


class TwinContactAtArm:
    """The twin's world (panel, contact, plant G, F/T noise, sander, removal) evaluated at the
    arm's *measured* joints: each tick the twin's pad is where the FR3's forward kinematics of
    the robot state puts it, so the loop runs against the real protocol with a virtual part.

    ``backend`` is a :class:`~robosand.twin.backend.TwinBackend` built on a
    :class:`FrankaPartRobot`; it is also the run's ``ForceSensor`` and ``SanderDevice``.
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


def build_franka_run(cfg, arm, *, panel_at=DEFAULT_PANEL_AT, mode: str = "constant-mrr",
                     input_spec: str = "script:stroke", rate: float | None = None, seed: int = 0, logger=None,
                     **kwargs):
    """An operator-loop run on the arm with ``--ft twin``: the twin cell's scan, surface map,
    controller design and input (:func:`robosand.app.session.build_twin_run`), with the
    FR3 as the manipulator (:class:`FrankaPartRobot` for the goal pose and IK) and the twin's
    contact evaluated at the arm's measured pose (:class:`TwinContactAtArm`).

    Returns ``(run, q_hover)``: move the arm to ``q_hover`` (the hover pose over the start
    point) before ``run.loop.run``; ``arm`` must be started.
    """
    from .session import TwinRun, build_twin_run
    from ..twin.backend import TwinBackend

    twin = build_twin_run(cfg, mode=mode, input_spec=input_spec, rate=rate, seed=seed, logger=logger, **kwargs)
    loop = twin.loop
    robot = FrankaPartRobot(panel_at=panel_at)
    backend = TwinBackend(cfg, twin.panel, robot, 1.0 / loop.s.rate, np.random.default_rng(seed),
                          grid_dx=cfg.teleop.removal_cell)
    world = TwinContactAtArm(backend, arm)
    x0, y0 = loop.start_xy
    px, py, pz, nx, ny, nz, _ = twin.surface.query1(x0, y0)
    pos, axis = robot.pose_for_contact((px, py, pz), (nx, ny, nz), -loop.s.hover_gap)
    q = robot.q_home.copy()
    for _ in range(50):
        res = robot.ik(pos, axis, q)
        q = res.q
        if res.ok:
            break
    if not res.ok:
        from ..errors import InputError

        raise InputError(f"--panel-at {tuple(float(v) for v in panel_at)}: the start point is out of the arm's reach")
    backend.q = q.copy()
    backend.step()
    loop.robot, loop.manipulator, loop.force_sensor, loop.sander, loop.world = robot, arm, backend, backend, world
    return TwinRun(loop, backend, twin.surface, twin.panel, twin.scan_points, twin.scan_normals, twin.design), q
