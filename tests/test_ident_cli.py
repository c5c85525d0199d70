"""CLI of chapters 5-6: twin data, identify, design; bad input is one line and exit status 2."""

import json

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from robosand.errors import InputError
from robosand.identification.readers import read_normalization, read_plant_json, read_rpm_log, read_sweep


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    from robosand.cli import main

    d = tmp_path_factory.mktemp("ident")
    assert main(["twin", "sweep", str(d / "sweep.csv"), "--duration", "60s", "--seed", "1"]) == 0
    assert main(["twin", "rpm-log", str(d / "log.csv"), "--duration", "30s"]) == 0
    assert main(["twin", "normalization", str(d / "norm.csv")]) == 0
    return d


def test_identify_plant_and_design_from_its_json(run_cli, data, tmp_path):
    code, out, err = run_cli("identify", "plant", data / "sweep.csv", "--json", "--save", tmp_path / "plant.json",
                             "--out", tmp_path / "figs")
    assert code == 0, err
    r = json.loads(out)
    assert {"discrete", "continuous", "dc_gain", "fit_percent", "na", "nb"} <= set(r)
    assert r["dc_gain"] == pytest.approx(4000.0, rel=0.03) and r["fit_percent"] >= 95
    assert (tmp_path / "figs" / "fig_5_1.png").exists() and (tmp_path / "figs" / "fig_5_2.svg").exists()
    code, out, err = run_cli("design", "--plant", tmp_path / "plant.json", "--json")
    assert code == 0, err
    g = json.loads(out)
    assert {"k_ff", "k_p", "k_i", "settling_time_s", "overshoot_percent", "robustness"} <= set(g)
    assert {"scale", "settling_time_s", "overshoot_percent", "stable"} <= set(g["robustness"][0])
    assert g["k_ff"] == pytest.approx(1 / r["dc_gain"])
    assert g["p_only"]["settling_time_s"] == pytest.approx(0.25, abs=0.05)  # thesis 6.1


def test_identify_rpm_and_normalization(run_cli, data, tmp_path):
    code, out, err = run_cli("identify", "rpm", data / "log.csv", "--json", "--out", tmp_path)
    assert code == 0, err
    r = json.loads(out)
    assert r["intercept_rpm"] == pytest.approx(6100, rel=0.02) and r["slope_rpm_per_n"] < 0 and r["r2"] > 0.8
    assert (tmp_path / "fig_5_3.png").exists() and (tmp_path / "fig_5_4.png").exists()
    code, out, err = run_cli("identify", "normalization", data / "norm.csv", "--json", "--out", tmp_path, "--overwrite")
    assert code == 0, err
    n = json.loads(out)
    assert n["x"]["slope_rad_per_n"] == pytest.approx(1.2e-3, rel=0.2) and n["y"]["r2"] > 0.8
    assert (tmp_path / "fig_6_9.png").exists()


def test_design_with_the_thesis_gains(run_cli):
    code, out, err = run_cli("design", "--k-p-gain", "18", "--k-i-gain", "15", "--json")
    assert code == 0, err
    g = json.loads(out)
    assert g["k_p_gain_normalized"] == pytest.approx(18) and g["k_i_gain_normalized"] == pytest.approx(15)
    assert g["k_p_gain"] == pytest.approx(18 * g["k_ff"]) and g["k_i_gain"] == pytest.approx(15 * g["k_ff"])
    assert all(r["stable"] for r in g["robustness"])
    # the thesis's K_I = 15 on the twin's plant: 0.76 s to the 5 % band (measured 0.764 s)
    assert g["settling_time_s"] == pytest.approx(0.76, abs=0.02)
    # the old spellings work for one release: the same numbers, a one-line notice per option on stderr
    code, out_old, err_old = run_cli("design", "--k-p", "18", "--k-i", "15", "--json")
    assert code == 0, err_old
    old = json.loads(out_old)
    assert old["k_p_gain"] == g["k_p_gain"] and old["k_p"] == old["k_p_gain"] and old["k_i"] == old["k_i_gain"]
    assert old["k_p_normalized"] == pytest.approx(18) and old["k_i_normalized"] == pytest.approx(15)
    assert "--k-p is deprecated, use --k-p-gain" in err_old and "--k-i is deprecated, use --k-i-gain" in err_old
    code, _, err = run_cli("design", "--k-p", "18", "--k-p-gain", "18")
    assert code == 2 and "--k-p" in err and "Traceback" not in err


def _bad(run_cli, args, *needles):
    code, out, err = run_cli(*args)
    assert code == 2, (code, out, err)
    assert "Traceback" not in err and err.count("\n") == 1, err
    for n in needles:
        assert n in err, err
    return err


SWEEP_HEAD = "t_s,d_m,force_n\n"


def _sweep_rows(n=60):
    return "".join(f"{k * 0.01},{0.005 + 0.001 * (k % 7)},{20 + (k % 5)}\n" for k in range(n))


