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
