"""The job estimate (robosand.depthmap.estimate): volume, coverages, time, the up-front 'cannot reach' line.

Every expected number is computed here independently: the volume as an analytic integral of the
target (the stroke's stadium, a Gaussian bump) and as a trapezoid integral of the map; the depth per
pass from Preston's rate (Eq. 3.1 with v = E omega, 3.17) times the pad's mean dwell on a crossed
line (3.15); a raster coverage from the pad's area over the raster's time density 1 / (lane v); the
removal of one simulated coverage at the force bound; the raster's time from its own path.
"""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
from scipy.special import erf

from robosand.config import Config
from robosand.depthmap.estimate import job_estimate, raster_plan, scenario_plan, stroke_plan
from robosand.depthmap.scenarios import bump_scenario, stroke_scenario
from robosand.profile import thesis_defaults
from robosand.rpm import RpmModel

RPM_TO_RAD = 2 * math.pi / 60


def _omega(rpm: RpmModel, f: float) -> float:
    return (rpm.intercept_rpm + rpm.slope_rpm_per_n * f) * RPM_TO_RAD


def _pass_depth(k_p, f, omega, R, E, v):
    """Preston's rate at the mean pressure times the mean dwell on a crossed line, pi R / (2 v)."""
    rate = k_p * (f / (math.pi * R * R)) * (E * omega)
    return rate * math.pi * R / (2 * v)


def _estimate(cfg, sc, know, f):
    return job_estimate(sc.target, scenario_plan(sc, cfg), k_p=know.k_p, rpm=know.rpm, R=cfg.sander.pad_radius,
                        E=cfg.sander.eccentricity, max_force=f)


ODD = dataclasses.replace(thesis_defaults(Config()), k_p=3.1e-9, rpm=RpmModel(5200.0, -21.0), source="odd")


@pytest.mark.parametrize("depth,amp,dx", [(25e-6, 0.2, 1e-3), (7e-6, 0.12, 2e-3), (300e-6, 0.25, 1.5e-3)])
def test_stroke_volume_is_the_stadium(cfg, depth, amp, dx):
    sc = stroke_scenario(cfg, depth=depth, amplitude=amp, dx=dx, periods=1)
    e = _estimate(cfg, sc, thesis_defaults(cfg), 35.0)
    R = cfg.sander.pad_radius
    stadium = 2 * amp * 2 * R + math.pi * R * R  # the band within R of the segment |x| <= A
    assert e["volume_m3"] == pytest.approx(depth * stadium, rel=0.01 * dx / 1e-3)
    assert e["peak_depth_m"] == pytest.approx(depth, rel=1e-12)
    assert e["mean_depth_m"] == pytest.approx(depth, rel=1e-12)
    assert e["area_m2"] == pytest.approx(stadium, rel=0.01 * dx / 1e-3)


@pytest.mark.parametrize("H,sigma,at,dx", [(50e-6, 0.03, (0.0, 0.0), 1e-3), (2e-3, 0.045, (0.03, -0.02), 2e-3),
                                           (12e-6, 0.025, (-0.01, 0.04), 1.5e-3)])
def test_gaussian_volume_and_mean(cfg, H, sigma, at, dx):
    """A Gaussian target: the volume is 2 pi sigma^2 H (the grid reaches 6 sigma); the mean over the cells at
    least 2 % of the peak is its mean over the disk r <= sigma sqrt(2 ln 50)."""
    from robosand.depthmap.maps import TargetMap
    from robosand.removal import Grid

    m = 6 * sigma
    g = Grid.covering(at[0] - m, at[0] + m, at[1] - m, at[1] + m, dx)
    r2 = (g.x[None, :] - at[0]) ** 2 + (g.y[:, None] - at[1]) ** 2
    e = job_estimate(TargetMap(g, H * np.exp(-r2 / (2 * sigma ** 2))), None, k_p=1.362e-9, rpm=RpmModel(5946, 0),
                     R=0.0635, E=0.0047625, max_force=35.0)
    assert e["volume_m3"] == pytest.approx(2 * math.pi * sigma ** 2 * H, rel=1e-6)
    rc2 = 2 * sigma ** 2 * math.log(50)  # T = 2 % of the peak
    area = math.pi * rc2
    assert e["area_m2"] == pytest.approx(area, rel=0.02 * dx / 1e-3)
    mean = 2 * math.pi * sigma ** 2 * H * (1 - 0.02) / area  # the Gaussian's integral over that disk / its area
    assert e["mean_depth_m"] == pytest.approx(mean, rel=0.02 * dx / 1e-3)
    assert e["plan"] is None and "coverages_needed" not in e


