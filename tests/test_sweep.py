"""robosand sweep: specs, cases as dask.distributed tasks, resume, a killed worker, the report."""

from __future__ import annotations

import json
import math
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

R_PAD = 0.0635  # m, 5 in pad (thesis 2.1)
K_P, SIGMA = 1.362e-9, 2.263e-10  # thesis 4.4

MODEL_SPEC = """
[sweep]
command = "model"
samples = {samples}
seed = {seed}
[fixed]
speed = "0.135m/s"
[vary]
force = {{ uniform = ["2lbf", "6lbf"] }}
"material.k_p" = {{ normal = [1.362e-9, 2.263e-10] }}
"""

STROKE_SPEC = """
[sweep]
command = "simulate stroke"
samples = 12
seed = 2
[fixed]
ideal = true
grid = "4mm"
mode = "constant-mrr"
[vary]
periods = { uniform = [30, 50] }
"""


def _write(tmp_path: Path, text: str, name: str = "spec.toml") -> Path:
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


def _rows(folder: Path) -> list[dict]:
    import pyarrow.parquet as pq

    return pq.read_table(folder / "results.parquet").to_pylist()


def _same(a: list[dict], b: list[dict]) -> bool:
    drop = lambda rows: [{k: v for k, v in r.items() if k != "elapsed_s"} for r in rows]  # noqa: E731
    return drop(a) == drop(b)


def _check_preston(rows: list[dict]) -> None:
    """Every row against Preston's law written out here: rate = k_p * F / (pi R^2) * mean speed."""
    for r in rows:
        assert r["status"] == "ok", r["error"]
        assert r["k_p"] == r["material.k_p"]  # the case's config file reached the command
        assert r["force_n"] == pytest.approx(r["force"], rel=1e-12)
        p = r["force"] / (math.pi * R_PAD**2)
        assert r["removal_rate_m_s"] == pytest.approx(r["material.k_p"] * p * r["mean_velocity_exact_m_s"], rel=1e-9)
        # depth per pass = rate x the mean dwell time under the pad (2R / v over the pad's mean chord)
        assert r["depth_per_pass_exact_m"] == pytest.approx(r["removal_rate_m_s"] * r["mean_dwell_time_s"], rel=1e-9)


def test_draws_follow_the_spec_over_many_seeds(tmp_path, run_cli):
    lbf = 4.4482216152605
    ks, fs = [], []
    for seed in range(5):
        spec = _write(tmp_path, MODEL_SPEC.format(samples=40, seed=seed), f"s{seed}.toml")
        code, out, err = run_cli("sweep", spec, "--out", tmp_path / f"o{seed}", "--scheduler", "serial", "--json")
        assert code == 0, err
        res = json.loads(out)
        assert (res["cases"], res["failed"], res["scheduler"]) == (40, 0, "serial")
        rows = _rows(tmp_path / f"o{seed}")
        assert [r["case"] for r in rows] == list(range(40))
        _check_preston(rows)
        ks += [r["material.k_p"] for r in rows]
        fs += [r["force"] for r in rows]
    fs, ks = np.array(fs), np.array(ks)
    assert fs.min() >= 2 * lbf and fs.max() <= 6 * lbf  # uniform between the units' SI values
    # 200 normal draws: the mean within 4 standard errors, the spread within 20 %
    assert abs(ks.mean() - K_P) < 4 * SIGMA / math.sqrt(ks.size)
    assert ks.std() == pytest.approx(SIGMA, rel=0.2)
    assert _rows(tmp_path / "o0") != _rows(tmp_path / "o1")  # another seed, other cases


def test_local_cluster_rows_equal_serial_rows(tmp_path, run_cli):
    spec = _write(tmp_path, MODEL_SPEC.format(samples=16, seed=7))
    code, out, err = run_cli("sweep", spec, "--out", tmp_path / "serial", "--scheduler", "serial", "--json")
    assert code == 0, err
    code, out, err = run_cli("sweep", spec, "--out", tmp_path / "local", "--workers", "2", "--json")
    assert code == 0, err
    res = json.loads(out)
    assert (res["cases"], res["failed"], res["scheduler"], res["workers"]) == (16, 0, "local", 2)
    local = _rows(tmp_path / "local")
    _check_preston(local)
    assert _same(local, _rows(tmp_path / "serial"))


