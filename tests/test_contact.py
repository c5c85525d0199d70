"""Contact pressure of a compliant pad on curved parts: closed forms, an independent numeric
Winkler solution, mr_sim's ConstantCurvature, removal maps on curved parts, the contact-aware law."""

import math

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.optimize import brentq

from robosand.contact import Curvature, HeightField, paraboloid_approach, solve_approach, tilted_contact
from robosand.contact.mrr import ContactMrrLaw, centreline_depth, centreline_integral
from robosand.contact.pad import pressure, torque_pressure
from robosand.errors import InputError
from robosand.model import mean_velocity_simple
from robosand.removal import Grid, RemovalMap, removal_map
from robosand.scenarios import stroke_grid, stroke_path

R, E, KP, W = 0.0635, 0.0047625, 1.362e-9, 622.66
K = 1.41e6  # Pa/m


# --- an independent Winkler solution: polar Gauss quadrature of the disk, brentq on the approach ---

def _indep(kx, ky, F, k=K, R=R, nr=200, nt=256):
    """Approach d and centreline integral I = int p(s, 0) ds for gap = kx x^2/2 + ky y^2/2."""
    r, wr = np.polynomial.legendre.leggauss(nr)
    r = 0.5 * R * (r + 1)
    wr = 0.5 * R * wr
    th = 2 * np.pi * np.arange(nt) / nt
    rr, tt = np.meshgrid(r, th)
    gap = 0.5 * (kx * (rr * np.cos(tt)) ** 2 + ky * (rr * np.sin(tt)) ** 2)
    wA = (wr * r)[None, :] * (2 * np.pi / nt)

    def force(d):
        return k * np.sum(wA * np.maximum(d - gap, 0.0)) - F

    lo, hi = gap.min() - 1e-9, gap.max() + F / (k * np.pi * R * R) + 1e-9
    d = brentq(force, lo, hi, xtol=1e-15)
    s_edge = math.sqrt(2 * d / kx) if (kx > 0 and d > 0 and 2 * d / kx < R * R) else None
    pts = [-s_edge, s_edge] if s_edge else None
    I, _ = quad(lambda s: k * max(d - 0.5 * kx * s * s, 0.0), -R, R, points=pts, limit=200)
    return d, I


def _straight_pass(surface, F, v=0.05, dx=1e-3, L=0.3):
    """Constant force and speed along y = 0; the interior centreline depth."""
    rate = 500.0
    t = np.arange(int(L / v * rate) + 1) / rate
    xy = np.column_stack([-L / 2 + v * t, np.zeros_like(t)])
    g = Grid.covering(-L / 2 - R - 0.01, L / 2 + R + 0.01, -R - 0.01, R + 0.01, dx)
    d = removal_map(g, t, xy, F, W, KP, R, E, exact=False, surface=surface, pad_stiffness=K)
    j = int(np.argmin(np.abs(g.y)))
    inner = np.abs(g.x) <= L / 2 - R - 0.01
    return g, d, float(d[j, inner].mean()), v


@pytest.mark.parametrize("kx,ky,F", [(1.0, 0.667, 20.0), (2.0, -2.0, 20.0), (-1.0, -1.0, 20.0),
                                     (0.0, 0.667, 20.0), (8.0, 8.0, 20.0), (3.0, 1.0, 12.0)])
def test_map_centreline_matches_independent_winkler(kx, ky, F):
    d_ref, I_ref = _indep(kx, ky, F)
    _, _, h, v = _straight_pass(Curvature(kx, ky), F)
    h_ref = KP * float(mean_velocity_simple(W, E)) * I_ref / v  # C.1
    assert h == pytest.approx(h_ref, rel=0.02)
    # the centreline integral of the law agrees too, and the approach of the sampled solver
    assert centreline_integral(F, K, R, kx, ky)[0] == pytest.approx(I_ref, rel=0.01)
    from robosand.contact.mrr import disk_points
    offs, A = disk_points(R, 200)
    d_num = float(solve_approach(Curvature(kx, ky).gap([[0, 0]], offs), A, F, K)[0])
    assert d_num == pytest.approx(d_ref, abs=1e-3 * max(abs(d_ref), F / (K * np.pi * R * R)))


