"""Fault injection: --fault KIND@T[:DURATION] specs and the per-sample appliers."""

import math
import time

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from robosand.errors import InputError
from robosand.kinematics import IKResult
from robosand.runtime import faults as F
from robosand.ports import TeleopInput, Wrench
from robosand.runtime.safety import FAULT_KINDS


@pytest.mark.parametrize("text, kind, start, duration", [
    ("ft-dropout@5", "ft-dropout", 5.0, math.inf),
    ("ft-nan@3.2:0.5", "ft-nan", 3.2, 0.5),
    ("loop-stall@4:0.05", "loop-stall", 4.0, 0.05),
    ("loop-stall@4", "loop-stall", 4.0, F.DEFAULT_STALL),
    ("  RPM-PIN@0 ", "rpm-pin", 0.0, math.inf),
    ("estop@1500ms:250ms", "estop", 1.5, 0.25),
])
def test_parse_fault(text, kind, start, duration):
    spec = F.parse_fault(text)
    assert (spec.kind, spec.start, spec.duration) == (kind, pytest.approx(start), pytest.approx(duration))


@pytest.mark.parametrize("text, needle", [
    ("ft-nan", "expected KIND@T[:DURATION]"),
    ("ft-nan@", "expected KIND@T[:DURATION]"),
    ("ft-nan@@1", "expected KIND@T[:DURATION]"),
    ("ft-nan@1:2:3", "expected KIND@T[:DURATION]"),
    ("ft-bogus@1", "unknown fault kind 'ft-bogus'"),
    ("ft-nan@-1", "start time must be >= 0"),
    ("ft-nan@1:0", "duration must be > 0"),
    ("ft-nan@1:-2", "duration must be > 0"),
    ("ft-nan@1kg", "start time"),
    ("ft-nan@x", "start time"),
    ("ft-nan@1:", "missing duration"),
])
def test_parse_fault_errors_name_the_option(text, needle):
    with pytest.raises(InputError) as exc:
        F.parse_fault(text, option="--fault")
    msg = str(exc.value)
    assert msg.startswith("--fault") and needle in msg and "\n" not in msg


@settings(max_examples=300, deadline=None)
@given(st.one_of(st.text(max_size=30),
                 st.builds(lambda k, a, b: f"{k}@{a}{b}", st.sampled_from(FAULT_KINDS + ("x",)),
                           st.text(max_size=8), st.text(max_size=8))))
def test_parse_fault_never_a_traceback(text):
    try:
        spec = F.parse_fault(text)
    except InputError as exc:
        assert str(exc).startswith("--fault") and "\n" not in str(exc)
    else:
        assert spec.kind in FAULT_KINDS and spec.start >= 0 and spec.duration > 0


def test_injector_windows_and_stall():
    inj = F.FaultInjector.parse(["ft-nan@3.2:0.5", "ft-dropout@5", "loop-stall@4:0.05"])
    assert inj.active(3.1) == frozenset()
    assert inj.active(3.2) == {"ft-nan"}
    assert inj.active(3.69) == {"ft-nan"} and inj.active(3.7) == frozenset()
    assert inj.active(4.01) == {"loop-stall"} and inj.is_active("loop-stall", 4.0)
    assert inj.active(1e6) == {"ft-dropout"}
    # the stall is applied once, on the first tick at or after its start
    assert inj.stall_due(3.999) == 0.0
    assert inj.stall_due(4.0) == pytest.approx(0.05)
    assert inj.stall_due(4.001) == 0.0 and inj.stall_due(9.0) == 0.0
    assert not F.FaultInjector() and inj
    with pytest.raises(InputError, match="--my-fault"):
        F.FaultInjector.parse(["nope@1"], option="--my-fault")


def _w(fz=12.0, fresh=True):
    return Wrench(t=1.0, force=np.array([0.1, -0.2, fz]), torque=np.array([0.01, 0.02, 0.03]), seq=7, fresh=fresh)


