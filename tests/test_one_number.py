"""One run, one number: `teleop`'s summary and `analyze` on its log give the same force tracking RMSE
and removed depth, and both equal what this test computes itself from the log (read with the `mcap`
library, not robosand's reader) and from the faults it injected.

The rule (robosand.runtime.numbers): force tracking over the ticks the supervisor logged as
"sanding"; removal over the ticks the pad pressed (approach, sanding, retract); both without the
span an F/T, rpm or loop-timing fault spoiled, from its first spoiled tick (here: the first tick at
or after the injected start; for a loop stall the tick before it, which holds over the stall) to the
end of the retract it caused (the next idle or stopped tick after the supervisor reported it).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from robosand.config import RPM, Config
from robosand.model import mean_velocity

from odd_twin import K_P as K_P_ODD, odd_toml

SENSOR = ("ft-dropout", "ft-nan", "ft-spike", "ft-stuck", "rpm-pin", "loop-stall")

# mode, loop rate (Hz), injected faults, seed, the odd twin (stiffness x1.5, moved poles, k_p 2.05e-9)
CASES = [
    ("constant-mrr", 100, (), 0, False),
    ("constant-mrr", 100, (), 1, True),
    ("constant-force", 500, (), 2, False),
    ("constant-mrr", 100, ("ft-spike@6:0.2",), 3, False),
    ("constant-force", 250, ("ft-stuck@5:0.5",), 4, True),
    ("constant-mrr", 100, ("rpm-pin@5.5:0.3",), 5, False),
    ("constant-force", 100, ("loop-stall@6:0.2",), 6, False),
    ("constant-mrr", 200, ("ft-nan@4.5:0.1",), 7, True),
    ("constant-mrr", 100, ("input-disconnect@6:0.1",), 8, False),
    ("map-aware", 100, ("ft-spike@7:0.1",), 10, False),
]


def _read_log(path):
    """The log's per-tick numbers, with the mcap library alone."""
    from mcap.reader import make_reader

    topics = {"/sander/force": {}, "/sander/rpm": {}, "/sander/pose": {}, "/safety/state": {}}
    with open(path, "rb") as fh:
        for _, ch, msg in make_reader(fh).iter_messages(topics=list(topics)):
            topics[ch.topic][msg.log_time] = json.loads(msg.data)
    ns = sorted(topics["/sander/force"])
    nan = float("nan")

    def num(v):
        return nan if v is None else float(v)

    out = {"t": np.array(ns, dtype=float) * 1e-9}
    out["ref"] = np.array([num(topics["/sander/force"][k]["reference_n"]) for k in ns])
    out["meas"] = np.array([num(topics["/sander/force"][k]["measured_n"]) for k in ns])
    out["rpm"] = np.array([num(topics["/sander/rpm"][k]["rpm"]) for k in ns])
    out["xy"] = np.array([[topics["/sander/pose"][k]["pose"]["position"][c] for c in "xy"] for k in ns], dtype=float)
    out["state"] = np.array([topics["/safety/state"][k]["state"] for k in ns])
    out["faults"] = [topics["/safety/state"][k]["faults"] for k in ns]
    return out


def _excluded(log, injected):
    """The ticks each injected sensor fault spoiled: its first tick to the end of its retract."""
    t, n = log["t"], log["t"].size
    bad = np.zeros(n, bool)
    seconds = 0.0
    for spec in injected:
        kind, start = spec.split("@")[0], float(spec.split("@")[1].split(":")[0])
        if kind not in SENSOR:
            continue
        first = int(np.searchsorted(t, start - 1e-9))
        if kind == "loop-stall":
            first -= 1  # the tick before the stall holds over it
        seen = next(i for i in range(n) if kind in log["faults"][i])
        end = next((i for i in range(seen + 1, n) if log["state"][i] in ("idle", "stopped")), n)
        bad[first:end] = True
        seconds += t[min(end, n - 1)] - t[first]
    return bad, seconds