@pytest.mark.parametrize("kx,ky,F", [(8.0, 8.0, 20.0), (8.0, 5.0, 7.0), (1.0, 0.667, 40.0), (-1.0, -2.0, 30.0)])
def test_closed_forms(kx, ky, F):
    d, case = paraboloid_approach(F, K, R, kx, ky)
    d_ref, _ = _indep(kx, ky, F)
    assert d == pytest.approx(d_ref, rel=1e-4)
    if case == "partial":  # F = pi k d^2 / sqrt(kx ky) and the contact ellipse inside the pad
        assert F == pytest.approx(math.pi * K * d * d / math.sqrt(kx * ky), rel=1e-12)
        assert 2 * d / min(kx, ky) <= R * R


def test_no_closed_form_in_mixed_contact():
    # 1.0, 0.667 /m at 20 N: d = 1.96 mm < R^2 kx / 2 = 2.02 mm, the rim along x lifts off
    assert paraboloid_approach(20.0, K, R, 1.0, 0.667) is None
    assert paraboloid_approach(3.0, K, R, -1.0, -2.0) is None  # a concave part: only the rim touches


def test_partial_contact_at_8_per_m():
    """kx = ky = 8 /m, 20 N: contact within about 39 mm of the 63.5 mm pad."""
    d, case = paraboloid_approach(20.0, K, R, 8.0, 8.0)
    assert case == "partial"
    assert math.sqrt(2 * d / 8.0) == pytest.approx(0.0389, abs=0.0005)


def test_against_mr_sim_constant_curvature_on_the_thesis_stroke():
    mr_sim = pytest.importorskip("mr_sim")
    Sim = mr_sim.create_simulation(mr_sim.ConstantCurvature, mr_sim.Round, mr_sim.Orbital, mr_sim.Preston)
    sim = Sim(0.56, 0.16, dx=1e-3, dy=1e-3, dt=0.01, radius=R, eccentricity=E, kp=KP, kx=8.0, ky=8.0,
              stiffness=K)
    sim.set_speed(orbital_speed=W)
    T = 2 * math.pi * 0.2 / 0.18
    n = int(round(T / 0.01))
    t = np.arange(n + 1) * 0.01
    xy = np.column_stack([0.2 * np.sin(2 * np.pi * t / T), np.zeros_like(t)])
    sim.set_force(20.0)
    for i in range(n):
        sim.set_location(*xy[i])
        sim.step()
    X, Y = sim.X[0], sim.Y[:, 0]
    g = Grid(float(X[0]), float(Y[0]), 1e-3, X.size, Y.size)
    ours = removal_map(g, t, xy, 20.0, W, KP, R, E, exact=False, surface=Curvature(8.0, 8.0), pad_stiffness=K)
    j = int(np.argmin(np.abs(Y)))
    a, b = ours[j], sim.profile[j]
    assert b.max() > 40e-6  # about 47 um on the centreline, where a flat part gets 17 um
    assert a.max() == pytest.approx(b.max(), rel=0.02)
    inner = np.abs(X) <= 0.2 - R
    assert a[inner].mean() == pytest.approx(b[inner].mean(), rel=0.02)
    assert np.abs(a - b).sum() / b.sum() < 0.02


def test_flat_curvature_reproduces_flat_model_and_volume_is_conserved():
    rng = np.random.default_rng(4)
    p = stroke_path(0.2, 0.18, 0.5, 500.0)
    g = stroke_grid(0.2, R, 1e-3)
    f = 20 + 10 * rng.random(p.t.size)
    flat = removal_map(g, p.t, p.xy, f, W, KP, R, E)
    zero = removal_map(g, p.t, p.xy, f, W, KP, R, E, surface=Curvature(0.0, 0.0))
    assert np.abs(zero - flat).max() <= 1e-12 * flat.max()
    vol = flat.sum()
    for s in (Curvature(8, 8), Curvature(2, -2), Curvature(-1, -1), Curvature(0, 0.667), Curvature(1, 0.667)):
        m = removal_map(g, p.t, p.xy, f, W, KP, R, E, surface=s, pad_stiffness=0.5e6 + 2e6 * rng.random())
        assert m.sum() == pytest.approx(vol, rel=1e-9)
        assert np.all(np.isfinite(m))


