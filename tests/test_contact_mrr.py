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


def test_centreline_depth_closed_form_partial_contact():
    # 8 /m, 20 N, partial contact: I = (4/3) k a d, d = sqrt(F sqrt(kx ky) / (pi k)), a = sqrt(2 d / kx)
    d = math.sqrt(20 * 8 / (math.pi * K))
    I = 4 / 3 * K * math.sqrt(2 * d / 8) * d
    h = centreline_depth(20.0, 0.1, 600.0, KP, R, E, K, Curvature(8, 8), exact=False)
    assert float(h) == pytest.approx(KP * E * 600.0 * I / 0.1, rel=1e-12)


@pytest.mark.xfail(reason="concave along the motion the pad presses at its leading and trailing rim, R ahead of and "
                          "behind its centre, where the sine stroke's speed (and so the memoryless law's force) is "
                          "not the centre's: measured interior CoV 2.8 % on (-1, -1) and on (-1, 1), 1.0 % on "
                          "(-0.3, -0.3) (depth within 2.4 % of the flat part's; the flat-model law misses by "
                          "-21.8 % and +48.9 %)", strict=True)
@pytest.mark.parametrize("kx,ky", [(-1.0, -1.0), (-1.0, 1.0)])
def test_contact_law_concave_along_the_motion(flat, kx, ky):
    s = Curvature(kx, ky)
    c = _run(ContactMrrLaw(RPM_MODEL, KP, R, E, K, s), s)
    assert c["mean_depth_m"] == pytest.approx(flat["mean_depth_m"], rel=0.03)
    assert c["interior_cov"] <= 0.01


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
