"""The series-elastic deflection tilts the twin's pad (thesis 6.3, Fig. 6.9; 8.1), and the normalization
offsets that commissioning identifies cancel it.

A rigid backing tilted on the compliant (Winkler) pad presses ``p = F / (pi R^2) - k g . r`` in full
contact (W.1 with the gap ``g . r``), so the pressure's centroid moves by ``-k g I / F`` from the pad's
centre, ``I = pi R^4 / 4`` the disk's second moment. With the arm deflected by ``a(f) = s f`` about x
and nothing commanded against it, ``g_y = -tan(s f)`` on a flat part, so the groove a stroke along x
cuts has its cross-section's centroid ``k I tan(s f) / f ~= k I s`` off the path, whatever the force
along the stroke: the number these tests check.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from odd_twin import odd_toml

SLOPE_X, SLOPE_Y, INTERCEPT_Y, PAD_K = 0.55e-3, -0.35e-3, 0.4e-3, 1.5e6
TILT_TOML = odd_toml() + f"""
[twin.normalization]
tilts = true
slope_x = {SLOPE_X}
slope_y = {SLOPE_Y}
intercept_x = 0.0
intercept_y = {INTERCEPT_Y}
scatter = 0.5e-3
"""
TILT_TOML = TILT_TOML.replace("[twin.sander]\n", f"[twin.sander]\npad_stiffness = {PAD_K}\n", 1)
R = 0.0635
I_DISK = math.pi * R ** 4 / 4.0


@pytest.fixture(scope="module")
def cfg(tmp_path_factory):
    from robosand.config import load_config

    p = Path(tmp_path_factory.mktemp("tilt")) / "tilt.toml"
    p.write_text(TILT_TOML)
    c = load_config(p)
    assert c.twin.normalization.tilts and c.twin.sander.pad_stiffness == PAD_K
    return c


def test_the_offsets_undo_the_deflection_exactly():
    """The arm's deflection is the inverse of the offsets' rotation (kinematics.tilt_axis): commanding the
    offsets at the force the pad presses with puts the pad's axis back on the normal, to round-off."""
    from robosand.config import Config
    from robosand.normalization import tilt_axis
    from robosand.twin.tilt import PadDeflection

    dfl = PadDeflection(Config())
    rng = np.random.default_rng(4)
    for _ in range(50):
        n = rng.normal(size=3) * (0.2, 0.2, 0.0) + (0.0, 0.0, 1.0)
        n /= np.linalg.norm(n)
        f = rng.uniform(0.0, 40.0)
        a = dfl.axis(tilt_axis(n, *dfl.offsets(f)), f)
        assert np.allclose(a, n, atol=1e-14)
        # without the offsets, on a flat part: the axis leans by the offsets' angle
        # (tan^2 = tan^2 a_x / cos^2 a_y + tan^2 a_y, exact for R_x(-a_x) R_y(-a_y) z)
        ax, ay = dfl.offsets(f)
        a = dfl.axis((0.0, 0.0, 1.0), f)
        lean = math.atan2(math.hypot(a[0], a[1]), a[2])
        assert math.tan(lean) ** 2 == pytest.approx(math.tan(ax) ** 2 / math.cos(ay) ** 2 + math.tan(ay) ** 2,
                                                    rel=1e-9)