def test_height_field_paraboloid_matches_curvature_and_overhang_conserves_volume():
    kx, ky = 1.5, 0.8
    hf = HeightField.from_function(lambda x, y: 0.05 - kx * x * x / 2 - ky * y * y / 2, -0.5, 0.5, -0.3, 0.3, 1e-3)
    g, a, ha, _ = _straight_pass(hf, 15.0)
    _, b, hb, _ = _straight_pass(Curvature(kx, ky), 15.0)
    assert ha == pytest.approx(hb, rel=0.005)
    # a panel that ends at x = 0.1: the pad hanging over its edge presses harder on what is left
    edge = HeightField.from_function(lambda x, y: np.where(x <= 0.1, 0.0 * x, np.nan), -0.5, 0.5, -0.3, 0.3, 1e-3)
    _, c, _, _ = _straight_pass(edge, 15.0)
    _, flat, _, _ = _straight_pass(None, 15.0)
    assert c.sum() == pytest.approx(flat.sum(), rel=1e-9)  # the force is carried: all volume on the part
    assert np.all(c[:, g.x > 0.1 + 2e-3] < 1e-12 * c.max())  # edge resolved to edge_step (1 mm) and a cell
    j = int(np.argmin(np.abs(g.y)))
    near = (g.x > 0.08) & (g.x < 0.1)
    assert c[j, near].mean() > 1.3 * flat[j, near].mean()


def test_pressure_off_part_and_never_nan():
    offs = np.random.default_rng(1).uniform(-R, R, (4000, 2))
    offs = offs[np.hypot(*offs.T) <= R]
    A = np.full(len(offs), np.pi * R * R / len(offs))
    gap = np.where(offs[:, 0] > 0.02, np.inf, 0.0)
    d = float(solve_approach(gap, A, 20.0, K))
    p = pressure(gap, d, K)
    assert np.sum(p * A) == pytest.approx(20.0, rel=1e-9)
    on = offs[:, 0] <= 0.02
    assert p[on].mean() == pytest.approx(20.0 / A[on].sum(), rel=1e-9)
    for g_ in (np.full(len(offs), np.inf), np.full(len(offs), np.nan)):
        assert np.all(np.isfinite(pressure(g_, solve_approach(g_, A, 20.0, K), K)))
    assert float(np.sum(pressure(gap, solve_approach(gap, A, 0.0, K), K))) == 0.0


def test_free_wrist_tilt_balances_moments():
    from robosand.contact.mrr import disk_points
    offs, A = disk_points(R, 80)
    gap = 0.5 * (4.0 * offs[:, 0] ** 2 + 1.0 * offs[:, 1] ** 2) + 0.02 * offs[:, 0] ** 3 * 100  # asymmetric
    d, ax, ay, p = tilted_contact(gap, A, offs[:, 0], offs[:, 1], 20.0, K)
    assert np.sum(p * A) == pytest.approx(20.0, rel=1e-8)
    assert abs(np.sum(p * A * offs[:, 0])) < 1e-9 * 20 * R
    assert abs(np.sum(p * A * offs[:, 1])) < 1e-9 * 20 * R
    # on a flat part the free wrist does not tilt and the pressure is uniform
    d, ax, ay, p = tilted_contact(np.zeros(len(A)), A, offs[:, 0], offs[:, 1], 20.0, K)
    assert abs(ax) < 1e-12 and abs(ay) < 1e-12
    assert np.allclose(p, 20.0 / A.sum(), rtol=1e-9)


def test_torque_pressure_integrates_to_force_and_moments():
    from robosand.contact.mrr import disk_points
    offs, A = disk_points(R, 200)
    p = torque_pressure(20.0, 0.3, -0.2, R, offs[:, 0], offs[:, 1])
    assert np.sum(p * A) == pytest.approx(20.0, rel=1e-6)
    assert np.sum(p * A * offs[:, 0]) == pytest.approx(-0.2, rel=0.01)  # Ty = int x p
    assert np.sum(-p * A * offs[:, 1]) == pytest.approx(0.3, rel=0.01)  # Tx = -int y p


