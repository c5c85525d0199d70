"""Benchmark: the map-aware law in real time (target: tick compute p99 <= 1 ms at 100 Hz, no overruns in a 20 s run).

    python bench/loop_mapaware.py [--repeats 3] [--fifo] [--map-aware-rates 100,500,1000] [--map-aware-duration 20]
                                  [--compare-seeds 3] [--law-profile]

(``bench/loop.py --map-aware-only`` runs the same.) The law on its three targets, as ``teleop --mode map-aware``
builds them: the stroke over a uniform 4 um target (``--target 4um --periods 2``: the footprint choice), the 50 um
bump under the scripted raster on the flat part (the planned field), and the same bump on the scanned sidewall part
(its target from the part's heights above a robust fit of its curved nominal surface). Per scenario and rate: tick
compute p50 / p99 in wall time and in the loop thread's CPU time, the whole tick's CPU p99 (the twin's world step
and the law's bookkeeping too), overruns, the late ticks and what made each late, period jitter p99, the re-plan
worker's time per step and the age of the field the tick swapped in (median of ``--repeats``), on the curved part
the stamp worker's time per stamp and the ticks that read the map with the last stamp outstanding, the loop thread's
page faults (in the first 0.5 s and over the run: a worker's fork shares the loop's pages copy-on-write until the
law copies them, ``depthmap.process.own_pages``), and the load average; a run whose sanding ended early prints why
(the supervisor's fault, the late tick's period). ``--compare-seeds N`` also runs the whole bump raster (78.5 s) in
real time and in simulated time on N seeds and prints the RMS error to the target of each (the re-plan's cadence in
real time is the worker's, not the tick's).
``--law-profile`` profiles the map-aware law's command in simulated time instead (deterministic), part by part per
scenario: each part's thread CPU per tick (the per-tick minimum of ``--repeats`` identical runs) and the
Python-level calls per tick where the guard binds and elsewhere.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from _common import print_table  # noqa: E402

from robosand.app.session import build_twin_run  # noqa: E402
from robosand.config import Config  # noqa: E402


# the map-aware law's targets as `teleop --mode map-aware` builds them (build_twin_run's arguments)
MAP_AWARE = {
    "stroke, uniform 4 um": dict(target_depth=4e-6, stroke_periods=2),
    "bump raster, flat part": dict(input_spec="script:raster", bump=(50e-6, 0.06, 0.0, 0.0)),
    "bump raster, scanned sidewall": dict(input_spec="script:raster", bump=(50e-6, 0.06, 0.0, 0.0),
                                          panel="sidewall"),
}


def _schedstat(fd) -> tuple[int, int]:
    """(ns on the CPU, ns runnable but waiting for it) of the calling thread (/proc/thread-self/schedstat)."""
    a = os.pread(fd, 64, 0).split()
    return int(a[0]), int(a[1])


def _tick_clocks(loop) -> dict:
    """Per tick, from the loop's thread: ``cpu`` its CPU time over the compute (ns); from the whole tick's end to the
    next one's start (the wait, pacing included) ``wait_wall``, ``wait_cpu`` and ``wait_delay`` (runnable but not
    running: another task held the core); over the whole tick (twin and bookkeeping too) ``tick_wall``,
    ``tick_cpu``, ``tick_delay``. A late tick is then one of: the previous tick ran long (its CPU), the loop's
    thread was kept off the core (run delay), or it slept past its wake-up (neither: the host ran something else
    on the virtual CPU, or the thread waited for a lock)."""
    import resource

    out = {k: [] for k in ("cpu", "wait_wall", "wait_cpu", "wait_delay", "tick_wall", "tick_cpu", "tick_delay", "minflt")}
    t0, fd, last = [0], [None], [None]
    sense, actuate, tick = loop.sense, loop.actuate, loop.tick

    def timed_sense(st):
        t0[0] = time.thread_time_ns()
        sense(st)

    def timed_actuate(st):
        actuate(st)
        out["cpu"].append(time.thread_time_ns() - t0[0])

    def timed_tick(st):
        if fd[0] is None:  # opened by the loop's thread: its own schedstat
            fd[0] = os.open("/proc/thread-self/schedstat", os.O_RDONLY)
        w0, c0, (_, d0) = time.perf_counter_ns(), time.thread_time_ns(), _schedstat(fd[0])
        f0 = resource.getrusage(resource.RUSAGE_THREAD).ru_minflt
        if last[0] is not None:
            out["wait_wall"].append(w0 - last[0][0])
            out["wait_cpu"].append(c0 - last[0][1])
            out["wait_delay"].append(d0 - last[0][2])
        ok = tick(st)
        w1, c1, (_, d1) = time.perf_counter_ns(), time.thread_time_ns(), _schedstat(fd[0])
        out["tick_wall"].append(w1 - w0)
        out["tick_cpu"].append(c1 - c0)
        out["tick_delay"].append(d1 - d0)
        out["minflt"].append(resource.getrusage(resource.RUSAGE_THREAD).ru_minflt - f0)  # the whole tick's page faults
        last[0] = (w1, c1, d1)
        return ok

    loop.sense, loop.actuate, loop.tick = timed_sense, timed_actuate, timed_tick
    return out


def late_ticks(period_s, clocks, rate: float) -> dict:
    """The ticks that started more than a quarter period late (the loop's own lateness rule, at least 0.5 ms), each
    put down to the largest of: the tick before ran long (its wall time past the period), the thread was kept off
    the core while it waited (run delay), or it slept past its wake-up (the rest of the lateness): counts, and the
    largest lateness (ms)."""
    T = 1.0 / rate
    per = np.asarray(period_s, dtype=float)[1:]
    n = min(per.size, len(clocks["wait_wall"]))
    per = per[:n]
    late = per - T
    prev_long = np.maximum(np.asarray(clocks["tick_wall"][:n], dtype=float) / 1e9 - T, 0.0)
    delay = np.asarray(clocks["wait_delay"][:n], dtype=float) / 1e9
    which = np.flatnonzero(late > max(0.25 * T, 5e-4))
    out = {"late": int(which.size), "ran long": 0, "kept off the core": 0, "overslept": 0,
           "max_late_ms": float(late.max() * 1e3) if n else 0.0}
    for k in which:
        parts = {"ran long": prev_long[k], "kept off the core": delay[k],
                 "overslept": late[k] - prev_long[k] - delay[k]}
        out[max(parts, key=parts.get)] += 1
    return out


def steal_s() -> float:
    """The machine's steal time so far (s, all CPUs: /proc/stat), the time the host ran something else."""
    with open("/proc/stat") as f:
        return int(f.readline().split()[8]) / os.sysconf("SC_CLK_TCK")


def what_ended_sanding(run) -> str:
    """Why the pad stopped sanding before the run's end: the supervisor's first fault while pressing (its detail, the
    late tick's period and compute) and the watchdog's lifts; '-' if it sanded to the end."""
    rec = run.loop.record.arrays()
    st = rec["state"]
    on = np.isin(st, ("approach", "sanding"))
    if not on.any():
        return "never pressed"
    sup = [f for f in run.loop.supervisor.faults if rec["t"][np.flatnonzero(on)[0]] <= f.t]
    wd = len(run.loop.watchdog.fired_at) if run.loop.watchdog is not None else 0
    if not sup:
        return f"- (watchdog lifts: {wd})"
    f = sup[0]
    k = int(np.searchsorted(rec["t"], f.t))
    k = min(k, len(st) - 1)
    return (f"{f.kind} at {f.t:.2f} s: {f.detail} (period {rec['period_s'][k] * 1e3:.1f} ms, compute "
            f"{rec['compute_s'][k] * 1e3:.2f} ms; watchdog lifts: {wd})")


def map_aware_run(scenario: str, rate: float, duration: float, realtime: bool = True, seed: int = 0,
                  fifo: bool = False):
    """One map-aware run: (summary, the worker's stats or None, the run); the summary also has the tick compute's
    p50 (wall) and its thread-CPU p50 / p99 and what ended the sanding early, if anything."""
    from robosand.app.franka import LOOP_PRIORITY, loop_priority

    run = build_twin_run(Config(), mode="map-aware", rate=rate, seed=seed, **MAP_AWARE[scenario])
    clocks = _tick_clocks(run.loop)
    cpu = clocks["cpu"]
    st0 = steal_s()
    with loop_priority(LOOP_PRIORITY if (fifo and realtime) else None):
        s = run.loop.run(duration, realtime=realtime)
    s["steal_s"] = steal_s() - st0
    rec = run.loop.record.arrays()
    comp = rec["compute_s"]
    s["late_ticks"] = late_ticks(rec["period_s"], clocks, rate)
    tc = np.asarray(clocks["tick_cpu"], dtype=float) / 1e6
    s["whole_tick_cpu_p99_ms"] = float(np.percentile(tc, 99)) if tc.size else 0.0
    s["tick_compute_p50_ms"] = float(np.median(comp) * 1e3) if comp.size else 0.0
    c = np.asarray(cpu, dtype=float) / 1e6
    s["tick_cpu_p50_ms"] = float(np.median(c)) if c.size else 0.0
    s["tick_cpu_p99_ms"] = float(np.percentile(c, 99)) if c.size else 0.0
    s["sanding_ended_by"] = what_ended_sanding(run)
    s["resumed"] = list(getattr(run.script, "resumed", None) or [])
    s["stamp"] = run.map_law.estimate.stamp_stats  # the curved stamp's worker (None on the flat part)
    flt = np.asarray(clocks["minflt"], dtype=float)
    s["page_faults"] = (int(flt[:int(0.5 * rate)].sum()), int(flt.sum()))  # the loop thread's: first 0.5 s, whole run
    s["own_pages"] = run.map_law.own_pages  # the fork's shared pages copied before the clock started
    return s, run.map_law.replan_stats, run


def map_aware_table(rates, repeats: int, duration: float, fifo: bool = False) -> None:
    rows = []
    for scenario in MAP_AWARE:
        for rate in rates:
            p50, p99, cpu50, cpu99, over, jit, step, age, loads = [], [], [], [], [], [], [], [], []
            whole, late, steal, stamp, held, faults = [], [], [], [], [], []
            for _ in range(repeats):
                l0 = os.getloadavg()[0]
                s, st, _ = map_aware_run(scenario, rate, duration, fifo=fifo)
                loads.append((l0, os.getloadavg()[0]))
                if s["sanding_ended_by"] and not s["sanding_ended_by"].startswith("-"):
                    again = "; ".join(f"after {r['after']}, pressing again at {r['t_s']:.2f} s" for r in s["resumed"])
                    print(f"  {scenario}, {rate:g} Hz: sanding interrupted by {s['sanding_ended_by']}"
                          + (f"; the script re-pressed: {again}" if again else ""), file=sys.stderr)
                p50.append(s["tick_compute_p50_ms"])
                p99.append(s["tick_compute_p99_ms"])
                cpu50.append(s["tick_cpu_p50_ms"])
                cpu99.append(s["tick_cpu_p99_ms"])
                over.append(s["overruns"])
                jit.append(s["period_jitter_p99_ms"])
                whole.append(s["whole_tick_cpu_p99_ms"])
                late.append(s["late_ticks"])
                steal.append(s["steal_s"])
                faults.append(s["page_faults"])
                if s["stamp"] is not None and s["stamp"]["stamp_p50_ms"] is not None:
                    stamp.append(s["stamp"]["stamp_p50_ms"])
                    held.append(s["stamp"]["held"])
                if st is not None and st["step_p50_ms"] is not None:
                    step.append(st["step_p50_ms"])
                    age.append(st["age_p50_ms"])
            load = f"{min(min(x) for x in loads):.1f}-{max(max(x) for x in loads):.1f}"
            lt = {k: sum(x[k] for x in late) for k in ("late", "ran long", "kept off the core", "overslept")}
            rows.append((scenario, f"{rate:g} Hz", _med(p50), _med(p99), _med(cpu50), _med(cpu99), _med(whole),
                         f"{int(np.median(over))} ({min(over)}-{max(over)})",
                         f"{lt['late']}: {lt['ran long']} / {lt['kept off the core']} / {lt['overslept']} "
                         f"(max {max(x['max_late_ms'] for x in late):.1f} ms)",
                         _med(jit), _med(step) if step else "- (no field)", _med(age) if age else "-",
                         f"{_med(stamp)}; {sum(held)}" if stamp else "- (on the tick)",
                         f"{int(np.median([f[0] for f in faults]))} / {int(np.median([f[1] for f in faults]))}", load,
                         f"{1e3 * float(np.median(steal)):.0f}"))
    print_table(f"The map-aware law in real time ({duration:g} s runs{'; the loop under SCHED_FIFO 40' if fifo else ''}; "
                f"median (range) of {repeats}; the re-plan in a worker process)", rows,
                ("scenario", "rate", "tick compute p50 (ms)", "tick compute p99 (ms)", "thread CPU p50 (ms)",
                 "thread CPU p99 (ms)", "whole tick CPU p99 (ms)", "overruns",
                 "late ticks: ran long / kept off the core / overslept", "period jitter p99 (ms)",
                 "re-plan step p50 (ms)", "field age p50 (ms)",
                 "stamp p50 in the worker (ms); ticks that read it with the last stamp outstanding",
                 "loop thread's page faults: first 0.5 s / run (median)", "load avg (1 min)", "steal (ms, all CPUs)"))
    print("late ticks: started more than a quarter period late, summed over the repeats; each put down to the tick "
          "before running past the period (the twin's world step and the law's bookkeeping count here), the loop's "
          "thread runnable but kept off the core (other real-time work of the machine), or asleep past its wake-up "
          "(no run delay: the host's steal, or a lock)")


def compare_seeds(seeds: int, rate: float = 100.0, fifo: bool = False, first: int = 0) -> None:
    """The whole bump raster in real time and in simulated time: RMS error to the target per seed (a real-time
    run that overran past the supervisor's limit retracts and never sands: its reason is printed)."""
    from robosand.app.franka import LOOP_PRIORITY, loop_priority
    from robosand.app.session import run_target_metrics

    scenario = "bump raster, flat part"
    rows = []
    for seed in range(first, first + seeds):
        out = []
        for realtime in (False, True):
            run = build_twin_run(Config(), mode="map-aware", rate=rate, seed=seed, **MAP_AWARE[scenario])
            with loop_priority(LOOP_PRIORITY if (fifo and realtime) else None):
                s = run.loop.run(run.script.t_end + 1.0, realtime=realtime)
            m = run_target_metrics(run, Config())
            out.append((m["rms_error_m"] * 1e6 if "rms_error_m" in m else float("nan"), s, m.get("reason")))
        (sim, _, _), (rt, srt, why) = out
        rows.append((str(seed), f"{sim:.4f}", f"{rt:.4f}" if why is None else why, f"{100 * (rt - sim) / sim:+.1f} %",
                     f"{srt['tick_compute_p99_ms']:.3f}", str(srt["overruns"])))
    print_table(f"Bump raster, map-aware at {rate:g} Hz: RMS error to the target (um), simulated time (re-plan every "
                "tick) vs real time (re-plan in the worker)", rows,
                ("seed", "simulated", "real time", "difference", "real-time tick p99 (ms)", "overruns"))


# the map-aware law's tick in simulated time, part by part (--law-profile): (label, owner, attribute), owner one of
# "law", "estimate", "choice", "field", "guard" (the module)
LAW_PARTS = (("command", "law", "command"), ("choose", "choice", "choose"), ("hold", "estimate", "hold"),
             ("field read", "field", "at"), ("block bound", "estimate", "room_lower"),
             ("pad's room", "guard", "least_room"), ("look-ahead", "guard", "brake_bound"),
             ("look-ahead rooms", "estimate", "rooms"), ("field brake", "choice", "_field_brake"),
             ("field brake read", "field", "at_many"), ("fall times", "guard", "fall_times"))


def law_profile(scenario: str, duration: float, repeats: int = 2, calls: bool = True) -> dict:
    """The map-aware law's command in simulated time (deterministic): each part's thread CPU per tick (µs, the
    per-tick minimum of ``repeats`` identical runs: what the tick's work costs, less what the machine's other load
    adds), and, in one more run, the Python-level calls per tick (``sys.setprofile``) and the ticks where the guard
    binds (its pad's room looked up)."""
    import functools

    from robosand.depthmap import guard
    from robosand.depthmap.process import blas_single_thread

    def one(count: bool):
        with blas_single_thread():
            run = build_twin_run(Config(), mode="map-aware", rate=100.0, **MAP_AWARE[scenario])
            law = run.map_law
            owners = {"law": law, "estimate": law.estimate, "choice": law.choice, "guard": guard,
                      "field": getattr(law.choice, "field", None)}
            ticks, cur, n = [], {}, [0]

            def counter(frame, event, arg):
                if event in ("call", "c_call"):
                    n[0] += 1

            def wrap(label, fn, outer=False):
                @functools.wraps(fn)
                def timed(*a, **k):
                    if outer:
                        cur.clear()
                        n[0] = 0
                        if count:
                            sys.setprofile(counter)
                    t0 = time.thread_time_ns()
                    try:
                        return fn(*a, **k)
                    finally:
                        cur[label] = cur.get(label, 0) + time.thread_time_ns() - t0
                        if outer:
                            sys.setprofile(None)
                            ticks.append(dict(cur, calls=n[0]))
                return timed

            saved = []
            for label, owner, attr in LAW_PARTS:
                obj = owners[owner]
                if obj is not None and hasattr(obj, attr):
                    saved.append((obj, attr, getattr(obj, attr)))
                    setattr(obj, attr, wrap(label, getattr(obj, attr), outer=label == "command"))
            try:
                run.loop.run(duration, realtime=False)
            finally:
                for obj, attr, fn in reversed(saved):
                    setattr(obj, attr, fn) if obj is guard else delattr(obj, attr) if attr in vars(obj) else None
        return ticks

    runs = [one(False) for _ in range(repeats)]
    counted = one(True) if calls else None
    k = min(len(r) for r in runs)
    out = {}
    for label, _, _ in LAW_PARTS:
        v = np.min([[r[i].get(label, 0) for i in range(k)] for r in runs], axis=0) / 1e3
        if v.any():
            out[label] = tuple(float(np.percentile(v, q)) for q in (50, 90, 99))
    if counted:
        c = np.array([t["calls"] for t in counted])
        bind = np.array(["pad's room" in t for t in counted])
        out["calls"] = (float(np.median(c[bind])) if bind.any() else 0.0, float(np.median(c[~bind])) if (~bind).any()
                        else 0.0, float(bind.mean()))
    return out


def law_profile_table(duration: float, repeats: int) -> None:
    for scenario in MAP_AWARE:
        r = law_profile(scenario, duration, repeats)
        calls = r.pop("calls", None)
        print_table(f"The map-aware law's command in simulated time, {scenario} ({duration:g} s; thread CPU per "
                    f"tick, µs, the per-tick minimum of {repeats} runs)",
                    [(k, f"{v[0]:.0f}", f"{v[1]:.0f}", f"{v[2]:.0f}") for k, v in r.items()],
                    ("part", "p50", "p90", "p99"))
        if calls:
            print(f"  Python-level calls per tick: {calls[0]:.0f} where the guard binds ({100 * calls[2]:.0f} % of the "
                  f"ticks), {calls[1]:.0f} elsewhere")


def _med(values) -> str:
    v = np.asarray(values, dtype=float)
    return f"{np.median(v):.3f} ({v.min():.3f}-{v.max():.3f})" if v.size > 1 else f"{v[0]:.3f}"


def add_arguments(ap) -> None:
    ap.add_argument("--map-aware-rates", default="100", help="rates of the map-aware table (Hz, comma-separated; "
                    "'' to skip it)")
    ap.add_argument("--map-aware-duration", type=float, default=20.0)
    ap.add_argument("--compare-seeds", type=int, default=0, help="the whole bump raster on N seeds, real vs simulated time")
    ap.add_argument("--first-seed", type=int, default=0)
    ap.add_argument("--law-profile", action="store_true", help="only the map-aware law's command in simulated time, "
                    "part by part, per scenario (--map-aware-duration s, the per-tick minimum of --repeats runs)")


def run(a) -> None:
    """The map-aware part of a parsed command line (:func:`add_arguments`, with ``repeats`` and ``fifo``)."""
    if a.law_profile:
        law_profile_table(a.map_aware_duration, a.repeats)
        return
    rates = [float(r) for r in a.map_aware_rates.split(",") if r.strip()]
    if rates:
        map_aware_table(rates, a.repeats, a.map_aware_duration, a.fifo)
    if a.compare_seeds:
        compare_seeds(a.compare_seeds, fifo=a.fifo, first=a.first_seed)


def main(argv=None):
    import argparse

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--fifo", action="store_true", help="real-time loops under SCHED_FIFO 40")
    add_arguments(ap)
    run(ap.parse_args(argv))


if __name__ == "__main__":
    main()