@pytest.mark.parametrize("g", [(4e-3, 0.0), (-2e-3, 3e-3), (0.0, -5e-3)])
def test_tilted_footprint_in_full_contact_is_the_one_contact_models(g):
    """Three stamps (flat + two moments) are the contact model's own solve on the tilted gap, and the
    pressure's centroid is -k g I / F (closed form, computed here)."""
    from robosand.removal import contact_footprint
    from robosand.twin.tilt import TiltPlane, TiltedFootprints

    dx, F = 2e-3, 20.0
    tf = TiltedFootprints(R, dx, PAD_K)
    assert tf.full_contact(*g, F)
    direct = contact_footprint(TiltPlane(*g), (0.0, 0.0), F, R, dx, PAD_K)
    assert np.max(np.abs(tf.footprint(*g, F) - direct)) <= 1e-9 * direct.max()
    cx, cy = tf.centroid(*g, F)
    # the lattice's second moment differs from pi R^4 / 4 by the disk's discretization (< 2 % at 2 mm)
    assert cx == pytest.approx(-PAD_K * g[0] * I_DISK / F, rel=0.02, abs=1e-6)
    assert cy == pytest.approx(-PAD_K * g[1] * I_DISK / F, rel=0.02, abs=1e-6)
    # the F/T sensor's torque: r x (0, 0, p) summed over the disk, (-k g_y I, k g_x I), as the footprint has it
    tx, ty = tf.moment(*g, F)
    assert tx == pytest.approx(-PAD_K * g[1] * I_DISK, rel=0.02, abs=1e-6)
    assert ty == pytest.approx(PAD_K * g[0] * I_DISK, rel=0.02, abs=1e-6)
    h = direct.shape[0] // 2
    X, Y = np.meshgrid((np.arange(direct.shape[0]) - h) * dx, (np.arange(direct.shape[0]) - h) * dx)
    assert tx == pytest.approx(F * float((direct * Y).sum() / direct.sum()), rel=1e-6, abs=1e-12)


def test_tilted_footprint_in_partial_contact_lifts_the_rim():
    """Past k |g| R = F / (pi R^2) the rim lifts: the footprint (from the contact model, cached) keeps the
    volume, has no pressure on the lifted side, and matches an independent bisection of W.2 here."""
    from robosand.removal import pad_kernel
    from robosand.twin.tilt import TiltedFootprints

    dx, F = 2e-3, 10.0
    tf = TiltedFootprints(R, dx, PAD_K)
    g = (3.0 * F / (math.pi * R ** 2) / (PAD_K * R), 0.0)  # three times the full-contact limit
    assert not tf.full_contact(*g, F)
    K = tf.footprint(*g, F)
    assert K.sum() * dx * dx == pytest.approx(math.pi * R * R, rel=1e-9)
    # independent: p = k max(0, d - g x) on the kernel's cells, d by bisection on sum p A = F
    A = pad_kernel(R, dx) * dx * dx
    h = A.shape[0] // 2
    X = np.meshgrid((np.arange(A.shape[0]) - h) * dx, (np.arange(A.shape[0]) - h) * dx)[0]
    lo, hi = -1.0, 1.0
    for _ in range(200):
        d = 0.5 * (lo + hi)
        if (PAD_K * np.maximum(d - g[0] * X, 0.0) * A).sum() > F:
            hi = d
        else:
            lo = d
    p = PAD_K * np.maximum(d - g[0] * X, 0.0) * A
    ref = p / p.sum() * math.pi * R * R / (dx * dx)
    # exact in the slope's magnitude, on a direction node here: the rim's pressure within round-off
    assert np.max(np.abs(K - ref)) <= 0.02 * ref.max()
    assert K[:, X[0] > R / 3].sum() == 0.0  # the side the backing lifts from carries nothing
    assert tf.centroid(*g, F)[0] < -R / 3  # the pressure sits on the side the axis leans to


