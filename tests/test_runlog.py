"""Run logs (MCAP): round trip, Foxglove schemas, truncation, kill -9."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
import warnings

import numpy as np
import pytest

from robosand.errors import InputError
from robosand.removal import Grid
from robosand.ports import TeleopInput
from robosand.runtime.runlog import RunLogger, TruncatedLogWarning, read_run
from robosand.runtime import topics as T


def _full_log(path, n=300, chunk_bytes=4096):
    g = Grid.covering(-0.1, 0.1, -0.05, 0.05, 5e-3)
    rng = np.random.default_rng(1)
    with RunLogger(path, chunk_bytes=chunk_bytes, metadata={"k_p": "1.362e-9"}) as log:
        log.log_scan(0.0, rng.normal(size=(50, 3)), rng.normal(size=(50, 3)))
        for i in range(n):
            t = i * 0.01
            log.log_force(t, 20.0 + i, 19.0 + i, 1e-4 * i)
            log.log_rpm(t, 5900.0 - i)
            log.log_pose(t, (0.001 * i, 0.0, 0.1), (0.0, 0.0, 0.0, 1.0))
            log.log_joints(t, ["x", "y", "z", "j1"], [0.1 * i, 0.0, 0.0, -0.5])
            log.log_input(t, TeleopInput(t, stick_x=0.5, trigger=0.25, buttons=frozenset({"a"})))
            log.log_safety(t, "running" if i < n // 2 else "estop", [] if i < n // 2 else ["estop_button"])
            if i % 50 == 0:
                log.log_depth(t, g, np.full(g.shape, 1e-6 * i))
            log.log("/custom/thing", t, {"i": i, "arr": np.arange(3)})
    return g


def test_round_trip_all_topics(tmp_path):
    p = tmp_path / "run.mcap"
    g = _full_log(p)
    run = read_run(p)
    assert not run.truncated and run.problem is None and run.bad_messages == 0
    n = 300
    np.testing.assert_allclose(run.force.t, np.arange(n) * 0.01, atol=1e-9)
    np.testing.assert_array_equal(run.force.reference_n, 20.0 + np.arange(n))
    np.testing.assert_array_equal(run.force.measured_n, 19.0 + np.arange(n))
    np.testing.assert_allclose(run.force.push_depth_m, 1e-4 * np.arange(n))
    np.testing.assert_array_equal(run.rpm.rpm, 5900.0 - np.arange(n))
    assert run.pose.position.shape == (n, 3) and run.pose.quaternion[0].tolist() == [0, 0, 0, 1]
    assert run.joints.names == ["x", "y", "z", "j1"] and run.joints.q.shape == (n, 4)
    assert run.input.buttons[0] == frozenset({"a"}) and run.input.connected.all()
    assert run.input.trigger[0] == 0.25
    # two events: the first state, then the change to estop
    assert [e["state"] for e in run.safety_events] == ["running", "estop"]
    assert run.safety_events[1]["faults"] == ["estop_button"]
    assert run.safety_events[1]["t"] == pytest.approx(1.5)
    assert len(run.depth) == 6 and run.depth[0].grid == g
    np.testing.assert_allclose(run.depth[-1].depth, 250e-6, rtol=1e-6)  # float32
    assert run.scan.points.shape == (50, 3) and run.scan.normals.shape == (50, 3)
    assert run.other["/custom/thing"][3][1] == {"i": 3, "arr": [0, 1, 2]}
    assert run.metadata["robosand"]["k_p"] == "1.362e-9"
    assert run.messages == 1 + 7 * n + 6  # scan + 7 topics per tick + 6 grids
    assert run.duration_s == pytest.approx(2.99)


def test_schemas_are_foxglove_json(tmp_path):
    """Channels are JSON with JSON Schemas; well-known topics carry Foxglove's schema names."""
    from mcap.reader import make_reader

    p = tmp_path / "run.mcap"
    _full_log(p, n=60)
    with open(p, "rb") as fh:
        summ = make_reader(fh).get_summary()
    by_topic = {c.topic: (c, summ.schemas[c.schema_id]) for c in summ.channels.values()}
    assert by_topic[T.DEPTH][1].name == "foxglove.Grid"
    assert by_topic[T.SCAN][1].name == "foxglove.PointCloud"
    assert by_topic[T.POSE][1].name == "foxglove.PoseInFrame"
    for topic, (ch, sc) in by_topic.items():
        assert ch.message_encoding == "json" and sc.encoding == "jsonschema"
        schema = json.loads(sc.data)
        assert schema["type"] == "object"
    force = json.loads(by_topic[T.FORCE][1].data)
    assert {"reference_n", "measured_n", "push_depth_m"} <= set(force["required"])


