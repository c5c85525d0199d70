"""``robosand analyze``: synthetic run logs of the thesis's stroke, written with RunLogger."""

from __future__ import annotations

import json

import numpy as np
import pytest

from robosand.config import RPM
from robosand.model import force_for_depth
from robosand.runtime.analysis import analyze_run, clean_rpm, moving_average
from robosand.runtime.runlog import RunLogger, read_run
from robosand.scenarios import simulate_stroke, stroke_path

DEPTH = 5e-6  # depth per pass of the constant-MRR law (illustrative default, config stroke.depth)


def _stroke_log(path, cfg, mode="constant-mrr", noise=0.0, rate=100.0, pins=0, seed=0, estop_at=None,
                chunk_bytes=1 << 20):
    """The thesis's stroke (6.2, 7.1) logged at ``rate`` Hz as the loop would log it."""
    sd, mat = cfg.sander, cfg.material
    sp = stroke_path(cfg.stroke.amplitude, cfg.stroke.peak_speed, 1.0, rate)
    if mode == "constant-mrr":
        f_ref = force_for_depth(DEPTH, sp.v_l, sd.orbit_speed, mat.k_p, sd.pad_radius, sd.eccentricity)
    else:
        f_ref = np.full(sp.t.size, cfg.stroke.force)
    rng = np.random.default_rng(seed)
    f = f_ref + noise * rng.standard_normal(sp.t.size)
    rpm = np.full(sp.t.size, sd.orbit_speed / RPM)
    rpm[:pins] = 6e7  # thesis 4.3: start-up readings pinned at 6e7
    with RunLogger(path, chunk_bytes=chunk_bytes) as log:
        for i, t in enumerate(sp.t):
            log.log_force(t, f_ref[i], f[i], 1e-3)
            log.log_rpm(t, rpm[i])
            log.log_pose(t, (sp.xy[i, 0], sp.xy[i, 1], 0.0))
            state = "running" if estop_at is None or t < estop_at else "estop"
            log.log_safety(t, state, [] if state == "running" else ["estop_button"])
    return sp, f_ref, f


def test_constant_mrr_stroke_matches_the_simulator(tmp_path, cfg):
    p = tmp_path / "mrr.mcap"
    _stroke_log(p, cfg, rate=100.0)
    res = analyze_run(read_run(p), cfg)
    r = res.summary["removal"]
    assert r["available"] and r["omega_source"] == "/sander/rpm"
    # the same samples through the stroke simulator (ideal force, constant rpm)
    sim = simulate_stroke(cfg, "constant-mrr", depth=DEPTH, rate=100.0)
    # Eq. 3.16 inverted: each interior point is passed twice per period, 5 um per pass on average
    # across the pad's width (mean chord pi R / 2, Eq. 3.15); on the track (chord 2R) that is 4/pi more
    assert r["interior_mean_depth_m"] == pytest.approx(2 * DEPTH * 4 / np.pi, rel=0.01)
    assert r["interior_mean_depth_m"] == pytest.approx(sim.metrics["mean_depth_m"], rel=0.02)
    assert r["interior_cov"] == pytest.approx(sim.metrics["interior_cov"], abs=0.02)
    # volume: depth.sum() dx^2 equals sum(k_p f v dt) of the samples (removal_map's conservation)
    assert r["volume_m3"] == pytest.approx(sim.depth.sum() * sim.grid.dx ** 2, rel=1e-6)
    assert res.summary["force_tracking_rmse_n"] == pytest.approx(0.0, abs=1e-9)


