"""The contact-aware constant-MRR law keeps the flat part's centreline depth per pass on curved parts."""

import math

import numpy as np
import pytest

from robosand.contact import Curvature
from robosand.contact.mrr import ContactMrrLaw, centreline_depth
from robosand.control.mrr import MrrLaw
from robosand.removal import removal_map
from robosand.rpm import RpmModel
from robosand.scenarios import stroke_grid, stroke_metrics, stroke_path

R, E, KP, K = 0.0635, 0.0047625, 1.362e-9, 1.41e6
RPM_MODEL = RpmModel(6100.0, -12.0)  # a sander slowing under load (thesis 5.2)
PATH = stroke_path(0.2, 0.18, 1.0, 1000.0)
GRID = stroke_grid(0.2, R, 1e-3)


def _run(law, surface, depth=5e-6):
    f = law.force(depth, PATH.v_l)
    w = law.omega(f)  # the rpm fixed point
    d = removal_map(GRID, PATH.t, PATH.xy, f, w, KP, R, E, exact=False, surface=surface, pad_stiffness=K)
    return stroke_metrics(GRID, d, 0.2, R, f)


@pytest.fixture(scope="module")
def flat():
    return _run(MrrLaw(RPM_MODEL, KP, R, E), None)


F_MAX, RATE = 60.0, 300.0  # the controller's force bound and the reference's slew (target.force_rate)


def _planned(surface, depth=5e-6):
    from robosand.contact.stroke import StrokeForcePlan

    plan = StrokeForcePlan(RPM_MODEL, KP, R, E, K, surface, 0.2, 0.18, depth, F_MAX, rate_max=RATE)
    f = plan.force(PATH.xy[:, 0])
    # within the force bound and the slew along the stroke (1 % over: the path's samples between the plan's nodes)
    assert f.min() >= 0.0 and f.max() <= F_MAX
    assert np.abs(np.diff(f) / np.diff(PATH.t)).max() <= 1.01 * RATE
    return _run_force(f, surface)


def _run_force(f, surface):
    d = removal_map(GRID, PATH.t, PATH.xy, f, RPM_MODEL.omega(f), KP, R, E, exact=False, surface=surface,
                    pad_stiffness=K)
    return stroke_metrics(GRID, d, 0.2, R, f)


def test_flat_law_equals_thesis_law_and_centreline_is_4_over_pi(flat):
    law = ContactMrrLaw(RPM_MODEL, KP, R, E, K, None)
    v = np.linspace(0.01, 0.18, 7)
    assert np.allclose(law.force(5e-6, v), MrrLaw(RPM_MODEL, KP, R, E).force(5e-6, v), rtol=1e-3)
    # the flat pad's centreline gets 4/pi times the depth per pass of Eq. 3.16; one period is two passes
    assert flat["mean_depth_m"] == pytest.approx(2 * 4 / math.pi * 5e-6, rel=0.01)


# (kx, ky) with the motion along x; the flat-model law's measured miss of the flat part's centreline depth:
# convex, a saddle convex along the motion, a trough concave across it
@pytest.mark.parametrize("kx,ky,miss", [(8.0, 8.0, 1.03), (0.0, 0.667, 0.24), (1.0, 0.667, 0.10),
                                        (2.0, -2.0, -0.686), (0.0, -0.667, -0.24)])
def test_contact_law_keeps_the_centreline_depth(flat, kx, ky, miss):
    s = Curvature(kx, ky)
    c = _run(ContactMrrLaw(RPM_MODEL, KP, R, E, K, s), s)
    assert c["interior_cov"] <= 0.01
    assert c["mean_depth_m"] == pytest.approx(flat["mean_depth_m"], rel=0.015)
    f = _run(MrrLaw(RPM_MODEL, KP, R, E), s)  # the flat model's law on the curved part
    assert f["mean_depth_m"] / flat["mean_depth_m"] - 1 == pytest.approx(miss, abs=0.03)
    # the force planned along the stroke (the products' default) does as well, to the map's own resolution (the
    # flat part's CoV under Eq. 3.19 in the same map): measured CoV 0.02 / 0.01 / 0.02 / 0.04 / 0.02 %
    p = _planned(s)
    assert p["interior_cov"] <= c["interior_cov"] + max(flat["interior_cov"], 1e-4)
    assert abs(p["mean_depth_m"] / flat["mean_depth_m"] - 1) <= abs(c["mean_depth_m"] / flat["mean_depth_m"] - 1) + 2e-3