def test_appliers():
    w = _w()
    d = F.drop_sample(w)
    assert not d.fresh and d.force[2] == 12.0 and w.fresh  # pure: the input is untouched
    n = F.nan_sample(w)
    assert n.fresh and np.all(np.isnan(n.force)) and np.all(np.isnan(n.torque)) and w.force[2] == 12.0
    for fz in (12.0, -12.0, 0.0, math.nan):
        s = F.spike_sample(_w(fz), 50.0)
        assert abs(s.force[2]) > 50.0 and math.isfinite(s.force[2])
    held = _w(9.0)
    fr = F.freeze_sample(_w(14.0), held)
    assert fr.force[2] == 9.0 and fr.fresh and fr.seq == 7
    fr.force[2] = 1.0
    assert held.force[2] == 9.0  # the frozen sample is a copy
    assert F.pin_rpm(5900.0) == 6e7  # thesis 4.3's pinned value
    inp = TeleopInput(t=2.0, stick_x=0.5, trigger=1.0, buttons=frozenset({"a"}))
    di = F.disconnect_input(inp)
    assert not di.connected and di.trigger == 0.0 and di.stick_x == 0.0
    es = F.press_estop(inp)
    assert "estop" in es.buttons and "a" in es.buttons and "estop" not in inp.buttons
    r = IKResult(np.ones(7), True, 0.0, 0.0, 1)
    rf = F.fail_ik(r)
    assert not rf.ok and r.ok and np.array_equal(rf.q, r.q)
    assert F.leave_workspace(True) is False


def test_injector_apply_helpers():
    inj = F.FaultInjector.parse(["ft-stuck@1:1", "rpm-pin@2:1", "estop@3:1", "input-disconnect@3:1",
                                 "ik-fail@4:1", "workspace@5:1", "ft-dropout@6:1", "ft-spike@7:1", "ft-nan@8:1"])
    held = _w(9.0)
    assert inj.apply_wrench(0.5, _w(), held, 50.0).force[2] == 12.0
    assert inj.apply_wrench(1.5, _w(), held, 50.0).force[2] == 9.0
    assert inj.apply_rpm(2.5, 5900.0) == 6e7 and inj.apply_rpm(3.5, 5900.0) == 5900.0
    inp = inj.apply_input(3.5, TeleopInput(t=3.5, trigger=1.0))
    assert not inp.connected and "estop" in inp.buttons  # the E-stop works without the pad
    r = IKResult(np.zeros(7), True, 0.0, 0.0, 1)
    assert not inj.apply_ik(4.5, r).ok and inj.apply_ik(3.5, r).ok
    assert inj.apply_workspace(5.5, True) is False and inj.apply_workspace(4.5, True) is True
    assert not inj.apply_wrench(6.5, _w(), held, 50.0).fresh
    assert inj.apply_wrench(7.5, _w(), held, 50.0).force[2] > 50.0
    assert np.isnan(inj.apply_wrench(8.5, _w(), held, 50.0).force[2])


# ---- every fault fires exactly once, on the first tick at or after its start -----------------------


def _ticks(rate, n, stalls=()):
    """Tick times as the simulated pacer makes them (ticks x period + the stalled seconds)."""
    period, stalled = 1.0 / rate, 0.0
    for k in range(n):
        yield k, k * period + stalled


def _stall_fires(start, rate=100.0, n=1000):
    inj = F.FaultInjector([F.FaultSpec("loop-stall", start, 0.05)])
    hits = [(k, t) for k, t in _ticks(rate, n) if inj.stall_due(t) > 0]
    return hits, inj


@pytest.mark.parametrize("rate", [100.0, 1000.0])
def test_stall_fires_once_on_every_grid_offset(rate):
    # every 0.01 s start in [3, 7] (3.4, 6.8, 5.01 among them: float gaps skipped them) and the
    # thousandths next to them: one firing, on the first tick whose time is at or after the start
    n = int(8 * rate)
    starts = [round(3.0 + 0.01 * i, 10) for i in range(401)] + [round(5.0 + 0.001 * i, 10) for i in range(20)]
    for start in starts:
        hits, inj = _stall_fires(start, rate, n)
        assert len(hits) == 1, (start, hits)
        k = hits[0][0]
        # independent: the first integer tick index k with k / rate >= start (to a nanosecond)
        k_expected = math.ceil(start * rate - 1e-6)
        assert k == k_expected, (start, k, k_expected)
        assert inj.fired()[0][1] == pytest.approx(k_expected / rate, abs=1e-9)


