"""Bad trials folders: one line naming file, row and column, exit status 2, never a traceback."""

import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from robosand.calibration import KpCalibration, UnlistedTrialWarning, load_trials, read_numeric_csv
from robosand.errors import InputError

HEADER = "t_s,x_m,y_m,z_m,rpm,force_n"
MANIFEST = "trial,panel,role,mass_before_g,mass_after_g,density_g_cm3,force_max_lbf,velocity_max_mps"


def _log(n=30, v=0.1, f=10.0):
    t = np.arange(n) * 0.01
    rows = [f"{ti:.2f},{v * ti:.6f},0.0,0.0,{6000.0:.1f},{f:.3f}" for ti in t]
    return HEADER + "\n" + "\n".join(rows) + "\n"


def make_folder(d, manifest_rows=None, logs=None):
    d.mkdir(parents=True, exist_ok=True)
    rows = manifest_rows or ["A,flat,train,1000.00,999.00,1.13,3,0.09",
                             "B,flat,train,1000.00,998.00,1.13,6,0.09",
                             "C,flat,validate,1000.00,999.10,1.13,3,0.09"]
    (d / "manifest.csv").write_text(MANIFEST + "\n" + "\n".join(rows) + "\n")
    for name in ("A", "B", "C"):
        (d / f"{name}.csv").write_text((logs or {}).get(name, _log(f=10.0 if name != "B" else 20.0)))
    return d


def test_good_folder(tmp_path, run_cli):
    d = make_folder(tmp_path / "t")
    cal = KpCalibration().fit(load_trials(d))
    assert cal.n_train_ == 2 and cal.n_validate_ == 1 and cal.k_p_ > 0


def _manifest(**bad):
    """The good folder's three manifest rows (A, B training; C validation) with the named ones replaced."""
    good = {"A": "A,flat,train,1000,999,1.13,3,0.09", "B": "B,flat,train,1000,998,1.13,6,0.09",
            "C": "C,flat,validate,1000,999,1.13,3,0.09"}
    return dict(manifest_rows=[bad.get(k, v) for k, v in good.items()])


def _bad_log_line(row, col, value):
    lines = _log().splitlines()
    cells = lines[row - 1].split(",")
    cells[HEADER.split(",").index(col)] = value
    lines[row - 1] = ",".join(cells)
    return "\n".join(lines) + "\n"


def _renamed(text, old, new):
    head, rest = text.split("\n", 1)
    return head.replace(old, new) + "\n" + rest


CASES = {
    "missing column": (dict(logs={"A": _renamed(_log(), ",rpm", "")}), "A.csv", "row 1", "'rpm'"),
    "misspelt column": (dict(logs={"B": _renamed(_log(), "force_n", "froce_n")}), "B.csv", "row 1", "'force_n'"),
    "misspelt manifest column": ("manifest-misspelt", "manifest.csv", "row 1", "'mass_before_g'"),
    "non-numeric cell": (dict(logs={"B": _bad_log_line(5, "force_n", "12,5N")}), "B.csv", "row 5", "column"),
    "letters in a cell": (dict(logs={"B": _bad_log_line(5, "force_n", "abc")}), "B.csv", "row 5", "'force_n'"),
    "empty cell": (dict(logs={"A": _bad_log_line(7, "x_m", "")}), "A.csv", "row 7", "'x_m'"),
    "nan": (dict(logs={"C": _bad_log_line(9, "rpm", "nan")}), "C.csv", "row 9", "'rpm'"),
    "inf": (dict(logs={"C": _bad_log_line(9, "z_m", "-inf")}), "C.csv", "row 9", "'z_m'"),
    "empty file": (dict(logs={"A": ""}), "A.csv", "row 1", "empty"),
    "header only": (dict(logs={"A": HEADER + "\n"}), "A.csv", "row 2", "no data"),
    "time not increasing": (dict(logs={"A": _bad_log_line(11, "t_s", "0.05")}), "A.csv", "row 11", "'t_s'"),
    "mass after > before": (_manifest(B="B,flat,train,1000,1000.5,1.13,6,0.09"), "manifest.csv", "row 3",
                            "'mass_after_g'"),
    "zero density": (_manifest(A="A,flat,train,1000,999,0,3,0.09"), "manifest.csv", "row 2", "'density_g_cm3'"),
    "negative density": (_manifest(B="B,flat,train,1000,998,-1.1,6,0.09"), "manifest.csv", "row 3",
                         "'density_g_cm3'"),
    "one training trial": (_manifest(B="B,flat,validate,1000,998,1.13,6,0.09"), "manifest.csv", "row", "'role'"),
    "bad role": (_manifest(B="B,flat,test,1000,998,1.13,6,0.09"), "manifest.csv", "row 3", "'role'"),
    "non-numeric mass": (_manifest(B="B,flat,train,1000,heavy,1.13,6,0.09"), "manifest.csv", "row 3",
                         "'mass_after_g'"),
    "listed without file": ("no-file", "D.csv", "row 5", "'trial'"),
    "ragged row": (dict(logs={"B": _log().replace("\n0.10,", "\n0.10,0.5,", 1)}), "B.csv", "row 12", "column"),
    "empty manifest": ("empty-manifest", "manifest.csv", "row 1", "empty"),
}


