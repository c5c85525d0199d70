"""Safety supervisor: every fault kind retracts within 20 ms at 100 Hz, 500 Hz and 1 kHz."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robosand.config import Config
from robosand.kinematics import IKResult
from robosand.runtime.faults import FaultInjector, FaultSpec
from robosand.ports import TeleopInput, Wrench
from robosand.runtime.safety import (FAULT_KINDS, LATCHING, SUPERVISOR_KINDS, Action, Observation, SafetySupervisor,
                                     State)
from robosand.rpm import RpmModel

CFG = Config()
FAULT_AT = 1.0


UNLOAD_AFTER = 0.02  # s: in the harness, the part is unloaded this long after a retract begins (the twin: ~10 ms)


def _run(kind, rate, *, duration=math.inf, t_end=1.6, seed=0, engage_until=math.inf, rpm_fn=None,
         unload_after=UNLOAD_AFTER, idle_load=None):
    """A healthy sanding run with one injected fault; returns the supervisor and per-tick records.

    The healthy signals are the twin's: measured force = the commanded force (thesis 6.2's
    sinusoidal MRR profile, 15 +- 10 N) plus 0.05 N sensor noise once in contact, the rpm of the
    twin's linear rpm(f) model (5.2) plus tachometer noise.
    """
    rng = np.random.default_rng(seed)
    sup = SafetySupervisor.from_config(CFG)
    inj = FaultInjector([FaultSpec(kind, FAULT_AT, duration)]) if kind else FaultInjector()
    rpm_model = RpmModel(CFG.twin.sander.free_rpm, -CFG.twin.sander.rpm_drop_per_n)
    dt = 1.0 / rate
    t, k, overrun, stalled = 0.0, 0, 0.0, 0.0
    sup.stall_end = None  # the harness notes when an injected stall ended
    held = None
    t_lift = None
    ik_res = IKResult(np.zeros(7), True, 0.0, 0.0, 1)
    rec = []
    obs = Observation(t=0.0)
    while t < t_end:
        f_ref = 15.0 + 10.0 * math.sin(2 * math.pi * t)
        contact = t >= 0.1
        f_true = f_ref if contact else 0.0
        if t_lift is not None and t >= t_lift + unload_after:
            f_true = 0.0  # lifted off the part
        if idle_load is not None and idle_load[0] <= t:
            f_true = idle_load[1]  # something presses on the pad (after the run's end, say)
        w = Wrench(t=t, force=np.array([0.0, 0.0, f_true + 0.05 * rng.standard_normal()]), torque=np.zeros(3), seq=k)
        if not inj.is_active("ft-stuck", t):
            held = w
        w = inj.apply_wrench(t, w, held, CFG.safety.abort_force)
        rpm = float(rpm_model.rpm(f_true)) + 15.0 * rng.standard_normal() if rpm_fn is None else rpm_fn(t, rng)
        rpm = inj.apply_rpm(t, rpm)
        inp = inj.apply_input(t, TeleopInput(t=t, trigger=1.0 if t >= 0.05 and t < engage_until else 0.0))
        obs.t = t
        obs.force = float(w.force[2])
        obs.ft_fresh = w.fresh
        obs.ft_age = t - w.t
        obs.rpm = rpm
        obs.input_connected = inp.connected
        obs.estop = "estop" in inp.buttons
        obs.engage = inp.connected and inp.trigger > 0.5
        obs.ik_ok = inj.apply_ik(t, ik_res).ok
        obs.in_workspace = inj.apply_workspace(t, True)
        obs.overrun = overrun
        obs.f_ref = f_ref
        d = sup.update(obs)
        if t_lift is None and d.state is State.RETRACT:
            t_lift = t
        rec.append((t, d))
        stall = inj.stall_between(t, t + dt)
        overrun = stall
        stalled += stall
        k += 1
        t = k * dt + stalled
        if stall:
            sup.stall_end = t
    return sup, rec


def _first(rec, pred):
    for t, d in rec:
        if pred(d):
            return t, d
    return None, None


@pytest.mark.parametrize("rate", [100.0, 500.0, 1000.0])
@pytest.mark.parametrize("kind", FAULT_KINDS)
def test_each_fault_retracts_within_20ms(kind, rate):
    duration = 0.05 if kind == "loop-stall" else math.inf
    sup, rec = _run(kind, rate, duration=duration)
    # healthy until the fault: sanding, no faults, no retract
    before = [d for t, d in rec if t < FAULT_AT]
    assert before[-1].state is State.SANDING
    assert not any(d.faults for d in before) and all(d.action is Action.NONE for d in before[-50:])
    t_fault, d = _first(rec, lambda d: d.faults)
    assert d is not None, kind
    assert [f.kind for f in d.faults] == [kind]
    assert d.action is Action.RETRACT and d.state is State.RETRACT and d.f_ref == 0.0
    # a stall delays the tick itself: latency counts from the end of the stall
    t0 = sup.stall_end if kind == "loop-stall" else FAULT_AT
    assert t_fault - t0 <= 0.020 + 1e-9, (kind, rate, t_fault)
    assert t_fault >= t0 - 1e-9
    # then: retracting until the measured force is below the contact force (the harness unloads the part
    # UNLOAD_AFTER into the retract), then stopped (latching) or idle (recoverable); a sensor that cannot
    # show the unload (NaN, stale, frozen, spiked for ever) holds the retract for retract_time, then stops
    t_end, d_end = _first([(t, d) for t, d in rec if t > t_fault], lambda d: d.action is not Action.RETRACT)
    assert d_end is not None, (kind, rate, "the retract never ended")
    if kind in ("ft-nan", "ft-dropout", "ft-stuck", "ft-spike"):
        assert t_end - t_fault == pytest.approx(CFG.safety.retract_time, abs=1.5 / rate)
        assert d_end.state is State.STOPPED and "unload" in sup.latched
    else:
        assert t_end - t_fault == pytest.approx(UNLOAD_AFTER, abs=1.5 / rate)
        if kind in LATCHING:
            assert d_end.state is State.STOPPED and d_end.action is Action.STOP
        else:
            assert d_end.state is State.IDLE and d_end.action is Action.NONE
    assert all(math.isfinite(d.f_ref) for _, d in rec)


def test_healthy_run_with_twin_rpm_spikes_has_no_faults():
    # The twin's tachometer has noise and single-sample spikes (thesis 4.3, 5.2): not faults.
    from robosand.twin.sander import SanderTwin

    twin = SanderTwin(CFG, np.random.default_rng(3))
    lo, hi = CFG.safety.orbit_speed_min, CFG.safety.orbit_speed_max
    for rate, dur in ((100.0, 20.0), (1000.0, 6.0)):
        n = int(dur * rate)
        t = np.arange(n) / rate
        rpms = twin.measure_rpm(15.0 + 10.0 * np.sin(2 * np.pi * t), pinned_start=False)
        omega = rpms * (2 * np.pi / 60)
        assert np.sum((omega < lo) | (omega > hi)) >= 3  # the run does contain implausible single spikes
        sup, rec = _run(None, rate, t_end=dur, rpm_fn=lambda tt, rng: float(rpms[min(int(round(tt * rate)), n - 1)]))
        assert sup.faults == []
        assert rec[-1][1].state is State.SANDING


def test_force_reference_clamp():
    sup = SafetySupervisor(CFG.safety)
    obs = Observation(t=0.0, force=0.0, rpm=5900.0, engage=False)
    sup.update(obs)
    obs.t, obs.engage, obs.f_ref = 0.001, True, 80.0
    d = sup.update(obs)
    assert d.state is State.APPROACH
    assert d.f_ref == CFG.safety.max_force == 35.0 and d.clamped
    for req, want in [(20.0, 20.0), (35.0, 35.0), (35.0001, 35.0), (-3.0, 0.0), (math.nan, 0.0), (math.inf, 35.0)]:
        obs.t += 0.001
        obs.f_ref = req
        d = sup.update(obs)
        assert d.f_ref == want, req
    # outside approach/sanding the reference is zero
    obs.t += 0.001
    obs.engage = False
    obs.f_ref = 20.0
    assert sup.update(obs).f_ref == 0.0


def test_recoverable_fault_needs_a_new_engage_press():
    sup, rec = _run("ft-nan", 1000.0, duration=0.05, t_end=2.0)
    # the trigger stays held: after the retract the robot idles and does not restart by itself
    assert rec[-1][1].state is State.IDLE
    sup.update(Observation(t=2.001, force=0.1, rpm=5900.0, engage=False))
    d = sup.update(Observation(t=2.002, force=0.1, rpm=5900.0, engage=True))
    assert d.state is State.APPROACH
    d = sup.update(Observation(t=2.003, force=5.0, rpm=5900.0, engage=True, f_ref=5.0))
    assert d.state is State.SANDING and d.f_ref == 5.0


def test_fault_present_blocks_engage_and_stopped_needs_reset():
    sup = SafetySupervisor()
    sup.update(Observation(t=0.0, force=0.0, input_connected=False))
    d = sup.update(Observation(t=0.001, force=0.0, input_connected=False, engage=True))
    assert d.state is State.IDLE  # disconnected: cannot engage
    d = sup.update(Observation(t=0.002, force=0.0, estop=True))
    assert d.state is State.STOPPED and d.action is Action.STOP and [f.kind for f in d.faults] == ["estop"]
    d = sup.update(Observation(t=0.003, force=0.0, engage=False))
    assert d.state is State.STOPPED
    sup.reset()
    d = sup.update(Observation(t=0.004, force=0.0, engage=False))
    d = sup.update(Observation(t=0.005, force=0.0, engage=True))
    assert d.state is State.APPROACH
    assert [f.kind for f in sup.faults] == ["input-disconnect", "estop"]  # history kept across reset


def test_engage_release_retracts_without_fault():
    sup, rec = _run(None, 500.0, engage_until=0.8, t_end=1.5)
    t_r, d = _first(rec, lambda d: d.state is State.RETRACT)
    assert t_r == pytest.approx(0.8, abs=2.5e-3) and not d.faults
    assert rec[-1][1].state is State.IDLE and sup.faults == []


@pytest.mark.parametrize("rate", [100.0, 500.0, 1000.0])
def test_loop_overrun_rule_is_in_time(rate):
    """More than max_overruns late ticks in a row that together fell more than stall_time behind are a
    loop stall, at any rate. Each tick here is late by just more than the loop counts as late (a quarter
    period, at least 0.5 ms: OperatorLoop.sense); the tick the stall is found on is computed here."""
    sc = CFG.safety
    dt = 1.0 / rate
    late = 1.01 * max(0.25 * dt, 5e-4)
    k_stall = max(sc.max_overruns + 1, math.floor(sc.stall_time / late) + 1)
    if rate == 100.0:
        assert k_stall == sc.max_overruns + 1  # at 100 Hz the time is the count: 6 late ticks are > 15 ms
    else:
        assert k_stall * late > sc.stall_time >= (k_stall - 1) * late and k_stall > sc.max_overruns + 1
    sup = SafetySupervisor(sc)
    found = []
    for k in range(1, k_stall + 5):
        d = sup.update(Observation(t=k * dt, force=0.0, overrun=late))
        found += [k for f in d.faults if f.kind == "loop-stall"]
    assert found == [k_stall]
    # a tick on time in between starts the count and the time again
    sup = SafetySupervisor(sc)
    found = []
    for k in range(1, 2 * k_stall - 1):  # k_stall - 2 late ticks, one on time, k_stall - 1 late
        d = sup.update(Observation(t=k * dt, force=0.0, overrun=0.0 if k == k_stall - 1 else late))
        found += [k for f in d.faults if f.kind == "loop-stall"]
    assert found == []
    # one tick late by more than stall_time is a stall at once, whatever came before
    sup = SafetySupervisor(sc)
    d = sup.update(Observation(t=dt, force=0.0, overrun=1.01 * sc.stall_time))
    assert [f.kind for f in d.faults] == ["loop-stall"]


_floats = st.floats(allow_nan=True, allow_infinity=True, width=64)


@settings(max_examples=300, deadline=None)
@given(st.lists(st.tuples(_floats, st.booleans(), _floats, _floats, st.booleans(), st.booleans(), st.booleans(),
                          st.booleans(), st.booleans(), _floats, _floats), min_size=1, max_size=30))
def test_never_nan_decision(ticks):
    sup = SafetySupervisor()
    for k, (f, fresh, age, rpm, conn, estop, engage, ik, ws, ov, ref) in enumerate(ticks):
        d = sup.update(Observation(t=k * 1e-3, force=f, ft_fresh=fresh, ft_age=age, rpm=rpm, input_connected=conn,
                                   estop=estop, engage=engage, ik_ok=ik, in_workspace=ws, overrun=ov, f_ref=ref))
        assert math.isfinite(d.f_ref) and 0.0 <= d.f_ref <= sup.config.max_force
        assert isinstance(d.state, State) and isinstance(d.action, Action)
        assert all(f.kind in FAULT_KINDS + SUPERVISOR_KINDS and math.isfinite(f.t) for f in d.faults)


def test_safety_config_from_toml(tmp_path):
    from robosand.config import load_config

    p = tmp_path / "cell.toml"
    p.write_text('[safety]\nmax_force = "6lbf"\nft_timeout = "3ms"\nmax_overruns = 2\n')
    cfg = load_config(p)
    assert cfg.safety.max_force == pytest.approx(6 * 4.4482216152605)
    sup = SafetySupervisor.from_config(cfg)
    obs = Observation(t=0.0, force=1.0, rpm=5900.0, f_ref=100.0)
    sup.update(obs)
    obs.t, obs.engage = 0.001, True
    assert sup.update(obs).f_ref == pytest.approx(cfg.safety.max_force)
    obs.ft_fresh = False
    kinds = []
    for k in range(2, 7):  # 1 kHz ticks without a fresh sample: stale after more than 3 ms
        obs.t = k * 1e-3
        kinds += [(obs.t, f.kind) for f in sup.update(obs).faults]
    assert kinds == [(pytest.approx(0.005), "ft-dropout")]
    with pytest.raises(Exception, match="safety.max_force"):
        p.write_text('[safety]\nmax_force = "3m"\n')
        load_config(p)


@pytest.mark.parametrize("rate", [100.0, 1000.0])
def test_a_retract_that_does_not_unload_stops_with_the_fault_unload(rate):
    # the pad stays loaded (the harness never lifts it): retract for retract_time, then the latching fault
    sup, rec = _run("input-disconnect", rate, unload_after=math.inf)
    t_fault, _ = _first(rec, lambda d: d.faults)
    t_un, d_un = _first(rec, lambda d: any(f.kind == "unload" for f in d.faults))
    assert d_un is not None, (rate, "no unload fault while the pad stayed loaded")
    assert t_un - t_fault == pytest.approx(CFG.safety.retract_time, abs=1.5 / rate)
    assert d_un.state is State.STOPPED and d_un.f_ref == 0.0
    assert rec[-1][1].state is State.STOPPED


@pytest.mark.parametrize("load", [CFG.safety.contact_force + 0.5, 20.0])
def test_a_force_above_the_contact_force_while_idle_is_a_fault(load):
    # a normal end (engage released at 1.2 s), then 3 N or 20 N on the pad at 1.4 s while idle
    sup, rec = _run(None, 100.0, engage_until=1.2, idle_load=(1.4, load), t_end=1.8)
    assert [d.state for t, d in rec if 1.3 <= t < 1.4] == [State.IDLE] * 10
    t_un, d_un = _first(rec, lambda d: any(f.kind == "unload" for f in d.faults))
    assert 1.4 - 1e-9 <= t_un <= 1.4 + 0.011
    assert d_un.action is Action.RETRACT  # lift off whatever presses, then stop
    assert rec[-1][1].state is State.STOPPED


# ---- the scripted operator re-presses after a recoverable fault -------------------------------------------------

def _stroke_job(fault, seed=0, follow=True):
    """The map-aware stroke over a uniform 4 um target (sanding from the lead-in's end, 3.3 s) with one fault."""
    import numpy as np

    from robosand.app.session import build_twin_run

    cfg = Config().replace("teleop", scan_lines=100, scan_beams=100)
    run = build_twin_run(cfg, mode="map-aware", rate=100.0, seed=seed, target_depth=4e-6, stroke_periods=2,
                         faults=[fault])
    if not follow:
        run.script.follow(None)
    s = run.loop.run(6.5, realtime=False)
    r = run.loop.record.arrays()
    return run, s, r, np.asarray(r["state"])


@pytest.mark.parametrize("fault, seed", [("ft-dropout@4.5:0.2", 0), ("ft-dropout@4.5:0.2", 1),
                                         ("loop-stall@4.6:0.05", 2), ("rpm-pin@4.5:0.1", 0)])
def test_the_script_presses_again_after_a_recoverable_fault_once_the_force_is_off_the_part(fault, seed):
    import numpy as np

    run, s, r, st = _stroke_job(fault, seed)
    contact = Config().safety.contact_force
    kind, t_f = fault.split("@")[0], float(fault.split("@")[1].split(":")[0])
    pressing = np.isin(st, ("approach", "sanding"))
    before = (r["t"] > t_f - 0.5) & (r["t"] < t_f)
    assert np.all(st[before] == "sanding") and r["f_meas"][before].min() > 3 * contact  # it was sanding
    assert [ev["after"] for ev in run.script.resumed] == [kind], run.script.resumed
    ev = run.script.resumed[0]
    # the release: the loop idle, every measured force off the part (below the contact force), for the 0.1 s the
    # trigger was let go; the supervisor had retracted on the fault before it
    rel = (r["t"] >= ev["released_s"]) & (r["t"] < ev["t_s"])
    assert rel.sum() >= 10 and np.all(st[rel] == "idle") and r["f_meas"][rel].max() < contact
    k_f = int(np.searchsorted(r["t"], t_f))
    assert "retract" in set(st[k_f:int(np.searchsorted(r["t"], ev["released_s"]))])
    # then sanding again, on the part: at least 0.5 s of sanding at forces of the kind before the fault
    again = r["t"] >= ev["t_s"]
    assert st[again][0] == "approach" and (st[again] == "sanding").sum() >= 50
    assert r["f_meas"][again & (st == "sanding")].max() > 3 * contact
    assert s["final_state"] == "idle" and s["final_force_n"] < contact  # and the run ends off the part
    assert any(f["kind"] == kind for f in s["faults"]) and pressing.sum() > 0


def test_a_latching_fault_is_never_pressed_again_nor_a_fault_without_the_scripts_re_press():
    import numpy as np

    # an E-stop latches: stopped to the end, no re-press, nothing pressing after it
    run, s, r, st = _stroke_job("estop@4.5:0.1")
    after = r["t"] > 4.52
    assert run.script.resumed == [] and s["final_state"] == "stopped"
    assert not np.any(np.isin(st[after], ("approach", "sanding")))
    # the same recoverable fault with the script's trigger held throughout (no re-press): the supervisor's rising
    # edge keeps the pad off the part to the end
    run, s, r, st = _stroke_job("ft-dropout@4.5:0.2", follow=False)
    assert not np.any(np.isin(st[r["t"] > 4.52], ("approach", "sanding"))) and run.script.resumed == []


def test_a_press_a_late_tick_swallowed_is_pressed_again():
    import numpy as np

    # a loop stall on the trigger's first press (the stroke presses at 3.30 s): the supervisor engages only on a
    # press with no fault present, so the held trigger never started the job; the script presses again
    run, s, r, st = _stroke_job("loop-stall@3.29:0.03")
    assert [ev["after"] for ev in run.script.resumed] == ["loop-stall"], run.script.resumed
    ev = run.script.resumed[0]
    assert not np.any(np.isin(st[r["t"] < ev["t_s"]], ("approach", "sanding")))  # nothing pressed before
    rel = (r["t"] >= ev["released_s"]) & (r["t"] < ev["t_s"])
    assert rel.sum() >= 10 and r["f_meas"][rel].max() < Config().safety.contact_force
    assert (st[r["t"] >= ev["t_s"]] == "sanding").sum() >= 100 and s["final_state"] == "idle"