def test_resume_skips_finished_cases(tmp_path, run_cli):
    spec = _write(tmp_path, MODEL_SPEC.format(samples=6, seed=1))
    out_dir = tmp_path / "study"
    assert run_cli("sweep", spec, "--out", out_dir, "--scheduler", "serial", "--json")[0] == 0
    first = _rows(out_dir)
    files = sorted((out_dir / "cases").glob("*.json"))
    assert len(files) == 6
    stamps = {f.name: f.stat().st_mtime_ns for f in files}
    for f in files[2:4]:  # as if the study had stopped before these two
        f.unlink()
    (out_dir / "results.parquet").unlink()
    time.sleep(0.01)
    code, out, err = run_cli("sweep", spec, "--out", out_dir, "--scheduler", "serial", "--json")
    assert code == 0, err
    assert json.loads(out)["cases"] == 6
    after = {f.name: f.stat().st_mtime_ns for f in (out_dir / "cases").glob("*.json")}
    assert [n for n in sorted(after) if after[n] != stamps[n]] == [files[2].name, files[3].name]
    assert _same(_rows(out_dir), first)


def test_failing_case_is_recorded_and_the_study_goes_on(tmp_path, run_cli):
    spec = _write(tmp_path, """
[sweep]
command = "model"
samples = 30
seed = 4
[fixed]
force = "20N"
[vary]
"material.k_p" = { normal = [1e-9, 1e-9] }
""")
    code, out, err = run_cli("sweep", spec, "--out", tmp_path / "o", "--scheduler", "serial", "--json")
    assert code == 0, err
    rows = _rows(tmp_path / "o")
    bad = [r for r in rows if r["material.k_p"] <= 0]
    assert 0 < len(bad) < len(rows)  # a normal of mean = sigma draws ~16 % negatives
    assert json.loads(out)["failed"] == len(bad)
    for r in rows:
        if r["material.k_p"] <= 0:
            assert r["status"] == "error" and "material.k_p" in r["error"] and "positive" in r["error"]
            assert "\n" not in r["error"]
        else:
            assert r["status"] == "ok" and r["error"] == ""
            assert r["depth_per_pass_exact_m"] > 0


@pytest.mark.parametrize("body, names", [
    ('[sweep]\ncommand = "modle"\n[vary]\nforce = { values = ["1N"] }', "sweep.command"),
    ('[sweep]\ncommand = "model"\n[vary]\nforse = { values = ["1N"] }', "--forse"),
    ('[sweep]\ncommand = "model"\nsamples = 4\n[vary]\nforce = { uniform = ["10N", "10N"] }', "force: uniform: empty"),
    ('[sweep]\ncommand = "model"\nsamples = 4\n[vary]\nforce = { uniform = ["1m", "10N"] }', "force"),
    ('[sweep]\ncommand = "model"\n[vary]\n"material.k_q" = { values = [1e-9] }', "material.k_q"),
    ('[sweep]\ncommand = "model"\n[fixed]\n"plant.stiffness" = "5um"\n[vary]\nforce = { values = ["1N"] }',
     "plant.stiffness"),
    ('[sweep]\ncommand = "model"\n[vary]\nforce = { uniform = ["1N", "2N"] }', "samples"),
    ('[sweep]\ncommand = "model"\nsmaples = 3\n[vary]\nforce = { values = ["1N"] }', "sweep.smaples"),
    ('[sweep]\ncommand = "simulate target"\n[fixed]\nmode = "best"\n[vary]\ngrid = { values = ["4mm"] }', "mode"),
])
def test_bad_spec_exits_2_naming_the_key_and_writes_nothing(tmp_path, run_cli, body, names):
    spec = _write(tmp_path, body)
    code, out, err = run_cli("sweep", spec, "--out", tmp_path / "o", "--scheduler", "serial")
    assert code == 2
    assert err.count("\n") == 1 and names in err and str(spec) in err and "Traceback" not in err
    assert not (tmp_path / "o").exists()