def test_incremental_map_with_surface_matches_batch():
    s = Curvature(3.0, 1.0)
    g = Grid.covering(-0.15, 0.15, -0.1, 0.1, 1e-3)
    rng = np.random.default_rng(9)
    t = np.arange(301) * 0.01
    xy = np.column_stack([0.05 * np.sin(t), 0.03 * np.cos(1.7 * t)])
    f = 15 + 5 * rng.random(t.size)
    batch = removal_map(g, t, xy, f, W, KP, R, E, surface=s, pad_stiffness=K, force_step=0.01)
    from robosand.removal import sample_weights
    w = sample_weights(t, xy, f, W, KP, R, E)
    m = RemovalMap(g, R, surface=s, pad_stiffness=K)
    for i in range(t.size - 1):
        m.add(xy[i, 0], xy[i, 1], w[i], force=f[i])
    assert np.abs(m.depth - batch).max() < 2e-3 * batch.max()
    assert m.depth.sum() == pytest.approx(batch.sum(), rel=1e-9)


def test_bad_stiffness_is_an_input_error():
    g = Grid.covering(-0.1, 0.1, -0.1, 0.1, 1e-3)
    t = np.linspace(0, 1, 11)
    with pytest.raises(InputError, match="pad-stiffness"):
        removal_map(g, t, np.zeros((11, 2)), 20.0, W, KP, R, E, surface=Curvature(1, 1), pad_stiffness=-1.0)


def test_volume_based_k_p_does_not_see_the_pressure_distribution():
    """Chapter 4's k_p is a volume over W/mu (Eqs. 4.7, 4.8): under Preston's linear law the pressure
    integrates to the force, so curvature cannot bias it, while the depth maps differ strongly."""
    from robosand.calibration.estimator import fit_through_origin, work_over_mu

    g = Grid.covering(-0.25, 0.25, -0.1, 0.1, 1e-3)
    trials = [(12.0, 0.05), (20.0, 0.08), (30.0, 0.12)]
    for surface in (None, Curvature(8, 8), Curvature(2, -2), Curvature(-1, -1)):
        V, Wm, peak = [], [], []
        for F, v in trials:
            t = np.arange(0, 0.3 / v, 0.01)
            xy = np.column_stack([-0.15 + v * t, np.zeros_like(t)])
            d = removal_map(g, t, xy, F, W, KP, R, E, surface=surface, pad_stiffness=K)
            V.append(d.sum() * g.dx ** 2)
            Wm.append(work_over_mu(t, np.full(t.size, F), np.full(t.size, W), np.full(t.size, v), E))
            peak.append(d.max())
        assert fit_through_origin(Wm, V) == pytest.approx(KP, rel=1e-9)
        if surface is None:
            flat_peak = peak
        elif surface == Curvature(8, 8):
            assert min(p / q for p, q in zip(peak, flat_peak)) > 1.5


@pytest.mark.parametrize("k_true", [0.6e6, 3.2e6])
def test_pad_stiffness_from_force_versus_approach(k_true):
    """The sweep is generated by the independent polar-quadrature Winkler solution of this file."""
    from robosand.contact.pad import fit_pad_stiffness

    rng = np.random.default_rng(int(k_true))
    # flat part: full contact at every approach
    F = np.linspace(2.0, 40.0, 6)
    d = np.array([_indep(0.0, 0.0, f, k=k_true)[0] for f in F])
    assert fit_pad_stiffness(d, F * (1 + 0.002 * rng.standard_normal(F.size)), R) == pytest.approx(k_true, rel=0.005)
    # a convex part, 8 /m and 5 /m, forces low enough that the contact ellipse stays inside the pad
    F = np.linspace(0.5, 6.0, 5) * k_true / 1.41e6
    d = np.array([_indep(8.0, 5.0, f, k=k_true)[0] for f in F])
    assert fit_pad_stiffness(d, F, R, 8.0, 5.0) == pytest.approx(k_true, rel=0.002)
    with pytest.raises(InputError, match="pad sweep"):
        fit_pad_stiffness(d, F[:-1], R)