@settings(max_examples=300, deadline=None)
@given(st.floats(0.0, 9.99, allow_nan=False), st.sampled_from([100.0, 250.0, 1000.0]))
def test_stall_fires_once_for_random_starts(start, rate):
    hits, _ = _stall_fires(start, rate, int(10 * rate))
    assert len(hits) == 1
    k, t = hits[0]
    assert t >= start - F.EPS and (k == 0 or (k - 1) / rate < start - F.EPS)


@settings(max_examples=200, deadline=None)
@given(st.floats(0.0, 4.99, allow_nan=False), st.floats(1e-6, 0.02), st.sampled_from(F.FAULT_KINDS[:-1]))
@example(1e-9, 1e-6, "ft-dropout")  # a start within EPS of tick 0 is on tick 0
def test_short_timed_faults_act_on_at_least_one_tick(start, duration, kind):
    # a fault shorter than the 10 ms tick still acts on the first tick at or after its start
    # (and on no tick before it), and fires once
    kind = kind if kind != "loop-stall" else "ft-nan"
    inj = F.FaultInjector([F.FaultSpec(kind, start, duration)])
    on = [k for k in range(500) if inj.is_active(kind, k * 0.01)]
    # the first tick at or after the start, by the injector's documented rule: a start within EPS of a
    # tick is on it (counted tick by tick: ceil(start * 100 - 1e-7) rounds 1e-9 up to tick 1)
    first = next(k for k in range(500) if k * 0.01 >= start - F.EPS)
    assert on and on[0] == first
    # independent count: the ticks inside [start, start + duration), at least the first
    inside = [k for k in range(500) if start - 1e-9 <= k * 0.01 < start + duration - 1e-9]
    assert on == (inside if inside else [first])


def test_outcomes_each_fault_reported():
    t = np.arange(0, 3.0, 0.01)
    state = np.where(t < 1.0, "idle", "sanding").astype(object)
    fired = [(F.FaultSpec("ik-fail", 0.5, 0.1), 0.5), (F.FaultSpec("ft-nan", 2.0, 0.5), 2.0),
             (F.FaultSpec("rpm-pin", 6.0, 0.2), None), (F.FaultSpec("ft-stuck", 2.0, 0.5), 2.0)]
    det = [{"kind": "ft-nan", "t_s": 2.0, "action": "retract"}, {"kind": "estop", "t_s": 2.9, "action": "stop"}]
    out = F.outcomes(fired, det, t, state, float(t[-1]))
    got = [(o["kind"], o["outcome"]) for o in out]
    assert got == [("ik-fail", F.IDLE), ("ft-nan", F.DETECTED), ("rpm-pin", F.AFTER_RUN),
                   ("ft-stuck", "masked by ft-nan"), ("estop", F.DETECTED)]
    assert out[1]["detected_after_ms"] == 0.0 and out[-1]["injected"] is False


@pytest.mark.parametrize("late_us", [1.0, 20.0, 150.0])
def test_a_fault_the_clock_fired_just_after_its_tick_is_that_ticks_detection(late_us):
    """In real time a device reads the clock a little after its tick's time: a fault that fired
    ``late_us`` after the tick is detected at that tick's time, one entry, never also an uninjected one."""
    rng = np.random.default_rng(int(late_us))
    t = np.cumsum(rng.uniform(1.9e-3, 2.1e-3, 2000))  # real-time ticks at about 500 Hz
    state = np.where(t < 0.5, "idle", "sanding").astype(object)
    k = 1234
    f = float(t[k]) + late_us * 1e-6
    fired = [(F.FaultSpec("ft-spike", f - 1e-7, 0.0), f)]
    det = [{"kind": "ft-spike", "t_s": float(t[k]), "action": "stop"}]
    out = F.outcomes(fired, det, t, state, float(t[-1]))
    assert [(o["kind"], o["outcome"], o["injected"]) for o in out] == [("ft-spike", F.DETECTED, True)]
    # a detection on the tick before it fired is not its own
    det = [{"kind": "ft-spike", "t_s": float(t[k - 1]), "action": "stop"}]
    out = F.outcomes(fired, det, t, state, float(t[-1]))
    assert [o["injected"] for o in out] == [True, False] and out[0]["outcome"] == F.UNDETECTED


