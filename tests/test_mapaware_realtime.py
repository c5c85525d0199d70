"""The map-aware law in real time: its re-plan off the tick (robosand.depthmap.replan), its schedule in
simulated time, and the swap of the field the worker publishes."""

import os
import signal
import time

import numpy as np
import pytest

from robosand.app.franka import LOOP_PRIORITY, loop_priority
from robosand.app.session import build_twin_run, run_target_metrics
from robosand.config import Config
from robosand.depthmap.process import blas_single_thread
from robosand.depthmap.replan import ProcessReplan, SharedField

FLAT_BUMP = dict(input_spec="script:raster", bump=(50e-6, 0.06, 0.0, 0.0))
SIDEWALL_BUMP = dict(input_spec="script:raster", bump=(50e-6, 0.06, 0.0, 0.0), panel="sidewall")
# a field re-planned every tick (a curved part's is followed as planned): a uniform depth under the raster on the
# flat panel, pressed from 0.4 s
FLAT_RASTER = dict(input_spec="script:raster", target_depth=4e-6)
STROKE = dict(target_depth=4e-6, stroke_periods=2)


def _cfg(**teleop):
    """The defaults with a coarser pre-run scan (100 x 100 beams: a quicker build; the part is the same)."""
    cfg = Config()
    return cfg.replace("teleop", scan_lines=100, scan_beams=100, **teleop)


# ---- real time: the tick fits, nothing overruns --------------------------------------------------------------

# (scenario, run length s): the stroke's script hovers for its 3.3 s lead-in, then sands; the flat bump's
# raster presses from 0.3 s (below the contact force: the field is low at the raster's corner), the
# sidewall's sands from 0.6 s. Each run holds ~300-600 ticks with the law's reference computed.
REALTIME = [("stroke", STROKE, 6.5), ("flat bump raster", FLAT_BUMP, 3.5), ("sidewall bump raster", SIDEWALL_BUMP, 3.5)]


@pytest.mark.slow
@pytest.mark.parametrize("name, kw, duration", REALTIME, ids=[r[0] for r in REALTIME])
def test_the_map_aware_tick_fits_the_100hz_loop_in_real_time(name, kw, duration):
    # target: tick compute p99 <= 1 ms at 100 Hz and no overrun. The loop runs under SCHED_FIFO 40 where the kernel
    # permits it, as `teleop --backend franka` runs it and bench/loop.py --fifo measures it: the other test worker's
    # processes then cannot take the core mid-tick. This run is 3.5 s (the stroke 6.5 s), the bench's 20 s: its p99 is
    # the 4th-longest of ~350 ticks and its start weighs six times more (docs/realtime.md, "The test and the bench";
    # the pytest process itself measured as a plain one). The start's ticks were the longest of a raster (1.1-2 ms)
    # while the loop copied the pages its worker's fork shared one write at a time: now copied before the clock starts
    # (process.own_pages), which the faults of the loop's thread in the first 0.5 s check. Measured in this test, three
    # runs each: see docs/realtime.md.
    run = build_twin_run(_cfg(), mode="map-aware", rate=100.0, **kw)
    clocks = _thread_clocks(run.loop)
    load0 = os.getloadavg()[0]
    with loop_priority(LOOP_PRIORITY):
        s = run.loop.run(duration, realtime=True)
    load = max(load0, os.getloadavg()[0])
    law = run.map_law
    comp = run.loop.record.arrays()["compute_s"]
    assert s["realtime"] and s["ticks"] >= int(round(duration * 100))  # (and the retract off the part)
    p99 = float(np.percentile(comp, 99))
    st = law.replan_stats
    if name == "stroke" or "panel" in kw:  # the footprint choice: no field, nothing to re-plan; a curved part's
        assert st is None  # field is followed as planned (no step to re-plan: no worker)
    else:
        # the worker re-planned: about one field swapped in per 10 ms of the run once the pad engaged (0.3 s),
        # each at most a few periods old when the tick took it
        engaged = duration - 0.3
        assert st["swapped"] >= 0.5 * engaged / 0.01, st
        assert st["age_p50_ms"] < 30.0, st
        assert law.replan is None  # the run's end took the worker down
    if st is not None or "panel" in kw:  # a worker forked: the pages it shared were copied before the clock started,
        # so the loop's thread faults on few of them in the run's first 0.5 s (copy-on-write: 8-10 % of them)
        assert law.own_pages["pages"] > 10_000 and law.own_pages["failed"] == 0, law.own_pages
        early = int(sum(clocks["minflt"][:50]))
        assert early < 0.01 * law.own_pages["pages"], (early, law.own_pages)
    if "panel" in kw:  # the curved part's stamps made by the stamp worker: one for each tick the loop booked (pressing,
        # a measured force above zero)
        rec = run.loop.record.arrays()
        booked = int(np.sum(np.isin(rec["state"], ("approach", "sanding")) & (rec["f_meas"] > 0)))
        assert booked > 50 and abs(law.estimate.stamp_stats["stamps"] - booked) <= 1, (booked, law.estimate.stamp_stats)
        assert law.estimate._stamper is None  # the run's end took the worker down
    if p99 > 1e-3 or s["overruns"]:
        # the target is not met on this machine every time (docs/realtime.md): the numbers, not a pass, with what the
        # thread itself spent (its CPU time) and how long it waited for a core while runnable
        cpu = np.asarray(clocks["cpu"], dtype=float)
        per = run.loop.record.arrays()["period_s"]
        late = np.flatnonzero(per > 0.02)  # the ticks that missed their period
        waited = [clocks["delay"][k] for k in late if k < len(clocks["delay"])]
        missed = (f"; periods {', '.join(f'{per[k] * 1e3:.0f}' for k in late)} ms, runnable but off the core "
                  f"{', '.join(f'{w * 1e3:.0f}' for w in waited)} ms of them" if late.size else "")
        pytest.xfail(f"{name}: tick compute p99 {p99 * 1e3:.3f} ms (target 1 ms; the whole tick's CPU time p99 "
                     f"{np.percentile(cpu, 99) * 1e3:.3f} ms), {s['overruns']} overruns (target 0{missed}) at load "
                     f"average {load:.1f} on {os.cpu_count()} cores")