def test_truncated_at_many_offsets_never_raises(tmp_path):
    """Every prefix of a log reads without error: complete chunks survive, a warning says why."""
    p = tmp_path / "run.mcap"
    _full_log(p, n=200, chunk_bytes=2048)
    data = p.read_bytes()
    full = read_run(p)
    q = tmp_path / "cut.mcap"
    counts = []
    for cut in np.unique(np.linspace(8, len(data) - 1, 120).astype(int)):
        q.write_bytes(data[:cut])
        with warnings.catch_warnings(record=True) as w:
            warnings.simplefilter("always")
            run = read_run(q)
        warned = any(issubclass(x.category, TruncatedLogWarning) for x in w)
        if run.truncated:
            assert warned and run.messages <= full.messages
            assert "ends early" in run.problem or "no end record" in run.problem
        else:  # cut inside the summary section, after the data's end record: nothing lost
            assert not warned and run.messages == full.messages
        # what was read is exactly a prefix of the full log
        k = run.force.t.size
        np.testing.assert_array_equal(run.force.measured_n, full.force.measured_n[:k])
        counts.append(run.messages)
    assert counts == sorted(counts) and counts[-1] > 0.9 * full.messages


def test_corrupt_bytes_read_up_to_the_damage(tmp_path):
    p = tmp_path / "run.mcap"
    _full_log(p, n=200, chunk_bytes=2048)
    data = bytearray(p.read_bytes())
    mid = len(data) // 2
    data[mid:mid + 16] = b"\xff" * 16
    p.write_bytes(bytes(data))
    with pytest.warns(TruncatedLogWarning):
        run = read_run(p)
    assert run.truncated and 0 < run.force.t.size < 200


def test_not_an_mcap(tmp_path):
    p = tmp_path / "x.mcap"
    p.write_bytes(b"hello world, not mcap")
    with pytest.raises(InputError, match="not an MCAP"):
        read_run(p)
    with pytest.raises(InputError, match="cannot read"):
        read_run(tmp_path / "missing.mcap")


def test_logger_bad_args(tmp_path):
    with pytest.raises(InputError):
        RunLogger(tmp_path / "nofolder" / "x.mcap")
    with pytest.raises(InputError):
        RunLogger(tmp_path / "x.mcap", compression="gzip")


_CHILD = textwrap.dedent("""
    import os, sys, time
    from robosand.runtime.runlog import RunLogger
    log = RunLogger(sys.argv[1], chunk_seconds=float(sys.argv[2]))
    period = 1.0 / 500                      # a 500 Hz loop: force, rpm and safety every tick
    t0 = time.monotonic()                   # the same clock as the test's (CLOCK_MONOTONIC)
    print(log._proc.pid, t0, flush=True)
    k = 0
    while True:
        t = time.monotonic() - t0
        log.log_force(t, 20.0, 19.0 + (k % 7), 1e-3)
        log.log_rpm(t, 5900.0)
        log.log_safety(t, "sanding", [])
        k += 1
        time.sleep(max(t0 + k * period - time.monotonic(), 0.0))
""")


def _run_and_kill(path, *, chunk_seconds, seconds, kill_writer):
    """Start a 500 Hz logging loop in a child process; SIGKILL it (and its writer) after ``seconds``.

    Returns the kill time on the child's clock (both read CLOCK_MONOTONIC)."""
    proc = subprocess.Popen([sys.executable, "-c", _CHILD, str(path), str(chunk_seconds)], stdout=subprocess.PIPE,
                            text=True)
    try:
        pid, t0 = proc.stdout.readline().split()
        writer_pid, t0 = int(pid), float(t0)
        time.sleep(seconds)
        if kill_writer:
            os.kill(writer_pid, signal.SIGKILL)  # both at once: the writer first, so it cannot finish
        t_kill = time.monotonic() - t0
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
    if not kill_writer:  # the writer sees its pipe close and finishes the file
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline:
            try:
                os.kill(writer_pid, 0)
            except ProcessLookupError:
                break
            time.sleep(0.02)
    return t_kill


def _default_reader_messages(path):
    """All messages through the mcap library's default (indexed) reader."""
    from mcap.reader import make_reader

    with open(path, "rb") as fh:
        return list(make_reader(fh).iter_messages())


