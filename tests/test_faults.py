"""Fault injection: --fault KIND@T[:DURATION] specs and the per-sample appliers."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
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
    # the stall is applied once, on the tick whose interval contains its start
    assert inj.stall_between(3.999, 4.0) == 0.0
    assert inj.stall_between(4.0, 4.001) == pytest.approx(0.05)
    assert inj.stall_between(4.001, 4.002) == 0.0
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