def _setup(tmp_path, spec):
    d = tmp_path / "trials"
    if spec == "manifest-misspelt":
        make_folder(d)
        m = (d / "manifest.csv").read_text().replace("mass_before_g", "mass_befor_g")
        (d / "manifest.csv").write_text(m)
    elif spec == "no-file":
        make_folder(d)
        with open(d / "manifest.csv", "a") as fh:
            fh.write("D,flat,train,1000,999,1.13,3,0.09\n")
    elif spec == "empty-manifest":
        make_folder(d)
        (d / "manifest.csv").write_text("")
    else:
        make_folder(d, **spec)
    return d


@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_input_one_line_exit_2(run_cli, tmp_path, case):
    spec, fname, row, col = CASES[case]
    d = _setup(tmp_path, spec)
    before = {p.name: p.read_bytes() for p in d.iterdir()}
    code, out, err = run_cli("calibrate", d, "--json", "--out", tmp_path / "figs")
    assert code == 2, (case, err)
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert fname in err and row in err and col in err and "column '" in err, err
    assert out == ""
    assert not (tmp_path / "figs").exists()  # nothing written on bad input
    assert {p.name: p.read_bytes() for p in d.iterdir()} == before


def test_bad_density_option(run_cli, tmp_path):
    d = make_folder(tmp_path / "t")
    for val in ("0", "-1.1g/cm^3", "3m"):
        code, _, err = run_cli("calibrate", d, "--density", val)
        assert code == 2 and "--density" in err and len(err.strip().splitlines()) == 1


def test_unlisted_file_is_a_warning(run_cli, tmp_path):
    d = make_folder(tmp_path / "t")
    (d / "Z.csv").write_text(_log())
    code, out, err = run_cli("calibrate", d, "--json")
    assert code == 0
    assert "warning" in err and "Z.csv" in err and len(err.strip().splitlines()) == 1
    with pytest.warns(UnlistedTrialWarning, match="Z.csv"):
        ts = load_trials(d)
    assert [t.name for t in ts] == ["A", "B", "C"]


def test_config_option(run_cli, tmp_path):
    d = make_folder(tmp_path / "t")
    code, out, _ = run_cli("calibrate", d, "--json")
    k0 = __import__("json").loads(out)["k_p"]
    cfgfile = tmp_path / "cell.toml"
    cfgfile.write_text('[sander]\neccentricity = "2mm"\n')
    code, out, err = run_cli("calibrate", d, "--json", "--config", cfgfile)
    assert code == 0, err
    # Eq. 3.8 ~ E omega_m (within ~v_l^2 / (4 E^2 omega_m^2) = 0.2 % here): a smaller orbit does less work,
    # so the same volumes need a larger k_p
    assert __import__("json").loads(out)["k_p"] == pytest.approx(k0 * 4.7625 / 2.0, rel=4e-3)