def test_centreline_depth_closed_form_partial_contact():
    # 8 /m, 20 N, partial contact: I = (4/3) k a d, d = sqrt(F sqrt(kx ky) / (pi k)), a = sqrt(2 d / kx)
    d = math.sqrt(20 * 8 / (math.pi * K))
    I = 4 / 3 * K * math.sqrt(2 * d / 8) * d
    h = centreline_depth(20.0, 0.1, 600.0, KP, R, E, K, Curvature(8, 8), exact=False)
    assert float(h) == pytest.approx(KP * E * 600.0 * I / 0.1, rel=1e-12)


@pytest.mark.parametrize("kx,ky", [(-1.0, -1.0), (-1.0, 1.0)])
def test_planned_law_concave_along_the_motion(flat, kx, ky):
    """Concave along the motion the pad presses at its rim, R ahead of and behind its centre; at the reversal the
    rim dwells at the interior's end |x| = A - R. The memoryless law (the force from the contact under the pad at
    the centre's speed) leaves the interior's end 16 % deep (interior CoV 2.8 %); the force planned along the
    known stroke (C.2 over the pass, the rpm model's orbit speed) keeps the flat part's centreline depth over the
    whole interior. Measured: CoV 0.05 / 0.06 %, mean +0.23 / +0.11 % (memoryless 2.81 / 2.82 %)."""
    s = Curvature(kx, ky)
    c = _run(ContactMrrLaw(RPM_MODEL, KP, R, E, K, s), s)
    assert c["interior_cov"] > 0.02  # the memoryless law's miss
    p = _planned(s)
    assert p["interior_cov"] <= 0.01
    assert p["mean_depth_m"] == pytest.approx(flat["mean_depth_m"], rel=0.01)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_planned_law_on_random_parts_and_depths(flat, seed):
    """Curvatures drawn in [-2, 2] /m each way (concave, convex, saddles, either along the motion) and a depth per
    pass in [2, 8] um: the planned force keeps the flat part's centreline depth per pass, 2 (4/pi) h a period (C.1
    on a flat part; the flat fixture's 5 um measures it within 1 %), interior CoV <= 1 %. Measured over seeds 0-2
    (0.55, -0.92 at 2.3 um; 0.05, 1.80 at 2.9 um; -0.95, -0.81 at 6.9 um): CoV 0.04 / 0.02 / 0.03 %, mean +0.12 / -0.07 /
    +0.13 %; six draws of another seed 0.01-0.11 %, where the memoryless law gave 0.42-2.46 %."""
    rng = np.random.default_rng(seed)
    kx, ky = rng.uniform(-2.0, 2.0, 2)
    h = rng.uniform(2e-6, 8e-6)
    p = _planned(Curvature(kx, ky), depth=h)
    assert p["interior_cov"] <= 0.01
    assert p["mean_depth_m"] == pytest.approx(2 * 4 / math.pi * h, rel=0.015)