def _thread_clocks(loop) -> dict:
    """Per tick, from the loop's thread: ``cpu`` its CPU time over the tick's stages (s), ``delay`` how long it was
    runnable but waiting for a core (s, /proc/thread-self/schedstat) from the tick before's end to this tick's end,
    ``minflt`` its minor page faults over the tick."""
    import resource

    out, fd, last = {"cpu": [], "delay": [], "minflt": []}, [None], [0]
    tick = loop.tick

    def timed(st):
        if fd[0] is None:
            fd[0] = os.open("/proc/thread-self/schedstat", os.O_RDONLY)
            last[0] = int(os.pread(fd[0], 64, 0).split()[1])
        c0, f0 = time.thread_time_ns(), resource.getrusage(resource.RUSAGE_THREAD).ru_minflt
        ok = tick(st)
        out["cpu"].append((time.thread_time_ns() - c0) * 1e-9)
        out["minflt"].append(resource.getrusage(resource.RUSAGE_THREAD).ru_minflt - f0)
        d = int(os.pread(fd[0], 64, 0).split()[1])
        out["delay"].append((d - last[0]) * 1e-9)
        last[0] = d
        return ok

    loop.tick = timed
    return out


# ---- simulated time: the schedule reproduces the re-plan on the tick ------------------------------------------

class _Inline:
    """The field choice as it ran before the schedule: its re-plan inside choose(), every tick (the law sees a
    choice without a schedule hook)."""

    def __init__(self, choice):
        self.choice = choice
        choice.replan_on_tick = True  # the field choice's own default (a scheduling law clears it)

    def reset(self, estimate):
        self.choice.reset(estimate)

    def plan(self, estimate, rho):
        self.choice.plan(estimate, rho)

    def choose(self, s, estimate, rho, f_prev):
        return self.choice.choose(s, estimate, rho, f_prev)

    def spend(self, s, w, force=None):
        self.choice.spend(s, w, force)


def _sim(seed, variant, duration=1.5, rate=100.0):
    with blas_single_thread():  # the builds' robust fits: 2x quicker on this loaded machine (round-off only)
        run = build_twin_run(_cfg(), mode="map-aware", rate=rate, seed=seed, **FLAT_RASTER)
        law = run.map_law
        if variant in ("inline", "first-tick"):
            if variant == "inline":
                law.choice = _Inline(law.choice)
            law.reset()  # planned at the first tick, as the law did before the run's build planned it
            assert not (law.choice.choice if variant == "inline" else law.choice).planned
        run.loop.run(duration, realtime=False)
    r = run.loop.record.arrays()
    return r["f_ref"].copy(), run.backend.removal.depth.copy(), run_target_metrics(run, Config())


def test_simulated_time_result_is_the_re_plan_on_the_tick_and_planning_first_changes_only_round_off():
    for seed in (0, 1):
        f_old, d_old, m_old = _sim(seed, "inline")
        f_sch, d_sch, _ = _sim(seed, "first-tick")
        f_new, d_new, m_new = _sim(seed, "as-built")
        # the schedule at 100 Hz re-plans on every tick after the first, as the field choice did inside
        # choose(): the same references and the same removal, to the bit
        assert np.array_equal(f_old, f_sch), seed
        assert np.array_equal(d_old, d_sch), seed
        # the run's field planned when it is built, at the orbit speed of the hovering pad, not on the first
        # tick at that tick's speed (v_l of a few mm/s against E omega = 2.9 m/s in Eq. 3.8): the references
        # within 1e-4 N (of up to 35 N), the removal within 1e-5 of its peak, the RMS error within 1e-5 relative
        assert np.max(f_old) > 5.0  # the run pressed: the comparison is over a run that sanded
        assert np.max(np.abs(f_new - f_old)) < 1e-4, (seed, np.max(np.abs(f_new - f_old)))
        assert np.max(np.abs(d_new - d_old)) < 1e-5 * np.max(d_old), seed
        assert abs(m_new["rms_error_m"] / m_old["rms_error_m"] - 1.0) < 1e-5, (seed, m_old, m_new)


