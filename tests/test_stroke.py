"""Thesis 7.1 claims on the ideal stroke (Figs. 7.1-7.3)."""

import math

import numpy as np
import pytest

from robosand.scenarios import simulate_stroke, stroke_path


def test_stroke_path_peak_speed_and_period():
    p = stroke_path(0.2, 0.18, 1.0, 1000.0)
    assert p.period == pytest.approx(2 * math.pi * 0.2 / 0.18)
    assert p.v_l.max() == pytest.approx(0.18, rel=1e-6)
    assert np.abs(p.xy[:, 0]).max() == pytest.approx(0.2, rel=1e-6)
    assert np.max(np.abs(np.diff(p.xy[:, 0]) * 1000)) <= 0.18 * (1 + 1e-6)


def test_constant_mrr_is_flat_in_the_interior_and_shallow_at_the_ends(cfg):
    r = simulate_stroke(cfg, "constant-mrr", depth=5e-6)
    x, d = r.centerline()
    A, R = 0.2, cfg.sander.pad_radius
    # two passes of 5 um per pass; on y = 0 the dwell is 2R/v_l against the band's mean pi R/(2 v_l): x 4/pi
    assert r.metrics["mean_depth_m"] == pytest.approx(2 * 5e-6 * 4 / math.pi, rel=5e-3)
    assert r.metrics["interior_cov"] < 0.01
    ends = d[(np.abs(x) > A - R) & (np.abs(x) <= A)]
    assert ends.max() <= r.metrics["mean_depth_m"] * 1.01
    # within R of the ends the depth falls off: the last pad radius is under-sanded
    at_end = d[np.argmin(np.abs(x - A))]
    assert at_end < 0.8 * r.metrics["mean_depth_m"]


def test_constant_force_is_deeper_at_the_ends(cfg):
    r = simulate_stroke(cfg, "constant-force", force=20.0)
    m = r.metrics
    assert 1.5 <= m["peak_over_interior_mean"] <= 1.75  # about 1.6 on this stroke
    x, d = r.centerline()
    assert abs(x[np.argmax(d)]) > 0.2 - cfg.sander.pad_radius  # the peak is near an end
    r2 = simulate_stroke(cfg, "constant-mrr")
    assert r2.metrics["interior_cov"] < m["interior_cov"] / 10


def test_constant_force_depth_scales_with_force(cfg):
    a = simulate_stroke(cfg, "constant-force", force=10.0).metrics["mean_depth_m"]
    b = simulate_stroke(cfg, "constant-force", force=30.0).metrics["mean_depth_m"]
    assert b / a == pytest.approx(3.0, rel=1e-9)  # Preston: linear in pressure


def test_max_force_of_constant_mrr_is_eq_3_19_at_peak_speed(cfg):
    from robosand.model import force_for_depth

    r = simulate_stroke(cfg, "constant-mrr", depth=5e-6)
    sd = cfg.sander
    fmax = force_for_depth(5e-6, 0.18, sd.orbit_speed, cfg.material.k_p, sd.pad_radius, sd.eccentricity)
    assert r.metrics["max_force_n"] == pytest.approx(float(fmax), rel=1e-6)


def test_errors_name_the_parameter_or_the_callers_option():
    """The library names its own parameter; a caller (the CLI) passes its option names."""
    from robosand.config import Config
    from robosand.errors import InputError

    cfg = Config()
    with pytest.raises(InputError, match=r"^force: must not be negative, got -1\.0$"):
        simulate_stroke(cfg, "constant-force", force=-1.0)
    with pytest.raises(InputError, match=r"^--force: must not be negative"):
        simulate_stroke(cfg, "constant-force", force=-1.0, names={"force": "--force"})
    with pytest.raises(InputError, match=r"^mode: expected one of constant-force, constant-mrr, got 'map-aware'$"):
        simulate_stroke(cfg, "map-aware")
    with pytest.raises(InputError, match=r"^--speed: must be positive"):
        stroke_path(0.2, 0.0, 1.0, 100.0, names={"peak_speed": "--speed"})