def _run(tmp_path, run_cli, mode, rate, faults, seed, odd, rigid=False):
    log = tmp_path / "run.mcap"
    args = ["teleop", "--fast", "--mode", mode, "--rate", str(rate), "--seed", str(seed), "--log", log, "--json"]
    if mode == "map-aware":
        args += ["--target", "4um"]
    for f in faults:
        args += ["--fault", f]
    if odd:  # only [twin.*] differs: the stack's configuration (k_p, R, E, rpm cleaning) stays the default
        toml = tmp_path / "odd.toml"
        toml.write_text(odd_toml())
        args += ["--config", toml]
    elif rigid:  # the default twin with a rigid arm: its pad stays square, as the prediction's does
        toml = tmp_path / "rigid.toml"
        toml.write_text("[twin.normalization]\ntilts = false\n")
        args += ["--config", toml]
    code, out, err = run_cli(*args)
    assert code == 0, err
    tele = json.loads(out)
    code, out, err = run_cli("analyze", log, "--json", *(["--config", tmp_path / "odd.toml"] if odd else []))
    assert code == 0, err
    return tele, json.loads(out), _read_log(log)


@pytest.mark.parametrize("mode,rate,faults,seed,odd", CASES)
def test_teleop_and_analyze_report_one_number(tmp_path, run_cli, mode, rate, faults, seed, odd):
    tele, ana, log = _run(tmp_path, run_cli, mode, rate, faults, seed, odd)
    cfg = Config()
    bad, seconds = _excluded(log, faults)
    # the same numbers from the summary and from the log
    assert ana["force_tracking_rmse_n"] == pytest.approx(tele["force_tracking_rmse_n"], rel=1e-9)
    for k in ("max_depth_m", "volume_m3"):
        assert ana["removal"][k] == pytest.approx(tele["removal"][k], rel=1e-9)
    assert ana["excluded"]["seconds"] == pytest.approx(tele["excluded"]["seconds"], rel=1e-9, abs=1e-12)
    # ... equal to this test's own computation from the log's samples
    sanding = (log["state"] == "sanding") & np.isfinite(log["ref"]) & np.isfinite(log["meas"]) & ~bad
    e = log["meas"][sanding] - log["ref"][sanding]
    assert sanding.sum() >= 0.5 * rate  # every case sands for a while before its fault
    assert tele["force_tracking_rmse_n"] == pytest.approx(math.sqrt(np.mean(e ** 2)), rel=1e-9)
    assert tele["excluded"]["seconds"] == pytest.approx(seconds, rel=1e-9, abs=1e-12)
    assert set(tele["excluded"]["faults"]) == {f.split("@")[0] for f in faults if f.split("@")[0] in SENSOR}
    # removal: the volume is sum(k_p f v dt) over the pressing ticks outside the spans (Eqs. 3.1, 3.8;
    # the removal map conserves it), with the orbit speed cleaned as thesis 4.3 does
    from robosand.calibration.estimator import clean_rpm

    f = log["meas"]
    press = np.isin(log["state"], ("approach", "sanding", "retract")) & np.isfinite(f) & (f > 0) & ~bad
    tr = cfg.trials
    omega = clean_rpm(np.where(np.isfinite(log["rpm"]), log["rpm"], tr.rpm_pinned), tr.rpm_median_window,
                      tr.rpm_pinned) * RPM
    dt = np.diff(log["t"])
    v_l = np.hypot(*np.diff(log["xy"], axis=0).T) / dt
    v = mean_velocity(omega[:-1], v_l, cfg.sander.eccentricity)
    k_p = cfg.material.k_p  # the stack's (no profile): what teleop planned and its log records
    vol = float(np.sum(np.where(press[:-1], k_p * f[:-1] * v * dt, 0.0)))
    assert tele["removal"]["volume_m3"] == pytest.approx(vol, rel=1e-6)
    assert tele["removal"]["k_p"] == k_p and ana["removal"]["k_p_source"] == "the run log's metadata"
    # and what the twin removed: k_p_twin / k_p_stack times the prediction (its rpm is measured), within the
    # little the excluded spans leave out (measured over 18 runs, seeds 20-48: within 0.12 % without a
    # sensor fault, 0.4-1.3 % with one, whose 0.02-0.3 s retract the prediction does not book)
    k_twin = K_P_ODD if odd else cfg.twin.material.k_p
    ratio = tele["twin_removal"]["volume_m3"] / tele["removal"]["volume_m3"]
    assert ratio == pytest.approx(k_twin / k_p, rel=0.03 if bad.any() else 0.005)