@pytest.mark.parametrize("H,sigma,at", [(50e-6, 0.03, (0.0, 0.0)), (2e-3, 0.045, (0.03, -0.02)),
                                        (12e-6, 0.025, (-0.01, 0.04))])
def test_bump_volume_is_the_target_maps_integral(cfg, H, sigma, at):
    sc = bump_scenario(cfg, height=H, sigma=sigma, at=at, dx=3e-3)
    e = _estimate(cfg, sc, thesis_defaults(cfg), 35.0)
    g = sc.grid
    trap = np.trapezoid(np.trapezoid(sc.target.depth, g.x, axis=1), g.y)
    assert e["volume_m3"] == pytest.approx(trap, rel=1e-3)
    assert e["peak_depth_m"] == pytest.approx(float(sc.target.depth.max()), rel=1e-12)


@pytest.mark.parametrize("know", [thesis_defaults(Config()), ODD], ids=["thesis", "odd-profile"])
@pytest.mark.parametrize("f,v,depth", [(35.0, 0.18, 25e-6), (20.0, 0.08, 60e-6), (12.5, 0.3, 4e-6)])
def test_stroke_coverages_are_peak_over_preston_pass(cfg, know, f, v, depth):
    sc = stroke_scenario(cfg, depth=depth, speed=v, periods=2, dx=4e-3)
    e = _estimate(cfg, sc, know, f)
    R, E = cfg.sander.pad_radius, cfg.sander.eccentricity
    h = _pass_depth(know.k_p, f, _omega(know.rpm, f), R, E, v)
    assert e["depth_per_pass_m"] == pytest.approx(h, rel=1e-9)
    assert e["coverages_needed"] == pytest.approx(depth / h, rel=1e-9)
    A = cfg.stroke.amplitude
    assert e["time_s"] == pytest.approx(math.ceil(depth / h - 1e-9) * math.pi * A / v, rel=1e-9)  # half periods
    assert e["reachable"] == (depth / h <= 4.0)
    assert e["left_m"] == pytest.approx(max(depth - 4 * h, 0.0), abs=1e-15)


@pytest.mark.parametrize("know", [thesis_defaults(Config()), ODD], ids=["thesis", "odd-profile"])
@pytest.mark.parametrize("f,v,lane,H", [(35.0, 0.15, 0.03, 50e-6), (22.0, 0.1, 0.02, 2e-3), (30.0, 0.25, 0.045, 80e-6)])
def test_raster_coverages_are_peak_over_area_time_density(cfg, know, f, v, lane, H):
    sc = bump_scenario(cfg, height=H, sigma=0.03, lane=lane, speed=v, passes=2, dx=4e-3)
    e = _estimate(cfg, sc, know, f)
    R, E = cfg.sander.pad_radius, cfg.sander.eccentricity
    w = _omega(know.rpm, f)
    # a coverage spends 1 / (lane v) s per m^2: the pad's area pi R^2 at Preston's rate k_p (F / pi R^2) E w
    per_cov = know.k_p * f * E * w / (lane * v)
    assert e["depth_per_coverage_m"] == pytest.approx(per_cov, rel=1e-9)
    assert e["depth_per_pass_m"] == pytest.approx(_pass_depth(know.k_p, f, w, R, E, v), rel=1e-9)
    peak = float(sc.target.depth.max())
    assert e["coverages_needed"] == pytest.approx(peak / per_cov, rel=1e-9)
    assert e["reachable"] == (peak / per_cov <= 2)


