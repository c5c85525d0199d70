"""The map-aware law's tick: its work cut down, its numbers kept. The guard's room bound (the same references, less
looked up), the curved part's stamp (both force nodes from one gap; in a worker process, the same map), the rooms and
field reads of many positions at once, and the footprint law's arithmetic (in place, and compiled for real time)."""

import os
import signal
import time

import numpy as np
import pytest

from robosand.app.franka import LOOP_PRIORITY, loop_priority
from robosand.app.session import build_twin_run
from robosand.config import Config
from robosand.depthmap.process import blas_single_thread

FLAT_BUMP = dict(input_spec="script:raster", bump=(50e-6, 0.06, 0.0, 0.0))
SIDEWALL_BUMP = dict(input_spec="script:raster", bump=(50e-6, 0.06, 0.0, 0.0), panel="sidewall")
# a uniform depth under the raster on the flat panel: a field re-planned every tick
FLAT_RASTER = dict(input_spec="script:raster", target_depth=4e-6)


def _cfg(**teleop):
    """The defaults with a coarser pre-run scan (100 x 100 beams: a quicker build; the part is the same)."""
    cfg = Config()
    return cfg.replace("teleop", scan_lines=100, scan_beams=100, **teleop)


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


def test_the_compiled_footprint_law_gives_the_numbers_of_its_expressions():
    # footprint_force is one compiled pass over the cells: each cell's steps are the expressions', but for the C
    # library's exp (within an ulp of numpy's), a product by 1 / v for the quotient and the sums in the cells' order,
    # so the reference is within the sums' round-off (n eps times the sum's scale) of the expressions as written here
    # with numpy's arrays, and the over-sand cap within its cells' round-off
    from robosand.depthmap.footprint import footprint_force

    cfg = Config()
    R = cfg.sander.pad_radius
    with blas_single_thread():  # (OpenBLAS's pool on a loaded 2-core machine: 15 ms a 13,000-cell dot)
        rng = np.random.default_rng(21)
        by_sums = same_fast = 0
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
            want, scale, n, cap_err = _footprint_force_as_written(*args, **kw)
            fast = footprint_force(X, Y, target, depth, *args[3:], **kw)
            assert abs(fast - want) <= 2 * n * np.finfo(float).eps * scale + cap_err, (k, fast, want, scale, cap_err)
            same_fast += fast == want
            free, _, _, _ = _footprint_force_as_written(*args, **dict(kw, tolerance=1.0))  # no cap: the sums' ratio
            by_sums += free <= want
    assert by_sums >= 30 and same_fast >= 30, (by_sums, same_fast)  # (the sums decide in many;
    # most are the same to the bit)