def test_partial_contact_footprints_match_a_bisection_in_every_direction():
    """In partial contact the footprint is W.1/W.2 on the tilted plane's gap at any slope: over 60 random
    slopes (1.05-300x the full-contact limit, any direction, 0.3-30 N) within 1 % of the peak of an
    independent bisection on the pad's cells (the direction nodes are half a degree apart), volume exact."""
    from robosand.removal import pad_kernel
    from robosand.twin.tilt import TiltedFootprints

    dx = 2e-3
    tf = TiltedFootprints(R, dx, PAD_K)
    A = pad_kernel(R, dx) * dx * dx
    h = A.shape[0] // 2
    X, Y = np.meshgrid((np.arange(A.shape[0]) - h) * dx, (np.arange(A.shape[0]) - h) * dx)
    rng = np.random.default_rng(7)
    for _ in range(60):
        F = rng.uniform(0.3, 30.0)
        m = rng.uniform(1.05, 300.0) * F / (math.pi * R ** 2) / (PAD_K * R)
        a = rng.uniform(-math.pi, math.pi)
        gx, gy = m * math.cos(a), m * math.sin(a)
        K = tf.footprint(gx, gy, F)
        gap = gx * X + gy * Y
        lo, hi = gap.min(), gap.max() + F / (PAD_K * A.sum())
        for _ in range(200):
            d = 0.5 * (lo + hi)
            lo, hi = (lo, d) if (PAD_K * np.maximum(d - gap, 0.0) * A).sum() > F else (d, hi)
        p = np.maximum(d - gap, 0.0) * A
        ref = p / p.sum() * math.pi * R * R / (dx * dx)
        assert K.sum() * dx * dx == pytest.approx(math.pi * R * R, rel=1e-9)
        assert np.max(np.abs(K - ref)) <= 0.01 * ref.max(), (F, m, a)


def _stroke(cfg, know, seed):
    from robosand.app.session import build_twin_run

    run = build_twin_run(cfg, mode="constant-mrr", rate=100.0, seed=seed, know=know)
    s = run.loop.run(run.script.t_end + 0.5, realtime=False)
    g, d = run.backend.grid, run.backend.removal.depth
    rec = run.loop.record.arrays()
    sanding = rec["state"] == "sanding"
    y_path = float(np.median(rec["y"][sanding]))
    assert np.ptp(rec["y"][sanding]) < 1e-9  # the stroke runs along x
    shift = float(d.sum(1) @ g.y / d.sum()) - y_path  # the groove's cross-section centroid off the path
    f = rec["f_true"][sanding]
    return shift, s, f


@pytest.fixture(scope="module")
def strokes(cfg):
    """The constant-MRR stroke on the tilting odd twin, three seeds, with the offsets commissioning's
    normalization procedure identifies (6.3, on the twin's manual normalizations) and with them zeroed."""
    from robosand.app.commission import identify_normalization_step
    from robosand.profile import knowledge

    base = knowledge(None, cfg)
    out = []
    for seed in (0, 1, 2):
        norm, _ = identify_normalization_step(cfg, np.random.default_rng(100 + seed))
        fitted = dataclasses.replace(base, normalization=norm.to_json())
        zero = dataclasses.replace(base, normalization={a: {"slope_rad_per_n": 0.0, "intercept_rad": 0.0}
                                                        for a in ("x", "y")})
        out.append((norm, _stroke(cfg, fitted, seed), _stroke(cfg, zero, seed)))
    return out


def test_without_the_offsets_the_groove_moves_by_the_tilts_moment(strokes):
    """Offsets zeroed: the groove's centroid is k I s_x off the path (10.5 mm here, full contact all along),
    within 10 % on each seed (the rest is the pose the stack commands from its scan's normals: measured
    -7 % to +8 % on seeds 0-2)."""
    want = PAD_K * I_DISK * SLOPE_X
    for _, _, (shift0, s0, f0) in strokes:
        assert s0["force_tracking_rmse_n"] <= 1.5 and f0.max() > 15.0
        assert shift0 == pytest.approx(want, rel=0.10)