@pytest.mark.parametrize("lane,v,half", [(0.03, 0.15, 0.09), (0.02, 0.1, 0.06), (0.045, 0.25, 0.12)])
def test_raster_time_is_the_planned_paths(cfg, lane, v, half):
    """N coverages of the estimate take what an N-coverage raster path takes; a coverage's length is its lanes
    and step-overs (each a rest-to-rest move: length / v + v / a at the bounded acceleration)."""
    from robosand.depthmap.paths import raster_path

    from robosand.depthmap.maps import TargetMap
    from robosand.removal import Grid

    know, f, a = thesis_defaults(cfg), 35.0, cfg.motion.max_acceleration
    per = know.k_p * f * cfg.sander.eccentricity * _omega(know.rpm, f) / (lane * v)  # a coverage's depth
    p = raster_plan(half, lane, v, a, cfg.sander.pad_radius, 2)
    n = int(math.floor(2 * half / lane + 1e-9)) + 1
    assert p.length == pytest.approx(n * 2 * half + (n - 1) * lane, rel=1e-12)
    for N in (1, 3, 6):  # the estimate's time for N coverages against the N-coverage path's
        e = job_estimate(TargetMap(Grid(0, 0, 1e-3, 2, 2), np.full((2, 2), N * 0.999 * per)), p, k_p=know.k_p,
                         rpm=know.rpm, R=cfg.sander.pad_radius, E=cfg.sander.eccentricity, max_force=f)
        assert e["time_s"] == pytest.approx(raster_path((0, 0), half, lane, v, a, 100.0, N).duration, rel=1e-6)

    def move(L):  # a rest-to-rest move of length L at speed v, acceleration a
        return L / v + v / a if L * a >= v * v else 2 * math.sqrt(L / a)

    lanes = n * move(2 * half)
    steps = (n - 1) * move(lane)
    o = (n - 1) * lane / 2  # the outer lanes' offset; coverage 1 ends its last lane at x = +-half
    end = (half if (n - 1) % 2 == 0 else -half, o)
    link = move(math.hypot(end[0] + o, end[1] + half))  # to coverage 2's first lane, x = -o from y = -half
    assert p.time == pytest.approx(lanes + steps, rel=1e-9)
    assert p.link == pytest.approx(link, rel=1e-9)


def test_one_coverage_at_the_bound_removes_the_estimate(cfg):
    """Physics: the removal map of one raster coverage at the force bound (the stack's k_p, constant orbit
    speed) averages the estimate's depth per coverage over the raster's interior (a lane period wide)."""
    from robosand.depthmap.paths import raster_path
    from robosand.removal import Grid, removal_map

    know = thesis_defaults(cfg)
    sd = cfg.sander
    half, lane, v, f = 0.12, 0.03, 0.15, 35.0
    path = raster_path((0.0, 0.0), half, lane, v, cfg.motion.max_acceleration, 100.0, 1)
    g = Grid.covering(-0.2, 0.2, -0.2, 0.2, 2e-3)
    d = removal_map(g, path.t, path.xy, f, sd.orbit_speed, know.k_p, sd.pad_radius, sd.eccentricity)
    inner = (np.abs(g.x)[None, :] <= 0.05) & (np.abs(g.y)[:, None] <= lane)
    p = raster_plan(half, lane, v, cfg.motion.max_acceleration, sd.pad_radius, 1)
    from robosand.depthmap.maps import TargetMap

    e = job_estimate(TargetMap(g, np.full(g.shape, 1e-5)), p, k_p=know.k_p, rpm=know.rpm, R=sd.pad_radius,
                     E=sd.eccentricity, max_force=f)
    assert float(d[inner].mean()) == pytest.approx(e["depth_per_coverage_m"], rel=0.03)


def test_no_twin_truth(cfg):
    """The estimate is the same on a twin unlike the defaults (its k_p, its sander): it reads the stack only."""
    sc = bump_scenario(cfg, sigma=0.03, dx=4e-3)
    odd = cfg.replace("twin.material", k_p=4e-9).replace("twin.sander", free_rpm=4000.0)
    assert _estimate(odd, sc, thesis_defaults(odd), 35.0) == _estimate(cfg, sc, thesis_defaults(cfg), 35.0)


def test_a_stalled_sander_removes_nothing(cfg):
    """An rpm model whose orbit speed is <= 0 at the force bound (1000 - 40 x 35 rpm): no coverage reaches."""
    from robosand.depthmap.estimate import estimate_text

    sc = stroke_scenario(cfg, depth=10e-6, periods=1, dx=4e-3)
    know = dataclasses.replace(thesis_defaults(cfg), rpm=RpmModel(1000.0, -40.0))
    e = _estimate(cfg, sc, know, 35.0)
    assert e["depth_per_pass_m"] == 0.0 and math.isinf(e["coverages_needed"]) and e["reachable"] is False
    assert e["left_m"] == pytest.approx(10e-6, rel=1e-12)
    assert "stalls the sander" in estimate_text(e)[-1]


