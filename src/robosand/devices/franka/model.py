"""The FR3's kinematics, limits and the sanding mount, as data and as a URDF.

The chain is Franka's published (modified) DH table of the FR3, the same numbers the
robot's own URDF carries::

    joint  a (m)     d (m)   alpha
    1      0         0.333   0
    2      0         0       -pi/2
    3      0         0.316   pi/2
    4      0.0825    0       pi/2
    5     -0.0825    0.384   -pi/2
    6      0         0       pi/2
    7      0.088     0       pi/2
    flange 0         0.107   0

The joint limits are the FR3's joint-space limits from Franka's datasheet (position,
velocity, acceleration, jerk); libfranka rejects a command stream that breaks them.

The mount continues the flange: the F/T sensor (thesis 2.1) then the sander, whose pad's
face is robosand's ``pad`` frame. As everywhere in robosand (see :mod:`robosand.kinematics`)
the pad's z axis points away from the workpiece, i.e. back at the flange: the pad frame is
the flange frame moved ``sensor.length + sander.length`` along the flange's z and turned
180 deg about x.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

JOINT_NAMES = tuple(f"joint{i}" for i in range(1, 8))

# (xyz, rpy) of joint i's frame in link i-1 (the DH table above, URDF form)
_CHAIN = (
    ((0.0, 0.0, 0.333), (0.0, 0.0, 0.0)),
    ((0.0, 0.0, 0.0), (-math.pi / 2, 0.0, 0.0)),
    ((0.0, -0.316, 0.0), (math.pi / 2, 0.0, 0.0)),
    ((0.0825, 0.0, 0.0), (math.pi / 2, 0.0, 0.0)),
    ((-0.0825, 0.384, 0.0), (-math.pi / 2, 0.0, 0.0)),
    ((0.0, 0.0, 0.0), (math.pi / 2, 0.0, 0.0)),
    ((0.088, 0.0, 0.0), (math.pi / 2, 0.0, 0.0)),
)
FLANGE_OFFSET_M = 0.107


@dataclass(frozen=True)
class FR3Limits:
    """Joint-space limits of the FR3 (rad, rad/s, rad/s^2, rad/s^3), joints 1..7."""

    q_min: tuple = (-2.7437, -1.7837, -2.9007, -3.0421, -2.8065, 0.5445, -3.0159)
    q_max: tuple = (2.7437, 1.7837, 2.9007, -0.1518, 2.8065, 4.5169, 3.0159)
    dq_max: tuple = (2.62, 2.62, 2.62, 2.62, 5.26, 4.18, 5.26)
    ddq_max: tuple = (10.0,) * 7
    dddq_max: tuple = (5000.0,) * 7
    torque_max: tuple = (87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0)


FR3 = FR3Limits()

#: The home pose of ``robosand arm home`` (rad): libfranka's usual "ready" pose, elbow up,
#: the flange 0.307 m in front of the base and 0.590 m up, pointing straight down;
#: every joint at least 0.6 rad inside its limits.
HOME_Q = (0.0, -math.pi / 4, 0.0, -3 * math.pi / 4, 0.0, math.pi / 2, math.pi / 4)


@dataclass(frozen=True)
class Part:
    """One rigid part of the mount: a cylinder along the flange's z."""

    length_m: float
    radius_m: float
    mass_kg: float