def test_with_the_profiles_offsets_the_groove_is_centred(strokes):
    """The identified offsets cancel the deflection: what the two runs differ by is the moment of the
    commanded offsets, k I (s_fit + i_fit / f) averaged over the removal, within 3 %. The removal rate is
    k_p (f / pi R^2) v (Eq. 3.1) with v ~ omega_m E nearly constant, so its mean of 1 / f is 1 / mean(f) over
    the pressing ticks. And the groove with the offsets is at most a fifth as far off the path as without."""
    for norm, (shift1, s1, f1), (shift0, _, _) in strokes:
        f_mean = float(f1[f1 > 0].mean())
        want = PAD_K * I_DISK * (norm.slope_x + norm.intercept_x / f_mean)
        assert shift0 - shift1 == pytest.approx(want, rel=0.03)
        assert abs(shift1) <= 0.2 * abs(shift0)
        assert s1["force_tracking_rmse_n"] <= 1.5  # the tilt leaves the normal force alone


def test_the_tilt_moves_the_removal_not_the_force_nor_the_volume(tmp_path):
    """The default twin's deflection (1.2e-3 rad/N: past full contact at every force) with no offsets
    commanded (the thesis's values): the same forces tick for tick as the rigid arm, the same volume
    removed (W.2: the pressure integrates to the force whatever the tilt), and the groove moved toward the
    side the pad leans to (+y for a positive tilt about x). At the full-contact limit k |g| R = F / (pi R^2)
    the centroid is k |g| I / F = R / 4 from the centre, along -g (the disk is symmetric about it); past the
    limit the rim lifts and it is further: so across the stroke the groove moves by more than R / 4 times
    the least share of the tilt about x, |a_x| / |a| over the forces."""
    from robosand.app.session import build_twin_run
    from robosand.config import load_config

    runs = {}
    for tilts in (False, True):
        p = tmp_path / f"t{tilts}.toml"
        p.write_text(f"[twin.normalization]\ntilts = {str(tilts).lower()}\n")
        run = build_twin_run(load_config(p), mode="constant-mrr", rate=100.0, seed=5)
        run.loop.run(run.script.t_end + 0.5, realtime=False)
        runs[tilts] = run
    r0, r1 = (runs[t].loop.record.arrays() for t in (False, True))
    assert np.array_equal(r0["f_true"], r1["f_true"])
    d0, d1 = runs[False].backend.removal.depth, runs[True].backend.removal.depth
    assert d1.sum() == pytest.approx(d0.sum(), rel=1e-9)
    y = runs[True].backend.grid.y
    shift = float(d1.sum(1) @ y / d1.sum() - d0.sum(1) @ y / d0.sum())
    twin = load_config(tmp_path / "tTrue.toml").twin
    n, k = twin.normalization, twin.sander.pad_stiffness
    f = np.linspace(0.0, 40.0, 401)
    ax, ay = n.slope_x * f + n.intercept_x, n.slope_y * f + n.intercept_y
    assert np.all(k * np.hypot(ax, ay) * R > f / (math.pi * R * R))  # partial contact throughout
    share = float(np.min(np.abs(ax) / np.hypot(ax, ay)))
    assert R / 4 * share < shift < R, shift