def _needed(cfg, depth, f=35.0, v=None):
    v = cfg.stroke.peak_speed if v is None else v
    return depth / _pass_depth(cfg.material.k_p, f, cfg.sander.orbit_speed, cfg.sander.pad_radius,
                               cfg.sander.eccentricity, v)


@pytest.mark.parametrize("depth_um,periods", [(100, 1), (19.5, 1.5), (17.7, 1.5), (25, 4)])
def test_cli_cannot_reach_line(run_cli, cfg, depth_um, periods):
    code, out, err = run_cli("simulate", "target", "--scenario", "stroke", "--ideal", "--mode", "constant-force",
                             "--grid", "6mm", "--target", f"{depth_um}um", "--periods", periods)
    assert code == 0
    need = _needed(cfg, depth_um * 1e-6)
    assert "job estimate:" in err and "mm^3" in err
    line = [ln for ln in err.splitlines() if ln.startswith("the target needs about")]
    if need > 2 * periods:
        h = depth_um * 1e-6 / need
        left = depth_um - 2 * periods * h * 1e6
        assert line == [f"the target needs about {math.ceil(need)} coverages; this run makes {2 * periods:g}: "
                        f"expect {left:.3g} um left"]
    else:
        assert line == []
    assert "job estimate" not in out


def test_cli_json_has_the_object(run_cli, cfg, tmp_path):
    toml = tmp_path / "c.toml"
    toml.write_text("[material]\nk_p = 2.7e-9\n[target]\nmax_force = \"25N\"\n")
    code, out, err = run_cli("simulate", "target", "--scenario", "bump", "--bump-sigma", "30mm", "--grid", "4mm",
                             "--ideal", "--mode", "constant-force", "--bump-height", "200um", "--config", toml, "--json")
    assert code == 0 and "job estimate" not in err
    e = json.loads(out)["job_estimate"]
    per = 2.7e-9 * 25.0 * cfg.sander.eccentricity * cfg.sander.orbit_speed / (cfg.target.lane * cfg.target.raster_speed)
    assert e["depth_per_coverage_m"] == pytest.approx(per, rel=1e-9)
    assert e["coverages_needed"] == pytest.approx(e["peak_depth_m"] / per, rel=1e-9)
    assert e["peak_depth_m"] == pytest.approx(200e-6, rel=0.02)
    # no --passes: from the whole coverages the target needs (200 um over 44.5 um a coverage: 5), the count whose plan
    # predicts the least residual (the fewest within 2 % of it), up to two more
    need = e["peak_depth_m"] / per
    cp = e["coverage_plan"]
    assert cp["counts"] == [5, 6, 7] and max(2, math.ceil(need)) == 5
    least = min(cp["predicted_rms_m"])
    pick = min(n for n, r in zip(cp["counts"], cp["predicted_rms_m"]) if r <= 1.02 * least)
    assert e["coverages_planned"] == cp["coverages"] == pick == json.loads(out)["info"]["coverages"]
    assert e["reachable"] is True
    assert e["volume_m3"] == pytest.approx(2 * math.pi * 0.03 ** 2 * 200e-6, rel=0.02)
    # --passes 2 named: the run makes 2, and the estimate says up front what they leave
    code, out, err = run_cli("simulate", "target", "--scenario", "bump", "--bump-sigma", "30mm", "--grid", "4mm",
                             "--ideal", "--mode", "constant-force", "--bump-height", "200um", "--config", toml,
                             "--passes", "2")
    assert code == 0
    left = (e["peak_depth_m"] - 2 * per) * 1e6
    assert f"the target needs about 5 coverages; this run makes 2: expect {left:.3g} um left" in err


@pytest.mark.parametrize("know", [thesis_defaults(Config()), ODD], ids=["thesis", "odd-profile"])
@pytest.mark.parametrize("H", [20e-6, 75e-6, 150e-6])
def test_the_raster_makes_the_coverages_the_target_needs(cfg, know, H):
    """Without named coverages a bump's raster makes ``target.coverages`` (2) or the whole coverages the
    target's peak needs at the force bound, Preston's k_p F E omega / (lane v) a coverage, whichever is more;
    named ones are kept."""
    from robosand.depthmap.scenarios import raster_coverages

    tc = cfg.target
    sc = bump_scenario(cfg, height=H, sigma=0.03, dx=4e-3, know=know, passes=2)
    assert sc.info["coverages"] == 2 and "coverage_plan" not in sc.info  # named ones are kept
    per = know.k_p * tc.max_force * cfg.sander.eccentricity * _omega(know.rpm, tc.max_force) / (tc.lane * tc.raster_speed)
    want = max(2, math.ceil(float(sc.target.depth.max()) / per))
    i = sc.path.info
    assert raster_coverages(cfg, sc.target, i["half"], i["lane"], i["speed"], know=know, center=i["center"]) == want
    assert want * per >= float(sc.target.depth.max())  # whole coverages enough for the peak at the bound
    assert bump_scenario(cfg, height=H, sigma=0.03, dx=4e-3).info["coverages"] == 2  # no knowledge: the setting


