"""``robosand arm``: the manipulator on its own (status, home), for bring-up and checks."""

from __future__ import annotations

import json

import click

from .common import FiniteRange  # float options: finite only

BACKENDS = ["franka"]


def _backend_options(f):
    f = click.option("--robot-ip", "robot_ip", required=True, metavar="HOST",
                     help="The robot's FCI address (the control box's, not Desk's shop-floor port).")(f)
    f = click.option("--backend", type=click.Choice(BACKENDS), default="franka", show_default=True,
                     help="Which arm driver.")(f)
    f = click.option("--timeout", type=FiniteRange(min=0, min_open=True, max=3600), default=3.0, show_default=True,
                     help="Seconds to wait for the robot to answer.")(f)
    return f


@click.group(name="arm")
def arm():
    """The arm on its own: its state, and a move to the home pose.

    \b
      robosand arm status --backend franka --robot-ip 172.16.0.2 --json
      robosand arm home --robot-ip 172.16.0.2
    """


@arm.command()
@_backend_options
@click.option("--json", "as_json", is_flag=True, help="Print the status as one JSON object.")
def status(backend, robot_ip, timeout, as_json):
    """Connect, read one robot state and print it: mode, joints, flange pose, active errors.

    An unreachable robot: the error names the host; exit status 1.
    """
    from ..devices import DeviceError
    from ..devices.franka.arm import FrankaArm
    from ..devices.franka.model import fr3_kinematics, pose_dict

    try:
        with FrankaArm(robot_ip, connect_timeout=timeout) as a:
            st = a.read()
    except DeviceError as exc:
        if as_json:
            click.echo(json.dumps({"connected": False, "robot_mode": None, "q": None, "flange_pose": None,
                                   "errors": [str(exc)]}))
        raise
    kin = fr3_kinematics()
    out = {"connected": True, "robot_mode": st.robot_mode, "q": [float(v) for v in st.q],
           "flange_pose": pose_dict(*kin.frame(st.q, "link8")), "errors": list(st.errors)}
    if as_json:
        click.echo(json.dumps(out))
        return
    p = out["flange_pose"]["position_m"]
    click.echo(f"robot {robot_ip}: connected, mode {st.robot_mode}")
    click.echo("q (rad): " + " ".join(f"{v:+.4f}" for v in st.q))
    click.echo(f"flange (m): x {p[0]:+.4f}  y {p[1]:+.4f}  z {p[2]:+.4f}")
    click.echo("errors: " + (", ".join(st.errors) if st.errors else "none"))


@arm.command()
@_backend_options
@click.option("--max-time", type=FiniteRange(min=0, min_open=True, max=86400), default=30.0, show_default=True, help="Give up after this many seconds.")
@click.option("--json", "as_json", is_flag=True, help="Print the result as one JSON object.")
def home(backend, robot_ip, timeout, max_time, as_json):
    """Move to the home pose within the joint limits (a fraction of the FR3's velocity,
    acceleration and jerk limits), then stop.

    Home: q = (0, -pi/4, 0, -3pi/4, 0, pi/2, pi/4) rad, the flange 0.307 m in front of the
    base and 0.590 m up, pointing down. A reflex or a lost connection: exit status 1.
    """
    import time

    import numpy as np

    from ..devices.franka.model import HOME_Q, fr3_kinematics, pose_dict
    from ..app.franka import peak_command
    from ..devices.franka.process import FrankaArmProcess

    target = np.array(HOME_Q)
    t0 = time.monotonic()
    # the 1 kHz loop in its own process: this one's interpreter lock cannot hold it up
    a = FrankaArmProcess(robot_ip, connect_timeout=timeout)
    a.start()
    try:
        st = a.move_to(target, timeout=max_time)
    finally:
        a.stop()
    peak = a.max_command_step
    kin = fr3_kinematics()
    out = {"reached": True, "seconds": round(time.monotonic() - t0, 3), "q": [float(v) for v in st.q],
           "max_error_rad": float(np.max(np.abs(st.q - target))), "flange_pose": pose_dict(*kin.frame(st.q, "link8")),
           "peak_command": peak_command(peak)}
    if as_json:
        click.echo(json.dumps(out))
    else:
        click.echo(f"robot {robot_ip}: at home in {out['seconds']:.2f} s (max joint error {out['max_error_rad']:.1e} rad)")