def test_stuck_and_nan_together_show_the_latching_fault():
    # two F/T faults at once: the sensor shows the latching one (ft-stuck holds the last good sample)
    inj = F.FaultInjector.parse(["ft-nan@1", "ft-stuck@1"])
    good, held = _w(12.0), _w(9.0)
    w = inj.apply_wrench(1.0, good, held, 50.0)
    assert w.force[2] == 9.0 and w.fresh
    inj = F.FaultInjector.parse(["ft-nan@1", "ft-spike@1"])
    assert inj.apply_wrench(1.0, good, held, 50.0).force[2] >= 75.0  # 1.5 x the abort force


# ---- on the twin: every injected fault fires, is seen once and is reported with its outcome ---------


def _twin(duration, faults, rate=100.0, realtime=False, cfg=None, seed=0):
    from robosand.app.session import build_twin_run
    from robosand.config import Config

    run = build_twin_run(cfg or Config(), mode="constant-mrr", rate=rate, faults=faults, seed=seed)
    return run, run.loop.run(duration, realtime=realtime)


def test_stalls_at_float_starts_all_fire_on_the_twin():
    # 3.4, 6.8 and 5.01 fell in the float gaps of a [t - dt, t) window; a random float start too
    rng = np.random.default_rng(7)
    starts = [3.4, 5.01, 6.8, float(np.round(rng.uniform(7.2, 7.8), 6))]
    run, s = _twin(8.2, [f"loop-stall@{x!r}:0.05" for x in starts])
    got = [f for f in s["faults"] if f["kind"] == "loop-stall"]
    assert [f["outcome"] for f in got] == ["detected"] * 4 and all(f["injected"] for f in got)
    r = run.loop.record.arrays()
    stalled = np.flatnonzero(r["period_s"] > 0.01 + 0.04)  # the tick after each 50 ms stall
    assert stalled.size == 4
    # each stall at the first tick at or after its start (the ticks are k x 10 ms plus the stalls before)
    for i, (x, f) in enumerate(zip(starts, got)):
        k = math.ceil(round((x - 0.05 * i) * 100, 6))
        assert f["fired_s"] == pytest.approx(k / 100 + 0.05 * i, abs=1e-9)
        assert r["period_s"][stalled[i]] == pytest.approx(0.01 + 0.05, abs=1e-9)


def test_two_faults_at_once_both_reported_and_the_latch_wins():
    _, s = _twin(6.0, ["ft-nan@5:0.4", "ft-stuck@5:0.4", "ik-fail@0.2:0.05", "rpm-pin@30"])
    by = {f["spec"]: f for f in s["faults"]}
    assert by["ft-stuck@5:0.4"]["outcome"] == "detected" and by["ft-stuck@5:0.4"]["detected_after_ms"] <= 200
    assert by["ft-nan@5:0.4"]["outcome"] == "masked by ft-stuck"
    assert by["ik-fail@0.2:0.05"]["outcome"] == "not active: the loop was idle"  # before the approach
    assert by["rpm-pin@30"]["outcome"] == "after the run" and by["rpm-pin@30"]["fired_s"] is None
    assert s["final_state"] == "stopped"  # ft-stuck latches


def test_a_stall_longer_than_the_run_is_cut_at_its_end():
    t0 = time.perf_counter()
    run, s = _twin(2.0, ["loop-stall@1:1000h"])
    assert time.perf_counter() - t0 < 30.0  # 1000 h of simulated stall would take hours
    r = run.loop.record.arrays()
    assert r["t"][-1] == pytest.approx(0.99, abs=1e-9)  # the last tick before the stall, which ends the run
    assert s["faults"][0]["outcome"] == "detected"


def test_a_200ms_stall_at_1khz_happens_in_real_time():
    run, s = _twin(0.8, ["loop-stall@0.3:0.2"], rate=1000.0, realtime=True)
    r = run.loop.record.arrays()
    gap = float(np.max(r["period_s"][1:]))
    assert 0.2 <= gap < 0.2 + 0.1  # the stall itself, plus scheduling noise on a shared machine
    k = int(np.argmax(r["period_s"][1:])) + 1
    assert r["t"][k - 1] >= 0.3 - 0.002  # it fired at the first tick at or after 0.3 s
    f = s["faults"][0]
    assert f["outcome"] == "detected" and f["kind"] == "loop-stall"
