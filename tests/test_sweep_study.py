"""robosand sweep: a study over the twin's truth ([twin.*] keys), and `sweep report` against the rows."""

from __future__ import annotations

import json
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

R_PAD = 0.0635  # m, 5 in pad (thesis 2.1)
K_P, SIGMA = 1.362e-9, 2.263e-10  # thesis 4.4
LBF = 4.4482216152605  # N


def _rows(folder: Path) -> list[dict]:
    import pyarrow.parquet as pq

    return pq.read_table(folder / "results.parquet").to_pylist()


def test_vary_over_a_twin_key_records_si_and_reaches_the_case_config(tmp_path, run_cli):
    """[vary] "twin.material.k_p": every row holds the SI value, the case's own TOML carries it into
    cfg.twin.material.k_p, and the stack (the MRR model of `robosand model`) keeps material.k_p."""
    from robosand.app.sweep import load_spec
    from robosand.app.sweep.case import make_tasks
    from robosand.cli import cli, main
    from robosand.config import config_from_dict

    spellings = ["1.1357e-9m*s^2/kg", "1.362e-9 1/Pa", "1.5883e-9ms^2/kg"]  # -1, 0, +1 sigma in three units
    spec = tmp_path / "twin.toml"
    spec.write_text(f"""
[sweep]
command = "model"
[fixed]
speed = "0.135m/s"
force = "4lbf"
[vary]
"twin.material.k_p" = {{ values = {json.dumps(spellings)} }}
"twin.material.k_p_sigma" = {{ values = ["2.263e-10 1/Pa", "1e-10m*s^2/kg"] }}
""", encoding="utf-8")
    code, out, err = run_cli("sweep", spec, "--out", tmp_path / "o", "--scheduler", "serial", "--json")
    assert code == 0, err
    assert json.loads(out)["cases"] == 6
    rows = _rows(tmp_path / "o")
    si = [1.1357e-9, 1.362e-9, 1.5883e-9]
    # the full grid, in the spec's order: the first key slowest
    assert [(r["twin.material.k_p"], r["twin.material.k_p_sigma"]) for r in rows] == [
        (k, s) for k in si for s in (2.263e-10, 1e-10)]
    for r in rows:
        assert r["status"] == "ok", r["error"]
        # Preston's law written out here, with the stack's k_p: the twin's truth is not the model's
        assert r["k_p"] == K_P
        rate = K_P * 4 * LBF / (math.pi * R_PAD**2) * r["mean_velocity_exact_m_s"]
        assert r["removal_rate_m_s"] == pytest.approx(rate, rel=1e-9)
    # the value each case's configuration file gives the twin is the row's SI value
    sp = load_spec(spec, root=cli)
    tasks = make_tasks(sp, sp.cases(), main)
    for t, r in zip(tasks, rows):
        cfg = config_from_dict(tomllib.loads(t.config_toml), "case")
        assert cfg.twin.material.k_p == r["twin.material.k_p"]
        assert cfg.twin.material.k_p_sigma == r["twin.material.k_p_sigma"]
        assert cfg.material.k_p == K_P


def test_random_draws_of_a_twin_key_are_the_rngs_draws(tmp_path, run_cli):
    """normal = [mean, sigma] over a twin key: case i holds the i-th draw of default_rng(seed), in SI."""
    spec = tmp_path / "draw.toml"
    spec.write_text("""
[sweep]
command = "model"
samples = 24
seed = 5
[fixed]
speed = "0.135m/s"
force = "4lbf"
[vary]
"twin.material.k_p" = { normal = ["1.362e-9 1/Pa", "2.263e-10m*s^2/kg"] }
"twin.sander.free_rpm" = { uniform = [5800, 6400] }   # a bare number (rpm)
""", encoding="utf-8")
    code, out, err = run_cli("sweep", spec, "--out", tmp_path / "o", "--scheduler", "serial", "--json")
    assert code == 0, err
    rows = _rows(tmp_path / "o")
    rng = np.random.default_rng(5)
    for r in rows:
        k = rng.normal(K_P, SIGMA)
        w = rng.uniform(5800, 6400)
        assert r["status"] == "ok", r["error"]
        assert r["twin.material.k_p"] == pytest.approx(k, rel=1e-15)
        assert r["twin.sander.free_rpm"] == pytest.approx(w, rel=1e-12)
        assert r["k_p"] == K_P


def _quantile(a, q: float) -> float:
    """The linear-interpolation quantile (numpy's default), written out: position q (n - 1) in the sorted values."""
    s = sorted(a)
    pos = q * (len(s) - 1)
    lo = math.floor(pos)
    hi = min(lo + 1, len(s) - 1)
    return s[lo] + (pos - lo) * (s[hi] - s[lo])


