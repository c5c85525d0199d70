import math

import pytest

from robosand.config import Config, config_from_dict, load_config
from robosand.errors import InputError, UnitError
from robosand.units import parse_quantity


@pytest.mark.parametrize("text,dim,si", [
    ("5um", "length", 5e-6), ("0.135m/s", "speed", 0.135), ("5946rpm", "angular_velocity", 5946 * 2 * math.pi / 60),
    ("6lbf", "force", 6 * 4.4482216152605), ("1.13g/cm^3", "density", 1130.0), ("4.7625mm", "length", 4.7625e-3),
    ("2.5 in", "length", 0.0635), ("0.25s", "time", 0.25), (" 12 ", "length", 12.0), (3, "force", 3.0),
    ("1e-9", "preston", 1e-9), ("1kHz", "frequency", 1000.0)])
def test_parse_quantity(text, dim, si):
    assert parse_quantity(text, dim) == pytest.approx(si, rel=1e-12)


@pytest.mark.parametrize("text,dim", [("5 furlongs", "length"), ("5rpm", "length"), ("abc", "force"),
                                      ("nan", "force"), (True, "force"), ("", "force"), ("inf", "length")])
def test_parse_quantity_errors(text, dim):
    with pytest.raises(UnitError):
        parse_quantity(text, dim, name="--x")


def test_defaults_are_the_thesis_values():
    c = Config()
    assert c.sander.pad_radius == pytest.approx(0.0635)  # 2.1: 5 in sander
    assert c.sander.eccentricity == pytest.approx(3 / 16 * 0.0254)  # 3/16 in
    assert c.sander.orbit_speed * 60 / (2 * math.pi) == pytest.approx(5946)  # 3.2
    assert c.material.k_p == 1.362e-9 and c.material.k_p_sigma == 2.263e-10  # 4.4
    assert c.material.density == pytest.approx(1130.0)  # 4.2
    assert c.motion.max_speed == 0.18  # 3.7
    # every value states its source
    assert all(r["source"] for r in c.describe())


def test_toml_with_units(tmp_path):
    p = tmp_path / "cell.toml"
    p.write_text('[sander]\npad_radius = "2.5in"\norbit_speed = "5000rpm"\n[material]\nk_p = 1.5e-9\n'
                 '[controller]\nscales = [0.5, 2]\nd_max = "1in"\n')
    c = load_config(p)
    assert c.sander.pad_radius == pytest.approx(0.0635)
    assert c.sander.orbit_speed == pytest.approx(5000 * 2 * math.pi / 60)
    assert c.material.k_p == 1.5e-9
    assert c.controller.scales == (0.5, 2.0) and c.controller.d_max == pytest.approx(0.0254)
    assert c.sander.eccentricity == Config().sander.eccentricity


@pytest.mark.parametrize("body,needle", [
    ('[sander]\npad_radiu = "1mm"\n', "sander.pad_radiu"),
    ('[sandr]\npad_radius = "1mm"\n', "[sandr]"),
    ('[sander]\npad_radius = "1rpm"\n', "sander.pad_radius"),
    ('[sander]\npad_radius = -1\n', "sander.pad_radius"),
    ('[sander\n', "not valid TOML"),
    ('[trials]\nrpm_median_window = 2.5\n', "trials.rpm_median_window"),
])
def test_toml_errors_name_the_key(tmp_path, body, needle):
    p = tmp_path / "cell.toml"
    p.write_text(body)
    with pytest.raises(InputError) as ei:
        load_config(p)
    assert needle in str(ei.value) and "cell.toml" in str(ei.value)


def test_removed_keys_are_ignored_with_a_warning(tmp_path, capsys):
    """Keys that had no effect are gone; a file that still sets one loads, with one warning line each."""
    from robosand.config import REMOVED_KEYS

    p = tmp_path / "old.toml"
    p.write_text('[sander]\npad_speed = "211rpm"\nmin_orbit_speed = 600\n[trials]\nforces = [13.3]\n'
                 '[material]\ngrit = 120\n')
    assert load_config(p) == Config()
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 4 and all("old.toml" in line and "ignored" in line for line in err)
    assert {"sander.pad_speed", "sander.min_orbit_speed", "trials.forces", "trials.speeds",
            "material.grit"} <= set(REMOVED_KEYS)
    assert not any(r["key"] in REMOVED_KEYS for r in Config().describe())


def test_gamepad_deadbands_come_from_the_config(monkeypatch):
    """devices.stick_deadband / trigger_deadband reach the driver (Gamepad.from_config), SDL's dummy video."""
    pytest.importorskip("pygame")
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    from robosand.devices.gamepad import Gamepad, radial_deadband

    cfg = Config().replace("devices", stick_deadband=0.2, trigger_deadband=0.1)
    gp = Gamepad.from_config(cfg)
    try:
        assert (gp.deadband, gp.trigger_db) == (0.2, 0.1)
        assert radial_deadband(0.15, 0.0, gp.deadband) == (0.0, 0.0)      # inside the wider deadband
        x, _ = radial_deadband(0.6, 0.0, gp.deadband)
        assert x == pytest.approx((0.6 - 0.2) / (1 - 0.2))                 # rescaled past it to reach 1
        default = Gamepad()
    finally:
        gp.close()
    try:
        assert (default.deadband, default.trigger_db) == (Config().devices.stick_deadband,
                                                          Config().devices.trigger_deadband)
    finally:
        default.close()


