"""``robosand commission`` on a twin whose truth is not the defaults: the profile finds the twin's numbers."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

SRC = Path(__file__).parent.parent / "src" / "robosand"

from odd_twin import K_P, RPM_DROP, STIFFNESS, TAUS, odd_toml

ODD_TOML = odd_toml()
# the thesis's relative trial-to-trial scatter (4.4: sigma 2.263e-10 on k_p 1.362e-9)
THESIS_SCATTER = 2.263e-10 / 1.362e-9


def odd_cfg(**material):
    from robosand.config import config_from_dict
    import tomllib

    cfg = config_from_dict(tomllib.loads(ODD_TOML), "odd.toml")
    return cfg.replace("twin.material", **material) if material else cfg


@pytest.fixture
def commissioned(tmp_path):
    from robosand.cli import main

    d = tmp_path
    (d / "odd.toml").write_text(ODD_TOML)
    import contextlib
    import io

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        code = main(["commission", "--backend", "twin", "--config", str(d / "odd.toml"), "--out", str(d / "cell"),
                     "--seed", "4", "--json"])
    assert code == 0
    return d / "cell", json.loads(buf.getvalue())


def test_commission_finds_the_odd_twin(commissioned):
    cell, r = commissioned
    t = r["truth"]
    # the truth table is the TOML's, not the defaults
    assert t["k_p"] == K_P and math.isclose(t["plant_dc_gain"], STIFFNESS, rel_tol=1e-12)
    assert t["rpm_slope"] == -RPM_DROP
    assert abs(r["k_p"] / K_P - 1) <= 0.03
    assert abs(r["plant"]["dc_gain"] / STIFFNESS - 1) <= 0.05
    # Eq. 6.1 on the identified plant as written to plant.json
    plant = json.loads((cell / "plant.json").read_text())["continuous"]
    assert math.isclose(r["controller"]["k_ff"], plant["den"][-1] / plant["num"][-1], rel_tol=1e-9)
    for key in ("k_ff", "k_p_gain", "k_i_gain", "settling_time_s"):
        assert key in r["controller"]
    assert set(r["normalization"]) == {"x", "y"} and r["profile"] == str(cell)
    html = (cell / "report.html").read_text()
    assert "twin&#x27;s truth" in html and html.count("<img") == 8
    _round_trip(cell, r)
    _gains_hold_on_the_true_plant(r)


def _round_trip(cell, r):
    from robosand.profile import load_profile

    k = load_profile(cell)
    assert k.k_p == r["k_p"] and k.k_p_sigma == r["k_p_sigma"]
    assert math.isclose(k.plant_dc_gain, r["plant"]["dc_gain"], rel_tol=1e-12)
    assert (k.k_ff, k.k_p_gain, k.k_i_gain) == tuple(r["controller"][x] for x in ("k_ff", "k_p_gain", "k_i_gain"))
    assert (k.rpm.intercept_rpm, k.rpm.slope_rpm_per_n) == (r["rpm"]["intercept_rpm"], r["rpm"]["slope_rpm_per_n"])
    assert load_profile(cell).to_json() == k.to_json()


def _gains_hold_on_the_true_plant(r):
    """The FF + PI designed on the identified plant, closed around the twin's true G (python-control)."""
    import control

    c = r["controller"]
    den = np.polymul(np.polymul([TAUS[0], 1.0], [TAUS[1], 1.0]), [TAUS[2], 1.0])
    G = control.tf([STIFFNESS], den.tolist())
    C = control.tf([c["k_p_gain"], c["k_i_gain"]], [1.0, 0.0])
    T = control.minreal(G * (c["k_ff"] + C) / (1 + G * C), verbose=False)
    assert np.all(np.real(control.poles(T)) < 0)
    t, y = control.step_response(T, np.linspace(0.0, 5.0, 20001))
    outside = np.flatnonzero(np.abs(y - 1.0) > 0.05)
    settle = t[outside[-1] + 1] if outside.size else 0.0
    # 6.1: FF + P aims at a quarter second; with K_I the thesis reports ~1 s worst case
    assert settle <= 1.0 and abs(y[-1] - 1.0) < 0.01


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_k_p_small_scatter_within_3_percent(seed):
    from robosand.app.commission import calibrate_step

    cal = calibrate_step(odd_cfg(), seed)
    assert abs(cal.k_p_ / K_P - 1) <= 0.03