def test_teleop_map_aware_says_it_up_front(run_cli, cfg):
    need = _needed(cfg, 30e-6, f=cfg.safety.max_force)
    code, out, err = run_cli("teleop", "--mode", "map-aware", "--target", "30um", "--periods", "0.5", "--fast",
                             "--duration", "3s", "--json")
    assert code == 0
    e = json.loads(out)["job_estimate"]
    assert e["coverages_needed"] == pytest.approx(need, rel=1e-9) and e["coverages_planned"] == 1
    assert e["reachable"] is False
    assert e["mean_depth_m"] == pytest.approx(30e-6, rel=1e-12)
    code, out, err = run_cli("teleop", "--mode", "map-aware", "--target", "30um", "--periods", "0.5", "--fast",
                             "--duration", "3s")
    assert code == 0
    assert f"the target needs about {math.ceil(need)} coverages; this run makes 1: " in err
    assert "job estimate: " in err and "ticks" in out
    code, out, err = run_cli("teleop", "--mode", "constant-mrr", "--fast", "--duration", "2s", "--json")
    assert code == 0 and "job_estimate" not in json.loads(out)


def test_teleop_raster_makes_the_coverages_the_target_needs(cfg):
    """teleop's scripted raster over a bump: the same rule, at the supervisor's force bound, from the law's own
    target (the twin part's bump over its fitted nominal surface): a 70 um bump at sigma 30 mm needs 3."""
    from robosand.app.session import build_twin_run

    know = thesis_defaults(cfg)
    run = build_twin_run(cfg, mode="map-aware", input_spec="script:raster", bump=(70e-6, 0.03, 0.0, 0.0))
    f, tc = cfg.safety.max_force, cfg.target
    per = know.k_p * f * cfg.sander.eccentricity * _omega(know.rpm, f) / (tc.lane * tc.raster_speed)
    want = max(2, math.ceil(float(np.nanmax(run.map_law.target.depth)) / per))
    assert want == 3 and run.script.plan["coverages"] == want  # the live raster keeps the capacity's count


# --- curved parts: the contact footprint at the target's peak, and the margin of a loop that slews ---------------

def _gaussian_target(at, sigma=0.04, H=50e-6, dx=2e-3, m=0.2):
    from robosand.depthmap.maps import TargetMap
    from robosand.removal import Grid

    g = Grid.covering(-m, m, -m, m, dx)
    r2 = (g.x[None, :] - at[0]) ** 2 + (g.y[:, None] - at[1]) ** 2
    return TargetMap(g, H * np.exp(-r2 / (2 * sigma ** 2)))


def _peak_cell(target):
    j, i = np.unravel_index(np.argmax(target.depth), target.depth.shape)
    return float(target.grid.x[i]), float(target.grid.y[j])