def test_missing_config_file(tmp_path):
    with pytest.raises(InputError, match="no such config file"):
        load_config(tmp_path / "nope.toml")


def test_config_from_dict_unknown_section():
    with pytest.raises(InputError, match="unknown section"):
        config_from_dict({"nope": {}})


# ---- plausible ranges: a bare number in the wrong unit is an error naming the unit it meant ---------

from robosand.units import PLAUSIBLE, SI_UNIT, check_plausible, plausible_range  # noqa: E402


@pytest.mark.parametrize("raw, dim, hi, meant", [
    ("1.13", "density", None, "1.13g/cm^3"),   # Bondo, 4.2: 1.13 g/cm^3 = 1130 kg/m^3
    ("2.7", "density", None, "2.7g/cm^3"),     # aluminium
    ("5", "length", 1e-3, "5um"),              # a depth per pass of 5 (um, not m)
    ("0.5", "length", 1e-3, "0.5mm"),          # 0.5 m is no depth; 0.5 mm is
    ("1130", "density", None, None),           # in range: accepted
])
def test_bare_numbers_out_of_range_name_the_unit(raw, dim, hi, meant):
    rng = plausible_range(dim, hi=hi)
    x = parse_quantity(raw, dim, name="--opt")
    if meant is None:
        assert check_plausible(x, raw, dim, "--opt", rng) == pytest.approx(float(raw))
        return
    with pytest.raises(UnitError) as exc:
        check_plausible(x, raw, dim, "--opt", rng)
    msg = str(exc.value)
    assert msg.startswith("--opt: ") and f"did you mean {meant}?" in msg and "\n" not in msg
    # the suggestion is itself in range (an independent conversion of the suggested text)
    assert rng[0] <= parse_quantity(meant, dim) <= rng[1]


def test_every_default_is_inside_its_plausible_range():
    rows = [r for r in Config().describe() if r["range"] is not None]
    assert len(rows) > 80
    for r in rows:
        vals = r["value"] if isinstance(r["value"], list) else [r["value"]]
        lo, hi = r["range"]
        assert all(lo <= v <= hi for v in vals), r


@pytest.mark.parametrize("text, newtons", [("20lbs", 20 * 4.4482216152605), ("20lb", 20 * 4.4482216152605),
                                           ("20lbf", 20 * 4.4482216152605), ("2kgf", 2 * 9.80665),
                                           ("0.02kN", 20.0)])
def test_force_aliases_all_work(text, newtons):
    assert parse_quantity(text, "force") == pytest.approx(newtons, rel=1e-12)


def test_a_mass_for_a_force_names_the_conversion():
    with pytest.raises(UnitError) as exc:
        parse_quantity("20kg", "force", name="--force")
    assert "a mass" in str(exc.value) and "20 kgf = 196.1 N" in str(exc.value)
    with pytest.raises(UnitError, match="500 kgf = 4903 N"):
        parse_quantity("500000g", "force", name="--force")


@pytest.mark.parametrize("text, dim", [("1e308h", "time"), ("1e308kN", "force"), ("1e307h", "time"),
                                       ("nan", "time"), ("inf", "force"), ("-inf", "length")])
def test_non_finite_after_conversion_is_refused(text, dim):
    with pytest.raises(UnitError, match="finite|cannot read"):
        parse_quantity(text, dim, name="--x")


def test_toml_bare_density_in_gcm3_is_refused(tmp_path):
    p = tmp_path / "c.toml"
    p.write_text("[material]\ndensity = 1.13\n")
    with pytest.raises(InputError) as exc:
        load_config(p)
    msg = str(exc.value)
    assert "material.density" in msg and "did you mean 1.13g/cm^3?" in msg
    p.write_text('[material]\ndensity = "1.13g/cm^3"\n')
    assert load_config(p).material.density == pytest.approx(1130.0)


def test_cli_density_and_depth_refused_with_exit_2(run_cli):
    code, out, err = run_cli("calibrate", "--density", "1.13")
    assert code == 2 and "did you mean 1.13g/cm^3?" in err and "Traceback" not in err
    code, out, err = run_cli("model", "--depth", "5")
    assert code == 2 and "did you mean 5um?" in err
    code, out, err = run_cli("model", "--force", "20kg")
    assert code == 2 and "20 kgf = 196.1 N" in err
    code, out, _ = run_cli("model", "--force", "20lbs", "--json")
    assert code == 0