def test_k_p_thesis_scatter_within_2_5_standard_errors():
    """At the thesis's scatter, the fit through the origin (Eq. 4.7) of 27 trials whose own constants
    scatter by sigma has standard error sigma sqrt(sum W^4) / sum W^2 (W: each training trial's work)."""
    from robosand.app.commission import calibrate_step

    sigma = THESIS_SCATTER * K_P
    cfg = odd_cfg(k_p_sigma=sigma)
    z = []
    for seed in range(5):
        cal = calibrate_step(cfg, seed)
        w = np.array([tr.work_over_mu_j for tr in cal.per_trial_ if tr.role == "train"])
        assert w.size == 27
        se = sigma * math.sqrt(np.sum(w**4)) / np.sum(w**2)
        z.append((cal.k_p_ - K_P) / se)
    assert np.all(np.abs(z) <= 2.5), z


@pytest.mark.parametrize("seed", [0, 7])
def test_plant_dc_gain_within_5_percent(seed):
    from robosand.app.commission import identify_plant_step

    plant, _ = identify_plant_step(odd_cfg(), np.random.default_rng(seed))
    assert abs(plant.dc_gain / STIFFNESS - 1) <= 0.05


def test_commission_bad_out_nothing_written(tmp_path, run_cli):
    f = tmp_path / "cell"
    f.write_text("keep me")
    code, _, err = run_cli("commission", "--out", f)
    assert code == 2 and "--out" in err and f.read_text() == "keep me"
    d = tmp_path / "broken"
    d.mkdir()
    (d / "profile.json").write_text("{not json")
    code, _, err = run_cli("commission", "--out", d)
    assert code == 2 and "profile.json" in err and "row 1" in err
    assert sorted(p.name for p in d.iterdir()) == ["profile.json"] and (d / "profile.json").read_text() == "{not json"


def test_deprecated_sections_still_load(tmp_path, run_cli):
    p = tmp_path / "old.toml"
    p.write_text('[plant]\nstiffness = 6000\nsweep_f1 = "10Hz"\n[twin_sander]\nfree_rpm = 6300\n')
    code, out, err = run_cli("config", "show", "--config", p, "--json")
    assert code == 0
    assert "[plant] stiffness is deprecated; write [twin.plant] stiffness" in err
    assert "[twin_sander] free_rpm is deprecated; write [twin.sander] free_rpm" in err
    rows = {r["key"]: r["value"] for r in json.loads(out)["values"]}
    assert rows["twin.plant.stiffness"] == 6000 and rows["identification.sweep_f1"] == 10.0
    assert rows["twin.sander.free_rpm"] == 6300
    from robosand.config import load_config

    cfg = load_config(p)
    assert cfg.plant.stiffness == 6000 and cfg.twin_sander.free_rpm == 6300  # the deprecated views


def _sources():
    return [(p, p.read_text()) for p in SRC.rglob("*.py")]


def test_only_the_twin_reads_the_twin_config():
    """``cfg.twin`` is read only inside robosand.twin; the profile, the commissioning and its report read
    neither it nor the deprecated views of the twin's truth; the truth table reaches the report through
    one function."""
    reads = re.compile(r"\b(cfg|config)\.twin\b")
    legacy = re.compile(r"\bcfg\.(plant|twin_sander|twin_trials)\b|RpmModel\.from_config|SeaPlant|truth_table")
    outside = [str(p.relative_to(SRC)) for p, text in _sources()
               if p.relative_to(SRC).parts[0] not in ("twin", "config") and reads.search(text)]
    assert outside == []
    for rel in ("profile/__init__.py", "profile/cell.py", "profile/files.py", "app/commission.py", "report/commission.py",
                "cli/commission.py", "cli/profile_cmd.py"):
        text = (SRC / rel).read_text()
        hits = [m.group(0) for m in legacy.finditer(text)]
        allowed = ["truth_table"] * 3 if rel == "app/commission.py" else []
        assert hits == allowed, (rel, hits)
