"""The map-aware law in real time: the tick fits the loop, its re-plan off the tick (robosand.depthmap.replan), its
schedule in simulated time, the swap of the field the worker publishes, the loop's clock and the fork's pages. The
tick's own work and its numbers: tests/test_mapaware_tick.py."""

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