def test_another_study_in_the_folder_is_refused(tmp_path, run_cli):
    a = _write(tmp_path, MODEL_SPEC.format(samples=2, seed=1), "a.toml")
    b = _write(tmp_path, MODEL_SPEC.format(samples=2, seed=2), "b.toml")
    assert run_cli("sweep", a, "--out", tmp_path / "o", "--scheduler", "serial")[0] == 0
    before = (tmp_path / "o" / "results.parquet").read_bytes()
    code, out, err = run_cli("sweep", b, "--out", tmp_path / "o", "--scheduler", "serial")
    assert code == 2 and "--out" in err and "another study" in err
    assert (tmp_path / "o" / "results.parquet").read_bytes() == before


def test_no_scheduler_answering_exits_1(tmp_path, run_cli):
    spec = _write(tmp_path, MODEL_SPEC.format(samples=2, seed=1))
    code, out, err = run_cli("sweep", spec, "--out", tmp_path / "o", "--scheduler", f"tcp://127.0.0.1:{_free_port()}")
    assert code == 1 and "--scheduler" in err and err.count("\n") == 1


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _dask(*args, log: Path) -> subprocess.Popen:
    exe = Path(sys.executable).with_name("dask")
    return subprocess.Popen([str(exe), *args], stdout=log.open("wb"), stderr=subprocess.STDOUT,
                            start_new_session=True)