@dataclass(frozen=True)
class Mount:
    """What the flange carries: the F/T sensor, then the sander (thesis 2.1)."""

    sensor: Part = field(default_factory=lambda: Part(0.03, 0.04, 0.3))
    sander: Part = field(default_factory=lambda: Part(0.12, 0.0635, 1.0))

    @property
    def pad_offset_m(self) -> float:
        """Flange to the pad's face along the flange's z."""
        return self.sensor.length_m + self.sander.length_m

    @property
    def mass_kg(self) -> float:
        return self.sensor.mass_kg + self.sander.mass_kg

    @property
    def com_m(self) -> float:
        """Centre of mass of the mount along the flange's z (from the flange)."""
        s, d = self.sensor, self.sander
        return (s.mass_kg * s.length_m / 2 + d.mass_kg * (s.length_m + d.length_m / 2)) / self.mass_kg

    def as_dict(self) -> dict:
        """The mount as plain numbers (the test model's builder reads this as JSON)."""
        def part(p):
            return {"length_m": p.length_m, "radius_m": p.radius_m, "mass_kg": p.mass_kg}

        return {"flange_offset_m": FLANGE_OFFSET_M, "sensor": part(self.sensor), "sander": part(self.sander)}

    def inertia_at_flange(self) -> np.ndarray:
        """The mount's 3x3 inertia about its centre of mass (solid cylinders, parallel axes)."""
        com = self.com_m
        out = np.zeros((3, 3))
        z0 = 0.0
        for p in (self.sensor, self.sander):
            ixx = p.mass_kg * (3 * p.radius_m ** 2 + p.length_m ** 2) / 12 + p.mass_kg * (z0 + p.length_m / 2 - com) ** 2
            out += np.diag([ixx, ixx, 0.5 * p.mass_kg * p.radius_m ** 2])
            z0 += p.length_m
        return out


def fr3_urdf(mount: Mount | None = None, limits: FR3Limits = FR3) -> str:
    """A kinematic URDF of the FR3 with the mount: links ``link0``..``link8`` (the flange),
    ``ft_sensor``, ``sander`` and the ``pad`` frame, joints ``joint1``..``joint7`` with their limits."""
    mount = mount or Mount()
    rows = ['<?xml version="1.0"?>', '<robot name="fr3_sander">', '  <link name="link0"/>']
    for i, ((x, y, z), (r, p, w)) in enumerate(_CHAIN, start=1):
        rows += [
            f'  <link name="link{i}"/>',
            f'  <joint name="joint{i}" type="revolute">',
            f'    <parent link="link{i - 1}"/><child link="link{i}"/>',
            f'    <origin xyz="{x!r} {y!r} {z!r}" rpy="{r!r} {p!r} {w!r}"/>',
            '    <axis xyz="0 0 1"/>',
            f'    <limit lower="{limits.q_min[i - 1]!r}" upper="{limits.q_max[i - 1]!r}" '
            f'velocity="{limits.dq_max[i - 1]!r}" effort="{limits.torque_max[i - 1]!r}"/>',
            '  </joint>',
        ]
    s, d = mount.sensor, mount.sander
    fixed = (("link8", "link7", FLANGE_OFFSET_M, "0 0 0"), ("ft_sensor", "link8", 0.0, "0 0 0"),
             ("sander", "ft_sensor", s.length_m, "0 0 0"), ("pad", "sander", d.length_m, f"{math.pi!r} 0 0"))
    for child, parent, dz, rpy in fixed:
        rows += [f'  <link name="{child}"/>',
                 f'  <joint name="{child}_mount" type="fixed"><parent link="{parent}"/><child link="{child}"/>'
                 f'<origin xyz="0 0 {dz!r}" rpy="{rpy}"/></joint>']
    rows.append("</robot>")
    return "\n".join(rows) + "\n"


def fr3_kinematics(mount: Mount | None = None, limits: FR3Limits = FR3, **kwargs):
    """A :class:`robosand.kinematics.Robot` (pinocchio) of the FR3 with the mount: FK of any frame
    (``link8`` is the flange, ``pad`` the pad's face), the pad Jacobian and the 5-D IK."""
    import pinocchio as pin

    from ...kinematics import Robot

    model = pin.buildModelFromXML(fr3_urdf(mount, limits))
    robot = Robot(model, "fr3_sander.urdf", **kwargs)
    robot.q_home = np.array(HOME_Q, dtype=float)
    return robot


def pose_dict(position, rotation) -> dict:
    """A pose as JSON-ready numbers: position (m) and the unit quaternion (x, y, z, w)."""
    from ...kinematics import rotation_quaternion

    return {"position_m": [float(v) for v in position], "quaternion_xyzw": [float(v) for v in rotation_quaternion(rotation)]}