def test_constant_force_ends_are_deeper_than_constant_mrr(tmp_path, cfg):
    """Fig. 7.1 vs 7.2: a constant force over-sands where the pad slows; the MRR law evens it."""
    a, b = tmp_path / "cf.mcap", tmp_path / "mrr.mcap"
    _stroke_log(a, cfg, "constant-force")
    _stroke_log(b, cfg, "constant-mrr")
    ra = analyze_run(read_run(a), cfg).summary["removal"]
    rb = analyze_run(read_run(b), cfg).summary["removal"]
    sim = simulate_stroke(cfg, "constant-force", rate=100.0)
    assert ra["peak_over_interior_mean"] == pytest.approx(sim.metrics["peak_over_interior_mean"], rel=0.02)
    assert ra["peak_over_interior_mean"] > 1.3 * rb["peak_over_interior_mean"]
    assert rb["peak_over_interior_mean"] < 1.01
    assert ra["interior_cov"] > 10 * rb["interior_cov"]


def test_force_tracking_noise_and_moving_average(tmp_path, cfg):
    p = tmp_path / "noisy.mcap"
    _stroke_log(p, cfg, "constant-force", noise=0.8, pins=15, estop_at=3.0)
    s = analyze_run(read_run(p), cfg, window=0.5).summary
    # white noise of 0.8 N: the raw RMSE is its sigma; a 0.5 s moving average of ~51 samples
    # divides it by about sqrt(51) (fewer samples at the ends)
    assert s["force_tracking_rmse_n"] == pytest.approx(0.8, rel=0.1)
    assert s["force_tracking_rmse_smoothed_n"] == pytest.approx(0.8 / np.sqrt(51), rel=0.35)
    assert [e["state"] for e in s["safety_events"]] == ["running", "estop"]
    assert s["safety_events"][1]["t"] == pytest.approx(3.0, abs=0.011)
    assert s["faults"] == ["estop_button"]
    assert np.isfinite(s["removal"]["interior_cov"])


def test_moving_average_and_rpm_cleaning():
    t = np.arange(11) * 0.1
    x = np.arange(11.0)
    # centred window of 0.2 s: neighbours i-1, i, i+1 (ends use fewer)
    np.testing.assert_allclose(moving_average(t, x, 0.2 + 1e-9)[1:-1], x[1:-1])
    assert moving_average(t, x, 0.2 + 1e-9)[0] == pytest.approx(0.5)
    r = np.full(30, 5900.0)
    r[[3, 17]] = 6e7  # isolated pins vanish under the 7-sample median (thesis 4.3)
    np.testing.assert_array_equal(clean_rpm(r, window=7, pinned=6e7), 5900.0)


def test_cli_json_and_figures(tmp_path, cfg, run_cli):
    p = tmp_path / "run.mcap"
    _stroke_log(p, cfg, noise=0.3)
    code, out, err = run_cli("analyze", p, "--json", "--out", tmp_path / "figs")
    assert code == 0, err
    d = json.loads(out)
    for k in ("duration_s", "messages", "force_tracking_rmse_n", "max_force_n", "removal", "safety_events",
              "truncated"):
        assert k in d
    assert d["truncated"] is False and d["messages"] == 4 * 699
    assert (tmp_path / "figs" / "fig_7_8_force_tracking.png").exists()
    assert (tmp_path / "figs" / "removal_heatmap.svg").exists()
    code, out, err = run_cli("analyze", p)
    assert code == 0 and "interior CoV" in out


def test_cli_truncated_and_bad_input(tmp_path, cfg, run_cli):
    p = tmp_path / "run.mcap"
    _stroke_log(p, cfg, chunk_bytes=8192)
    data = p.read_bytes()
    q = tmp_path / "cut.mcap"
    q.write_bytes(data[: len(data) // 2])
    code, out, err = run_cli("analyze", q, "--json")
    assert code == 0, err
    d = json.loads(out)
    assert d["truncated"] is True and 0 < d["messages"] < 4 * 699
    bad = tmp_path / "bad.mcap"
    bad.write_text("not a log")
    code, out, err = run_cli("analyze", bad)
    assert code == 2 and "not an MCAP" in err and "Traceback" not in err
    code, out, err = run_cli("analyze", tmp_path / "none.mcap")
    assert code == 2 and "cannot read" in err