def test_separate_dask_processes_and_a_worker_killed_mid_study(tmp_path, run_cli):
    """A `dask scheduler` and two `dask worker` processes on loopback; one worker dies mid-study."""
    spec = _write(tmp_path, STROKE_SPEC)
    port = _free_port()
    addr = f"tcp://127.0.0.1:{port}"
    procs = [_dask("scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard",
                   log=tmp_path / "scheduler.log")]
    try:
        for i in range(2):  # no nanny: a killed worker stays dead
            procs.append(_dask("worker", addr, "--nthreads", "1", "--no-nanny", "--no-dashboard",
                               log=tmp_path / f"worker{i}.log"))
        out_dir = tmp_path / "dist"
        study = subprocess.Popen([sys.executable, "-m", "robosand.cli", "sweep", str(spec), "--out", str(out_dir),
                                  "--scheduler", addr, "--workers", "2", "--json"],
                                 stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and len(list((out_dir / "cases").glob("*.json"))) < 2:
            assert study.poll() is None, study.communicate()
            time.sleep(0.05)
        at_kill = len(list((out_dir / "cases").glob("*.json")))
        os.kill(procs[1].pid, signal.SIGKILL)
        out, err = study.communicate(timeout=120)
        assert study.returncode == 0, err.decode()
        res = json.loads(out)
        assert 2 <= at_kill < 12
        assert (res["cases"], res["failed"], res["workers"], res["scheduler"]) == (12, 0, 2, addr)
    finally:
        for p in procs:
            if p.poll() is None:
                p.terminate()
        for p in procs:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
    rows = _rows(out_dir)
    assert [r["case"] for r in rows] == list(range(12)) and all(r["status"] == "ok" for r in rows)
    # constant MRR: the same depth every pass, so the mean depth grows in proportion to the periods
    per_period = np.array([r["metrics.mean_depth_m"] / r["periods"] for r in rows])
    assert per_period.std() / per_period.mean() < 0.01
    code, _, err = run_cli("sweep", spec, "--out", tmp_path / "serial", "--scheduler", "serial")
    assert code == 0, err
    assert _same(rows, _rows(tmp_path / "serial"))


def test_maps_in_zarr_and_the_report(tmp_path, run_cli):
    import zarr

    spec = _write(tmp_path, """
[sweep]
command = "simulate target"
[fixed]
scenario = "stroke"
ideal = true
grid = "4mm"
[vary]
mode = { values = ["constant-force", "constant-mrr"] }
"material.k_p" = { values = [1.362e-9, 1.5883e-9] }
""")
    code, out, err = run_cli("sweep", spec, "--out", tmp_path / "o", "--scheduler", "serial", "--save-maps", "--json")
    assert code == 0, err
    rows = _rows(tmp_path / "o")
    assert [(r["mode"], r["material.k_p"]) for r in rows] == [
        ("constant-force", 1.362e-9), ("constant-force", 1.5883e-9), ("constant-mrr", 1.362e-9),
        ("constant-mrr", 1.5883e-9)]
    g = zarr.open_group(str(tmp_path / "o" / "maps.zarr"), mode="r")
    depth = {}
    for r in rows:
        c = g[f"case_{r['case']:06d}"]
        d, t = c["depth"][:], c["target"][:]
        assert r["metrics.residual_max_m"] == pytest.approx(float((t - d)[t > 0].max()), rel=1e-9)
        depth[r["case"]] = d
    # material.k_p is the stack's belief; the twin removes with its own k_p (1.362e-9). The laws' forces scale
    # with 1/k_p (Eq. 3.19 inverts Eq. 3.16), so the map scales with 1.362e-9 / k_p, but for the force's first
    # ramp: from 0 at the configured rate r to a force F. Against a step to F the ramp misses at most F^2 / (2 r)
    # of force x time, and a cell under the pad loses at most k_p p |v_rel| of depth per second, p = F / (pi R^2)
    # (Eq. 3.16), |v_rel| <= omega e + v (the pad's orbit at the free orbit speed plus the stroke's peak speed).
    # Either map (the first scaled) misses at most that; they differ by at most the larger. The twin's rpm
    # curve (a square term the stack's line does not contain) adds: the orbit speed at the two k_p's forces
    # differs by at most curv (F^2 - (F k_a / k_b)^2) / rpm, F up to the max force.
    from robosand.config import Config

    cfg = Config()
    v_rel = cfg.sander.orbit_speed * cfg.sander.eccentricity + cfg.stroke.peak_speed
    twin_k_p = cfg.twin.material.k_p
    ts, F = cfg.twin.sander, cfg.safety.max_force
    rel = ts.rpm_curvature * F ** 2 * (1 - (1.362 / 1.5883) ** 2) / (
        ts.free_rpm - ts.rpm_drop_per_n * F - ts.rpm_curvature * F ** 2)
    for a, b in ((0, 1), (2, 3)):
        scale = rows[a]["material.k_p"] / rows[b]["material.k_p"]
        missed = [twin_k_p * v_rel / (math.pi * R_PAD**2) * rows[i]["metrics.max_force_n"] ** 2
                  / (2 * cfg.target.force_rate) for i in (a, b)]
        assert rows[a]["metrics.max_force_n"] * K_P == pytest.approx(rows[b]["metrics.max_force_n"] * 1.5883e-9,
                                                                      rel=1e-3)  # F ~ 1/k_p
        assert np.max(np.abs(depth[b] - depth[a] * scale)) <= max(missed[0] * scale, missed[1]) + rel * np.max(depth[b])
    thr = 1e-6
    code, out, err = run_cli("sweep", "report", tmp_path / "o", "--out", tmp_path / "rep", "--threshold", "1um",
                             "--json")
    assert code == 0, err
    res = json.loads(out)
    assert set(res["modes"]) == {"constant-force", "constant-mrr"}
    for m, s in res["modes"].items():
        over = [r["metrics.oversand_max_m"] for r in rows if r["mode"] == m]
        assert s["cases"] == 2
        assert s["p_oversand_above_threshold"] == np.mean(np.array(over) > thr)
        assert s["oversand_max_m"]["max"] == max(over)
    html = (tmp_path / "rep" / "sweep_report.html").read_text()
    assert html.count("<img") == 3 and (tmp_path / "rep" / "sweep_oversand_max_m.png").exists()
    code, out, err = run_cli("sweep", "report", tmp_path / "nothing", "--out", tmp_path / "rep2")
    assert code == 2 and "results.parquet" in err and not (tmp_path / "rep2").exists()
