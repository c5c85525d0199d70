"""The fault matrix: every fault kind x phase (approach, mid-sanding, turnaround) x mode, at 100 Hz and 1 kHz.

Each case is a short simulated-time twin run (``--fast``) of the thesis stroke with one fault injected
at the phase's time; the assertions read the loop's record (the measured force the F/T sensor gave
the loop, and the state): the fault is detected, the measured force is below 2 N within 100 ms of
detection, the run does not end sanding and its final measured force is below 2 N. The numbers are
collected into the README's Safety table by :func:`matrix` (``python tests/test_fault_matrix.py``).
"""

import dataclasses
import math
import os

import numpy as np
import pytest

from robosand.app.session import build_twin_run
from robosand.config import Config
from robosand.runtime.faults import FaultSpec
from robosand.runtime.safety import FAULT_KINDS

# A short operator script (the stroke's speed and trigger, without its 3 s lead-in): hover 0.2 s, then
# engage and move +x at full stick, reverse at 1.3 s. Healthy at 100 Hz and 1 kHz: approach 0.20-0.51 s,
# contact from 0.52 s, the pad at its x maximum (velocity reversing) at 1.46-1.48 s.
SCRIPT = "t_s,stick_x,stick_y,trigger,buttons\n0,0,0,0,\n0.2,1,0,0.5,\n1.3,-1,0,0.5,\n3.0,-1,0,0.5,\n"
PHASES = {"approach": 0.35, "mid-sanding": 0.9, "turnaround": 1.465}
MODES = ("constant-force", "constant-mrr", "map-aware")
RATES = (100.0, 1000.0)
UNLOADED = 2.0  # N: the target
WINDOW = 0.100  # s: within this of detection
FAULT_LEN = 0.2  # s: each injected fault lasts this long
AFTER = 0.45  # s: each case runs this long past the fault's start


def _cfg():
    """The defaults with a coarser pre-run scan (100 x 100 beams: the build costs 0.2 s, not 0.5 s)."""
    cfg = Config()
    return dataclasses.replace(cfg, teleop=dataclasses.replace(cfg.teleop, scan_lines=100, scan_beams=100))


# Faults of the force measurement itself: while one lasts, the F/T reading the loop gets is not the
# force on the part (NaN, frozen, or absent), so the part's load is read from the twin's contact force
# (what a healthy sensor would measure); loop-stall too, since the loop takes no reading while stalled.
SENSOR_BLIND = {"ft-nan", "ft-stuck", "ft-dropout", "ft-spike", "loop-stall"}


class _Steps:
    """The twin itself, with the contact force noted after every step of the world (stalls included)."""

    def __init__(self, backend):
        self.backend, self.t, self.f = backend, [], []

    def step(self, dt=None):
        self.backend.step(dt)
        self.t.append(self.backend.t)
        self.f.append(self.backend.force_true)

    def __getattr__(self, name):
        return getattr(self.backend, name)


def run_case(kind, phase, mode, rate, cfg=None, script=None):
    """One case: (detection delay s, time until the load < 2 N s, max load after detection N, summary).

    The load is the measured force of the loop's record, except for :data:`SENSOR_BLIND` faults (the twin's
    contact force, sampled every world step)."""
    t0 = PHASES[phase]
    kw = {"target_depth": 5e-6} if mode == "map-aware" else {}
    if script is None:
        script = _script()
    run = build_twin_run(cfg or _cfg(), mode=mode, rate=rate, faults=[FaultSpec(kind, t0, FAULT_LEN)],
                         input_spec=f"script:{script}", **kw)
    world = run.loop.world = _Steps(run.backend)
    s = run.loop.run(t0 + AFTER, realtime=False)
    ev = [f for f in s["faults"] if f["kind"] == kind]
    if not ev:
        return None, None, None, s
    td = ev[0]["t_s"]
    if kind in SENSOR_BLIND:
        t, f = np.asarray(world.t) - 1.0 / rate, np.asarray(world.f)  # the force at a step's start
    else:
        r = run.loop.record.arrays()
        t, f = r["t"], r["f_meas"]
    after = t >= td - 1e-9
    below = np.flatnonzero(after & (f < UNLOADED))
    t_unload = float(t[below[0]] - td) if below.size else math.inf
    return td - t0, t_unload, float(np.nanmax(np.where(after, f, -np.inf))), s


def _script():
    import tempfile

    path = os.path.join(tempfile.gettempdir(), f"robosand-fault-matrix-{os.getpid()}.csv")
    with open(path, "w") as fh:
        fh.write(SCRIPT)
    return path


def check(cases):
    """Run the cases; every fault detected, the load below 2 N within 100 ms, the run ends off the part."""
    slow, missed, rows = [], [], {}
    for c in cases:
        det, unload, fmax, s = rows[c] = run_case(*c)
        if det is None:
            missed.append(c)
            continue
        if not unload <= WINDOW:
            slow.append((c, unload))
        assert s["final_state"] != "sanding", c
        assert s["final_force_n"] < UNLOADED, (c, s["final_force_n"])
    assert not missed, f"faults never detected: {missed}"
    assert not slow, f"load not below {UNLOADED} N within {WINDOW * 1e3:.0f} ms of detection: {slow}"
    return rows


# In `make test`: every kind x phase for constant force and constant MRR at 100 Hz and 1 kHz, and for the map-aware
# law at 1 kHz (every phase, 36 s on this loaded 2-core machine) and at 100 Hz mid-sanding. The map-aware law here is
# the footprint choice (a uniform target, no forecast): its per-tick dot product over the pad's 13,000 cells took
# ~15 ms on OpenBLAS's thread pool on this machine; a loop's run now holds BLAS on one thread (0.6 ms), so a 1 kHz
# case costs 1-2 s instead of 30-96 s. `python tests/test_fault_matrix.py` prints the README's table.
GROUPS = [(m, r, tuple(PHASES)) for m in ("constant-force", "constant-mrr") for r in RATES]
GROUPS += [("map-aware", 100.0, ("mid-sanding",)), ("map-aware", 1000.0, tuple(PHASES))]


@pytest.mark.parametrize("mode, rate, phases", GROUPS, ids=[f"{m}-{r:.0f}Hz" for m, r, _ in GROUPS])
def test_every_fault_unloads_the_part_within_100ms(mode, rate, phases):
    check([(k, p, mode, rate) for p in phases for k in FAULT_KINDS])


def matrix():
    """The table of the README's Safety part: per kind, the worst case over the cases of :data:`GROUPS`."""
    res = check([(k, p, m, r) for m, r, phases in GROUPS for p in phases for k in FAULT_KINDS])
    print("| fault | detected after (ms, max) | force < 2 N after (ms, max) | max force after detection (N) |")
    print("|---|---|---|---|")
    for k in FAULT_KINDS:
        rows = [v for c, v in res.items() if c[0] == k and v[0] is not None]
        print(f"| {k} | {max(r[0] for r in rows) * 1e3:.0f} | {max(r[1] for r in rows) * 1e3:.0f} | "
              f"{max(r[2] for r in rows):.1f} |")


if __name__ == "__main__":
    matrix()