@pytest.mark.parametrize("kx,ky", [(2.0, -2.0), (8.0, 8.0), (0.0, -0.667)])
def test_surface_law_on_a_height_field_keeps_the_centreline_depth(flat, kx, ky):
    """The operator loop's law (C.1 tabulated over a height field, read at the pad's position and heading) on a
    sampled paraboloid: its force along x and along y is ContactMrrLaw's on the curvatures seen along each
    (the closed forms where they hold), and the stroke it drives keeps the flat part's centreline depth."""
    from robosand.contact import HeightField
    from robosand.contact.mrr import SurfaceMrrLaw

    hf = HeightField.from_function(lambda X, Y: -(kx * X ** 2 + ky * Y ** 2) / 2, -0.35, 0.35, -0.15, 0.15, 2e-3)
    law = SurfaceMrrLaw(RPM_MODEL, KP, R, E, K, hf, (-0.2, 0.2, -0.05, 0.05))
    along_x = ContactMrrLaw(RPM_MODEL, KP, R, E, K, Curvature(kx, ky))
    along_y = ContactMrrLaw(RPM_MODEL, KP, R, E, K, Curvature(ky, kx))
    for depth in (2e-6, 5e-6):
        assert law.at(depth, 0.1, 0.03, 0.01, 0.1, 0.0) == pytest.approx(along_x(depth, 0.1), rel=0.02)
        assert law.at(depth, 0.1, -0.05, 0.0, 0.0, -0.1) == pytest.approx(along_y(depth, 0.1), rel=0.02)
    vel = np.gradient(PATH.xy[:, 0], PATH.t)
    f = np.array([law.at(5e-6, v, x, y, vx, 0.0) for v, (x, y), vx in zip(PATH.v_l, PATH.xy, vel)])
    d = removal_map(GRID, PATH.t, PATH.xy, f, law.omega(f), KP, R, E, exact=False, surface=hf, pad_stiffness=K)
    m = stroke_metrics(GRID, d, 0.2, R, f)
    assert m["interior_cov"] <= 0.01
    assert m["mean_depth_m"] == pytest.approx(flat["mean_depth_m"], rel=0.02)


def test_operator_loop_constant_mrr_on_the_sidewall_reads_the_scan():
    """teleop --panel sidewall: the constant-MRR law inverts C.1 on the scan's surface map. Moving along the
    cylinder's axis (x) the pad sees the curvature 1 / 1.5 m across the motion, along y the same along it:
    ContactMrrLaw on those curvatures (the twin's article is a cylinder of radius 1.5 m)."""
    from robosand.app.session import build_twin_run
    from robosand.config import Config
    from robosand.profile import knowledge

    cfg = Config()
    run = build_twin_run(cfg, mode="constant-mrr", panel="sidewall")
    law = run.loop.laws["constant-mrr"].mrr
    know, sd = knowledge(None, cfg), cfg.sander
    b = run.surface.bounds
    cx, cy = 0.5 * (b[0] + b[1]), 0.5 * (b[2] + b[3])
    for (vx, vy), (kx, ky) in (((0.1, 0.0), (0.0, 1 / 1.5)), ((0.0, 0.1), (1 / 1.5, 0.0))):
        ref = ContactMrrLaw(know.rpm, know.k_p, sd.pad_radius, sd.eccentricity, sd.pad_stiffness, Curvature(kx, ky),
                            cfg.safety.max_force)
        assert law.at(5e-6, 0.1, cx, cy, vx, vy) == pytest.approx(ref(5e-6, 0.1), rel=0.04)
    flat_law = MrrLaw(know.rpm, know.k_p, sd.pad_radius, sd.eccentricity, f_max=cfg.safety.max_force)
    assert law(5e-6, 0.1) == pytest.approx(flat_law(5e-6, 0.1), rel=2e-3)  # off the stations: the flat part's


# ---- the products' wiring: simulate target's constant MRR and teleop's map-aware law on a curved part -------------



