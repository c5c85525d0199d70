"""Benchmark: the operator loop (Fig. 2.1) on the twin.

Targets: tick compute p99 <= 0.25 ms and period jitter p99 <= 0.2 ms at 500 Hz and 1 kHz in
real time, with the MCAP run log on and off (the log's encoding and writing run in a writer
process). Tick compute is input -> ... -> joint command (the controller's work); the twin's
physics and the log are timed apart. The table also gives the loop thread's CPU time over the
same span (p99): equal to the wall time unless the thread lost its core. Each real-time configuration runs ``--repeats`` times
(default 3) and the table gives the median and the range; the machine's load average (1 min)
before and after each run is printed, since the loop shares the cores with whatever else runs.

    python bench/loop.py [--repeats 3] [--duration 10] [--busy-wait] [--fifo]
                         [--map-aware-rates 100,500,1000] [--map-aware-duration 20] [--compare-seeds 3]

``--fifo`` runs the real-time loops under SCHED_FIFO 40 (as ``teleop --backend franka`` does,
where the kernel permits it): what a loaded machine's other processes then take from the loop.
``--calls`` counts the Python functions and builtins each stage calls per tick (simulated time); ``--cold`` times
the stages in simulated time with the caches thrashed between ticks (the tick's own cost, load aside).
``--stages`` profiles the real-time tick at 1 kHz and 500 Hz with the log off and on: each stage's
p50 / p99 in wall time and in the loop thread's CPU time (``time.thread_time_ns``), the tick compute
(input read to joint command: what a real cell's loop pays before its command goes out), the
twin's world step (the world, which a real cell does not pay), the record and the log's enqueue,
and what the p99 ticks of the tick compute had in them (a collection, a page fault, the thread
kept off its core, the log's hand-over to its writer the tick before, a long world step before).

Then the map-aware law in real time on its three targets (``--map-aware-only``: only that): bench/loop_mapaware.py,
whose docstring says what it measures; ``--law-profile`` its simulated-time profile.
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
import loop_mapaware  # noqa: E402
from loop_mapaware import _schedstat  # noqa: E402


def one(rate, realtime, duration, log=False, busy=False, fifo=False):
    from robosand.app.franka import LOOP_PRIORITY, loop_priority

    cfg = Config().replace("teleop", busy_wait=busy)
    logger = None
    if log:
        from robosand.runtime.runlog import RunLogger

        logger = RunLogger(Path(tempfile.mkdtemp()) / "run.mcap")
    run = build_twin_run(cfg, rate=rate, logger=logger)
    cpu = _compute_cpu(run.loop) if realtime else None
    with loop_priority(LOOP_PRIORITY if (fifo and realtime) else None) as prio:
        t0 = time.perf_counter()
        s = run.loop.run(duration, realtime=realtime)
        wall = time.perf_counter() - t0
    if fifo and realtime and not prio.realtime:
        print("note: SCHED_FIFO not permitted here; the loop ran at normal priority", file=sys.stderr)
    if logger is not None:
        logger.close()
    if cpu:
        s["tick_cpu_p99_ms"] = float(np.percentile(np.asarray(cpu, dtype=float), 99) / 1e6)
    return s, wall


def _compute_cpu(loop) -> list:
    """The loop thread's CPU time (ns) over each tick's compute, its first stage's start to its command (two
    ``time.thread_time_ns`` calls a tick, about 1 us): equal to the wall time unless the thread lost the core."""
    out, t0 = [], [0]
    sense, actuate = loop.sense, loop.actuate

    def timed_sense(st):
        t0[0] = time.thread_time_ns()
        sense(st)

    def timed_actuate(st):
        actuate(st)
        out.append(time.thread_time_ns() - t0[0])

    loop.sense, loop.actuate = timed_sense, timed_actuate
    return out


def _med(values) -> str:
    v = np.asarray(values, dtype=float)
    return f"{np.median(v):.3f} ({v.min():.3f}-{v.max():.3f})" if v.size > 1 else f"{v[0]:.3f}"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--busy-wait", action="store_true", help="also the busy-wait configurations")
    ap.add_argument("--fifo", action="store_true", help="real-time loops under SCHED_FIFO 40")
    ap.add_argument("--stages", action="store_true", help="only the per-stage profile of the real-time tick")
    ap.add_argument("--calls", action="store_true", help="only the calls per tick and stage (simulated time, 1 kHz)")
    ap.add_argument("--cold", action="store_true", help="only the stages' times in simulated time with the caches "
                    "thrashed between ticks (500 Hz and 1 kHz)")
    ap.add_argument("--map-aware-only", action="store_true", help="only the map-aware table (and --compare-seeds)")
    loop_mapaware.add_arguments(ap)
    a = ap.parse_args(argv)
    if a.law_profile:
        loop_mapaware.run(a)
        return
    if a.stages:
        stages_table(a)
        return
    if a.calls:
        calls_table()
        return
    if a.cold:
        cold_table(a)
        return
    if not a.map_aware_only:
        constant_mrr(a)
    loop_mapaware.run(a)


STAGES = ("sense", "path", "reference", "supervise", "control", "actuate", "advance", "publish")


def stage_profile(rate: float, log: bool, duration: float, fifo: bool = True) -> dict:
    """One real-time constant-MRR run with every stage timed (wall and the loop thread's CPU, ns) per tick, the
    twin's world step inside ``advance`` apart, and per tick: page faults, collections, the log's hand-overs to its
    writer, the thread's run delay (runnable, off the core). Returns the per-tick arrays (ms) and the summary."""
    import gc
    import resource

    from robosand.app.franka import LOOP_PRIORITY, loop_priority

    logger = None
    if log:
        from robosand.runtime.runlog import RunLogger

        logger = RunLogger(Path(tempfile.mkdtemp()) / "run.mcap")
    run = build_twin_run(Config(), rate=rate, logger=logger)
    loop = run.loop
    n = int(duration * rate) + int(rate) + 16
    W, C = np.zeros((n, len(STAGES) + 1)), np.zeros((n, len(STAGES) + 1))  # the last column: the world step
    ev = {k: np.zeros(n) for k in ("minflt", "gc", "send", "delay")}
    k, ngc, fd = [0], [0], [None]

    def on_gc(phase, info):
        if phase == "start":
            ngc[0] += 1

    gc.callbacks.append(on_gc)
    if logger is not None:
        send = logger._send

        def counted_send():
            ev["send"][k[0]] += 1
            send()

        logger._send = counted_send
    wstep = loop.world.step

    def timed_world(dt=None):
        w0, c0 = time.perf_counter_ns(), time.thread_time_ns()
        wstep(dt)
        W[k[0], -1] += time.perf_counter_ns() - w0
        C[k[0], -1] += time.thread_time_ns() - c0

    loop.world.step = timed_world
    for j, name in enumerate(STAGES):
        def timed(st, f=getattr(loop, name), j=j):
            w0, c0 = time.perf_counter_ns(), time.thread_time_ns()
            f(st)
            W[k[0], j] += time.perf_counter_ns() - w0
            C[k[0], j] += time.thread_time_ns() - c0

        setattr(loop, name, timed)
    tick = loop.tick

    def timed_tick(st):
        if fd[0] is None:  # opened by the loop's thread: its own schedstat
            fd[0] = os.open("/proc/thread-self/schedstat", os.O_RDONLY)
        i = k[0]
        f0, g0, (_, d0) = resource.getrusage(resource.RUSAGE_THREAD).ru_minflt, ngc[0], _schedstat(fd[0])
        ok = tick(st)
        ev["minflt"][i] = resource.getrusage(resource.RUSAGE_THREAD).ru_minflt - f0
        ev["gc"][i], ev["delay"][i] = ngc[0] - g0, _schedstat(fd[0])[1] - d0
        k[0] = min(i + 1, n - 1)
        return ok

    loop.tick = timed_tick
    l0 = os.getloadavg()[0]
    try:
        with loop_priority(LOOP_PRIORITY if fifo else None):
            s = loop.run(duration, realtime=True)
    finally:
        gc.callbacks.remove(on_gc)
        if logger is not None:
            logger.close()
    m = k[0]
    s["load"] = (l0, os.getloadavg()[0])
    rec = loop.record.arrays()
    return {"wall": W[:m] / 1e6, "cpu": C[:m] / 1e6, "compute": rec["compute_s"][:m] * 1e3,
            "period": rec["period_s"][:m] * 1e3, **{k_: v[:m] for k_, v in ev.items()}, "summary": s}


def p99_ticks(p: dict, rate: float) -> str:
    """What the ticks at or above the tick compute's p99 had in them, against all ticks."""
    comp, cpu, wall = p["compute"], p["cpu"], p["wall"]
    top = np.flatnonzero(comp >= np.percentile(comp, 99))
    top = top[top > 0]
    world = wall[:, -1]
    long_world = world > np.percentile(world, 90)
    cc = cpu[:, :6].sum(1)
    parts = {
        "thread CPU / wall": f"{np.median(cc[top] / comp[top]):.2f}",
        "a collection": int((p["gc"][top] > 0).sum()),
        "a page fault": f"{int((p['minflt'][top] > 0).sum())} (all ticks {100 * (p['minflt'] > 0).mean():.1f} %)",
        "kept off the core > 20 us": int((p["delay"][top] > 2e4).sum()),
        "the log's hand-over the tick before": f"{int((p['send'][top - 1] > 0).sum())} "
                                               f"(all ticks {100 * (p['send'] > 0).mean():.1f} %)",
        "a world step over its p90 before": f"{int(long_world[top - 1].sum())} (10 %)",
        "late (period over 1.25 T)": int((p["period"][top] > 1250.0 / rate).sum()),
    }
    return f"{top.size} ticks: " + ", ".join(f"{k} {v}" for k, v in parts.items())


def late_after(p: dict, rate: float) -> str:
    """The ticks whose period was more than 0.2 ms off, and how many came after a tick (its stages, the world step in)
    that ran past the period less the pacer's spin: those a loop whose tick fits would not have; the period jitter
    p99 over the ticks after a tick that fit."""
    from robosand.config import Config as _C

    T = 1e3 / rate
    spin = _C().teleop.spin_us * 1e-3
    whole = p["wall"][:, :8].sum(1)  # ms: the whole tick, world step in
    per = p["period"][1:]
    prev_long = whole[:-1] > T - spin
    off = np.abs(per - T) > 0.2
    fit = ~prev_long
    j = float(np.percentile(np.abs(per[fit] - T), 99)) if fit.any() else float("nan")
    return (f"{int(off.sum())} more than 0.2 ms off, {int((off & prev_long).sum())} of them after a tick that ran past "
            f"{T - spin:.2f} ms ({100 * prev_long.mean():.1f} % of ticks did); jitter p99 after a tick that fit {j:.3f} ms")


def stages_table(a) -> None:
    names = ("sense", "path", "law (reference)", "supervise", "control", "actuate (goal, IK, command)", "law booking",
             "record + log (publish)", "world step (twin)")
    for rate in (1000.0, 500.0):
        for log in (False, True):
            runs = [stage_profile(rate, log, a.duration, a.fifo) for _ in range(a.repeats)]
            rows = []

            def row(name, w, c):
                rows.append((name, _med([np.median(x) for x in w]), _med([np.percentile(x, 99) for x in w]),
                             _med([np.median(x) for x in c]), _med([np.percentile(x, 99) for x in c])))

            for j, name in enumerate(names):
                if j == 6:  # advance less the world step: the laws' bookkeeping
                    row(name, [r["wall"][:, 6] - r["wall"][:, -1] for r in runs],
                        [r["cpu"][:, 6] - r["cpu"][:, -1] for r in runs])
                elif j == 8:
                    row(name, [r["wall"][:, -1] for r in runs], [r["cpu"][:, -1] for r in runs])
                else:
                    row(name, [r["wall"][:, j] for r in runs], [r["cpu"][:, j] for r in runs])
            row("tick compute (sense to command)", [r["compute"] for r in runs], [r["cpu"][:, :6].sum(1) for r in runs])
            row("the loop's whole work (world step out)", [r["wall"][:, :8].sum(1) - r["wall"][:, -1] for r in runs],
                [r["cpu"][:, :8].sum(1) - r["cpu"][:, -1] for r in runs])
            row("whole tick (world step in)", [r["wall"][:, :8].sum(1) for r in runs], [r["cpu"][:, :8].sum(1) for r in runs])
            loads = [r["summary"]["load"] for r in runs]
            jit = [r["summary"]["period_jitter_p99_ms"] for r in runs]
            over = [r["summary"]["overruns"] for r in runs]
            print_table(f"The real-time tick per stage, {rate:g} Hz, log {'on' if log else 'off'} ({a.duration:g} s, "
                        f"{'SCHED_FIFO 40' if a.fifo else 'normal priority'}; median (range) of {a.repeats}; load "
                        f"{min(min(x) for x in loads):.1f}-{max(max(x) for x in loads):.1f}; period jitter p99 "
                        f"{_med(jit)} ms, overruns {int(np.median(over))})", rows,
                        ("stage", "wall p50 (ms)", "wall p99 (ms)", "thread CPU p50 (ms)", "thread CPU p99 (ms)"))
            for r in runs:
                print("  p99 ticks of the tick compute:", p99_ticks(r, rate))
            for r in runs:
                print("  late ticks:", late_after(r, rate))


def calls_table(rate: float = 1000.0, duration: float = 5.0) -> None:
    """Per tick and stage of the constant-MRR stroke in simulated time: the Python functions and the builtins
    (C functions and methods: ``tolist``, ``math.sqrt``, ...) it calls, counted with ``sys.setprofile``. Numpy's
    ufuncs and operators (``+``, ``@``, ``np.matmul``) and pinocchio's functions are not builtins and are not
    counted; the most called of the rest are listed."""
    import collections

    run = build_twin_run(Config(), rate=rate)
    loop = run.loop
    stages = STAGES[:6]
    py = {s_: collections.Counter() for s_ in stages}
    cc = {s_: collections.Counter() for s_ in stages}
    cur = [stages[0]]

    def prof(frame, event, arg):
        if event == "call":
            co = frame.f_code
            py[cur[0]][f"{Path(co.co_filename).name}:{co.co_name}"] += 1
        elif event == "c_call":
            cc[cur[0]][getattr(arg, "__qualname__", str(arg))] += 1

    for name in stages:
        def counted(st, f=getattr(loop, name), name=name):
            cur[0] = name
            sys.setprofile(prof)
            try:
                f(st)
            finally:
                sys.setprofile(None)

        setattr(loop, name, counted)
    s = loop.run(duration, realtime=False)
    n = s["ticks"]
    rows = []
    for name in stages:
        p = sum(py[name].values()) / n - 1.0  # less the stage's own frame ...
        c = sum(cc[name].values()) / n - 1.0  # ... and the profiler's switch-off
        top = ", ".join(f"{k} {v / n:.1f}" for k, v in (py[name] + cc[name]).most_common(6) if v / n >= 0.5
                        and not k.endswith(f":{name}") and k != "setprofile")
        rows.append((name, f"{p:.1f}", f"{c:.1f}", top))
    rows.append(("tick compute", f"{sum(float(r[1]) for r in rows):.1f}", f"{sum(float(r[2]) for r in rows):.1f}", ""))
    print_table(f"Calls per tick, constant-MRR stroke, {rate:g} Hz, simulated time ({n} ticks)", rows,
                ("stage", "Python calls", "builtin calls", "most called (per tick)"))


def cold_stages(rate: float, duration: float) -> np.ndarray:
    """Wall time (us) of each stage of the tick compute per tick, the constant-MRR stroke in simulated time with
    the caches thrashed between ticks (8 MB read and some unrelated Python run, as a real-time loop's sleep on a
    shared machine leaves them): the tick's own cost without the machine's other work in the numbers."""
    import json

    run = build_twin_run(Config(), rate=rate)
    loop = run.loop
    n = int(duration * rate) + int(rate) + 16
    T = np.zeros((n, 6))
    k = [0]
    big = np.ones(1 << 20)
    junk = {"a": list(range(200)), "b": {str(i): 0.5 * i for i in range(100)}}
    for j, name in enumerate(STAGES[:6]):
        def timed(st, f=getattr(loop, name), j=j):
            t0 = time.perf_counter_ns()
            f(st)
            T[k[0], j] = time.perf_counter_ns() - t0

        setattr(loop, name, timed)
    tick = loop.tick

    def thrashed(st):
        big.sum()
        json.dumps(junk)
        sorted(junk["b"].items())
        ok = tick(st)
        k[0] = min(k[0] + 1, n - 1)
        return ok

    loop.tick = thrashed
    loop.run(duration, realtime=False)
    return T[:k[0]] / 1e3


def cold_table(a) -> None:
    rows = []
    for rate in (500.0, 1000.0):
        runs = [cold_stages(rate, 6.0) for _ in range(a.repeats)]
        for j, name in enumerate((*STAGES[:6], "tick compute")):
            x = [r.sum(1) if j == 6 else r[:, j] for r in runs]
            rows.append((f"{rate:g} Hz", name, _med([np.median(v) for v in x]), _med([np.percentile(v, 90) for v in x]),
                         _med([np.percentile(v, 99) for v in x])))
    print_table(f"The tick's stages in simulated time, caches thrashed between ticks (us; median (range) of {a.repeats} "
                "runs of 6 s)", rows, ("rate", "stage", "p50", "p90", "p99"))


def constant_mrr(a):
    rows = []
    for rate in (100.0, 500.0, 1000.0):
        s, wall = one(rate, False, a.duration)
        rows.append((f"{rate:g} Hz, simulated time", f"{s['tick_compute_p99_ms']:.3f}", "-", "-", "-",
                     f"{1e3 * wall / s['ticks']:.3f}", f"{s['force_tracking_rmse_n']:.3f}", "-"))
    configs = [(500.0, False, False), (500.0, True, False), (1000.0, False, False), (1000.0, True, False)]
    if a.busy_wait:
        configs += [(500.0, True, True), (1000.0, True, True)]
    for rate, log, busy in configs:
        comp, cpu, jit, over, per_tick, rmse, loads = [], [], [], [], [], [], []
        for _ in range(a.repeats):
            l0 = os.getloadavg()[0]
            s, wall = one(rate, True, a.duration, log, busy, a.fifo)
            loads.append((l0, os.getloadavg()[0]))
            comp.append(s["tick_compute_p99_ms"])
            cpu.append(s.get("tick_cpu_p99_ms", float("nan")))
            jit.append(s["period_jitter_p99_ms"])
            over.append(s["overruns"])
            per_tick.append(1e3 * wall / s["ticks"])
            rmse.append(s["force_tracking_rmse_n"])
        load = f"{min(min(x) for x in loads):.1f}-{max(max(x) for x in loads):.1f}"
        rows.append((f"{rate:g} Hz, real time{', busy-wait' if busy else ''}{' + MCAP log' if log else ''}",
                     _med(comp), _med(cpu), _med(jit), f"{int(np.median(over))}", _med(per_tick), _med(rmse), load))
    print_table(f"Operator loop on the twin: the stroke in constant-MRR mode ({a.duration:g} s; real time"
                f"{' under SCHED_FIFO' if a.fifo else ''}: "
                f"median (range) of {a.repeats} runs)", rows,
                ("run", "tick compute p99 (ms)", "its thread CPU p99 (ms)", "period jitter p99 (ms)", "overruns",
                 "wall per tick (ms)", "force RMSE (N)", "load avg (1 min)"))


if __name__ == "__main__":
    main()