@pytest.mark.parametrize("layout, thresholds_um", [("varied-mode", (1.0, 20.0)), ("modes-per-case", (5.0,))])
def test_sweep_report_numbers_are_the_rows(tmp_path, run_cli, layout, thresholds_um):
    """`sweep report --json` against the rows of a results.parquet: counts, means, medians, p95 and
    P(over-sand > threshold) per law, recomputed here; failed cases left out."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    rng = np.random.default_rng(11)
    modes = ("constant-mrr", "map-aware")
    n = 57
    rows, values = [], {m: {"rms_error_m": [], "residual_max_m": [], "oversand_max_m": []} for m in modes}
    scale = {"constant-mrr": 30e-6, "map-aware": 3e-6}
    for i in range(n):
        failed = i % 10 == 3
        draw = {m: {"rms_error_m": float(rng.uniform(0.1, 1.0) * scale[m]),
                    "residual_max_m": float(rng.uniform(0.0, 0.5) * scale[m]),
                    "oversand_max_m": float(rng.exponential(scale[m]))} for m in modes}
        if layout == "varied-mode":
            m = modes[i % 2]
            row = {"case": i, "mode": m, "twin.material.k_p": float(rng.normal(K_P, SIGMA))}
            if not failed:
                row.update({f"metrics.{k}": v for k, v in draw[m].items()})
                for k, v in draw[m].items():
                    values[m][k].append(v)
        else:
            row = {"case": i, "twin.material.k_p": float(rng.normal(K_P, SIGMA))}
            if not failed:
                for m in modes:
                    row.update({f"metrics.{m}.{k}": v for k, v in draw[m].items()})
                    for k, v in draw[m].items():
                        values[m][k].append(v)
        row.update({"status": "error" if failed else "ok", "error": "exit status 1" if failed else "",
                    "elapsed_s": 1.0})
        rows.append(row)
    names = []
    for r in rows:
        names += [k for k in r if k not in names]
    folder = tmp_path / "study"
    folder.mkdir()
    pq.write_table(pa.Table.from_pylist([{k: r.get(k) for k in names} for r in rows]), folder / "results.parquet")
    for thr_um in thresholds_um:
        out = tmp_path / f"rep{thr_um:g}"
        code, text, err = run_cli("sweep", "report", folder, "--out", out, "--threshold", f"{thr_um}um", "--json")
        assert code == 0, err
        res = json.loads(text)
        assert res["cases"] == n and res["threshold_m"] == pytest.approx(thr_um * 1e-6, rel=1e-12)
        assert set(res["modes"]) == set(modes)
        for m in modes:
            s, v = res["modes"][m], values[m]
            over = v["oversand_max_m"]
            assert s["cases"] == len(over) == sum(1 for r in rows if r["status"] == "ok"
                                                  and (layout == "modes-per-case" or r["mode"] == m))
            hits = sum(1 for x in over if x > thr_um * 1e-6)
            assert s["p_oversand_above_threshold"] == pytest.approx(hits / len(over), abs=1e-15)
            for k, vals in v.items():
                assert s[k]["mean"] == pytest.approx(math.fsum(vals) / len(vals), rel=1e-12)
                assert s[k]["median"] == pytest.approx(_quantile(vals, 0.5), rel=1e-12)
                assert s[k]["p95"] == pytest.approx(_quantile(vals, 0.95), rel=1e-12)
                assert s[k]["max"] == max(vals)
        assert (out / "sweep_report.html").exists()


def test_the_demos_one_sigma_study_is_the_laws_own_runs(quick_demo):
    """The demo's small study (through `robosand sweep` in a child process; the section of `robosand demo --quick`
    itself, shared with tests/test_demo.py): six cases, and at the true k_p the stack believes, each law's numbers are
    those of the law run here directly on the same bump."""
    from robosand.config import Config
    from robosand.depthmap.scenarios import bump_scenario
    from robosand.depthmap.runs import run_mode
    from robosand.report.sections_sweep import MODES

    cfg = Config()
    out, res = quick_demo
    metrics = res["metrics"]["sweep_one_sigma"]
    assert sorted(metrics) == sorted(f"{m}/{n:+d}sigma" for m in MODES for n in (-1, 0, 1))
    assert (out / "figures" / "sweep_one_sigma.png").exists()
    sc = bump_scenario(cfg, sigma=0.03, dx=6e-3)
    for m in MODES:
        direct = run_mode(cfg, sc, m, ideal=True).metrics
        for k in ("rms_error_m", "residual_max_m", "oversand_max_m", "max_force_n"):
            assert metrics[f"{m}/+0sigma"][k] == pytest.approx(direct[k], rel=1e-9, abs=1e-12), (m, k)