def test_a_spike_is_excluded_not_booked(tmp_path, run_cli):
    """The case that made two numbers: with an injected ft-spike the spiked force (beyond the abort force)
    is not booked as removal; the prediction stays with the twin's depth. The prediction is a square pad's
    (Eqs. 3.1, 3.8 through the removal map), so the twin's arm is rigid here on purpose: on the thesis's
    values (no profile, no normalization offsets) the tilting arm sands off square and its deepest cell is
    not a square pad's (tests/test_twin_tilt.py); the volumes, which the tilt leaves alone (W.2), are checked
    on the tilting twin above."""
    tele, ana, log = _run(tmp_path, run_cli, "constant-mrr", 100, ("ft-spike@6:0.2",), 9, False, rigid=True)
    assert np.nanmax(log["meas"]) > Config().safety.abort_force
    assert ana["removal"]["max_depth_m"] == pytest.approx(tele["twin_removal"]["max_depth_m"], rel=0.03)
    assert ana["excluded"]["spans"][0]["faults"] == ["ft-spike"]
    assert ana["excluded"]["spans"][0]["t_start_s"] == pytest.approx(6.0, abs=1e-6)


def test_a_stale_sensor_is_excluded_from_its_first_repeated_reading():
    """A driver that drops out repeats its last sample (the Net F/T's, fresh=False): the span starts at the first
    repeat, before the supervisor's timeout reports it, and ends with the retract; NaN readings and a pinned
    tachometer likewise from their first sample."""
    from robosand.runtime.numbers import RunSamples, fault_spans, force_tracking_rmse

    n, dt = 400, 0.01
    t = np.arange(n) * dt
    rng = np.random.default_rng(5)
    ref = np.full(n, 10.0)
    meas = ref + 0.3 * rng.standard_normal(n)
    meas[200:230] = meas[199]  # stale from tick 200; the supervisor's timeout reports it at 203
    state = np.array(["sanding"] * 203 + ["retract"] * 20 + ["idle"] * (n - 223))
    rpm = np.full(n, 5946.0)
    s = RunSamples(t, ref, meas, np.zeros((n, 2)), rpm, state, [(203, ("ft-dropout",))])
    bad, spans = fault_spans(s)
    assert np.flatnonzero(bad).tolist() == list(range(200, 223))
    assert spans == [{"faults": ["ft-dropout"], "t_start_s": t[200], "t_end_s": t[223], "seconds": t[223] - t[200]}]
    e = (meas - ref)[:200]
    assert force_tracking_rmse(s, bad) == pytest.approx(math.sqrt(np.mean(e ** 2)), rel=1e-12)
    # a pinned tachometer (thesis 4.3: 6e7) from tick 150, reported 3 ticks later; an E-stop changes nothing
    rpm2 = rpm.copy()
    rpm2[150:190] = 6e7
    s2 = RunSamples(t, ref, meas, np.zeros((n, 2)), rpm2, state, [(153, ("rpm-pin", "estop"))])
    bad2, spans2 = fault_spans(s2)
    assert np.flatnonzero(bad2).tolist() == list(range(150, 223)) and spans2[0]["faults"] == ["rpm-pin"]
    s3 = RunSamples(t, ref, meas, np.zeros((n, 2)), rpm, state, [(153, ("estop",))])
    assert not fault_spans(s3)[0].any()
