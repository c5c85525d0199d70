"""The cell profile: documents, save -> load, the thesis's defaults, and every bad file refused."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

# a stable third-order plant unlike the nominal one: 6000 N/m, poles at -0.8, -50, -160 1/s
POLES = (-0.8, -50.0, -160.0)
STIFFNESS = 6000.0


def _plant():
    den = np.poly(POLES)
    num = [STIFFNESS * float(np.prod([-p for p in POLES]))]
    return num, [float(x) for x in den]


@pytest.fixture(scope="module")
def docs():
    from robosand.control.design import design_controller
    from robosand.profile import (calibration_document, controller_document, normalization_document,
                                  plant_document, rpm_document)

    num, den = _plant()
    design = design_controller(num, den, scales=(1.0,))
    return {
        "calibration": calibration_document({"k_p": 2.05e-9, "sigma": 2.05e-11, "n_train": 27, "n_validate": 5}),
        "plant": plant_document({"continuous": {"num": num, "den": den},
                                 "discrete": {"num": [0.0, 1.0], "den": [1.0, -0.5], "dt": 0.002},
                                 "dc_gain": STIFFNESS, "fit_percent": 97.0}),
        "controller": controller_document(design.to_json(), num, den),
        "rpm": rpm_document({"intercept_rpm": 6300.0, "slope_rpm_per_n": -15.6, "r2": 0.97}),
        "normalization": normalization_document({"x": {"slope_rad_per_n": 1.1e-3, "intercept_rad": 2e-3, "r2": 0.9},
                                                 "y": {"slope_rad_per_n": -6e-4, "intercept_rad": -1e-3, "r2": 0.9}}),
    }


@pytest.fixture
def cell(tmp_path, docs):
    from robosand.profile import save

    d = tmp_path / "cell"
    for kind, doc in docs.items():
        save(d, kind, doc)
    return d


def test_save_load_round_trip(cell, docs):
    from robosand.profile import load_profile

    k = load_profile(cell)
    num, den = _plant()
    assert k.k_p == 2.05e-9 and k.k_p_sigma == 2.05e-11
    assert list(k.plant_num) == num and list(k.plant_den) == den and k.plant_dt == 0.002
    assert math.isclose(k.plant_dc_gain, STIFFNESS, rel_tol=1e-12)
    d = docs["controller"]["design"]
    assert (k.k_ff, k.k_p_gain, k.k_i_gain) == (d["k_ff"], d["k_p"], d["k_i"])
    assert math.isclose(k.k_ff, 1.0 / STIFFNESS, rel_tol=1e-9)  # Eq. 6.1, K_ff = 1/dcgain(G)
    assert (k.rpm.intercept_rpm, k.rpm.slope_rpm_per_n) == (6300.0, -15.6)
    ax, ay = k.normalization_offsets(20.0)
    assert math.isclose(ax, 2e-3 + 20 * 1.1e-3) and math.isclose(ay, -1e-3 - 20 * 6e-4)
    m = json.loads((cell / "profile.json").read_text())
    from robosand import __version__

    assert m["files"] == {kind: f"{kind}.json" for kind in docs} and m["robosand_version"] == __version__
    assert m["date"][:4].isdigit()


def test_thesis_defaults():
    from robosand.control.design import design_controller
    from robosand.profile import nominal_plant, thesis_defaults

    k = thesis_defaults()
    assert k.source is None and k.k_p == 1.362e-9 and k.k_p_sigma == 2.263e-10  # 4.4
    assert math.isclose(k.plant_dc_gain, 4000.0, rel_tol=1e-12)  # the nominal 4000 N/m arm
    assert math.isclose(k.k_p_gain / k.k_ff, 18.0) and math.isclose(k.k_i_gain / k.k_ff, 15.0)  # 6.1
    assert float(k.rpm.rpm(0.0)) == 5946.0 and float(k.rpm.rpm(26.7)) == 5946.0  # 3.2, whatever the force
    # the 6.1 procedure on the nominal plant lands near the thesis's K_P = 18 (measured 17.2; 10 % margin)
    num, den = nominal_plant()
    assert abs(design_controller(num, den, scales=(1.0,)).k_p_normalized - 18.0) < 1.8
    # the stack's own sections, not the twin's truth: [material] and [sander] feed the defaults
    from robosand.config import Config

    cfg = Config().replace("material", k_p=1.5e-9).replace("sander", orbit_speed=5000 * 2 * math.pi / 60)
    cfg = cfg.replace("twin.material", k_p=9e-9).replace("twin.sander", free_rpm=7000.0)
    k = thesis_defaults(cfg)
    assert k.k_p == 1.5e-9 and math.isclose(float(k.rpm.rpm(10.0)), 5000.0)


def test_cli_profile_show(cell, run_cli):
    code, out, _ = run_cli("profile", cell, "--json")
    assert code == 0
    r = json.loads(out)
    assert r["profile"] == str(cell) and r["k_p"] == 2.05e-9
    assert math.isclose(r["plant"]["dc_gain"], STIFFNESS, rel_tol=1e-12)
    code, out, _ = run_cli("profile", "--json")
    assert code == 0 and json.loads(out)["profile"] is None and json.loads(out)["k_p"] == 1.362e-9


def _edit(path, fn):
    doc = json.loads(path.read_text())
    fn(doc)
    path.write_text(json.dumps(doc))


def _set(key, value):
    def fn(doc):
        cur = doc
        *head, last = key.split(".")
        for h in head:
            cur = cur[h]
        cur[last] = value
    return fn


def _other_plant(doc):  # the controller stays designed for the old plant
    doc["continuous"]["num"] = [doc["continuous"]["num"][0] * 1.5]


BAD = [
    ("plant.json", _set("schema", "robosand.plant/0"), "schema"),
    ("calibration.json", _set("units.k_p", "kg"), "units.k_p"),
    ("plant.json", _set("continuous.den", [1.0, -0.5, 2.0]), "continuous.den"),        # a pole at +0.25 +- 1.39j
    ("calibration.json", _set("k_p", float("nan")), "k_p"),
    ("calibration.json", _set("k_p", -1.362e-9), "k_p"),
    ("plant.json", _other_plant, "plant_hash"),
    ("rpm.json", _set("slope_rpm_per_n", "fast"), "slope_rpm_per_n"),
    ("profile.json", _set("files.normalization", None), "files.normalization"),
]


@pytest.mark.parametrize("name,edit,key", BAD, ids=[f"{b[0]}:{b[2]}" for b in BAD])
def test_bad_profile_file_exit_2_naming_file_and_key(cell, run_cli, name, edit, key, tmp_path):
    _edit(cell / name, edit)
    code, out, err = run_cli("profile", cell)
    assert code == 2 and out == ""
    line = err.strip()
    assert "\n" not in line and "Traceback" not in line
    blamed = "controller.json" if key == "plant_hash" else name
    assert blamed in line and f"'{key}'" in line, line


def test_missing_profile_file(cell, run_cli):
    (cell / "rpm.json").unlink()
    code, _, err = run_cli("profile", cell)
    assert code == 2 and "rpm.json" in err and "missing" in err


def test_bad_manifest_nothing_written(cell, run_cli, tmp_path):
    """A --save into a folder whose profile.json is broken: exit 2 before the fit, nothing written."""
    from robosand.twin.plant import normalization_data
    from robosand.config import Config

    d = normalization_data(Config(), np.random.default_rng(1))
    csv = tmp_path / "norm.csv"
    csv.write_text("force_n,angle_x_rad,angle_y_rad\n"
                   + "".join(f"{f:.17g},{x:.17g},{y:.17g}\n" for f, x, y in zip(d.force, d.angle_x, d.angle_y)))
    (cell / "normalization.json").unlink()
    (cell / "profile.json").write_text('{"schema": "robosand.profile/1", "files": [1, 2]}')
    before = {p.name: p.read_bytes() for p in cell.iterdir()}
    code, _, err = run_cli("identify", "normalization", csv, "--save", cell)
    assert code == 2 and "profile.json" in err and "'files'" in err
    assert {p.name: p.read_bytes() for p in cell.iterdir()} == before
    # with the manifest repaired the same command writes normalization.json and names it
    (cell / "profile.json").write_text('{"schema": "robosand.profile/1", "files": {}}')
    code, _, _ = run_cli("identify", "normalization", csv, "--save", cell)
    assert code == 0
    doc = json.loads((cell / "normalization.json").read_text())
    slope = np.polyfit(d.force, d.angle_x, 1)[0]  # the least-squares line, independently
    assert math.isclose(doc["x"]["slope_rad_per_n"], slope, rel_tol=1e-9)
    assert json.loads((cell / "profile.json").read_text())["files"] == {"normalization": "normalization.json"}


def test_save_refuses_invalid_document(tmp_path, docs):
    from robosand.errors import InputError
    from robosand.profile import save

    bad = dict(docs["calibration"], k_p=float("nan"))
    with pytest.raises(InputError, match="'k_p'"):
        save(tmp_path / "cell", "calibration", bad)
    assert not (tmp_path / "cell").exists()