def _per_cell_partial(R_, dx, k, gx, gy, F):
    """The partial footprint and its centroid the long way: each of the two direction nodes around the slope's
    direction sorted on its own (the contact model's SortedGap on the unit gap u . r), W.1 on every cell, the
    volume summed, the footprints blended linearly, the centroid summed over the blended kernel."""
    from robosand.contact.pad import SortedGap
    from robosand.removal import pad_kernel
    from robosand.twin.tilt import _DIRECTION_STEP

    A = pad_kernel(R_, dx) * dx * dx
    n = A.shape[0]
    off = (np.arange(n) - n // 2) * dx
    X, Y = np.meshgrid(off, off)
    ins = A > 0
    bx, by = k * gx / F, k * gy / F
    a = math.atan2(by, bx) / _DIRECTION_STEP
    i = math.floor(a)
    w = a - i
    b = math.hypot(bx, by)
    K = np.zeros(A.shape)
    for node, wt in ((i, 1.0 - w), (i + 1, w)):
        t = node * _DIRECTION_STEP
        u = X[ins] * math.cos(t) + Y[ins] * math.sin(t)
        d = float(SortedGap(u, A[ins], k).approach(k / b))
        p = np.maximum(d - u, 0.0) * A[ins]
        K[ins] += wt * p * (math.pi * R_ * R_ / (dx * dx) / p.sum())
    return K, (float((K * X).sum() / K.sum()), float((K * Y).sum() / K.sum()))


@pytest.mark.parametrize("dx", [2e-3, 1.7e-3])
def test_partial_footprint_from_the_octants_sums_is_the_per_cell_one(dx):
    """The partial footprint comes from the first octant's 91 sorted nodes (the lattice's mirror images give the
    other seven) and its centroid (the F/T torque) from the nodes' cumulative sums, with no work per cell: the
    same footprint as each node sorted on its own and summed cell by cell, within round-off (1e-12 of the peak;
    centroid 1e-13 m), in every octant and on the octants' edges, at 0.3-30 N and 1.05-300x the full-contact
    limit."""
    from robosand.twin.tilt import TiltedFootprints

    tf = TiltedFootprints(R, dx, PAD_K)
    rng = np.random.default_rng(11)
    edges = [j * math.pi / 4 for j in range(-4, 5)]
    for q in range(40):
        F = rng.uniform(0.3, 30.0)
        m = rng.uniform(1.05, 300.0) * F / (math.pi * R ** 2) / (PAD_K * R)
        a = edges[q] if q < len(edges) else rng.uniform(-math.pi, math.pi)
        gx, gy = m * math.cos(a), m * math.sin(a)
        assert not tf.full_contact(gx, gy, F)
        K_ref, c_ref = _per_cell_partial(R, dx, PAD_K, gx, gy, F)
        K = tf.footprint(gx, gy, F)
        assert np.max(np.abs(K - K_ref)) <= 1e-12 * K_ref.max(), (F, m, a)
        c = tf.centroid(gx, gy, F)
        assert abs(c[0] - c_ref[0]) <= 1e-13 and abs(c[1] - c_ref[1]) <= 1e-13, (c, c_ref)
        assert tf.moment(gx, gy, F) == (F * c[1], -F * c[0])
    assert len(tf._dirs) <= 91


def test_the_stamp_worker_makes_the_per_tick_map_bit_for_bit():
    """A real-time run's stamps go to a worker process (the tick books x, y, w, force and slope in a ring): the map
    it makes is the one stamped on the tick bit for bit, over 600 stamps in partial and full contact, untilted
    and flat, across the map's edge; the live preview never waits and the worker ends with the run."""
    from robosand.removal import Grid
    from robosand.twin.tilt import TiltedRemovalMap

    grid = Grid.covering(-0.2, 0.2, -0.15, 0.15, 2e-3)
    tick, worker = TiltedRemovalMap(grid, R, PAD_K), TiltedRemovalMap(grid, R, PAD_K)
    worker.start_worker()
    rng = np.random.default_rng(3)
    lim = 1.0 / (math.pi * R ** 2) / (PAD_K * R)  # the full-contact limit of |g| per newton
    for k in range(600):
        x, y = -0.25 + k * 8.5e-4, 0.12 * math.sin(k / 160.0)
        F, a = rng.uniform(0.5, 30.0), rng.uniform(-math.pi, math.pi)
        g = F * lim * rng.choice([0.0, 0.5, 4.0, 40.0])
        w = rng.uniform(0.0, 2e-8)
        for m in (tick, worker):
            if k % 7 == 0:
                m.add(x, y, w)
            else:
                m.add_tilted(x, y, w, F, g * math.cos(a), g * math.sin(a))
    now = worker.depth_now
    assert now.shape == tick.depth.shape
    stats = worker.stop_worker()
    assert stats["stamps"] == 600
    assert np.array_equal(worker.depth, tick.depth) and worker.total_weight == tick.total_weight
    assert worker._worker is None and tick.depth.max() > 0.0