@pytest.mark.parametrize("kx,ky", [(8.0, 8.0), (-0.5, -0.5)])
def test_simulate_target_constant_mrr_inverts_the_contact_depth_per_pass(kx, ky):
    """``simulate target --surface curvature:KX,KY --mode constant-mrr``: each tick's force gives the centreline
    depth per pass (C.1, Eq. 3.17's speed at the rpm model's orbit speed) of the flat part at the planned depth,
    ``(4/pi) h``, from the closed forms written here where they hold: partial contact on the convex part
    (``I = (4/3) k a d``, ``d = sqrt(F sqrt(kx ky) / (pi k))``, ``a = sqrt(2 d / kx)``, the ellipse inside the
    pad), full contact on the concave one (``I = 2F/(pi R) + k R^3 ((kx + ky)/4 - kx/3)`` while
    ``d = F / (k pi R^2) + R^2 (kx + ky) / 8 >= 0``; below, the pad touches only at its rim). The flat model's
    force (Eq. 3.19) misses it by the measured amounts below."""
    from robosand.config import Config
    from robosand.control.mrr import MrrLaw
    from robosand.depthmap.scenarios import stroke_scenario
    from robosand.depthmap.runs import run_mode
    from robosand.profile import knowledge

    cfg = Config()
    know, sd = knowledge(None, cfg), cfg.sander
    sc = stroke_scenario(cfg, dx=4e-3, periods=2)
    r = run_mode(cfg, sc, "constant-mrr", ideal=True, surface=Curvature(kx, ky), pad_stiffness=K, know=know)
    h = r.info["depth_per_pass_m"]

    def I(F):  # C.1's integral and where its closed form holds
        F = np.asarray(F, dtype=float)
        if kx > 0:
            d = np.sqrt(F * math.sqrt(kx * ky) / (math.pi * K))
            return 4 / 3 * K * np.sqrt(2 * d / kx) * d, np.sqrt(2 * d / min(kx, ky)) <= R
        d = F / (K * math.pi * R ** 2) + R ** 2 * (kx + ky) / 8
        return 2 * F / (math.pi * R) + K * R ** 3 * ((kx + ky) / 4 - kx / 3), d >= 0.0

    v = np.hypot(*sc.path.velocity.T)
    f = r.force_ref[:-1]
    step = np.abs(np.diff(r.force_ref, prepend=0.0))[:-1]
    own = (step < 0.999 * cfg.target.force_rate * np.diff(sc.path.t)) & (f < cfg.target.max_force) & (v > 0.02)
    Ic, holds = I(f)
    own &= holds
    assert own.sum() > 0.5 * f.size, own.sum()  # most of the stroke
    hc = know.k_p * sd.eccentricity * know.rpm.omega(f[own]) * Ic[own] / v[own]
    assert np.abs(hc / (4 / math.pi * h) - 1).max() < 0.01
    # the flat model's force at the same depth per pass and speed
    ff = MrrLaw(know.rpm, know.k_p, R, sd.eccentricity).force(h, v[own])
    If, holds = I(ff)
    miss = (know.k_p * sd.eccentricity * know.rpm.omega(ff) * If / v[own] / (4 / math.pi * h) - 1)[holds]
    assert holds.sum() > 0.5 * own.sum()
    # measured: +101 ... +246 % (convex: the narrow ellipse; the most at the lowest forces), -33 ... -12 % (concave)
    lo, hi = {8.0: (0.9, 2.6), -0.5: (-0.4, -0.1)}[kx]
    assert lo < miss.min() and miss.max() < hi, (miss.min(), miss.max())


