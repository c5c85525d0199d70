"""Benchmark: IK warm-start time per call (the loop's every-tick call) and the safety supervisor's update.

Targets (kinematics / safety brief): warm-started IK p99 <= 0.1-0.15 ms for small moves;
supervisor update <= 10 us per call.
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from _common import print_table  # noqa: E402

from robosand.config import Config  # noqa: E402
from robosand.kinematics import Robot  # noqa: E402
from robosand.runtime.safety import Observation, SafetySupervisor  # noqa: E402


def _pct(ts):
    a = np.asarray(ts) * 1e6
    return f"{np.percentile(a, 50):.1f}", f"{np.percentile(a, 99):.1f}", f"{a.mean():.1f}"


def main():
    t0 = time.perf_counter()
    robot = Robot.load()
    load = time.perf_counter() - t0
    rows = [("Robot.load (URDF, pinocchio)", f"{load * 1e3:.1f} ms", "", "", "")]

    # warm-started IK along the thesis's sinusoidal stroke at 1 kHz (0.18 m/s peak, normal wobbling)
    rate, n = 1000.0, 20000
    q = robot.q_home.copy()
    ts, its = [], []
    for k in range(n):
        t = k / rate
        p = np.array([1.0 + 0.2 * math.sin(0.9 * t), 0.5 + 0.05 * math.sin(3 * t), 0.12])
        a = np.array([0.3 * math.sin(2 * t), 0.3 * math.cos(2 * t), 1.0])
        s = time.perf_counter()
        res = robot.ik(p, a, q)
        ts.append(time.perf_counter() - s)
        q = res.q
        its.append(res.iterations)
    rows.append(("ik, warm start, 1 kHz stroke (20,000 ticks)", *_pct(ts[10:]), f"{np.mean(its):.2f}"))

    # cold: from home to a random reachable pose (tilt up to 45 deg)
    rng = np.random.default_rng(0)
    ts, its = [], []
    for _ in range(2000):
        tilt, az = rng.uniform(0, math.radians(45)), rng.uniform(0, 2 * math.pi)
        a = np.array([math.sin(tilt) * math.cos(az), math.sin(tilt) * math.sin(az), math.cos(tilt)])
        p = rng.uniform([0.5, 0.2, 0.0], [1.4, 0.8, 0.3])
        s = time.perf_counter()
        res = robot.ik(p, a, robot.q_home)
        ts.append(time.perf_counter() - s)
        its.append(res.iterations)
    rows.append(("ik, cold start from home (2,000 poses)", *_pct(ts), f"{np.mean(its):.2f}"))

    ts = []
    for _ in range(5000):
        s = time.perf_counter()
        robot.fk(q)
        ts.append(time.perf_counter() - s)
    rows.append(("fk (pad pose)", *_pct(ts), ""))

    # supervisor: a healthy sanding tick (the common case) and a tick with a fault
    sup = SafetySupervisor.from_config(Config())
    obs = Observation(t=0.0, force=0.0, rpm=5900.0, engage=False, f_ref=15.0)
    sup.update(obs)
    obs.engage = True
    ts = []
    for k in range(1, 50001):
        obs.t = k * 1e-3
        obs.force = 15.0 + 0.05 * math.sin(k)
        obs.rpm = 5800.0 + 10 * math.cos(k)
        s = time.perf_counter()
        sup.update(obs)
        ts.append(time.perf_counter() - s)
    assert sup.state.value == "sanding" and not sup.faults
    rows.append(("SafetySupervisor.update, healthy tick (50,000)", *_pct(ts), ""))
    ts = []
    obs.estop = True
    for k in range(50001, 60001):
        obs.t = k * 1e-3
        s = time.perf_counter()
        sup.update(obs)
        ts.append(time.perf_counter() - s)
    rows.append(("SafetySupervisor.update, E-stop held (10,000)", *_pct(ts), ""))
    print_table("IK (pinocchio, 7 joints, 5-D task) and safety supervisor, per call",
                rows, ("what", "p50 (us)", "p99 (us)", "mean (us)", "mean iterations"))


if __name__ == "__main__":
    main()