@pytest.mark.parametrize("kx,ky,at", [(8.0, 8.0, (0.0071, -0.0043)), (12.0, 5.0, (0.015, 0.0)), (6.0, 9.0, (0.0, 0.0))])
def test_raster_coverage_on_a_paraboloid_in_partial_contact(cfg, kx, ky, at):
    """On the paraboloid ``gap = kx x^2/2 + ky y^2/2`` in partial contact a Winkler pad at force F sinks
    ``d = sqrt(F sqrt(kx ky) / (pi k))`` (F = pi k d^2 / sqrt(kx ky)), and a line at ``q`` from its centre across
    ``ky`` carries ``J(q) = (4/3) k e sqrt(2 e / kx)``, ``e = d - ky q^2 / 2`` (the pressure integrated along the
    lane). A raster coverage cuts the peak by the lanes' J: the estimate's coverage is Eq. 3.18's (Preston at the
    mean pressure times the dwell, 2R/lane passes) times that sum over the flat pad's chords on the same lanes,
    both lane directions; a flat part in full contact keeps Eq. 3.18's number."""
    from robosand.contact import Curvature

    know, R, E, k, f, v, lane, half = thesis_defaults(cfg), 0.0635, 0.0047625, 1.41e6, 35.0, 0.15, 0.03, 0.1
    d = math.sqrt(f * math.sqrt(kx * ky) / (math.pi * k))
    assert math.sqrt(2 * d / min(kx, ky)) < R  # the contact ellipse inside the pad
    target = _gaussian_target(at)
    plan = raster_plan(half, lane, v, 2.0, R, center=(0.0, 0.0))
    px, py = _peak_cell(target)
    offs = (np.arange(int(math.floor(2 * half / lane + 1e-9)) + 1) - 0.5 * int(math.floor(2 * half / lane + 1e-9))) * lane

    def J(q, ka, kb):  # lanes along the axis of curvature ka, q across (curvature kb)
        e = np.maximum(d - kb * q * q / 2, 0.0)
        return 4.0 / 3.0 * k * e * np.sqrt(2 * e / ka)

    def chord(q):
        return 2 * f * np.sqrt(np.maximum(R * R - q * q, 0.0)) / (math.pi * R * R)

    on = J(py - offs, kx, ky).sum() + J(px - offs, ky, kx).sum()  # x lanes, then y lanes
    flat = chord(py - offs).sum() + chord(px - offs).sum()
    omega = _omega(know.rpm, f)
    per = _pass_depth(know.k_p, f, omega, R, E, v) * 2 * R / lane * on / flat
    e = job_estimate(target, plan, k_p=know.k_p, rpm=know.rpm, R=R, E=E, max_force=f, surface=Curvature(kx, ky),
                     pad_stiffness=k)
    assert e["depth_per_coverage_m"] == pytest.approx(per, rel=2e-3)
    assert e["coverages_needed"] == pytest.approx(50e-6 / per, rel=2e-3)
    assert e["footprint_factor"] == pytest.approx(on / flat, rel=2e-3)
    for s in (None, Curvature(0.0, 0.0)):  # flat: Eq. 3.18's coverage, to round-off
        e0 = job_estimate(target, plan, k_p=know.k_p, rpm=know.rpm, R=R, E=E, max_force=f, surface=s, pad_stiffness=k)
        assert e0["depth_per_coverage_m"] == pytest.approx(_pass_depth(know.k_p, f, omega, R, E, v) * 2 * R / lane,
                                                           rel=1e-9)


def test_a_narrow_footprint_cuts_the_peak_less_between_lanes(cfg):
    """On a part so curved (40 /m both ways) that the contact (radius ``sqrt(2 d / 40)``, 30 mm at 35 N) is narrower
    than the lanes (60 mm apart), a coverage cuts a peak on a lane by ``J(0)`` per direction and one 20 mm off
    every lane by ``J(20 mm)`` (the lanes 40 mm away miss it): the depth per coverage there falls by
    ``(e / d)^(3/2)``, ``e = d - 40 (0.02)^2 / 2``, against the flat pad's chords, which barely change."""
    from robosand.contact import Curvature

    know, R, k, f, lane = thesis_defaults(cfg), 0.0635, 1.41e6, 35.0, 0.06
    plan = raster_plan(0.12, lane, 0.15, 2.0, R, center=(0.0, 0.0))  # lanes at 0, +-60, +-120 mm
    d = math.sqrt(f * 40.0 / (math.pi * k))
    assert math.sqrt(2 * d / 40.0) < lane - 0.02

    def per(at):
        return job_estimate(_gaussian_target(at), plan, k_p=know.k_p, rpm=know.rpm, R=R, E=0.0047625, max_force=f,
                            surface=Curvature(40.0, 40.0), pad_stiffness=k)["depth_per_coverage_m"]

    lanes = (np.arange(5) - 2) * lane

    def ratio(at):  # J over the flat pad's chords, on every lane, both directions, at the target's peak cell
        q = np.concatenate([_peak_cell(_gaussian_target(at))[1] - lanes, _peak_cell(_gaussian_target(at))[0] - lanes])
        e = np.maximum(d - 40.0 * q * q / 2, 0.0)
        return (e ** 1.5).sum() / np.sqrt(np.maximum(R * R - q * q, 0.0)).sum()

    expect = ratio((0.02, 0.02)) / ratio((0.0, 0.0))
    assert per((0.02, 0.02)) / per((0.0, 0.0)) == pytest.approx(expect, rel=3e-3)
    assert expect < 0.5