def test_simulate_target_constant_mrr_on_a_panel_reads_its_surface_along_the_motion():
    """``simulate target --surface panel:moose-nose --mode constant-mrr``: the raster's lanes along x and its second
    coverage's along y; the moose nose's top is the elliptic paraboloid of curvatures ``H / a^2``, ``H / b^2`` (crown
    H over half-extents a, b) everywhere. The law's force at each tick gives C.1's centreline depth along the
    tick's motion on that paraboloid (the contact model on the analytic curvature, not the sampled surface the
    law planned on) within 2 %; the flat model's force misses it by the measured amount."""
    from robosand.app.contoured import realize_surface
    from robosand.config import Config
    from robosand.contact.mrr import line_integral
    from robosand.control.mrr import MrrLaw
    from robosand.depthmap.scenarios import bump_scenario
    from robosand.depthmap.runs import run_mode
    from robosand.profile import knowledge
    from robosand.twin.panels import get_panel

    cfg = Config()
    know, sd = knowledge(None, cfg), cfg.sander
    panel = get_panel("moose-nose")
    sc = bump_scenario(cfg, sigma=46e-3, dx=8e-3)
    r = run_mode(cfg, sc, "constant-mrr", ideal=True, surface=realize_surface(panel, sc.grid), pad_stiffness=K,
                 know=know)
    h = r.info["depth_per_pass_m"]
    shape = Curvature(panel.param / panel.half_length ** 2, panel.param / panel.half_width ** 2)
    vel = sc.path.velocity
    v = np.hypot(*vel.T)
    f = r.force_ref[:-1]
    step = np.abs(np.diff(r.force_ref, prepend=0.0))[:-1]
    own = (step < 0.999 * cfg.target.force_rate * np.diff(sc.path.t)) & (f > 0.5) & (v > 0.1)
    along = {"x": own & (np.abs(vel[:, 1]) < 1e-3), "y": own & (np.abs(vel[:, 0]) < 1e-3)}
    misses = []
    for axis, m in along.items():
        idx = np.flatnonzero(m)[::40]
        assert idx.size > 10, axis
        for i in idx:
            th = math.atan2(vel[i, 1], vel[i, 0])
            I = line_integral(shape, (0.0, 0.0), [f[i]], K, R, th)[0]
            hc = know.k_p * sd.eccentricity * float(know.rpm.omega(f[i])) * I / v[i]
            assert hc == pytest.approx(4 / math.pi * h, rel=0.02), (axis, i)
            ff = MrrLaw(know.rpm, know.k_p, R, sd.eccentricity).force(h, v[i])
            I_ff = line_integral(shape, (0.0, 0.0), [ff], K, R, th)[0]
            misses.append(know.k_p * sd.eccentricity * float(know.rpm.omega(ff)) * I_ff / v[i] / (4 / math.pi * h) - 1)
    # measured: the law within -0.05 ... +0.9 % (8 mm cells); the flat model's force +12 ... +42 %
    assert 0.05 < min(misses) and max(misses) < 0.6, (min(misses), max(misses))


def test_teleop_map_aware_on_a_panel_stamps_the_contact_footprint():
    """``teleop --panel sidewall --mode map-aware``: the law's removal estimate stamps the pad's contact pressure on
    the scan's surface. At 25 N on the sidewall (a cylinder of 1.5 m: ky = 1/1.5 across x) the pad is in full
    contact and the pressure at its centre is ``F / (pi R^2) + k R^2 (kx + ky) / 8`` (W.1, W.2), 24 % above the
    flat pad's uniform ``F / (pi R^2)``: the estimate's deepest cell after one tick there, over Eq. 3.9's
    uniform depth, is that ratio."""
    from robosand.app.session import build_twin_run
    from robosand.config import Config
    from robosand.control.laws import LawInput
    from robosand.model import mean_velocity

    cfg = Config().replace("teleop", scan_lines=100, scan_beams=100)
    run = build_twin_run(cfg, mode="map-aware", panel="sidewall", target_depth=4e-6)
    est = run.map_law.estimate
    b = run.surface.bounds
    x, y = 0.5 * (b[0] + b[1]) + 0.0123, 0.5 * (b[2] + b[3]) - 0.0071
    F, omega, v_l, dt = 25.0, 600.0, 0.1, 0.01
    kx, ky, k = 0.0, 1 / 1.5, cfg.sander.pad_stiffness
    d = F / (k * math.pi * R ** 2) + R ** 2 * (kx + ky) / 8
    assert d >= R ** 2 * max(kx, ky) / 2  # full contact
    ratio = k * d / (F / (math.pi * R ** 2))
    assert ratio == pytest.approx(1.24, abs=0.01)
    before = est.depth.copy()
    est.add(LawInput(0.0, dt, x, y, v_l, 0.0, v_l, 1.0, F, omega, True), F, omega)
    uniform = run.knowledge.k_p * mean_velocity(omega, v_l, cfg.sander.eccentricity) * F / (math.pi * R ** 2) * dt
    assert (est.depth - before).max() / uniform == pytest.approx(ratio, rel=0.02)
