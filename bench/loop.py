"""Benchmark: the operator loop (Fig. 2.1) on the twin.

Targets: tick compute p99 <= 0.25 ms (so 1 kHz is possible);
period jitter p99 <= 0.2 ms at 500 Hz in real time on an idle core.
Tick compute is input -> ... -> joint command (the controller's work); the twin's
physics and the log are timed apart.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path


sys.path.insert(0, str(Path(__file__).parent))
from _common import print_table  # noqa: E402

from robosand.config import Config  # noqa: E402
from robosand.app.session import build_twin_run  # noqa: E402


def one(rate, realtime, duration, log=False, busy=False):
    cfg = Config().replace("teleop", busy_wait=busy)
    logger = None
    if log:
        from robosand.runtime.runlog import RunLogger

        logger = RunLogger(Path(tempfile.mkdtemp()) / "run.mcap")
    run = build_twin_run(cfg, rate=rate, logger=logger)
    t0 = time.perf_counter()
    s = run.loop.run(duration, realtime=realtime)
    wall = time.perf_counter() - t0
    if logger is not None:
        logger.close()
    return s, wall


def main():
    rows = []
    for rate in (100.0, 500.0, 1000.0):
        s, wall = one(rate, False, 10.0)
        rows.append((f"{rate:g} Hz, simulated time", f"{s['tick_compute_p99_ms']:.3f}", "-", "-",
                     f"{1e3 * wall / s['ticks']:.3f}", f"{s['force_tracking_rmse_n']:.3f}"))
    for rate, log, busy in ((500.0, False, False), (500.0, True, False), (1000.0, False, False),
                            (500.0, False, True), (1000.0, False, True), (1000.0, True, True)):
        s, wall = one(rate, True, 10.0, log, busy)
        rows.append((f"{rate:g} Hz, real time{', busy-wait' if busy else ''}{' + MCAP log' if log else ''}", f"{s['tick_compute_p99_ms']:.3f}",
                     f"{s['period_jitter_p99_ms']:.3f}", str(s["overruns"]), f"{1e3 * wall / s['ticks']:.3f}",
                     f"{s['force_tracking_rmse_n']:.3f}"))
    print_table("Operator loop on the twin: the stroke in constant-MRR mode (10 s)", rows,
                ("run", "tick compute p99 (ms)", "period jitter p99 (ms)", "overruns", "wall per tick (ms)",
                 "force RMSE (N)"))


if __name__ == "__main__":
    main()