@pytest.mark.parametrize("text,needles", [
    ("t_s,d_m\n0,1\n", ("row 1", "'force_n'", "missing")),
    (SWEEP_HEAD + _sweep_rows(10) + "0.1,abc,3\n" + _sweep_rows(60)[200:], ("row 12", "'d_m'", "not a number")),
    (SWEEP_HEAD + "0,0.005,20\n0,0.006,21\n" + _sweep_rows(60), ("row 3", "'t_s'", "does not increase")),
    (SWEEP_HEAD + "0,0.005\n", ("row 2", "'force_n'", "missing value")),
    (SWEEP_HEAD + "0,nan,20\n", ("row 2", "'d_m'", "finite")),
    (SWEEP_HEAD + _sweep_rows(5), ("need at least 50",)),
    ("", ("row 1", "empty")),
])
def test_bad_sweep_files(run_cli, tmp_path, text, needles):
    p = tmp_path / "bad.csv"
    p.write_text(text)
    keep = tmp_path / "plant.json"
    keep.write_text("precious")
    _bad(run_cli, ("identify", "plant", p, "--save", keep), str(p), *needles)
    assert keep.read_text() == "precious"  # nothing on disk is overwritten on bad input


def test_bad_log_and_normalization_files(run_cli, tmp_path):
    p = tmp_path / "log.csv"
    p.write_text("t_s,force_n,rpm\n" + "".join(f"{k},{k},{6000 - k}\n" for k in range(20)) + "20,5,-3\n")
    _bad(run_cli, ("identify", "rpm", p), str(p), "row 22", "'rpm'", "negative")
    q = tmp_path / "norm.csv"
    q.write_text("force_n,angle_x_rad\n1,2\n")
    _bad(run_cli, ("identify", "normalization", q), str(q), "row 1", "'angle_y_rad'")
    q.write_text("force_n,angle_x_rad,angle_y_rad\n5,0.1,0.2\n5,0.1,0.2\n5,0.1,0.3\n")
    _bad(run_cli, ("identify", "normalization", q), str(q), "'force_n'", "constant")
    _bad(run_cli, ("identify", "rpm", tmp_path / "missing.csv"), "no such file")


@pytest.mark.parametrize("text,needles", [
    ("{not json", ("row 1", "column", "not valid JSON")),
    ('{"discrete": {}}', ("'continuous'", "missing")),
    ('{"continuous": {"num": [1], "den": "x"}}', ("'continuous.den'",)),
    ('{"continuous": {"num": [1, "a"], "den": [1, 2]}}', ("'continuous.num[1]'",)),
    ('{"continuous": {"num": [1], "den": [1, 0]}}', ("DC gain",)),
    ('{"continuous": {"num": [1, 2, 3], "den": [1, 2]}}', ("improper",)),
    ('{"continuous": {"num": [1], "den": [1, -2]}}', ("not stable",)),
])
def test_bad_plant_json(run_cli, tmp_path, text, needles):
    p = tmp_path / "plant.json"
    p.write_text(text)
    _bad(run_cli, ("design", "--plant", p), str(p), *needles)


def test_twin_commands_check_options(run_cli, tmp_path):
    _bad(run_cli, ("twin", "sweep", tmp_path / "s.csv", "--f0", "5Hz", "--f1", "1Hz"), "--f1")
    _bad(run_cli, ("twin", "sweep", tmp_path / "nofolder" / "s.csv"), "OUT")
    _bad(run_cli, ("twin", "sweep", tmp_path / "s.csv", "--noise", "3m"), "--noise")


_cell = st.one_of(st.floats(allow_nan=True, allow_infinity=True).map(repr), st.text(max_size=6),
                  st.integers(-5, 5).map(str))


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(header=st.lists(st.sampled_from(["t_s", "d_m", "force_n", "rpm", "angle_x_rad", "angle_y_rad", "x", ""]),
                       max_size=5),
       rows=st.lists(st.lists(_cell, max_size=5), max_size=70))
def test_readers_never_raise_anything_but_input_error(tmp_path, header, rows):
    p = tmp_path / "h.csv"
    p.write_text(",".join(header) + "\n" + "\n".join(",".join(r) for r in rows))
    for reader in (read_sweep, read_rpm_log, read_normalization):
        try:
            reader(p)
        except InputError as exc:
            assert "\n" not in str(exc) and str(p) in str(exc)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(obj=st.recursive(st.one_of(st.none(), st.booleans(), st.floats(), st.integers(), st.text(max_size=4)),
                        lambda c: st.one_of(st.lists(c, max_size=4),
                                            st.dictionaries(st.sampled_from(["continuous", "num", "den", "discrete"]),
                                                            c, max_size=3)), max_leaves=12))
def test_plant_reader_never_raises_anything_but_input_error(tmp_path, obj):
    p = tmp_path / "p.json"
    p.write_text(json.dumps(obj))
    try:
        read_plant_json(p)
    except InputError as exc:
        assert "\n" not in str(exc)
