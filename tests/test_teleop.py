"""The operator loop (thesis Fig. 2.1) on the twin: tracking, faults, limits, logs."""

import json
import math
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from robosand.config import Config
from robosand.app.session import build_twin_run

FAULT_KINDS = ["ft-dropout", "ft-nan", "ft-spike", "ft-stuck", "rpm-pin", "input-disconnect", "loop-stall", "ik-fail",
               "workspace", "estop"]


def run_twin(mode="constant-mrr", duration=None, rate=100.0, faults=(), cfg=None, **kw):
    run = build_twin_run(cfg or Config(), mode=mode, rate=rate, faults=faults, **kw)
    if duration is None:
        duration = run.script.t_end + 0.5
    return run, run.loop.run(duration, realtime=False)


def test_constant_mrr_stroke_tracks_force_within_1n():
    run, s = run_twin("constant-mrr")
    assert s["sanding_s"] > 6.0  # one period of the stroke, T = 2 pi 0.2 / 0.18 = 6.98 s, in contact
    assert s["force_tracking_rmse_n"] <= 1.0  # target: 1 N, measured vs reference while sanding
    assert s["faults"] == [] and s["final_state"] == "idle"
    r = run.loop.record.arrays()
    # the stroke swept x = -A .. A on the part (thesis 6.2)
    assert r["x"].min() == pytest.approx(-0.2, abs=2e-3) and r["x"].max() == pytest.approx(0.2, abs=2e-3)
    # the peak force is the MRR law's at the stroke's peak speed (Eq. 3.19 x area at the rpm model's
    # orbit speed, 5 um per pass), tracked within 1 N
    from robosand.control import MrrLaw
    from robosand.rpm import RpmModel

    cfg, sd = Config(), Config().sander
    law = MrrLaw(RpmModel(cfg.twin.sander.free_rpm, -cfg.twin.sander.rpm_drop_per_n), cfg.material.k_p, sd.pad_radius, sd.eccentricity, cfg.safety.max_force)
    assert s["max_force_n"] == pytest.approx(law(cfg.stroke.depth, cfg.stroke.peak_speed), abs=1.0)


def test_the_thesis_controller_alone_tracks_worse_than_with_rate_feedforward():
    _, s_thesis = run_twin("constant-mrr", rate_feedforward=False)
    _, s_ff = run_twin("constant-mrr", rate_feedforward=True)
    assert s_ff["force_tracking_rmse_n"] < 0.6 * s_thesis["force_tracking_rmse_n"]


def test_constant_mrr_removal_is_even_in_the_interior():
    """Eq. 3.19 in the live loop: the twin's map is flat where the pad crossed its whole diameter."""
    cfg = Config()
    run, _ = run_twin("constant-mrr", cfg=cfg)
    g, d = run.backend.grid, run.backend.removal.depth
    j = int(np.argmin(np.abs(g.y)))
    inner = np.abs(g.x) <= 0.2 - cfg.sander.pad_radius - 0.01
    line = d[j, inner]
    assert line.std() / line.mean() < 0.05
    # two passes of 5 um per pass, on y = 0 the chord is 4/pi of the band's mean (Eq. 3.15)
    assert line.mean() == pytest.approx(2 * 5e-6 * 4 / math.pi, rel=0.08)
    runf, _ = run_twin("constant-force", cfg=cfg)
    df = runf.backend.removal.depth[j]
    assert df.max() / df[inner].mean() > 1.3  # constant force: deeper at the stroke ends (7.1)


@pytest.mark.parametrize("kind", FAULT_KINDS)
def test_each_fault_is_detected_and_retracts_within_20ms(kind):
    spec = f"{kind}@4.5:0.05" if kind == "loop-stall" else f"{kind}@4.5:0.3"
    run, s = run_twin("constant-mrr", duration=5.2, faults=[spec])
    ev = [f for f in s["faults"] if f["kind"] == kind]
    assert ev, s["faults"]
    assert ev[0]["detected_after_ms"] <= 20.0 + 1e-6
    assert ev[0]["action"] in ("retract", "stop")
    r = run.loop.record.arrays()
    # within 2 ticks of the detection the push depth is the retract (hover) command, along the normal
    k = int(np.searchsorted(r["t"], ev[0]["t_s"] - 1e-9))
    assert np.all(r["d"][k:k + 3] <= -run.loop.s.hover_gap + 1e-12) or kind == "loop-stall"
    assert s["final_state"] in ("idle", "retract", "stopped")


