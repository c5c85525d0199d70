"""Franka Research 3 (FR3) arm through pylibfranka, the vendor's bindings of libfranka (FCI).

* :mod:`.model` -- the FR3's kinematic chain (Franka's published DH parameters), its joint
  limits, and the sanding mount (flange -> F/T sensor -> sander -> pad) as a URDF for pinocchio;
* :mod:`.motion` -- :class:`JointTargetFilter`, which turns the loop's joint targets into a
  1 kHz command stream inside the arm's velocity, acceleration and jerk limits;
* :mod:`.arm` -- :class:`FrankaArm`, a :class:`~robosand.ports.Manipulator`: the robot state
  streamed at 1 kHz in a control thread (``readOnce``/``writeOnce``), joint position targets
  under the robot's internal joint impedance, and the arm's errors and reflexes as a named
  fault.

pylibfranka is imported lazily (inside :class:`FrankaArm`), so importing this package is cheap.
"""

from __future__ import annotations

from .model import FR3, FR3Limits, Mount, fr3_urdf
from .motion import JointTargetFilter

__all__ = ["FR3", "FR3Limits", "Mount", "fr3_urdf", "JointTargetFilter", "FrankaArm", "ArmState", "probe"]


def __getattr__(name):
    if name in ("FrankaArm", "ArmState", "probe"):
        from . import arm

        return getattr(arm, name)
    raise AttributeError(name)
