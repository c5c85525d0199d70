"""Build the FR3 + flange + F/T sensor + sander model that franka-sim simulates in the tests.

Run with the Python of franka-sim's own environment (it has MuJoCo)::

    .venv-franka-sim/bin/python tools/franka_model/build_fr3_mjcf.py OUT.xml [--mount JSON]

The kinematic chain and the link inertials come from the URDF that franka-sim ships
(``franka_sim/models/fr3.urdf``, joints ``joint1``..``joint7``) with its ``<visual>`` and
``<collision>`` mesh elements removed (offline there are no meshes). On link 7 the script adds
what a sanding cell carries: ``link8`` (the flange, 0.107 m along link 7's z, as in the URDF),
the F/T sensor and the sander, each with its mass and inertia (a solid cylinder; the numbers
come from ``--mount``, the robosand mount description, so the tests and the driver agree), a
``pad`` site at the pad's face, and per-joint damping and armature (rotor inertia reflected
through the gear). MuJoCo compiles the result (a check that it is a valid model) and writes it
as MJCF; point ``FR3_MJCF`` at it.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

# Joint damping (N m s/rad) and armature (kg m^2), joints 1..7: the FR3's big drives (1-4) and
# small drives (5-7). The armature is the rotor inertia reflected through the harmonic drive
# (about 3e-5 kg m^2 x 100^2); it also keeps the simulator's joint servo (derivative gains of
# 450..200 N m s/rad, applied explicitly at a 1 ms step) stable: that needs an inertia above
# K_D dt / 2 = 0.1..0.23 kg m^2 at each joint, which the wrist's links alone do not have.
DAMPING = (2.0, 2.0, 2.0, 2.0, 1.0, 1.0, 1.0)
ARMATURE = (0.3, 0.3, 0.3, 0.3, 0.2, 0.2, 0.2)

DEFAULT_MOUNT = {"flange_offset_m": 0.107,
                 "sensor": {"length_m": 0.03, "radius_m": 0.04, "mass_kg": 0.3},
                 "sander": {"length_m": 0.12, "radius_m": 0.0635, "mass_kg": 1.0}}


def stripped_urdf(path: Path) -> str:
    """The URDF's text without its <visual> and <collision> elements (and without link8)."""
    root = ET.parse(path).getroot()
    removed = 0
    for link in root.iter("link"):
        for child in list(link):
            if child.tag in ("visual", "collision"):
                link.remove(child)
                removed += 1
    # the URDF's massless link8 is replaced by the flange body added in build()
    for joint in list(root.findall("joint")):
        if joint.find("child") is not None and joint.find("child").get("link") == "link8":
            root.remove(joint)
    for link in list(root.findall("link")):
        if link.get("name") == "link8":
            root.remove(link)
    joints = {j.get("name") for j in root.iter("joint") if j.get("type") == "revolute"}
    missing = [f"joint{i}" for i in range(1, 8) if f"joint{i}" not in joints]
    if missing:
        raise SystemExit(f"{path}: no revolute {', '.join(missing)}")
    return ET.tostring(root, encoding="unicode")


def cylinder_inertia(mass: float, radius: float, length: float) -> list[float]:
    """Principal inertia of a solid cylinder about its centre, axis along z."""
    ixx = mass * (3.0 * radius ** 2 + length ** 2) / 12.0
    return [ixx, ixx, 0.5 * mass * radius ** 2]


def build(urdf: Path, mount: dict):
    import mujoco

    spec = mujoco.MjSpec.from_string(stripped_urdf(urdf))
    spec.compiler.fusestatic = False  # keep link8, the sensor and the sander as bodies
    link7 = spec.find_body("link7")
    if link7 is None:
        raise SystemExit(f"{urdf}: no link7")
    flange = link7.add_body()
    flange.name = "link8"
    flange.pos = [0.0, 0.0, float(mount["flange_offset_m"])]
    z = 0.0
    parent = flange
    for name in ("sensor", "sander"):
        part = mount[name]
        body = parent.add_body()
        body.name = "ft_sensor" if name == "sensor" else "sander"
        body.pos = [0.0, 0.0, z]
        length, radius, mass = float(part["length_m"]), float(part["radius_m"]), float(part["mass_kg"])
        body.mass = mass
        body.ipos = [0.0, 0.0, 0.5 * length]
        body.inertia = cylinder_inertia(mass, radius, length)
        body.explicitinertial = True
        parent, z = body, length
    pad = parent.add_site()
    pad.name = "pad"
    pad.pos = [0.0, 0.0, z]
    pad.quat = [0.0, 1.0, 0.0, 0.0]  # 180 deg about x: the pad's z points back at the arm
    for i in range(1, 8):
        joint = next(j for j in spec.joints if j.name == f"joint{i}")
        joint.damping = DAMPING[i - 1]
        joint.armature = ARMATURE[i - 1]
        joint.frictionloss = 0.0
    model = spec.compile()
    return spec, model


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", type=Path)
    ap.add_argument("--urdf", type=Path, default=None, help="default: franka_sim/models/fr3.urdf")
    ap.add_argument("--mount", default=None, help="mount description as JSON (default: robosand's)")
    args = ap.parse_args(argv)
    if args.urdf is None:
        import franka_sim

        args.urdf = Path(franka_sim.__file__).parent / "models" / "fr3.urdf"
    mount = json.loads(args.mount) if args.mount else DEFAULT_MOUNT
    spec, model = build(args.urdf, mount)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    tmp = args.out.with_suffix(".tmp")
    tmp.write_text(spec.to_xml())
    tmp.replace(args.out)
    total = sum(model.body_mass)
    print(f"{args.out}: {model.nbody} bodies, {model.njnt} joints, {total:.3f} kg, "
          f"pad {sum(float(mount[k]['length_m']) for k in ('sensor', 'sander')):.3f} m past the flange")
    return 0


if __name__ == "__main__":
    sys.exit(main())
