"""The stack runs on the cell profile, never on the twin's truth (``--profile``).

On a twin whose truth differs from the defaults (stiffness x1.5, the poles moved, a 10 ms delay, rpm
slope x1.3, k_p 2.05e-9), commission it, then run the constant-MRR stroke on the profile and on the
thesis's defaults: the profile tracks the force within 1 N; the defaults, whose K_ff is 1/4000 m/N
against the twin's 6000 N/m and whose k_p is 1.362e-9 against the twin's 2.05e-9, do measurably worse.
"""

from __future__ import annotations

import contextlib
import io
import json

import pytest

from odd_twin import K_P as K_P_TWIN, RPM_DROP, odd_toml

K_P_THESIS, THESIS_RPM, FREE_RPM = 1.362e-9, 5946.0, 6100.0
ODD_TOML = odd_toml(delay_s=0.010)
# The same twin with a rigid arm, on purpose, for the stroke runs below: they compare the profile's run with
# the thesis's values', whose normalization offsets are zero, so on the tilting arm the defaults' pad would sand
# up to 2.3 degrees off square and its groove would move and deepen (tests/test_twin_tilt.py measures that and
# the profile's offsets cancelling it). Rigid, the two runs differ by the calibration alone (k_p, rpm line,
# plant), the numbers these tests check. The force is the tilting arm's tick for tick (the tilt moves the
# removal, not the force: tests/test_twin_tilt.py), so the force-tracking numbers are the tilting cell's too.
RIGID_TOML = ODD_TOML + "\n[twin.normalization]\ntilts = false\n"


def run(*args):
    from robosand.cli import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(list(args))
    return code, out.getvalue(), err.getvalue()


@pytest.fixture(scope="module")
def cell(commissioned_twin):
    """The odd twin with its delay commissioned once (seed 3; shared with tests/test_bumps.py): ``twin.toml``,
    ``cell/``, ``commission.json``."""
    return commissioned_twin(ODD_TOML, seed=3)


@pytest.fixture(scope="module")
def rigid(tmp_path_factory):
    """RIGID_TOML as a file."""
    f = tmp_path_factory.mktemp("rigid") / "rigid.toml"
    f.write_text(RIGID_TOML)
    return f


def test_identification_through_the_delay_keeps_the_dc_gain(cell):
    """5.1 on the delayed twin: the ARX(3,3) + Tustin fit's DC gain within 5 % of the twin's
    stiffness (6000 N/m, its truth) although the fit has no delay term; K_ff = 1 / dcgain (6.1)."""
    from odd_twin import STIFFNESS

    r = json.loads((cell / "commission.json").read_text())
    assert r["truth"]["plant_delay_s"] == pytest.approx(0.010)
    assert r["plant"]["dc_gain"] == pytest.approx(STIFFNESS, rel=0.05)
    assert r["controller"]["k_ff"] == pytest.approx(1.0 / r["plant"]["dc_gain"], rel=1e-9)