def test_kill_minus_9_of_loop_and_writer_then_recover(tmp_path, run_cli):
    """kill -9 of a 500 Hz run (writer too): the default reader fails; after `log recover` it opens the log,
    which holds the data up to at most 0.5 s (the chunk time) before the kill."""
    p = tmp_path / "killed.mcap"
    t_kill = _run_and_kill(p, chunk_seconds=0.5, seconds=2.2, kill_writer=True)
    partial = tmp_path / "killed.partial.mcap"
    assert not p.exists() and partial.exists()
    with pytest.raises(Exception):  # RecordLengthLimitExceeded, EndOfFile...: a killed log has no summary
        _default_reader_messages(partial)
    with pytest.warns(TruncatedLogWarning):
        streamed = read_run(partial)  # the stream reader reads it as it is
    code, out, err = run_cli("log", "recover", str(p), "--json")
    assert code == 0, err
    d = json.loads(out)
    assert d["out"] == str(p) and not d["complete"] and not partial.exists()
    msgs = _default_reader_messages(p)
    assert len(msgs) == d["messages"] == streamed.messages
    run = read_run(p)
    assert not run.truncated
    t = run.force.t
    # the three topics up to the same tick (a chunk may end between a tick's messages)
    assert 0 <= t.size - run.rpm.t.size <= 1 and 0 <= t.size - len(run.safety.state) <= 1
    assert np.all(np.diff(t) > 0)
    assert t_kill - 0.5 - 0.05 <= t[-1] <= t_kill + 0.05, (t[-1], t_kill)  # 50 ms: the kill's own latency
    # 500 Hz up to there: no tick missing from what was written
    assert t.size == pytest.approx(t[-1] * 500, rel=0.03)
    np.testing.assert_array_equal(run.force.measured_n, 19.0 + np.arange(t.size) % 7)


def test_kill_minus_9_of_the_loop_alone_the_writer_finishes(tmp_path):
    """The loop's process killed, its writer alive: the partial log is finished, indexed, within 20 ms of the kill."""
    p = tmp_path / "run.mcap"
    p.write_bytes(b"an older log")
    t_kill = _run_and_kill(p, chunk_seconds=0.5, seconds=1.5, kill_writer=False)
    assert p.read_bytes() == b"an older log"  # a run that did not finish never replaces a log
    msgs = _default_reader_messages(tmp_path / "run.partial.mcap")
    force = [m for m in msgs if m[1].topic == T.FORCE]
    t_last = max(m[2].log_time for m in force) / 1e9
    assert t_kill - 0.02 - 0.05 <= t_last <= t_kill + 0.05, (t_last, t_kill)
    assert len(force) == pytest.approx(t_last * 500, rel=0.03)


def test_a_failed_run_never_touches_the_existing_log(tmp_path):
    p = tmp_path / "run.mcap"
    _full_log(p, n=50)
    before = p.read_bytes()
    with pytest.raises(ZeroDivisionError):
        with RunLogger(p) as log:  # a run that fails after logging
            log.log_force(0.0, 20.0, 19.0, 1e-3)
            1 / 0
    assert p.read_bytes() == before
    kept = read_run(tmp_path / "run.partial.mcap")  # the failed run's own log, finished
    assert kept.force.measured_n.tolist() == [19.0] and not kept.truncated
    with pytest.raises(InputError, match="did not finish"):  # and it is never overwritten either
        RunLogger(p)
    (tmp_path / "run.partial.mcap").unlink()
    try:  # a failure before anything was logged (a bad option): no partial file is left
        log = RunLogger(p)
        raise ValueError("bad option")
    except ValueError:
        log.close()
    assert p.read_bytes() == before and not (tmp_path / "run.partial.mcap").exists()
    with RunLogger(p) as log:  # a clean close replaces it
        log.log_rpm(0.0, 6000.0)
    assert read_run(p).rpm.rpm.tolist() == [6000.0]


@pytest.mark.parametrize("bad", [["--trigger", "nan"], ["--input", "script:missing.csv"]])
def test_teleop_bad_option_keeps_the_log(tmp_path, run_cli, bad):
    p = tmp_path / "existing.mcap"
    _full_log(p, n=40)
    before = p.read_bytes()
    code, out, err = run_cli("teleop", "--fast", "--duration", "0.5", "--log", str(p), *bad)
    assert code == 2 and "Traceback" not in err
    assert p.read_bytes() == before and not (tmp_path / "existing.partial.mcap").exists()