def _constant_loop(rise, fall, fmax=35.0):
    from robosand.depthmap.forceloop import LoopResponse

    lv = np.linspace(0.0, fmax, 8)
    return LoopResponse(0.0, lv, np.full(lv.size, float(rise)), np.full(lv.size, float(fall)))


@pytest.mark.parametrize("rise,fall,sigma", [(50.0, 25.0, 0.045), (140.0, 60.0, 0.03), (30.0, 30.0, 0.06)])
def test_slew_margin_is_what_a_rate_limited_force_delivers(cfg, rise, fall, sigma):
    """A loop that rises at ``r`` and falls at ``c`` N/s (constant) along a lane at speed ``v``: the most of the
    asked force ``a(t)`` it can deliver without exceeding it is the lower envelope ``min_tau a(tau) + r (t - tau)^+ +
    c (tau - t)^+`` (brute force here); its share of the ask at the peak, weighted by the flat pad's uniform
    pressure within R, both ways along both lane directions, is the estimate's ``slew_efficiency``, and the loop's
    count is the fewest n with ``n eta_n`` at least the coverages needed at the force bound."""
    from robosand.depthmap.estimate import slew_efficiency

    know, R, f, v = thesis_defaults(cfg), 0.0635, 35.0, 0.15
    target = _gaussian_target((0.0, 0.0), sigma=sigma, H=50e-6, dx=4e-3)
    plan = raster_plan(0.1, 0.03, v, 2.0, R, center=(0.0, 0.0))
    resp = _constant_loop(rise, fall)
    e = job_estimate(target, plan, k_p=know.k_p, rpm=know.rpm, R=R, E=0.0047625, max_force=f, response=resp)
    per, need = e["depth_per_coverage_m"], e["coverages_needed"]
    j, i = np.unravel_index(np.argmax(target.depth), target.depth.shape)
    s = (np.arange(target.grid.nx) - i) * target.grid.dx
    dt = target.grid.dx / v

    def eta(n):
        got = asked = 0.0
        for line in (target.depth[j, :], target.depth[:, i]):
            for way in (1, -1):
                a = np.minimum(f, f * line[::way] / (n * per))
                t = np.arange(a.size) * dt
                up = np.maximum(t[:, None] - t[None, :], 0.0)
                env = np.min(a[None, :] + rise * up + fall * up.T, axis=1)
                w = (np.abs(s[::way]) <= R).astype(float)
                got += (w * env).sum()
                asked += (w * a).sum()
        return got / asked

    for n in (1, 2, 3, 5):
        assert slew_efficiency(target, plan, resp, n, per, f) == pytest.approx(eta(n), rel=1e-9)
    m = next(n for n in range(1, 50) if n * eta(n) >= need)
    assert e["coverages_loop"] == max(m, math.ceil(need))
    assert e["coverages"] == math.ceil(need)  # the raster runs the count at the force bound
    assert eta(m) < 1.0 or m == math.ceil(need)
    # a loop that follows any step delivers all of it: no margin
    from robosand.depthmap.forceloop import ideal_response

    e1 = job_estimate(target, plan, k_p=know.k_p, rpm=know.rpm, R=R, E=0.0047625, max_force=f,
                      response=ideal_response(f))
    assert e1["slew_efficiency"] == 1.0 and e1["coverages_loop"] == math.ceil(need)