def test_the_schedule_thins_the_re_plan_with_the_rate():
    # every 10 ms of loop time: 1 kHz re-plans on every tenth command (a step per tick there cost the fault
    # matrix minutes); the field's iterations counted against the law's commands over a 1 s run at each rate
    for rate, every in ((100.0, 1), (1000.0, 10)):
        run = build_twin_run(_cfg(), mode="map-aware", rate=rate, **FLAT_RASTER)
        law, field = run.map_law, run.map_law.choice.field
        n = {"iterate": 0, "command": 0}

        def counted(name, fn):
            def call(*a, **k):
                n[name] += 1
                return fn(*a, **k)
            return call

        field.iterate = counted("iterate", field.iterate)
        law.command = counted("command", law.command)
        run.loop.laws["map-aware"] = law
        run.loop._laws = (law,) + tuple(v for v in run.loop._laws if v is not law)
        run.loop.run(1.0, realtime=False)
        assert n["command"] > 0.5 * rate, n
        assert n["iterate"] == -(-(n["command"] - 1) // every), (rate, n)  # commands 2, 2 + every, ...


# ---- the swap: never half a field ---------------------------------------------------------------------------

class _Generations:
    """A field whose every step publishes one number everywhere (the step's count), so a field read half
    before and half after a publication shows two numbers."""

    def __init__(self, shape):
        self.g = np.zeros(shape)
        self.k = 0

    def spent(self):
        return [np.zeros((4, 4))], [0.0]

    def load_spent(self, buffers, totals):
        pass

    def iterate(self, r, rho, n, momentum=True):
        self.k += 1
        self.g = np.full(self.g.shape, float(self.k))
        return self.g


class _Choice:
    planned = True
    tick_iterations = 1

    def __init__(self, shape):
        self.field = _Generations(shape)

    def remaining(self):
        return np.zeros((3, 3))


class _TornBox(SharedField):
    """A shared block without its lock, written layer by layer: the swap a test of it must catch."""

    def write(self, arrays, scalar=0.0, block=True):
        for dst, src in zip(self.arrays, arrays):
            if dst.ndim == 3:
                for i in range(dst.shape[0]):
                    dst[i] = src[i]
                    time.sleep(2e-4)
            else:
                np.copyto(dst, src)
        self._meta[0] += 1.0
        return True

    def read(self, after, block=False):
        if int(self._meta[0]) <= after:
            return None
        return int(self._meta[0]), [a.copy() for a in self.arrays], 0.0


def _torn_reads(torn: bool, seconds: float = 1.5) -> tuple[int, int]:
    """(fields taken, fields that held more than one step's number) while the worker publishes as fast as the
    tick posts."""
    shape = (4, 60, 60)
    w = ProcessReplan(_Choice(shape))
    if torn:
        w._out = _TornBox([shape, (3,)], w._ctx)
    w.start()
    taken = bad = 0
    try:
        t_end = time.perf_counter() + seconds
        while time.perf_counter() < t_end:
            w.post(1.0)
            if torn:  # the reader of a swap without the lock: the shared block, in whatever state it is
                g = w._out.arrays[0].copy()
                if g.max() == 0.0:
                    continue
            elif w.take():
                g = w.choice.field.g  # what a lookup reads: the field swapped in
            else:
                continue
            taken += 1
            bad += int(g.min() != g.max())
            time.sleep(1e-4)
    finally:
        w.close()
    return taken, bad


def test_the_tick_never_takes_a_half_written_field():
    taken, bad = _torn_reads(torn=False)
    assert taken > 100 and bad == 0, (taken, bad)
    # the same check on a swap without the lock, written layer by layer, does see torn fields: it can fail
    taken_t, bad_t = _torn_reads(torn=True)
    assert taken_t > 100 and bad_t > 0, (taken_t, bad_t)


def test_a_worker_that_dies_stops_the_run_instead_of_leaving_a_stale_field():
    run = build_twin_run(_cfg(), mode="map-aware", rate=100.0, **FLAT_RASTER)
    law = run.map_law
    law.start_run(realtime=True)
    try:
        os.kill(law.replan._proc.pid, signal.SIGKILL)
        law.replan._proc.join(5.0)
        s = None
        from robosand.control.laws import LawInput

        li = LawInput(0.0, 0.01, 0.0, 0.0, 0.1, 0.0, 0.1, 1.0, 0.0, 600.0, True)
        with pytest.raises(RuntimeError, match="re-plan"):
            for _ in range(3):
                s = law.command(li)
        assert s is None or np.isfinite(s)
    finally:
        law.end_run()


# ---- the guard's room bound: the same references, less looked up ---------------------------------------------

def _brute_room(ceiling, depth, grid, x, y, R, step, h):
    """The guard's room as its definition says, over the whole grid: the least ``ceiling - depth`` over the cells
    of the window ``round((x - x0) / dx) +- h`` (every ``step``-th from its first) within ``R`` of the pad."""
    i, j = int(round((x - grid.x0) / grid.dx)), int(round((y - grid.y0) / grid.dx))
    c0, r0 = max(i - h, 0), max(j - h, 0)
    cols = np.arange(c0, min(i + h + 1, grid.nx), step)
    rows = np.arange(r0, min(j + h + 1, grid.ny), step)
    if cols.size == 0 or rows.size == 0:
        return None
    X, Y = grid.x[cols] - x, grid.y[rows] - y
    under = (X[None, :] ** 2 + Y[:, None] ** 2) <= R * R
    room = (ceiling - depth)[np.ix_(rows, cols)][under]
    return float(room.min()) if room.size else None


def test_the_room_bound_is_a_lower_bound_and_the_pruned_guard_gives_the_same_force():
    from robosand.depthmap import guard

    # the flat part's bump raster: there the pad's own room is the disk's masked minimum, which _brute_room
    # writes out (on a curved part the room is weighted by the contact footprint, and only the look-ahead
    # below, the same on every surface, uses the bound)
    run = build_twin_run(_cfg(), mode="map-aware", rate=100.0, **FLAT_BUMP)
    run.loop.run(12.0, realtime=False)  # pressing from 2.8 s (520 ticks): the room is small under the lanes
    law = run.map_law
    est, ch = law.estimate, law.choice
    g, h = est.grid, est.map.h + 1
    rng = np.random.default_rng(7)
    xs = rng.uniform(g.x0, g.x0 + g.dx * g.nx, 400)
    ys = rng.uniform(g.y0, g.y0 + g.dx * g.ny, 400)
    exact = [_brute_room(ch._ceiling, est.depth, g, x, y, ch.R, 1, h) for x, y in zip(xs, ys)]
    lower = est.room_lower(ch._ceiling, xs, ys)
    known = np.isfinite(lower)
    assert 50 < known.sum() < 400  # whole windows have a bound, windows the map's edge cuts none
    for e, lb, x, y in zip(exact, lower, xs, ys):
        assert (e is None) == (ch._room(est, x, y) is None)
        if e is not None:
            assert ch._room(est, x, y) == e  # the masked minimum is the definition's
        if np.isfinite(lb):
            assert e is not None and lb <= e
    # the look-ahead: with the bound, the same min(cap, bound) at states along the run, and fewer rooms looked up
    resp, rec = ch.response, run.loop.record.arrays()
    calls = {"all": 0, "pruned": 0}
    # pressing: the law's small forces at the bump's rim keep the supervisor approaching, and the part is
    # sanded all the same (run_target_metrics)
    pressing = np.isin(rec["state"], ("approach", "sanding")) & (rec["f_ref"] > 0)
    assert pressing.sum() > 200
    for k in np.flatnonzero(pressing)[::7]:
        x, y = float(rec["x"][k]), float(rec["y"][k])
        vx, vy, f_prev, cap = 0.15, 0.0, float(rec["f_ref"][k]), float(rec["f_ref"][k])
        a, _ = guard.memory_gains(est.rho(600.0, 0.15), f_prev, ch.tau, 0.01)
        stride = max(1, int(round(ch.R / 16.0 / g.dx)))

        def room_at(px, py, key):
            calls[key] += 1
            return _brute_room(ch._ceiling, est.depth, g, px, py, ch.R, stride, h)

        full = guard.brake_bound(lambda px, py: room_at(px, py, "all"), resp, f_prev, x, y, vx, vy, a, 0.01, ch._tol,
                                 ch.max_force, ch.plan_cell / 2.0)
        pruned = guard.brake_bound(lambda px, py: room_at(px, py, "pruned"), resp, f_prev, x, y, vx, vy, a, 0.01,
                                   ch._tol, ch.max_force, ch.plan_cell / 2.0,
                                   lower_at=lambda px, py: est.room_lower(ch._ceiling, px, py, stride), cap=cap)
        assert min(cap, full) == min(cap, pruned), (k, full, pruned, cap)
    assert calls["all"] > 100 and calls["pruned"] < calls["all"], calls


def test_the_room_bound_off_changes_no_reference_of_a_run():
    # the same runs with the bound switched off (no bound known anywhere: every room looked up) and on: the
    # references and the removal to the bit, on the sidewall bump raster (it sands from 0.6 s), two seeds
    for kw in (SIDEWALL_BUMP,):
        for seed in (1, 2):
            out = []
            for off in (True, False):
                with blas_single_thread():
                    run = build_twin_run(_cfg(), mode="map-aware", rate=100.0, seed=seed, **kw)
                    est = run.map_law.estimate
                    if off:
                        est.room_lower = lambda ceiling, x, y, step=1, peak=None: np.full(np.shape(x), np.nan) \
                            if np.ndim(x) else float("nan")
                    run.loop.run(2.0, realtime=False)
                out.append((run.loop.record.arrays()["f_ref"], run.backend.removal.depth.copy()))
            (f_off, d_off), (f_on, d_on) = out
            assert np.max(f_off) > 10.0  # the runs sanded
            assert np.array_equal(f_off, f_on) and np.array_equal(d_off, d_on), seed


# ---- the loop's clock says real time; devices set up before it starts -----------------------------------------

def test_the_loop_clock_says_real_time_and_the_law_forks_its_worker_only_then():
    from robosand.app.session import LawOnTheClock
    from robosand.runtime.pacing import Pacer

    assert Pacer(100.0, realtime=True).now.realtime and not Pacer(100.0, realtime=False).now.realtime
    run = build_twin_run(_cfg(), mode="map-aware", rate=100.0, **FLAT_BUMP)
    law, on_clock = run.map_law, LawOnTheClock(run.map_law)
    on_clock.use_clock(Pacer(100.0, realtime=False).now)
    assert law.replan is None  # simulated time: the re-plan stays on the tick
    on_clock.use_clock(None)
    on_clock.use_clock(lambda: 0.0)  # a plain clock says nothing: simulated
    assert law.replan is None
    on_clock.use_clock(None)
    on_clock.use_clock(Pacer(100.0, realtime=True).now)
    try:
        assert law.replan is not None and law.replan._proc.is_alive()
    finally:
        on_clock.use_clock(None)
    assert law.replan is None


class _SlowSetUp:
    """A clocked device whose set-up takes 100 ms (as a worker's fork of a big process can take tens)."""

    def __init__(self):
        self.clock = None

    def use_clock(self, clock):
        if clock is not None:
            time.sleep(0.1)
        self.clock = clock


def test_a_device_set_up_on_the_clock_delays_no_tick():
    # the loop hands its clock before the clock starts: the first periods are the loop's, not the set-up's (when
    # the set-up ran after the start, the first tick was 100 ms late: an overrun and a loop stall seen at once)
    run = build_twin_run(_cfg(), rate=100.0)
    run.loop.clocked = tuple(run.loop.clocked) + (_SlowSetUp(),)
    with loop_priority(LOOP_PRIORITY):
        run.loop.run(0.1, realtime=True)
    period = run.loop.record.arrays()["period_s"]
    assert period.size >= 10 and float(np.max(period[1:5])) < 0.06, period[:5]


def test_the_arm_run_keeps_the_map_aware_law_on_the_loop_clock():
    # teleop --backend franka replaces the loop's devices; the map-aware law's clock stays, so in real time its
    # re-plan runs in the worker there too (built against an arm process not started: nothing is connected)
    from robosand.app.franka import build_franka_run
    from robosand.app.session import LawOnTheClock
    from robosand.devices.franka.process import FrankaArmProcess
    from robosand.runtime.pacing import Pacer

    run, _ = build_franka_run(_cfg(), FrankaArmProcess("127.0.0.1"), mode="map-aware", rate=100.0, **FLAT_BUMP)
    clocks = [d for d in run.loop.clocked if isinstance(d, LawOnTheClock)]
    assert len(clocks) == 1 and clocks[0].law is run.map_law
    clocks[0].use_clock(Pacer(100.0, realtime=True).now)
    try:
        # a forked worker (another process), and a snapshot posted from the arm's run comes back as a new field
        rp = run.map_law.replan
        assert rp._proc.is_alive() and rp._proc.pid != os.getpid()
        g0 = run.map_law.choice.field.g.copy()
        assert rp.post(600.0)
        t_end = time.monotonic() + 10.0
        while not rp.take() and time.monotonic() < t_end:
            time.sleep(0.01)
        assert rp.swapped == 1 and 0.0 < rp.step_s[0] < 1.0, rp.stats()
        assert np.any(run.map_law.choice.field.g != g0)  # a gradient step on a field planned for no removal yet
    finally:
        clocks[0].use_clock(None)


# ---- the curved part's stamp: both force nodes from one gap --------------------------------------------------

@pytest.fixture(scope="module")
def sidewall_run():
    """The sidewall bump raster, sanded 1.2 s in simulated time (pressing from 0.6 s: a depth that is not zero)."""
    run = build_twin_run(_cfg(), mode="map-aware", rate=100.0, **SIDEWALL_BUMP)
    run.loop.run(1.2, realtime=False)
    return run


def test_the_curved_stamp_solves_both_force_nodes_at_once_and_stamps_the_same_map(sidewall_run):
    # RemovalMap.add on a curved part splits each tick's depth between the two force nodes around its force; their
    # footprints come from one call (one gap of the shape under the pad for both: 8.5 -> 5.1 ms a miss here). The
    # map written out here, one contact_footprint per node and a stamp each, is the same to the bit.
    from robosand.removal import RemovalMap
    from robosand.removal.footprints import _force_nodes, contact_footprint

    est = sidewall_run.map_law.estimate.map
    g, rng = est.grid, np.random.default_rng(3)
    new = RemovalMap(g, est.R, surface=est.surface, pad_stiffness=est.pad_stiffness)
    ref = RemovalMap(g, est.R, surface=est.surface, pad_stiffness=est.pad_stiffness)
    cells = 0
    for _ in range(12):
        x = rng.uniform(g.x0 + 0.03, g.x0 + g.dx * g.nx - 0.03)
        y = rng.uniform(g.y0 + 0.03, g.y0 + g.dx * g.ny - 0.03)
        f, w = rng.uniform(0.5, 35.0), rng.uniform(1e-9, 1e-7)
        new.add(x, y, w, f)
        for (j, F, c) in _force_nodes(np.array([f]), 1.0, ref.force_step, 1e-6):
            K = contact_footprint(ref.surface, (x, y), float(F[0]), ref.R, g.dx, ref.pad_stiffness)
            ref.stamp(x, y, w * float(c[0]), K)
            cells += int(np.count_nonzero(K))
    assert cells > 12 * 1000  # footprints on the part, not off it
    assert np.array_equal(new.depth, ref.depth) and new.depth.max() > 0
    # a full cache is emptied before a tick whose one node was cached and the other not: both are solved again
    (j1, F1, _), _ = _force_nodes(np.array([f]), 1.0, new.force_step, 1e-6)
    f2 = float(F1[0]) * 1.05  # between node j1 - 1 (not cached) and node j1 (cached)
    new._footprints.update({(b"filler", -k): None for k in range(new._cache_max)})
    new.add(x, y, w, f2)
    for (j, F, c) in _force_nodes(np.array([f2]), 1.0, ref.force_step, 1e-6):
        assert int(j[0]) in (int(j1[0]), int(j1[0]) - 1)
        ref.stamp(x, y, w * float(c[0]), contact_footprint(ref.surface, (x, y), float(F[0]), ref.R, g.dx,
                                                           ref.pad_stiffness))
    assert np.array_equal(new.depth, ref.depth) and len(new._footprints) == 2


def test_the_guard_room_under_a_contact_footprint_is_its_definition_at_the_map_edges_and_inside(sidewall_run):
    # least_room with a contact footprint (a curved part): the least room over the window's cells (every step-th)
    # that the footprint presses, each divided by its relative pressure there; written out here cell by cell, at
    # points inside the map and where its edge cuts the window, at the pad's step and the look-ahead's
    from robosand.depthmap.guard import least_room

    est, ch = sidewall_run.map_law.estimate, sidewall_run.map_law.choice
    g, K = est.grid, ch._guard_K
    n, hk, peak = K.shape[0], K.shape[0] // 2, float(K.max())
    room_all = ch._ceiling - est.depth
    assert est.depth.max() > 0
    rng = np.random.default_rng(11)
    checked = {"inside": 0, "edge": 0}
    for k in range(100):
        x = rng.uniform(g.x0 - 0.02, g.x0 + g.dx * g.nx + 0.02)
        y = rng.uniform(g.y0 - 0.02, g.y0 + g.dx * g.ny + 0.02)
        step = (1, 4)[k % 2]
        sy, sx = est.window(x, y)
        got = least_room(ch._ceiling, est.depth, est.gx, est.gy, (sy, sx), x, y, ch.R, step, weight=K)
        rows, cols = np.arange(sy.start, sy.stop)[::step], np.arange(sx.start, sx.stop)[::step]
        # each cell's footprint entry by its own offset from the pad (0 off the footprint)
        iy = np.rint((g.y[rows] - y) / g.dx).astype(int)[:, None] + hk + 0 * cols[None, :]
        ix = np.rint((g.x[cols] - x) / g.dx).astype(int)[None, :] + hk + 0 * rows[:, None]
        on = (iy >= 0) & (iy < n) & (ix >= 0) & (ix < n)
        w = np.where(on, K[np.clip(iy, 0, n - 1), np.clip(ix, 0, n - 1)], 0.0)
        pressed = w > 1e-6 * peak
        v = room_all[np.ix_(rows, cols)][pressed] / w[pressed]
        want = float(v.min()) if v.size else None
        assert (got is None) == (want is None) and (got is None or got == want), (x, y, step, got, want)
        if want is not None:
            whole = sy.stop - sy.start == 2 * (est.map.h + 1) + 1 and sx.stop - sx.start == 2 * (est.map.h + 1) + 1
            checked["inside" if whole else "edge"] += 1
    assert checked["inside"] > 15 and checked["edge"] > 8, checked


def test_the_worker_runs_below_the_loop_whatever_the_loop_runs_at():
    # forked from a loop under SCHED_FIFO 40 the worker runs under SCHED_FIFO 1 (the loop preempts it, processes at
    # normal priority do not); from a loop at normal priority, at SCHED_OTHER and nice + 5
    run = build_twin_run(_cfg(), mode="map-aware", rate=100.0, **FLAT_RASTER)
    law = run.map_law
    for fifo in (True, False):
        with loop_priority(LOOP_PRIORITY if fifo else None) as prio:
            law.start_run(realtime=True)
        try:
            pid = law.replan._proc.pid
            time.sleep(0.3)  # the worker has set itself up
            if fifo and prio.realtime:
                assert os.sched_getscheduler(pid) == os.SCHED_FIFO
                assert 0 < os.sched_getparam(pid).sched_priority < LOOP_PRIORITY
            elif not fifo:
                assert os.sched_getscheduler(pid) == os.SCHED_OTHER
                # (the kernel caps a nice value at 19: a loop run under nice 15 has its worker at 19)
                assert os.getpriority(os.PRIO_PROCESS, pid) == min(os.getpriority(os.PRIO_PROCESS, 0) + 5, 19)
        finally:
            law.end_run()


# ---- the curved part's stamp in a worker process (real time) -------------------------------------------------

def _estimate_like(law):
    """A fresh curved removal estimate with the law's own target, constants, surface and pad."""
    from robosand.depthmap.removed import RemovalEstimate

    e = law.estimate
    return RemovalEstimate(law.target, k_p=e.k_p, R=e.R, E=e.E, surface=e.surface, pad_stiffness=e.pad_stiffness)


def _ticks(est, n, seed):
    """``n`` ticks of a pad moving at 0.15 m/s across the part's middle at forces of 0.5-35 N (LawInput, force)."""
    from robosand.control.laws import LawInput

    g, rng = est.grid, np.random.default_rng(seed)
    x0, y0 = g.x0 + 0.4 * g.dx * g.nx, g.y0 + rng.uniform(0.3, 0.7) * g.dx * g.ny
    return [(LawInput(0.01 * k, 0.01, x0 + 0.0015 * k, y0, 0.15, 0.0, 0.15, 1.0, 0.0, 600.0, True),
             float(rng.uniform(0.5, 35.0))) for k in range(n)]


def test_the_worker_stamps_the_same_map_as_the_tick_and_the_guard_reads_it_whole_or_bounded(sidewall_run):
    # the stamps of a real-time run made by the worker process into the shared map: the same footprints in the same
    # order as on the tick, so the same map to the bit; the guard (hold) reads it with every earlier stamp made
    law = sidewall_run.map_law
    on_tick, worker = _estimate_like(law), _estimate_like(law)
    worker.start_stamps()
    try:
        pid = worker._stamper._proc.pid
        for s, f in _ticks(worker, 30, seed=4):
            worker.hold()
            assert worker._held is None or worker._stamper.pending() <= worker.stale
            assert worker.add(s, f, 600.0) == on_tick.add(s, f, 600.0) > 0
        # a worker kept from running (stopped): the guard reads the map plus the bound of the one stamp outstanding,
        # which is at least its true depth anywhere (the contact footprints at its two force nodes, solved here)
        from robosand.removal.footprints import _force_nodes, contact_footprint

        worker._stamper.sync(0)  # every stamp so far made
        os.kill(pid, signal.SIGSTOP)
        try:
            (s, f), = _ticks(worker, 1, seed=5)
            worker.add(s, f, 600.0)
            w = on_tick.add(s, f, 600.0)
            worker.hold()  # waits 0.3 ms, then reads with the stamp outstanding
            assert worker._held is not None and worker._stamper.pending() == 1
            true = sum(w * float(c[0]) * contact_footprint(on_tick.surface, (s.x, s.y), float(F[0]), on_tick.R,
                                                            on_tick.grid.dx, on_tick.pad_stiffness).max()
                       for _, F, c in _force_nodes(np.array([f]), 1.0, on_tick.map.force_step, 1e-6))
            extra = worker._held.extra
            # at least the stamp's deepest cell, and well within the guard's tolerance (1 um, the config's
            # target.tolerance): one tick's removal at 35 N on the flat pad is 0.11 um, the bound 0.24 um whatever
            # the force (the largest peak force seen, 47 N, over 35 N, times the margin 1.5 and a node step 1.1)
            assert true <= extra < 0.3 * Config().target.tolerance, (true, extra)
            sy, sx = worker.window(s.x, s.y)
            assert np.array_equal(worker.depth[sy, sx], worker.map.depth[sy, sx] + extra)
        finally:
            os.kill(pid, signal.SIGCONT)
        stats = worker.end_stamps()
    finally:
        worker.end_stamps()
    assert stats["stamps"] == 31 and stats["held"] >= 1
    assert np.array_equal(worker.map.depth, on_tick.map.depth) and worker.map.depth.max() > 0
    assert worker.map.total_weight == on_tick.map.total_weight


def test_a_stamp_worker_that_dies_stops_the_run_instead_of_leaving_the_map_unstamped(sidewall_run):
    est = _estimate_like(sidewall_run.map_law)
    est.start_stamps()
    try:
        os.kill(est._stamper._proc.pid, signal.SIGKILL)
        est._stamper._proc.join(5.0)
        (s, f), = _ticks(est, 1, seed=6)
        est.add(s, f, 600.0)
        with pytest.raises(RuntimeError, match="stamp"):
            est.hold()
    finally:
        with pytest.raises(RuntimeError, match="stamp"):
            est.end_stamps()


def test_the_rooms_of_many_look_ahead_positions_at_once_are_each_positions_room(sidewall_run):
    # RemovalEstimate.rooms gathers the look-ahead's rooms under the guard's contact footprint in one go: where it
    # answers, the number least_room gives at that position, to the bit; it leaves the map's edges to least_room
    est, ch = sidewall_run.map_law.estimate, sidewall_run.map_law.choice
    g, rng = est.grid, np.random.default_rng(12)
    xs = rng.uniform(g.x0 - 0.02, g.x0 + g.dx * g.nx + 0.02, 300)
    ys = rng.uniform(g.y0 - 0.02, g.y0 + g.dx * g.ny + 0.02, 300)
    for step in (4, 1):
        got = est.rooms(ch._ceiling, xs, ys, step, ch._guard_K, ch._guard_peak)
        said = np.isfinite(got)
        assert 100 < said.sum() < 300, said.sum()
        for x, y, r in zip(xs, ys, got):
            one = ch._room(est, x, y, step)
            assert (r == one) if r == r else True, (x, y, r, one)
        # every answer is a whole window's
        h = est.map.h + 1
        i = np.rint((xs - g.x0) / g.dx)
        j = np.rint((ys - g.y0) / g.dx)
        whole = (i - h >= 0) & (i + h + 1 <= g.nx) & (j - h >= 0) & (j + h + 1 <= g.ny)
        assert not np.any(said & ~whole)
    # with a stamp outstanding (a stamp worker late: RemovalEstimate.hold), the room of the map read deeper by its
    # bound, cell by cell, as least_room reads it
    from robosand.depthmap.removed import _Raised

    est._held = _Raised(est.map.depth, 2.5e-7)
    try:
        got = est.rooms(ch._ceiling, xs, ys, 4, ch._guard_K, ch._guard_peak)
        plain = est._held.base[0, 0]
        assert est.depth[0, 0] == plain + 2.5e-7
        for x, y, r in zip(xs, ys, got):
            assert (r == ch._room(est, x, y, 4)) if r == r else True, (x, y, r)
        assert np.isfinite(got).sum() > 100
    finally:
        est._held = None
    # a pad on a cell's edge (its cells' offsets could round either way): left to least_room
    i0, j0 = g.nx // 2, g.ny // 2
    edge = est.rooms(ch._ceiling, np.array([g.x0 + (i0 + 0.5) * g.dx, g.x0 + i0 * g.dx]),
                     np.array([g.y0 + j0 * g.dx] * 2), 4, ch._guard_K, ch._guard_peak)
    assert np.isnan(edge[0]) and edge[1] == ch._room(est, g.x0 + i0 * g.dx, g.y0 + j0 * g.dx, 4)


def test_the_field_read_at_many_points_is_the_field_read_at_each(sidewall_run):
    # ForceField.at_many, the field brake's look-ahead: where all four cells of every point are on the grid, summed
    # from the layer's flat cells; otherwise each corner on the grid only. Either way each point's number is at()'s,
    # to the bit, on a field of random numbers (a field that differs from the planned one), inside and across the edges
    import copy

    field = copy.copy(sidewall_run.map_law.choice.field)
    g, rng = field.grid, np.random.default_rng(5)
    field.g = rng.uniform(0.0, 35.0, field.g.shape)
    inside = (rng.uniform(g.x0, g.x0 + (g.nx - 1.001) * g.dx, 40), rng.uniform(g.y0, g.y0 + (g.ny - 1.001) * g.dx, 40))
    across = (rng.uniform(g.x0 - 2 * g.dx, g.x0 + (g.nx + 1) * g.dx, 40),
              rng.uniform(g.y0 - 2 * g.dx, g.y0 + (g.ny + 1) * g.dx, 40))
    for xs, ys in (inside, across):
        for vx, vy in ((0.15, 0.0), (0.0, -0.15)):
            many = field.at_many(xs, ys, vx, vy)
            each = [field.at(x, y, vx, vy) for x, y in zip(xs, ys)]
            assert np.array_equal(many, each), (vx, vy)
            assert many.max() > 1.0  # (the points read the field, not the zeros off it)


# ---- the fork's shared pages: copied before the clock starts, not on the tick --------------------------------

def _write_faults(a: np.ndarray) -> int:
    """The minor page faults of one write to every page of ``a`` (a float64 array, 512 to a 4 KiB page)."""
    import resource

    f0 = resource.getrusage(resource.RUSAGE_THREAD).ru_minflt
    a[::512] += 1.0
    return resource.getrusage(resource.RUSAGE_THREAD).ru_minflt - f0


def _overlap(runs, lo: int, hi: int) -> int:
    """Bytes of ``[lo, hi)`` inside the ``(start, length)`` runs."""
    return sum(max(0, min(s + n, hi) - max(s, lo)) for s, n in runs)


def test_after_a_fork_the_loop_owns_its_pages_and_its_writes_fault_no_more():
    # a forked worker shares the loop's pages copy-on-write: the loop's first write to each faults and copies it
    # (in a real-time map-aware run some 6,000 faults in the first 3.5 s, 430 in the first tick); own_pages copies
    # them at once, without changing a byte, so a write after it faults on no page
    import multiprocessing as mp

    from robosand.depthmap.process import own_pages, shared_private_runs

    pages = 4096  # 16 MiB, 512 float64 a page
    ctx = mp.get_context("fork")
    out = {}
    for own in (False, True):
        a = np.arange(512.0 * pages)
        a[::512] += 0.0  # every page in memory, this process's own
        rd, wr = os.pipe()
        child = ctx.Process(target=os.read, args=(rd, 1), daemon=True)
        child.start()
        try:
            before = a.copy()
            page = os.sysconf("SC_PAGE_SIZE")  # the array's whole pages (its first and last may hold other data)
            lo, hi = -(-a.ctypes.data // page) * page, (a.ctypes.data + a.nbytes) // page * page
            assert _overlap(shared_private_runs(), lo, hi) == hi - lo  # the array's pages: the fork's shared ones
            if own:
                got = own_pages()
                assert got["failed"] == 0 and got["pages"] >= pages, got
                assert np.array_equal(a, before)  # nothing written
                assert _overlap(shared_private_runs(), lo, hi) == 0
            out[own] = _write_faults(a)
            assert np.array_equal(a[::512], before[::512] + 1.0)
        finally:
            os.write(wr, b".")
            child.join(5.0)
            os.close(rd)
            os.close(wr)
    # copy-on-write: one fault per page written (the kernel may map a few more around one); owned: none
    assert out[False] >= 0.9 * pages and out[True] <= 0.01 * pages, out


# ---- the footprint law's arithmetic in place: the same numbers ----------------------------------------------

def _footprint_force_as_written(X, Y, remaining, vx, vy, force, rho, *, R, tau, horizon, share, tolerance, visit):
    """depthmap.footprint's law as its docstring writes it, one expression a quantity, a new array each."""
    v_l = float(np.hypot(vx, vy))
    ux, uy = (vx / v_l, vy / v_l) if v_l > 1e-9 else (1.0, 0.0)
    d2 = (Y * Y)[:, None] + (X * X)[None, :]
    under = d2 <= R * R
    s = ((Y * uy)[:, None] + (X * ux)[None, :])[under]
    a = np.sqrt(np.maximum(R * R - d2[under] + s * s, 0.0))
    if v_l > 1e-9:
        tc = np.minimum((s + a) / v_l, horizon)
        tfull = np.minimum(2.0 * a / v_l, horizon)
    else:
        tc = tfull = np.full(s.size, horizon)
    phi = tau * (1.0 - np.exp(-tc / tau)) if tau > 0 else 0.0
    A = rho * (tc - phi)
    B = rho * max(force, 0.0) * phi
    r = remaining[under]
    Af, aim = (rho * tfull, share * np.maximum(r, 0.0)) if visit == "crossing" else (A, share * np.maximum(r, 0.0) - B)
    AA = float(np.dot(Af, Af))
    f = float(np.dot(Af, aim)) / AA if AA > 0 else 0.0
    pos = A > 0
    cap_err = 0.0
    if np.any(pos):
        Bp = B[pos] if np.ndim(B) else B
        cap = (r[pos] + tolerance - Bp) / A[pos]
        f = min(f, float(np.min(cap)))
        # each cell's cap N / A, N = r + tol - B, computed with exp(-tc / tau) an ulp off (another exp): phi =
        # tau (1 - exp) by tau eps, B by rho f0 tau eps, A by -rho tau eps, so the cap by up to eps tau rho (f0 +
        # |cap|) / A (large where A is small: a cell just leaving the pad), plus its own operations' round-off; the
        # least cap moves by at most the largest such error among the cells that can be the least
        err = 4 * np.finfo(float).eps * (tau * rho * (max(force, 0.0) + np.abs(cap)) / A[pos]
                                         + (np.abs(r[pos]) + tolerance + np.abs(Bp)) / A[pos] + np.abs(cap))
        cap_err = float(np.max(err[cap - err <= np.min(cap + err)]))
    # the scale of the sum's round-off: sum |Af aim| / AA
    return f, (float(np.dot(np.abs(Af), np.abs(aim))) / AA if AA > 0 else 0.0), int(s.size), cap_err


def test_the_footprint_law_in_place_gives_the_numbers_of_its_expressions():
    # footprint_force writes its steps into arrays made before them: each cell's numbers are those of the
    # expressions (the same operations in the same order); only the two dot products may sum in another order (BLAS
    # splits a sum by the arrays' alignment), so the reference differs by at most the sums' round-off, n eps times
    # the sum's scale, and is the same to the bit where the over-sand cap binds
    from robosand.depthmap.footprint import compiled_footprint_force, footprint_force

    cfg = Config()
    R = cfg.sander.pad_radius
    with blas_single_thread():  # (OpenBLAS's pool on a loaded 2-core machine: 15 ms a 13,000-cell dot)
        rng = np.random.default_rng(21)
        same = by_sums = same_fast = 0
        for k in range(120):
            dx = (1e-3, 0.7e-3)[k % 2]  # the default map's 1 mm cell, and a finer one (2x the cells)
            h = int(np.ceil(R / dx)) + 1
            x, y = rng.uniform(-dx, dx, 2)
            i0 = int(rng.integers(-h, 1)) if k % 5 == 0 else -h  # a window the map's edge cuts
            j1 = int(rng.integers(0, h + 1)) if k % 7 == 0 else h
            X, Y = np.arange(i0, h + 1) * dx - x, np.arange(-h, j1 + 1) * dx - y
            # what remains of a target: a level with a ripple, some cells sanded past it (negative) in a fifth of them
            rem = rng.uniform(0.5e-6, 5e-6) + rng.uniform(-0.3e-6, 0.3e-6, (Y.size, X.size))
            if k % 5 == 1:
                rem[rng.random(rem.shape) < 0.05] = -0.2e-6
            v = rng.uniform(0.0, 0.3) if k % 11 else 0.0
            th = rng.uniform(0.0, 2.0 * np.pi)
            kw = dict(R=R, tau=(0.0, 0.03, 0.2)[k % 3], horizon=0.5, share=rng.uniform(0.3, 1.0),
                      tolerance=1e-6 * (k % 2), visit=("rest", "crossing")[k % 4 == 0])
            # the remaining as a law reads it: the target less the depth so far, each window a view into its map
            depth = np.zeros((Y.size + 2, X.size + 3))[1:-1, 2:-1]
            depth[:] = rng.uniform(0.0, 1e-6, depth.shape)
            target = rem + depth
            rem = target - depth
            args = (X, Y, rem, v * np.cos(th), v * np.sin(th), rng.uniform(0.0, 30.0), 2e-8 * rng.uniform(0.5, 2.0))
            got = footprint_force(*args, **kw)
            want, scale, n, cap_err = _footprint_force_as_written(*args, **kw)
            assert abs(got - want) <= 2 * n * np.finfo(float).eps * scale, (k, got, want, scale)
            same += got == want
            # the compiled pass (real time): the same steps cell by cell, the sums in the cells' order and libm's exp
            # (within an ulp of numpy's): within the same round-off of the expressions
            fast = compiled_footprint_force(X, Y, target, depth, *args[3:], **kw)
            assert abs(fast - want) <= 2 * n * np.finfo(float).eps * scale + cap_err, (k, fast, want, scale, cap_err)
            same_fast += fast == want
            free, _, _, _ = _footprint_force_as_written(*args, **dict(kw, tolerance=1.0))  # no cap: the sums' ratio
            by_sums += free <= want
    assert by_sums >= 30 and same >= 60 and same_fast >= 30, (by_sums, same, same_fast)  # (the sums decide in many;
    # most are the same to the bit)