@pytest.mark.parametrize("rate", [500.0, 1000.0])
@pytest.mark.parametrize("kind", ["ft-dropout", "rpm-pin", "ft-nan"])
def test_faults_at_higher_rates(rate, kind):
    _, s = run_twin("constant-mrr", duration=4.7, rate=rate, faults=[f"{kind}@4.5:0.1"])
    ev = [f for f in s["faults"] if f["kind"] == kind]
    assert ev and ev[0]["detected_after_ms"] <= 20.0


def test_force_reference_is_clamped_and_joints_stay_finite_and_in_limits():
    cfg = Config().replace("safety", max_force=15.0)
    run, s = run_twin("constant-mrr", cfg=cfg)
    r = run.loop.record.arrays()
    assert r["f_ref"].max() <= 15.0 + 1e-9
    q = run.backend.q
    rob = run.loop.robot.robot
    assert np.all(np.isfinite(q)) and np.all(q >= rob.lower - 1e-12) and np.all(q <= rob.upper + 1e-12)


def test_csv_script_input(tmp_path):
    p = tmp_path / "in.csv"
    rows = ["t_s,stick_x,stick_y,trigger,buttons", "0,0,0,0,", "0.5,0.5,0,0.5,", "2.5,-0.5,0,0.5,", "4.5,0,0,0,"]
    p.write_text("\n".join(rows) + "\n")
    run, s = run_twin("constant-force", duration=5.0, input_spec=f"script:{p}")
    assert s["sanding_s"] > 3.0
    # a constant-force trigger of 0.5 is half the config's full-trigger force
    r = run.loop.record.arrays()
    sand = r["state"] == "sanding"
    assert np.median(r["f_ref"][sand]) == pytest.approx(0.5 * Config().teleop.trigger_force)


@pytest.mark.parametrize("body,needle", [
    ("t_s,stick_x\n0,0\n", "missing column 'stick_y'"),
    ("t_s,stick_x,stick_y,trigger,buttons\n0,2,0,0,\n", "row 2, column 'stick_x'"),
    ("t_s,stick_x,stick_y,trigger,buttons\n0,0,0,0,\n0,0,0,0,\n", "row 3, column 't_s'"),
    ("t_s,stick_x,stick_y,trigger,buttons\n0,0,0,0,jump\n", "unknown button"),
    ("", "empty input script"),
])
def test_bad_scripts_one_line_exit_2(run_cli, tmp_path, body, needle):
    p = tmp_path / "in.csv"
    p.write_text(body)
    code, out, err = run_cli("teleop", "--fast", "--input", f"script:{p}", "--json")
    assert code == 2 and needle in err and len(err.strip().splitlines()) == 1


def test_cli_json_keys_and_log(run_cli, tmp_path):
    log = tmp_path / "run.mcap"
    code, out, err = run_cli("teleop", "--backend", "twin", "--input", "script:stroke", "--mode", "constant-mrr",
                             "--fast", "--duration", "5", "--log", log, "--json")
    assert code == 0, err
    d = json.loads(out)
    for k in ("ticks", "rate_hz", "duration_s", "tick_compute_p99_ms", "period_jitter_p99_ms",
              "force_tracking_rmse_n", "max_force_n", "faults", "final_state"):
        assert k in d
    # 5 s at 100 Hz, then the run ends off the part: a retract until the measured force is below the
    # contact force (the twin unloads within ~20 ms: 1-3 ticks), never ending sanding
    assert 500 < d["ticks"] <= 503 and d["final_state"] == "idle" and d["final_force_n"] < 2.0
    from robosand.runtime.runlog import read_run

    run = read_run(log)
    assert run.force.t.size == d["ticks"] and len(run.depth) >= 5
    # the logged scan is the flat panel's (2.2.1, table removed): its points on one plane within the LIDAR's range
    # noise, its normals within 2 degrees of the plane's
    cfg = Config()
    z, nz = run.scan.points[:, 2], run.scan.normals[:, 2]
    assert z.size > 10_000 and np.std(z) < 2 * cfg.scan.range_noise
    assert np.mean(nz > np.cos(np.radians(2))) > 0.99


def test_bad_fault_spec_writes_nothing(run_cli, tmp_path):
    log = tmp_path / "run.mcap"
    log.write_bytes(b"precious")
    code, _, err = run_cli("teleop", "--fast", "--fault", "ft-melt@3", "--log", log)
    assert code == 2 and "--fault" in err
    assert log.read_bytes() == b"precious"