def test_missing_folder_and_manifest(run_cli, tmp_path):
    code, _, err = run_cli("calibrate", tmp_path / "nope")
    assert code == 2 and "nope" in err
    (tmp_path / "empty").mkdir()
    code, _, err = run_cli("calibrate", tmp_path / "empty")
    assert code == 2 and "manifest.csv" in err


def test_fast_and_slow_parsers_agree(tmp_path):
    rng = np.random.default_rng(1)
    a = rng.normal(size=(50, 6)) * 10.0 ** rng.integers(-8, 8, size=(50, 6))
    body = "\n".join(",".join(repr(float(x)) for x in row) for row in a)
    p = tmp_path / "fast.csv"
    p.write_text(HEADER + "\n" + body + "\n")
    q = tmp_path / "slow.csv"
    q.write_text(HEADER.replace(",", ", ") + "\r\n" + body.replace(",", " , ").replace("\n", "\r\n"))
    for path in (p, q):
        d = read_numeric_csv(path)
        assert np.array_equal(np.column_stack([d[c] for c in HEADER.split(",")]), a)


def test_columns_in_any_order_and_extra_columns(tmp_path):
    d = make_folder(tmp_path / "t")
    perm = [5, 0, 4, 1, 3, 2]
    rows = [r.split(",") for r in _log().splitlines()]
    text = "\n".join(",".join([r[i] for i in perm] + ["note" if k == 0 else "ok"]) for k, r in enumerate(rows))
    (d / "A.csv").write_text(text + "\n")
    a = load_trials(d).trials[0]
    assert np.allclose(a.t, np.arange(30) * 0.01) and np.allclose(a.rpm, 6000.0)


# ---- property tests: malformed CSVs never give a traceback, only InputError ----

cell = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.integers(-10**6, 10**6).map(str),
    st.sampled_from(["", " ", "nan", "abc", "1e", "-", ".", "1,2", '"3"', "6e7", "0x10", "1_0", "\t", "inf"]),
    st.text(max_size=5),
)
row = st.lists(cell, min_size=0, max_size=8)
header = st.one_of(st.just(HEADER.split(",")), st.permutations(HEADER.split(",")),
                   st.lists(st.sampled_from(HEADER.split(",") + ["rmp", "t", "", "x_m"]), max_size=8))


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(header, st.lists(row, max_size=12), st.sampled_from(["\n", "\r\n", "\r"]))
def test_trial_csv_property_never_traceback(tmp_path, head, rows, eol):
    p = tmp_path / "x.csv"
    p.write_text(",".join(head) + eol + eol.join(",".join(r) for r in rows), encoding="utf-8")
    try:
        read_numeric_csv(p, min_rows=3)
    except InputError as exc:
        assert "\n" not in str(exc) and str(p) in str(exc)


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.lists(st.lists(cell, min_size=8, max_size=8), min_size=0, max_size=4), st.binary(max_size=60))
def test_folder_property_never_traceback(tmp_path, mrows, junk):
    d = tmp_path / "f"
    make_folder(d)
    (d / "manifest.csv").write_text(MANIFEST + "\n" + "\n".join(["A,flat,train,1000,999,1.13,3,0.09"]
                                                                 + [",".join(r) for r in mrows]) + "\n")
    (d / "A.csv").write_bytes(_log().encode() + junk)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            KpCalibration().fit(load_trials(d))
    except InputError as exc:
        assert "\n" not in str(exc)


def test_identical_constants_give_null_z(run_cli, tmp_path):
    # two training trials with the same work and mass loss: sigma = 0, z undefined -> null in JSON
    d = make_folder(tmp_path / "t", manifest_rows=["A,flat,train,1000,999,1.13,3,0.09",
                                                   "B,flat,train,1000,999,1.13,3,0.09",
                                                   "C,flat,validate,1000,999.5,1.13,3,0.09"],
                    logs={"B": _log()})
    code, out, err = run_cli("calibrate", d, "--json")
    assert code == 0, err
    import json
    assert "NaN" not in out  # strict JSON
    res = json.loads(out)
    assert res["sigma"] == 0.0 and res["validation"][0]["z"] is None