def test_moose_nose_panel_coverage_is_its_paraboloids(cfg):
    """The general case, a part the stack knows as a height field: the moose nose's nominal top surface (an elliptic
    paraboloid, ``h = t + H (1 - u^2 / (2 a^2) - v^2 / (2 b^2))``, curvatures ``H / a^2`` and ``H / b^2``) sampled
    over the panel (app.contoured.estimate_contact) gives the coverage of the closed form on those curvatures, at a
    bound low enough (8 N) for partial contact: ``J(q)`` summed over the lanes as above, within 1 %."""
    from robosand.app.contoured import estimate_contact
    from robosand.twin.panels import get_panel

    panel = get_panel("moose-nose")
    kx, ky = panel.param / panel.half_length ** 2, panel.param / panel.half_width ** 2
    know, R, E, k, f, v, lane, half = thesis_defaults(cfg), 0.0635, 0.0047625, 1.2e6, 8.0, 0.15, 0.03, 0.12
    con = estimate_contact(cfg, panel, know, k, ideal=True)
    assert con["response"] is None  # the ideal loop: no margin
    d = math.sqrt(f * math.sqrt(kx * ky) / (math.pi * k))
    assert math.sqrt(2 * d / kx) < R
    target = _gaussian_target((0.011, -0.0063), sigma=0.045)
    plan = raster_plan(half, lane, v, 2.0, R, center=(0.0, 0.0))
    px, py = _peak_cell(target)
    offs = (np.arange(9) - 4) * lane

    def J(q, ka, kb):
        e = np.maximum(d - kb * q * q / 2, 0.0)
        return 4.0 / 3.0 * k * e * np.sqrt(2 * e / ka)

    def chord(q):
        return 2 * f * np.sqrt(np.maximum(R * R - q * q, 0.0)) / (math.pi * R * R)

    factor = (J(py - offs, kx, ky).sum() + J(px - offs, ky, kx).sum()) / (chord(py - offs).sum() + chord(px - offs).sum())
    e = job_estimate(target, plan, k_p=know.k_p, rpm=know.rpm, R=R, E=E, max_force=f, **con)
    assert e["footprint_factor"] == pytest.approx(factor, rel=0.01)


@pytest.mark.parametrize("know,H,sigma,at", [(thesis_defaults(Config()), 50e-6, 0.04, (0.0, 0.0)),
                                             (ODD, 30e-6, 0.045, (-0.04, 0.025))], ids=["thesis", "odd-profile"])
def test_the_count_is_the_plans_least_predicted_residual(cfg, know, H, sigma, at):
    """A flat raster's count without --passes: of the capacity's whole coverages at the force bound and two more, the
    one whose plan (the map-aware law's own, as the run builds it: ``make_law`` on the scenario of that count, on the
    stack's model of its loop) predicts the least RMS residual over the raster's square, the fewest within 2 %. The
    residual here is recomputed from the law the run builds, cell by cell on the plan's 16 mm cells."""
    from robosand.depthmap.runs import make_law, make_loop

    sc = bump_scenario(cfg, height=H, sigma=sigma, at=at, dx=4e-3, know=know)
    cp = sc.info["coverage_plan"]
    first = cp["counts"][0]
    assert cp["counts"] == [first, first + 1, first + 2] and first >= cfg.target.coverages
    for n, pred in zip(cp["counts"], cp["predicted_rms_m"]):
        s = bump_scenario(cfg, height=H, sigma=sigma, at=at, dx=4e-3, know=know, passes=n)
        dt = 1.0 / cfg.target.rate
        law, _ = make_law(cfg, s, "map-aware", make_loop(cfg, False, dt, know), max_force=cfg.target.max_force, dt=dt,
                          know=know)
        rho = law.estimate.rho(cfg.sander.orbit_speed, 0.0)
        law.plan(cfg.sander.orbit_speed)
        ch = law.choice
        cg = ch._field_args[0]  # the plan's cells
        e = ch._Tc - ch.field.predicted(rho)  # nothing removed yet
        i = s.path.info
        inside = ((np.abs(cg.x[None, :] - i["center"][0]) <= i["half"] * (1 + 1e-9))
                  & (np.abs(cg.y[:, None] - i["center"][1]) <= i["half"] * (1 + 1e-9)))
        assert pred == pytest.approx(float(np.sqrt(np.mean(e[inside] ** 2))), rel=1e-9)
        assert 0.0 < pred < float(np.sqrt(np.mean(ch._Tc[inside] ** 2)))  # the plan takes some of the target off
    least = min(cp["predicted_rms_m"])
    pick = min(n for n, r in zip(cp["counts"], cp["predicted_rms_m"]) if r <= 1.02 * least)
    assert sc.info["coverages"] == sc.path.info["coverages"] == cp["coverages"] == pick
    from robosand.depthmap.estimate import estimate_text

    text = "\n".join(estimate_text(_estimate(cfg, sc, know, cfg.target.max_force)))
    pred = " / ".join(f"{v * 1e6:.3g}" for v in cp["predicted_rms_m"])
    assert f"predicts an RMS residual of {pred} um on {first} / {first + 1} / {first + 2} coverages: this run makes {pick}" in text