def test_recover_a_truncated_finished_log_in_place(tmp_path, run_cli):
    """A finished log cut in the middle (copied off a full disk): recovered in place, a prefix of the original."""
    p = tmp_path / "run.mcap"
    _full_log(p, n=200, chunk_bytes=2048)
    full = read_run(p)
    data = p.read_bytes()
    p.write_bytes(data[: int(len(data) * 0.6)])
    code, out, err = run_cli("log", "recover", str(p), "--json")
    assert code == 0, err
    d = json.loads(out)
    run = read_run(p)
    assert not run.truncated and 0 < run.force.t.size < 200 and d["messages"] == run.messages
    k = run.force.t.size
    np.testing.assert_array_equal(run.force.measured_n, full.force.measured_n[:k])
    assert len(_default_reader_messages(p)) == run.messages
    assert run.metadata["robosand"]["k_p"] == "1.362e-9"


def test_recover_bad_input(tmp_path, run_cli):
    code, out, err = run_cli("log", "recover", str(tmp_path / "none.mcap"))
    assert code == 2 and "none.mcap" in err
    q = tmp_path / "x.mcap"
    q.write_bytes(b"not an mcap at all")
    code, out, err = run_cli("log", "recover", str(q))
    assert code == 2 and "not an MCAP" in err and q.read_bytes() == b"not an mcap at all"
    # the partial of RUN.mcap when RUN.mcap exists: never overwritten without --out
    _full_log(tmp_path / "a.mcap", n=10)
    (tmp_path / "a.partial.mcap").write_bytes((tmp_path / "a.mcap").read_bytes()[:300])
    before = (tmp_path / "a.mcap").read_bytes()
    code, out, err = run_cli("log", "recover", str(tmp_path / "a.partial.mcap"))
    assert code == 2 and "--out" in err and (tmp_path / "a.mcap").read_bytes() == before


from hypothesis import HealthCheck, given, settings, strategies as st  # noqa: E402

_MAGIC = b"\x89MCAP0\r\n"


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(junk=st.binary(max_size=400), keep=st.integers(min_value=0, max_value=4000), flip=st.integers(0, 4000))
def test_any_bytes_read_without_traceback(tmp_path_factory, junk, keep, flip):
    """Random tails, cuts and flipped bytes after a valid start: a Run or an InputError, never a crash."""
    base = tmp_path_factory.getbasetemp() / "hyp_base.mcap"
    if not base.exists():
        _full_log(base, n=20, chunk_bytes=512)
    data = bytearray(base.read_bytes()[:keep])
    if 8 < flip < len(data):
        data[flip] ^= 0xFF
    p = tmp_path_factory.getbasetemp() / "hyp.mcap"
    p.write_bytes(bytes(data) + junk)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            run = read_run(p)
        except InputError:
            assert not bytes(data + junk).startswith(_MAGIC)
            return
    assert run.messages >= 0 and run.force.t.size == run.force.measured_n.size