@pytest.fixture(scope="module")
def stroke_runs(cell, rigid):
    """teleop on the constant-MRR stroke, on the profile and on the thesis's defaults, over three seeds (the
    arm rigid: see RIGID_TOML)."""
    runs = {}
    for seed in (0, 1, 2):
        for which in ("profile", "defaults"):
            extra = ("--profile", str(cell / "cell")) if which == "profile" else ()
            code, out, err = run("teleop", "--config", str(rigid), "--input", "script:stroke", "--fast",
                                 "--mode", "constant-mrr", "--seed", str(seed), "--json", *extra)
            assert code == 0, err
            runs[which, seed] = json.loads(out)
    return runs


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_teleop_on_the_profile_tracks_the_force_and_the_defaults_do_worse(cell, stroke_runs, seed):
    p, d = stroke_runs["profile", seed], stroke_runs["defaults", seed]
    assert p["profile"] == str(cell / "cell") and d["profile"] is None
    assert p["force_tracking_rmse_n"] <= 1.0  # the target
    # the defaults' feed-forward is 1.5x too strong on this twin and the thesis's K_P = 18, K_I = 15 settle in
    # 0.76 s: at least twice the profile's error (measured about 4x)
    assert d["force_tracking_rmse_n"] >= 2.0 * p["force_tracking_rmse_n"]


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_defaults_over_sand_by_the_calibration_error(stroke_runs, seed):
    """The MRR law's force is h v / (k_p omega ...) (Eq. 3.19 x area): planned with the thesis's k_p and a
    constant 5946 rpm, the twin (k_p 2.05e-9, rpm 6100 - 15.6 f) removes k_true omega_true / (k_plan omega_plan)
    times the depth the profile's run removes (whose plan knows both)."""
    p, d = stroke_runs["profile", seed], stroke_runs["defaults", seed]
    f = d["max_force_n"]  # the deepest cells lie where the force is largest (the stroke's ends)
    expected = (K_P_TWIN / K_P_THESIS) * (FREE_RPM - RPM_DROP * f) / THESIS_RPM
    # what the twin removed (its truth; "removal" is the depth the stack predicts from the run's samples)
    ratio = d["twin_removal"]["max_depth_m"] / p["twin_removal"]["max_depth_m"]
    assert ratio == pytest.approx(expected, rel=0.05)


def test_simulate_plans_with_the_stack_and_removes_with_the_twin(cell):
    """simulate stroke --ideal: the force as commanded at the nominal orbit speed, so the depth scales exactly
    as the twin's k_p over the k_p the law planned with (the thesis's, or the profile's)."""
    cfg = str(cell / "twin.toml")
    args = ("simulate", "stroke", "--ideal", "--mode", "constant-mrr", "--grid", "2mm", "--json")
    _, out0, _ = run(*args)  # the default twin: its k_p is the thesis's
    _, out1, _ = run(*args, "--config", cfg)
    _, out2, _ = run(*args, "--config", cfg, "--profile", str(cell / "cell"))
    base, odd, prof = (json.loads(o) for o in (out0, out1, out2))
    k_profile = json.loads((cell / "cell" / "calibration.json").read_text())["k_p"]
    assert base["profile"] is None and odd["profile"] is None and prof["profile"] == str(cell / "cell")
    m0 = base["metrics"]["mean_depth_m"]
    assert odd["metrics"]["mean_depth_m"] / m0 == pytest.approx(K_P_TWIN / K_P_THESIS, rel=1e-6)
    assert prof["metrics"]["mean_depth_m"] / m0 == pytest.approx(K_P_TWIN / k_profile, rel=1e-6)


def test_simulate_target_says_which_profile(cell):
    args = ("simulate", "target", "--scenario", "stroke", "--ideal", "--mode", "constant-mrr", "--json",
            "--config", str(cell / "twin.toml"))
    code, out, err = run(*args, "--profile", str(cell / "cell"))
    assert code == 0, err
    assert json.loads(out)["profile"] == str(cell / "cell")
    code, out, err = run(*args)
    assert code == 0, err
    assert json.loads(out)["profile"] is None


@pytest.mark.parametrize("cmd", [("teleop", "--fast"), ("simulate", "stroke", "--ideal"),
                                 ("simulate", "target", "--ideal", "--scenario", "stroke")])
def test_a_broken_profile_is_exit_2_naming_the_file_and_key(cell, tmp_path, cmd):
    import shutil

    bad = tmp_path / "bad"
    shutil.copytree(cell / "cell", bad)
    doc = json.loads((bad / "calibration.json").read_text())
    doc["k_p"] = -1.0
    (bad / "calibration.json").write_text(json.dumps(doc))
    out_dir = tmp_path / "figs"
    code, out, err = run(*cmd, "--profile", str(bad), "--out", str(out_dir))
    assert code == 2
    assert "calibration.json" in err and "'k_p'" in err and "Traceback" not in err
    assert not out_dir.exists()  # nothing written
