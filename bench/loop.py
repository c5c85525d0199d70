"""Benchmark: the operator loop (Fig. 2.1) on the twin.

Targets: tick compute p99 <= 0.25 ms and period jitter p99 <= 0.2 ms at 500 Hz and 1 kHz in
real time, with the MCAP run log on and off (the log's encoding and writing run in a writer
process). Tick compute is input -> ... -> joint command (the controller's work); the twin's
physics and the log are timed apart. Each real-time configuration runs ``--repeats`` times
(default 3) and the table gives the median and the range; the machine's load average (1 min)
before and after each run is printed, since the loop shares the cores with whatever else runs.

    python bench/loop.py [--repeats 3] [--duration 10] [--busy-wait] [--fifo]

``--fifo`` runs the real-time loops under SCHED_FIFO 40 (as ``teleop --backend franka`` does,
where the kernel permits it): what a loaded machine's other processes then take from the loop.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from _common import print_table  # noqa: E402

from robosand.config import Config  # noqa: E402
from robosand.app.session import build_twin_run  # noqa: E402


def one(rate, realtime, duration, log=False, busy=False, fifo=False):
    from robosand.app.franka import LOOP_PRIORITY, loop_priority

    cfg = Config().replace("teleop", busy_wait=busy)
    logger = None
    if log:
        from robosand.runtime.runlog import RunLogger

        logger = RunLogger(Path(tempfile.mkdtemp()) / "run.mcap")
    run = build_twin_run(cfg, rate=rate, logger=logger)
    with loop_priority(LOOP_PRIORITY if (fifo and realtime) else None) as prio:
        t0 = time.perf_counter()
        s = run.loop.run(duration, realtime=realtime)
        wall = time.perf_counter() - t0
    if fifo and realtime and not prio.realtime:
        print("note: SCHED_FIFO not permitted here; the loop ran at normal priority", file=sys.stderr)
    if logger is not None:
        logger.close()
    return s, wall


def _med(values) -> str:
    v = np.asarray(values, dtype=float)
    return f"{np.median(v):.3f} ({v.min():.3f}-{v.max():.3f})" if v.size > 1 else f"{v[0]:.3f}"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--busy-wait", action="store_true", help="also the busy-wait configurations")
    ap.add_argument("--fifo", action="store_true", help="real-time loops under SCHED_FIFO 40")
    a = ap.parse_args(argv)
    rows = []
    for rate in (100.0, 500.0, 1000.0):
        s, wall = one(rate, False, a.duration)
        rows.append((f"{rate:g} Hz, simulated time", f"{s['tick_compute_p99_ms']:.3f}", "-", "-",
                     f"{1e3 * wall / s['ticks']:.3f}", f"{s['force_tracking_rmse_n']:.3f}", "-"))
    configs = [(500.0, False, False), (500.0, True, False), (1000.0, False, False), (1000.0, True, False)]
    if a.busy_wait:
        configs += [(500.0, True, True), (1000.0, True, True)]
    for rate, log, busy in configs:
        comp, jit, over, per_tick, rmse, loads = [], [], [], [], [], []
        for _ in range(a.repeats):
            l0 = os.getloadavg()[0]
            s, wall = one(rate, True, a.duration, log, busy, a.fifo)
            loads.append((l0, os.getloadavg()[0]))
            comp.append(s["tick_compute_p99_ms"])
            jit.append(s["period_jitter_p99_ms"])
            over.append(s["overruns"])
            per_tick.append(1e3 * wall / s["ticks"])
            rmse.append(s["force_tracking_rmse_n"])
        load = f"{min(min(x) for x in loads):.1f}-{max(max(x) for x in loads):.1f}"
        rows.append((f"{rate:g} Hz, real time{', busy-wait' if busy else ''}{' + MCAP log' if log else ''}",
                     _med(comp), _med(jit), f"{int(np.median(over))}", _med(per_tick), _med(rmse), load))
    print_table(f"Operator loop on the twin: the stroke in constant-MRR mode ({a.duration:g} s; real time"
                f"{' under SCHED_FIFO' if a.fifo else ''}: "
                f"median (range) of {a.repeats} runs)", rows,
                ("run", "tick compute p99 (ms)", "period jitter p99 (ms)", "overruns", "wall per tick (ms)",
                 "force RMSE (N)", "load avg (1 min)"))


if __name__ == "__main__":
    main()
