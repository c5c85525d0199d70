"""The pad modulus identified from force-versus-approach sweeps (thesis 8.1): `twin pad-sweep`,
`identify pad`, pad.json in the cell profile, and the commissioning step."""

import json
import math

import numpy as np
import pytest

TWIN_K = 2.3e6  # differs from the default 1.41e6 Pa/m, so a fit that fell back to it would fail


def _twin():
    from robosand.config import config_from_dict

    return config_from_dict({"twin": {"sander": {"pad_stiffness": TWIN_K}}})


@pytest.fixture
def twin_cfg():
    return _twin()


@pytest.fixture(scope="module")
def commissioned(tmp_path_factory):
    from robosand.app.commission import commission_twin

    out = tmp_path_factory.mktemp("cell") / "cell"
    return commission_twin(_twin(), out, seed=3), out


@pytest.mark.parametrize("surface", [None, (8.0, 8.0), (12.0, 5.0), (1.0, 0.667)])
def test_identified_modulus_within_3_percent_over_seeds(twin_cfg, surface):
    from robosand.contact import Curvature
    from robosand.contact.pad import fit_pad_sweep
    from robosand.twin.pad import pad_sweep_data

    s = None if surface is None else Curvature(*surface)
    R = twin_cfg.sander.pad_radius
    errs = []
    for seed in range(8):
        d = pad_sweep_data(twin_cfg, np.random.default_rng(seed), surface=s, force_max=30.0)
        errs.append(fit_pad_sweep(d.approach, d.force, R, s)["pad_stiffness"] / TWIN_K - 1.0)
    assert max(abs(e) for e in errs) <= 0.03, errs


def test_twin_sweep_force_is_the_winkler_force(twin_cfg):
    # independent of the model's quadrature: flat F = k pi R^2 delta; convex partial F = pi k d^2 / sqrt(kx ky)
    from robosand.contact import Curvature
    from robosand.twin.pad import pad_sweep_data

    R = twin_cfg.sander.pad_radius
    flat = pad_sweep_data(twin_cfg, np.random.default_rng(0), noise=0.0, position_noise=0.0)
    d = flat.approach
    assert flat.true_force == pytest.approx(TWIN_K * math.pi * R * R * d, rel=1e-9)
    assert flat.true_force[-1] == pytest.approx(40.0, rel=1e-9)
    cur = pad_sweep_data(twin_cfg, np.random.default_rng(0), surface=Curvature(8, 8), noise=0.0, position_noise=0.0)
    d = cur.approach
    assert cur.true_force[5:] == pytest.approx(math.pi * TWIN_K * d[5:] ** 2 / 8.0, rel=0.01)


def test_cli_sweep_identify_save_and_load(run_cli, tmp_path):
    from robosand.profile import load_profile

    cfgf = tmp_path / "cell.toml"
    cfgf.write_text(f"[twin.sander]\npad_stiffness = {TWIN_K}\n")
    csv = tmp_path / "pad.csv"
    code, out, err = run_cli("twin", "pad-sweep", csv, "--surface", "curvature:8,8", "--seed", "4",
                             "--config", cfgf, "--json")
    assert code == 0, err
    assert json.loads(out)["true_pad_stiffness_pa_per_m"] == TWIN_K
    cell = tmp_path / "cell"
    code, out, err = run_cli("identify", "pad", csv, "--surface", "curvature:8,8", "--save", cell, "--json")
    assert code == 0, err
    k = json.loads(out)["pad_stiffness"]
    assert k == pytest.approx(TWIN_K, rel=0.03)
    doc = json.loads((cell / "pad.json").read_text())
    assert doc["schema"] == "robosand.pad/1" and doc["pad_stiffness"] == k
    assert json.loads((cell / "profile.json").read_text())["files"]["pad"] == "pad.json"
    with pytest.raises(Exception):  # the folder holds only pad.json: not a whole profile
        load_profile(cell)


def test_commission_identifies_the_pad_beside_the_truth(twin_cfg, commissioned):
    from robosand.app.commission import twin_truth
    from robosand.profile import load_profile
    from robosand.report.commission import comparison_rows

    res, cell = commissioned
    ident = res.to_json()
    assert ident["pad"]["pad_stiffness"] == pytest.approx(TWIN_K, rel=0.03)
    assert load_profile(cell).pad_stiffness == ident["pad"]["pad_stiffness"]
    row = [r for r in comparison_rows(ident, twin_truth(twin_cfg)) if r[0].startswith("pad modulus")][0]
    assert row[2] == TWIN_K
    assert abs(float(row[3].rstrip(" %"))) <= 3.0


@pytest.mark.parametrize("text,needle", [('{"schema": "robosand.pad/1"}', "pad_stiffness"),
                                         ('{"schema": "robosand.pad/1", "pad_stiffness": -3}', "pad_stiffness"),
                                         ('{"schema": "robosand.rpm/1", "pad_stiffness": 1e6}', "schema")])
def test_bad_pad_json_names_the_file_and_key(commissioned, tmp_path, text, needle):
    import shutil

    from robosand.errors import InputError
    from robosand.profile import load_profile

    cell = tmp_path / "cell"
    shutil.copytree(commissioned[1], cell)
    (cell / "pad.json").write_text(text)
    with pytest.raises(InputError, match=needle) as e:
        load_profile(cell)
    assert "pad.json" in str(e.value)


@pytest.mark.parametrize("args,needle", [(("--surface", "curvature:2,-2"), "--surface"),
                                         (("--surface", "bumpy"), "--surface")])
def test_identify_pad_bad_input_exit_2(run_cli, tmp_path, args, needle):
    csv = tmp_path / "pad.csv"
    csv.write_text("approach_m,force_n\n0.001,10\n0.002,20\n")
    code, out, err = run_cli("identify", "pad", csv, *args)
    assert code == 2 and needle in err and "Traceback" not in err