def test_a_tick_row_is_the_six_messages_of_the_six_calls(tmp_path):
    """log_tick packs a tick into one row; the writer turns it into the same six messages, byte for byte and in the
    same order, as the six typed calls, with states, buttons and faults changing and other topics in between."""
    from mcap.reader import make_reader

    g = Grid.covering(-0.01, 0.01, -0.01, 0.01, 5e-3)
    rng = np.random.default_rng(7)
    names = ("gantry_x", "gantry_y", "gantry_z", "arm_yaw", "arm_shoulder", "arm_wrist_pitch", "arm_wrist_roll")
    states = ("idle", "approach", "sanding", "retract")
    ticks = []
    for i in range(700):
        inp = TeleopInput(i * 1e-3, stick_x=float(rng.uniform(-1, 1)), stick_y=float(rng.uniform(-1, 1)),
                          trigger=float(rng.uniform()),
                          buttons=frozenset(str(b) for b in rng.choice(["a", "x", "start"], size=i % 3, replace=False)),
                          connected=bool(i % 5))
        faults = () if i % 97 else (("ft_timeout",) if i % 2 else ("overrun", "ft_timeout"))
        ticks.append((i * 1e-3 + 1e-9 * i, *rng.normal(size=3), float(rng.uniform(0, 6000)), rng.normal(size=3),
                      list(rng.normal(size=4)), names, rng.normal(size=7), inp, states[(i // 50) % 4], faults))
    ticks[3] = (*ticks[3][:4], float("nan"), *ticks[3][5:])  # a NaN rpm (null in JSON)

    def write(path, packed):
        with RunLogger(path, chunk_bytes=2048) as log:
            for i, a in enumerate(ticks):
                if packed:
                    log.log_tick(*a)
                else:
                    t, fr, fm, d, rpm, pos, quat, nm, q, inp, state, faults = a
                    log.log_force(t, fr, fm, d)
                    log.log_rpm(t, rpm)
                    log.log_pose(t, pos, quat)
                    log.log_joints(t, nm, q)
                    log.log_input(t, inp)
                    log.log_safety(t, state, faults)
                if i % 100 == 0:
                    log.log_depth(a[0], g, np.full(g.shape, 1e-6 * i))
                    log.log("/custom/thing", a[0], {"i": i})
        with open(path, "rb") as fh:
            return [(c.topic, m.log_time, m.sequence, m.data) for _, c, m in make_reader(fh).iter_messages(log_time_order=False)]

    a, b = write(tmp_path / "six.mcap", False), write(tmp_path / "row.mcap", True)
    assert len(a) == 700 * 6 + 14
    assert a == b
    run = read_run(tmp_path / "row.mcap")
    assert run.force.t.size == 700 and np.isnan(run.rpm.rpm[3])
    assert run.safety.state[120] == "sanding" and list(run.safety.faults[97]) == ["ft_timeout"]


_OPERATOR_LOOP_CHILD = textwrap.dedent("""
    import os, signal, sys
    import numpy as np
    from robosand.app.session import build_twin_run
    from robosand.config import Config
    from robosand.runtime.runlog import RunLogger
    log = RunLogger(sys.argv[1])
    cfg = Config().replace("teleop", scan_lines=60, scan_beams=60)  # a coarse scan: the run starts sooner
    run = build_twin_run(cfg, rate=float(sys.argv[3]), logger=log)
    t_kill, publish = float(sys.argv[2]), run.loop.publish
    print(log._proc.pid, flush=True)

    def publish_then_die(st):                # the tick at t_kill is logged, then the loop's process is killed
        publish(st)
        if st.t >= t_kill:
            np.save(sys.argv[4], run.loop.record.arrays()["t"])  # the loop's own ticks, for the test
            print(repr(st.t), flush=True)
            os.kill(os.getpid(), signal.SIGKILL)

    run.loop.publish = publish_then_die
    run.loop.run(10.0, realtime=True)
""")


def test_kill_minus_9_of_the_operator_loop_at_a_known_time(tmp_path):
    """The operator loop at 1 kHz with its run log, its process killed by SIGKILL right after the tick at 1.2 s of
    its clock: the writer finishes the partial log (indexed), whose last tick is at most the loop's hand-over
    interval (20 ms) and a tick before the kill (the target: at most 0.5 s lost), with every tick up to there."""
    from robosand.runtime.runlog.writer import SEND_SECONDS

    p, rate = tmp_path / "run.mcap", 1000.0
    proc = subprocess.run([sys.executable, "-c", _OPERATOR_LOOP_CHILD, str(p), "1.2", str(rate), str(tmp_path / "t.npy")],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == -signal.SIGKILL, proc.stderr[-2000:]
    writer_pid, t_kill = proc.stdout.split()
    t_kill = float(t_kill)
    deadline = time.monotonic() + 20
    while time.monotonic() < deadline:  # the writer sees its pipe close and finishes the file
        try:
            os.kill(int(writer_pid), 0)
        except ProcessLookupError:
            break
        time.sleep(0.02)
    assert not p.exists()
    msgs = _default_reader_messages(tmp_path / "run.partial.mcap")  # finished: the indexed reader reads it
    ns = np.array(sorted(m[2].log_time for m in msgs if m[1].topic == T.FORCE))
    ticks = ns / 1e9
    lost = t_kill - ticks[-1]
    assert 0.0 <= lost <= SEND_SECONDS + 2.0 / rate <= 0.5, (lost, t_kill)
    # every tick the loop made up to there, none twice (a late tick skips the periods it missed: the loop's times)
    loop_t = np.load(tmp_path / "t.npy")
    assert loop_t[-1] == t_kill and len(ticks) > 0.5 * len(loop_t)
    np.testing.assert_array_equal(ns, (loop_t[:len(ticks)] * 1e9).astype(np.int64))
    assert all(sum(1 for m in msgs if m[1].topic == topic) == len(ticks)
               for topic in (T.RPM, T.POSE, T.JOINTS, T.INPUT, T.SAFETY))
