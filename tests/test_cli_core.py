import json
import subprocess
import sys
import time

import pytest


def test_help_is_fast_and_lazy():
    t0 = time.perf_counter()
    out = subprocess.run([sys.executable, "-c",
                          "import sys; from robosand.cli import main; rc = main(['--help']);"
                          "heavy = [m for m in ('numpy', 'scipy', 'matplotlib', 'control', 'pinocchio') if m in sys.modules];"
                          "print('HEAVY', heavy)"], capture_output=True, text=True)
    elapsed = time.perf_counter() - t0
    assert "HEAVY []" in out.stdout
    assert "simulate" in out.stdout
    assert elapsed < 1.5  # whole interpreter start; the CLI itself imports only click


def test_model_json(run_cli):
    code, out, err = run_cli("model", "--rpm", "600rad/s", "--speed", "0.18m/s", "--depth", "5um", "--force", "6lbf", "--json")
    assert code == 0, err
    d = json.loads(out)
    assert round(d["simple_error_percent"], 3) == 0.099
    assert d["force_n"] == pytest.approx(6 * 4.4482216152605)
    assert d["force_for_depth_exact_n"] > 0


def test_model_bare_rpm(run_cli):
    code, out, _ = run_cli("model", "--rpm", "5946", "--json")
    assert json.loads(out)["omega_m_rad_s"] == pytest.approx(5946 * 0.10471975511965977)


@pytest.mark.parametrize("args,needle", [
    (("model", "--speed", "3rpm"), "--speed"),
    (("model", "--force", "-2N"), "--force"),
    (("model", "--bogus"), "--bogus"),
    (("simulate", "stroke", "--ideal", "--grid", "0"), "--grid"),
    (("simulate", "stroke", "--ideal", "--mode", "fast"), "--mode"),
    (("model", "--config", "/nonexistent/cell.toml"), "cell.toml"),
])
def test_bad_options_one_line_exit_2(run_cli, args, needle):
    code, out, err = run_cli(*args)
    assert code == 2
    assert needle in err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_simulate_stroke_json_and_figures(run_cli, tmp_path):
    code, out, err = run_cli("simulate", "stroke", "--ideal", "--mode", "constant-force", "--force", "20N",
                             "--json", "--out", tmp_path / "figs")
    assert code == 0, err
    d = json.loads(out)
    assert set(d) >= {"mode", "grid", "centerline", "metrics", "elapsed_s"}
    assert set(d["metrics"]) == {"interior_cov", "peak_over_interior_mean", "mean_depth_m", "max_force_n",
                                 "contact_area_m2"}
    assert len(d["centerline"]["x_m"]) == len(d["centerline"]["depth_m"]) == d["grid"]["nx"]
    for n in ("fig_7_1", "fig_7_2", "fig_7_3"):
        assert (tmp_path / "figs" / f"{n}.png").stat().st_size > 1000
        assert (tmp_path / "figs" / f"{n}.svg").exists()


def test_out_is_a_file_is_refused_and_kept(run_cli, tmp_path):
    f = tmp_path / "precious.txt"
    f.write_text("keep me")
    code, _, err = run_cli("simulate", "stroke", "--ideal", "--out", f)
    assert code == 2 and "--out" in err
    assert f.read_text() == "keep me"


def test_config_show(run_cli):
    code, out, _ = run_cli("config", "show", "--json")
    rows = {r["key"]: r for r in json.loads(out)["values"]}
    assert rows["material.k_p"]["value"] == 1.362e-9 and "4.4" in rows["material.k_p"]["source"]


def test_outputs_get_normal_file_modes(tmp_path):
    import os
    import stat

    from robosand.io import atomic_write_text

    p = atomic_write_text(tmp_path / "a.txt", "x")
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE(p.stat().st_mode) == 0o666 & ~umask


def test_docs_defaults_table_is_current(run_cli):
    from pathlib import Path

    code, out, _ = run_cli("config", "show", "--markdown")
    assert code == 0
    doc = (Path(__file__).parent.parent / "docs" / "defaults.md").read_text()
    assert out in doc, "docs/defaults.md is stale: regenerate it with `robosand config show --markdown`"