def test_kill_9_during_a_run_leaves_a_readable_log(tmp_path):
    log = tmp_path / "run.mcap"
    partial = tmp_path / "run.partial.mcap"  # the log's name until a clean close
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen([sys.executable, "-m", "robosand.cli", "teleop", "--duration", "30", "--log", str(log)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
    try:
        deadline = time.time() + 60
        while time.time() < deadline and (not partial.exists() or partial.stat().st_size < 20000):
            time.sleep(0.1)
        time.sleep(2.0)
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
    from robosand.runtime.runlog import read_run

    deadline = time.time() + 20  # the writer process sees the loop gone and finishes the file
    while time.time() < deadline and read_run(partial, warn=False).truncated:
        time.sleep(0.1)
    run = read_run(partial, warn=False)
    assert run.force.t.size > 100  # real time at 100 Hz: seconds of data survived
    assert not run.truncated and not log.exists()


@pytest.fixture(scope="module")
def commissioned(commissioned_twin):
    """The default twin commissioned (seed 0; ``robosand commission --backend twin --seed 0``, shared with
    tests/test_bumps.py): the map-aware runs plan on the cell's profile, as a user runs them. Its arm tilts the pad
    by its deflection (6.3), which only the profile's normalization offsets cancel: on the thesis's values (no
    offsets) the pad sands up to 2.3 degrees off square and the law's estimate, a square pad's, misplaces the removal."""
    from robosand.profile import load_profile

    out = commissioned_twin(None, seed=0) / "cell"
    return out, load_profile(out)


def test_map_aware_mode_runs_and_stops_at_the_target(commissioned):
    run, s = run_twin("map-aware", target_depth=4e-6, stroke_periods=2, know=commissioned[1])
    d = run.backend.removal.depth
    assert s["sanding_s"] > 1.0
    # it hovers where the target is reached: over-sand within the law's tolerance plus the 2 um the
    # offline tests allow a force loop with dynamics (tests/test_target.py)
    assert (d - run.map_law.target.depth).max() <= Config().target.tolerance + 2e-6
    assert d.max() > 0.5 * 4e-6  # and it did sand toward the target
    # the reference that ran ahead during the approach restarts from the force at first contact (3.1 N without)
    assert s["force_tracking_rmse_n"] <= 1.0


def test_cli_map_aware_reports_the_target_and_the_optimum_on_its_path(run_cli, commissioned):
    import json

    code, out, err = run_cli("teleop", "--mode", "map-aware", "--target", "4um", "--periods", "1", "--fast",
                             "--optimum", "--json", "--profile", commissioned[0])
    assert code == 0, err
    m = json.loads(out)["target"]
    assert {"rms_error_m", "residual_max_m", "oversand_max_m", "max_force_n", "optimum_rms_error_m"} <= set(m)
    # nothing does better than the optimum on the same path; the stroke's rim stays under-sanded (7.1)
    assert m["rms_over_optimum"] >= 0.98
    assert 0.5 * 4e-6 <= m["residual_max_m"] <= 4e-6 + 1e-12


def test_map_aware_raster_on_a_bump_in_the_live_loop(commissioned):
    """Beyond the thesis: the live loop sands a 50 um Bondo bump toward its target (targets: <= 1/10 of
    constant force's RMS error over the swept region, constant force is ~30 um here, offline; and <= 2x
    the non-causal optimum on the path the run took)."""
    from robosand.depthmap.scenarios import bump_scenario
    from robosand.depthmap.runs import run_mode

    from robosand.app.session import run_target_metrics

    # on the commissioned cell's profile (on the thesis's defaults, 5946 rpm whatever the force and K_I = 15,
    # the same run on a rigid arm measures 2.24x the optimum). The arm is rigid here on purpose: the optimum,
    # the yardstick, plans with a square pad, and the loop commands the profile's offsets at the reference
    # force (6.3: "at any desired force"), so where the true force lags it the tilting arm's pad stands off
    # square by slope x lag and the ratio measures that too (1.99x on the tilting default twin, seed 0)
    cfg = Config().replace("twin.normalization", tilts=False)
    run, s = run_twin("map-aware", input_spec="script:raster", bump=(50e-6, 0.06, 0.0, 0.0), know=commissioned[1],
                      cfg=cfg)
    m = run_target_metrics(run, cfg, optimum=True)
    # the law's forecast is the operator's plan with its time on the lanes (as simulate target's): 3 sigma around
    # the bump, the configured lanes and speed, and 2 coverages (the job estimate: the 50 um peak needs 1.64 at
    # 35 N on this profile; the live raster keeps the capacity's count, docs/target.md "Bumps"); the field is read
    # along the lanes only
    tg = cfg.target
    assert run.map_law.choice.forecast.lanes == {"center": (0.0, 0.0), "half": pytest.approx(3 * 0.06),
                                                 "lane": tg.lane, "speed": tg.raster_speed, "coverages": 2,
                                                 "moves": True}  # and its moves between coverages (a flat part)
    T = run.map_law.target.depth
    d = run.backend.removal.depth
    g = run.backend.grid
    X, Y = np.meshgrid(g.x, g.y)
    reach = 3 * 0.06 + cfg.sander.pad_radius
    swept = (np.abs(X) <= reach) & (np.abs(Y) <= reach)  # the raster's square and a pad radius around it
    rms = float(np.sqrt(np.mean((d - T)[swept] ** 2)))
    assert m["rms_error_m"] == pytest.approx(rms, rel=0.1)  # the metrics count over what the pad swept
    assert m["residual_max_m"] == pytest.approx(float((T - d)[swept].max()), rel=1e-9)
    cf = run_mode(cfg.replace("target", segment=0.1), bump_scenario(cfg, dx=4e-3), "constant-force", ideal=False)
    assert s["max_force_n"] <= cfg.safety.max_force + 1.0
    assert m["rms_error_m"] <= cf.metrics["rms_error_m"] / 10
    assert m["rms_over_optimum"] <= 2.0
    # the law's own map is the twin's (measured force against true force): it books every engaged tick,
    # also those the supervisor still calls approach because the law asks for little force there
    # (0.43 um when approach went unbooked), at the profile's k_p: off the twin's by the calibration error, and
    # up to the twin's rpm curve, which the law's line (5.2) does not contain: removal scales with the orbit
    # speed, so the maps differ by at most the square term's share of it at the run's largest force
    cal = abs(run.knowledge.k_p / cfg.twin.material.k_p - 1.0)
    ts, fm = cfg.twin.sander, s["max_force_n"]
    rel = ts.rpm_curvature * fm ** 2 / (ts.free_rpm - ts.rpm_drop_per_n * fm - ts.rpm_curvature * fm ** 2)
    assert float(np.abs(run.map_law.depth - d).max()) <= 0.25e-6 + (cal + rel) * float(d.max())


def test_operator_buttons_switch_mode_and_stop_the_run(tmp_path):
    """X / Y pick the force law on the fly; Back ends the run after a retract (2.2.2: the Xbox controller)."""
    p = tmp_path / "in.csv"
    rows = ["t_s,stick_x,stick_y,trigger,buttons", "0,0,0,0,", "0.5,0.5,0,0.5,", "1.5,0.5,0,0.5,x",
            "1.6,-0.5,0,0.5,", "2.8,-0.5,0,0.5,y", "2.9,0.5,0,0.5,", "4.0,0,0,0.5,back", "4.1,0,0,0.5,"]
    p.write_text("\n".join(rows) + "\n")
    run, s = run_twin("constant-mrr", duration=10.0, input_spec=f"script:{p}")
    assert [m["mode"] for m in s["mode_changes"]] == ["constant-force", "constant-mrr"]
    r = run.loop.record.arrays()
    assert r["t"][-1] < 5.0  # ended after Back, well before the 10 s asked for
    assert s["final_state"] == "idle"
    k = (r["t"] > 1.8) & (r["t"] < 2.7) & (r["state"] == "sanding")
    assert np.allclose(r["f_ref"][k], 0.5 * Config().teleop.trigger_force)  # constant force in between


def test_loop_record_grows_and_keeps_every_tick():
    """The record is columns of numbers (about 90 bytes a tick), not lists of Python floats."""
    from robosand.runtime.loop import LoopRecord

    rec = LoopRecord(capacity=16)
    for i in range(1000):
        rec.append(0.01 * i, i, -i, 1.0, 2.0, math.nan, 600.0, 1e-3, "sanding" if i % 2 else "idle", 1e-4, 0.01)
    a = rec.arrays()
    assert len(rec) == 1000 and a["t"].size == 1000 and a["t"][-1] == pytest.approx(9.99)
    assert a["x"][999] == 999 and a["y"][999] == -999 and np.isnan(a["f_true"]).all()
    assert list(a["state"][:3]) == ["idle", "sanding", "idle"] and (a["state"] == "sanding").sum() == 500
    assert rec._buf.nbytes + rec._state.nbytes <= 1024 * 100  # 1024 rows of 10 float64 and a byte
