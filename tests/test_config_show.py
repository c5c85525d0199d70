"""``robosand config show``: every value with its SI unit, and the file as the source of what a file sets."""

from __future__ import annotations

import json
import math

import pytest

# SI units written out here, independently of robosand.units, for the dimensions the rows below use
SI = {"length": "m", "angular_velocity": "rad/s", "density": "kg/m^3", "stiffness": "N/m", "time": "s",
      "force": "N", "frequency": "Hz", "preston": "1/Pa"}

TOML = """
[material]
density = "1.2g/cm^3"

[twin.plant]
stiffness = "6000N/m"
tau_1 = "1200ms"

[twin.sander]
free_rpm = 6200

[plant]            # the deprecated section: its key lands in [identification]
norm_points = 9
"""


@pytest.fixture
def cell(tmp_path):
    p = tmp_path / "cell.toml"
    p.write_text(TOML)
    return p


def _rows(run_cli, *args):
    code, out, err = run_cli("config", "show", "--json", *args)
    assert code == 0, err
    return {r["key"]: r for r in json.loads(out)["values"]}


def test_units_of_a_few_rows_and_their_values(run_cli):
    rows = _rows(run_cli)
    r = rows["sander.orbit_speed"]
    assert r["unit"] == SI["angular_velocity"] and r["value"] == pytest.approx(5946 * 2 * math.pi / 60, rel=1e-12)
    r = rows["sander.pad_radius"]
    assert r["unit"] == "m" and r["value"] == pytest.approx(2.5 * 0.0254, rel=1e-12)  # 2.1: R = 2.5 in
    r = rows["material.density"]
    assert r["unit"] == "kg/m^3" and r["value"] == pytest.approx(1130.0)  # 4.2: 1.13 g/cm^3
    assert rows["material.k_p"]["unit"] == "1/Pa" and rows["material.k_p"]["value"] == pytest.approx(1.362e-9)  # 4.4
    # values with no dimension to parse carry their unit in the metadata
    assert rows["sander.pad_stiffness"]["unit"] == "Pa/m" and rows["sander.pad_stiffness"]["value"] == 1.41e6
    assert rows["twin.sander.free_rpm"]["unit"] == "rpm"
    assert rows["twin.sander.rpm_drop_per_n"]["unit"] == "rpm/N"
    assert rows["twin.normalization.slope_x"]["unit"] == "rad/N"
    # counts, flags, names and fractions have none
    for key in ("trials.rpm_median_window", "teleop.rate_feedforward", "teleop.panel", "controller.settling_band"):
        assert rows[key]["unit"] == "", key


def test_every_dimensioned_row_has_the_si_unit_of_its_dimension(run_cli):
    from robosand.config import Config

    rows = _rows(run_cli)
    assert set(rows) == {r["key"] for r in Config().describe()}
    seen = set()
    for r in rows.values():
        if r["dimension"] in SI:
            assert r["unit"] == SI[r["dimension"]], r["key"]
            seen.add(r["dimension"])
        elif r["dimension"] not in (None, "count"):
            assert r["unit"], r["key"]  # some other dimension: still a unit
        if isinstance(r["value"], float) and r["dimension"] is None and r["unit"] == "":
            assert 0 <= r["value"] <= 10, r["key"]  # a unitless number here is a fraction or a ratio
    assert seen == set(SI)


def test_a_value_the_file_sets_names_the_file(run_cli, cell):
    from robosand.config import Config, load_config

    default = {r["key"]: r for r in Config().describe()}
    rows = _rows(run_cli, "--config", cell)
    mine = {"material.density": 1200.0, "twin.plant.stiffness": 6000.0, "twin.plant.tau_1": 1.2,
            "twin.sander.free_rpm": 6200.0, "identification.norm_points": 9}
    for key, value in mine.items():
        r = rows[key]
        assert r["source"] == str(cell), key
        assert r["default_source"] == default[key]["source"], key
        assert r["value"] == pytest.approx(value, rel=1e-12), key
        assert r["unit"] == default[key]["unit"], key
    # the values are the loaded configuration's own
    cfg = load_config(cell)
    assert rows["material.density"]["value"] == cfg.material.density
    # everything else keeps the default's source and value
    for key, r in rows.items():
        if key not in mine:
            assert r["source"] == default[key]["source"] and "default_source" not in r, key
            assert r["value"] == default[key]["value"], key


def test_the_table_for_people_has_the_unit_and_the_file(run_cli, cell):
    code, out, err = run_cli("config", "show", "--config", cell)
    assert code == 0, err
    head, *lines = out.splitlines()
    assert head.split()[:4] == ["key", "value", "(SI)", "unit"]
    row = {ln.split()[0]: ln.split() for ln in lines}
    assert row["material.density"][1:4] == ["1200", "kg/m^3", str(cell)]
    assert row["sander.orbit_speed"][1:3] == [f"{5946 * 2 * math.pi / 60:g}", "rad/s"]
    assert row["sander.pad_stiffness"][1:3] == ["1.41e+06", "Pa/m"]


def test_markdown_has_a_unit_column(run_cli):
    code, out, _ = run_cli("config", "show", "--markdown")
    assert code == 0
    lines = out.splitlines()
    assert [c.strip() for c in lines[0].strip("|").split("|")] == ["key", "default (SI)", "unit", "plausible range",
                                                                  "source"]
    cells = {ln.split("|")[1].strip(" `"): [c.strip() for c in ln.strip("|").split("|")] for ln in lines[2:]}
    assert cells["material.density"][1:3] == ["1130", "kg/m^3"]
    assert cells["twin.sander.free_rpm"][2] == "rpm"
