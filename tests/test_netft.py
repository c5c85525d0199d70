"""The Net F/T driver against an RDT responder on loopback (a UDP server thread written here)."""

from __future__ import annotations

import json
import socket
import struct
import threading
import time

import numpy as np
import pytest

from robosand.devices import SensorTimeout
from robosand.devices.netft import (CMD_SET_BIAS, CMD_START_REALTIME, CMD_STOP, HEADER, NetFT, parse_address,
                                    parse_record, parse_records)
from robosand.errors import InputError

CPF = 1_000_000  # the Net F/T's default counts per force / torque


class RdtResponder:
    """A fake Net F/T: answers RDT requests on 127.0.0.1 with 36-byte records at ``rate`` Hz.

    ``gap_every``: skip one RDT sequence number every that many records (a lost datagram);
    ``malformed_every``: send a 20-byte datagram every that many records; ``silent``: never answer.
    Bounded: it stops by itself after ``max_seconds``.
    """

    def __init__(self, rate=1000.0, wrench=(1.0, -2.0, 30.0, 0.1, 0.2, -0.3), noise=0.0, gap_every=0,
                 malformed_every=0, silent=False, max_seconds=10.0):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.01)
        self.port = self.sock.getsockname()[1]
        self.rate, self.wrench, self.noise = rate, np.array(wrench), noise
        self.gap_every, self.malformed_every, self.silent = gap_every, malformed_every, silent
        self.max_seconds = max_seconds
        self.commands: list[tuple[int, int, int]] = []
        self.sent = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self):
        rng = np.random.default_rng(0)
        t_end = time.monotonic() + self.max_seconds
        peer, streaming, t0, n, seq, remaining = None, False, 0.0, 0, 0, 0
        while not self._stop.is_set() and time.monotonic() < t_end:
            try:
                data, addr = self.sock.recvfrom(64)
                cmd = struct.unpack("!HHI", data)
                self.commands.append(cmd)
                if cmd[0] == HEADER and cmd[1] == CMD_START_REALTIME and not self.silent:
                    peer, streaming, t0, n, remaining = addr, True, time.monotonic(), 0, cmd[2]
                elif cmd[1] == CMD_STOP:
                    streaming = False
            except socket.timeout:
                pass
            if not streaming:
                continue
            due = int((time.monotonic() - t0) * self.rate) - n
            for _ in range(max(due, 0)):
                n += 1
                seq += 1
                if self.gap_every and n % self.gap_every == 0:
                    seq += 1  # a datagram lost on the wire
                if self.malformed_every and n % self.malformed_every == 0:
                    self.sock.sendto(b"\x00" * 20, peer)
                    continue
                w = self.wrench + self.noise * rng.standard_normal(6)
                counts = np.rint(w * CPF).astype(np.int64).tolist()
                self.sock.sendto(struct.pack("!IIIiiiiii", seq, 10 * seq, 0, *counts), peer)
                self.sent += 1
                if remaining and self.sent >= remaining:
                    streaming = False
                    break

    def close(self):
        self._stop.set()
        self._thread.join(2)
        # commands still queued on the socket (a client's last STOP can arrive while the thread is
        # busy sending or already stopping): read them so `commands` holds all that was sent
        self.sock.setblocking(False)
        try:
            while True:
                data, _ = self.sock.recvfrom(64)
                if len(data) == 8:
                    self.commands.append(struct.unpack("!HHI", data))
        except (BlockingIOError, OSError):
            pass
        self.sock.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def test_records_and_requests():
    raw = struct.pack("!IIIiiiiii", 7, 70, 0, 1_000_000, -2_000_000, 3, 4, 5, -6)
    assert parse_record(raw) == (7, 70, 0, 1_000_000, -2_000_000, 3, 4, 5, -6)
    arr = parse_records(raw * 3)
    assert arr["rdt_seq"].tolist() == [7, 7, 7] and arr["ft"][0, 1] == -2_000_000
    with pytest.raises(ValueError):
        parse_record(raw[:20])
    with pytest.raises(ValueError):
        parse_records(raw + b"x")


def test_streams_scales_and_reads_latest():
    with RdtResponder(rate=1000) as srv, NetFT("127.0.0.1", srv.port, timeout=1.0) as ft:
        data = ft.collect(200)
        # counts / counts-per-force: the responder's wrench in N and N m
        np.testing.assert_allclose(data[:, 1:].mean(axis=0), srv.wrench, atol=1e-6)
        w = ft.read()
        assert w.fresh and w.seq > 0
        np.testing.assert_allclose(w.force, srv.wrench[:3], atol=1e-6)
        np.testing.assert_allclose(w.torque, srv.wrench[3:], atol=1e-6)
        w2 = ft.read()  # immediately again: most likely the same sample
        if w2.seq == w.seq:
            assert not w2.fresh and ft.stats.stale_reads >= 1
        assert ft.stats.dropped == 0 and ft.stats.malformed == 0
        assert 500 < ft.stats.rate_hz < 1500
        assert srv.commands[0] == (HEADER, CMD_START_REALTIME, 0)
    assert srv.commands[-1][1] == CMD_STOP  # close() stops streaming


def test_counts_per_force_and_torque_are_configurable():
    with RdtResponder(rate=500) as srv, NetFT(f"127.0.0.1:{srv.port}", counts_per_force=2e6,
                                               counts_per_torque=5e5) as ft:
        m = ft.collect(50)[:, 1:].mean(axis=0)
    np.testing.assert_allclose(m[:3], srv.wrench[:3] / 2, atol=1e-6)
    np.testing.assert_allclose(m[3:], srv.wrench[3:] * 2, atol=1e-6)


def test_tare_software_and_sensor_bias():
    with RdtResponder(rate=1000, noise=0.05) as srv, NetFT("127.0.0.1", srv.port) as ft:
        bias = ft.tare(200, sensor=True)
        np.testing.assert_allclose(bias, srv.wrench, atol=0.02)  # mean of 200 samples, sigma 0.05
        after = ft.collect(300)[:, 1:].mean(axis=0)
        np.testing.assert_allclose(after, 0.0, atol=0.02)
        assert (HEADER, CMD_SET_BIAS, 0) in srv.commands


def test_gaps_and_malformed_are_counted():
    with RdtResponder(rate=1000, gap_every=10, malformed_every=25) as srv, NetFT("127.0.0.1", srv.port) as ft:
        ft.collect(300)
        st = ft.stats
        total = st.received + st.dropped  # sequence numbers seen or missed
        # one sequence number lost per 10 records, and one per malformed datagram (every 25th)
        assert st.dropped / total == pytest.approx(1 / 10 + 1 / 25, abs=0.02)
        assert st.malformed / total == pytest.approx(1 / 25, abs=0.01)
        assert st.late == 0 and st.out_of_window == 0 and st.resyncs == 0  # gaps only, no reordering
        w = ft.read()  # the newest record taken: its sequence number and the responder's wrench
        assert w.seq == st.last_seq and w.status == 0
        np.testing.assert_allclose(w.force, srv.wrench[:3], atol=1e-6)


def _rec(seq, wrench, status=0):
    counts = np.rint(np.asarray(wrench, dtype=float) * CPF).astype(np.int64).tolist()
    return struct.pack("!IIIiiiiii", seq, 10 * seq & 0xFFFFFFFF, status, *counts)


class ScriptedSender:
    """A Net F/T that answers the start command with a given list of datagrams at ``rate`` Hz, then falls silent."""

    def __init__(self, datagrams, rate=2000.0, delay=0.0):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(3.0)
        self.port = self.sock.getsockname()[1]
        self.datagrams, self.rate, self.delay = list(datagrams), rate, delay
        self.done = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self):
        try:
            data, peer = self.sock.recvfrom(64)
        except OSError:
            return
        time.sleep(self.delay)
        t0 = time.monotonic()
        for k, d in enumerate(self.datagrams):
            while time.monotonic() - t0 < k / self.rate:
                time.sleep(0.0002)
            self.sock.sendto(d, peer)
        self.done.set()

    def close(self):
        self._thread.join(5)
        self.sock.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _take_all(ft, srv):
    """Every sample the driver takes until the sender is done (the driver's buffer holds them all)."""
    assert srv.done.wait(5)
    time.sleep(0.05)
    return np.array([s[3] for s in ft._buf]) / CPF if ft._buf else np.zeros((0, 6))


A, B, WILD = (1.0, -2.0, 30.0, 0.1, 0.2, -0.3), (0.5, 0.5, 12.0, 0.0, 0.0, 0.05), (0, 0, 999.0, 0, 0, 0)


@pytest.mark.parametrize("start", [1, 5_000, 0xFFFFFFFF - 100])  # across the 32-bit wrap too
def test_wild_datagram_is_never_taken_and_the_stream_goes_on(start):
    seqs = [(start + k) & 0xFFFFFFFF for k in range(400)]
    grams = [_rec(s, A) for s in seqs[:200]] + [_rec((seqs[199] + 1_000_000_000) & 0xFFFFFFFF, WILD)]
    grams += [_rec(s, A) for s in seqs[200:]]
    with ScriptedSender(grams) as srv, NetFT("127.0.0.1", srv.port, timeout=2.0) as ft:
        taken = _take_all(ft, srv)
        st = ft.stats
        assert st.received == 400 and st.out_of_window == 1 and st.resyncs == 0 and st.dropped == 0
        assert taken.shape == (400, 6) and np.abs(taken[:, 2]).max() == pytest.approx(30.0)  # never 999 N
        w = ft.read()
        assert w.seq == seqs[-1] and w.force[2] == pytest.approx(30.0)


@pytest.mark.parametrize("uptime", [300, 20_000])
def test_sensor_reboot_resynchronises_after_three(uptime):
    """The sequence restarts at 1 (a reboot): after 3 in-sequence datagrams the driver follows it."""
    before = [_rec(s, A) for s in range(uptime - 299, uptime + 1)]
    after = [_rec(s, B) for s in range(1, 301)]
    with ScriptedSender(before + after) as srv, NetFT("127.0.0.1", srv.port, timeout=2.0) as ft:
        taken = _take_all(ft, srv)
        st = ft.stats
        assert st.resyncs == 1 and st.out_of_window == 2  # the reboot's seq 1 and 2 wait; seq 3 resyncs
        assert st.received == 300 + 298 and st.dropped == 0
        np.testing.assert_allclose(taken[:300, 2], 30.0, atol=1e-6)
        np.testing.assert_allclose(taken[300:, 2], 12.0, atol=1e-6)
        w = ft.read()
        assert w.seq == 300 and w.force[2] == pytest.approx(12.0)


def test_reordered_datagrams_are_late_not_lost():
    """Pairs swapped on the wire (2, 1, 4, 3, ...): nothing is lost; every second datagram came late."""
    order = [s for k in range(1, 401, 2) for s in (k + 1, k)]
    with ScriptedSender([_rec(s, A) for s in order]) as srv, NetFT("127.0.0.1", srv.port, timeout=2.0) as ft:
        _take_all(ft, srv)
        st = ft.stats
        # taken: 2, 4, ..., 400 (each skips one, counted lost until it comes late); late: 1, 3, ..., 399
        assert st.dropped == 0 and st.late == 200 and st.received == 200 and st.out_of_window == 0


def test_status_word_is_a_sensor_fault_read_as_nan():
    grams = [_rec(s, A) for s in range(1, 51)] + [_rec(s, (0, 0, 2000.0, 0, 0, 0), 0x80010000) for s in range(51, 61)]
    with ScriptedSender(grams) as srv, NetFT("127.0.0.1", srv.port, timeout=2.0) as ft:
        taken = _take_all(ft, srv)
        w = ft.read()
        st = ft.stats
    assert w.status == 0x80010000 and np.isnan(w.force).all()  # never 2000 N
    assert st.status_faults == 10 and st.status_seen == 0x80010000 and st.received == 60
    assert np.isnan(taken[50:]).all() and np.allclose(taken[:50, 2], 30.0)


def test_collect_keeps_the_samples_that_came_before_it_and_drops_stale_ones():
    """collect(n) right after the stream started: the samples already in the buffer are the next
    ones (a whole 100-sample burst in it gives all 100, never "99 of 100, then none"); samples
    older than the timeout are stale and not returned."""
    grams = [_rec(s, (0, 0, float(s), 0, 0, 0)) for s in range(1, 101)]
    with ScriptedSender(grams) as srv, NetFT("127.0.0.1", srv.port, timeout=0.3) as ft:
        assert srv.done.wait(5)
        time.sleep(0.05)  # every datagram taken before collect starts
        data = ft.collect(100)
        np.testing.assert_allclose(data[:, 3], np.arange(1, 101))  # fz of each datagram, in order
    grams = [_rec(s, (0, 0, 1.0, 0, 0, 0)) for s in range(1, 21)]
    with ScriptedSender(grams) as srv, NetFT("127.0.0.1", srv.port, timeout=0.2) as ft:
        assert srv.done.wait(5)
        time.sleep(0.4)  # older than the timeout: stale
        with pytest.raises(SensorTimeout):
            ft.collect(1)


def test_cli_status_fault_exit_1_names_the_bits(run_cli):
    grams = [_rec(s, (0, 0, -2000.0, 0, 0, 0), 0x80010000 if s % 2 else 0) for s in range(1, 101)]
    with ScriptedSender(grams) as srv:
        code, out, err = run_cli("ft", "read", "--address", f"127.0.0.1:{srv.port}", "--samples", "100", "--json")
    assert code == 1 and out == "" and "Traceback" not in err
    assert "0x80010000" in err and "bits 31, 16" in err and "in 50 of 100 samples" in err


def test_timeout_message_counts_what_arrived():
    """5 good, 4 malformed, 3 late (behind the newest), 2 far out of the window, then silence."""
    grams = [_rec(s, A) for s in range(10, 15)] + [b"\x00" * 20] * 4 + [_rec(s, A) for s in (11, 12, 13)]
    grams += [_rec(9_000_000, A), _rec(5_000_000, A)]
    with ScriptedSender(grams, delay=0.15) as srv, NetFT("127.0.0.1", srv.port, timeout=0.6) as ft:
        with pytest.raises(SensorTimeout) as ei:
            ft.collect(100)  # from before the first datagram
    msg = str(ei.value)
    assert "got 5 of 100 samples" in msg
    for part in ("5 taken", "4 malformed", "3 late", "2 out of the sequence window"):
        assert part in msg, msg
    assert "lost" not in msg  # 10..14 in sequence: nothing lost


@pytest.mark.parametrize("value", ["inf", "1e-320", "nan", "0", "-1", "1e12"])
def test_counts_per_unit_must_be_plausible(run_cli, value):
    for opt in ("--counts-per-force", "--counts-per-torque"):
        code, out, err = run_cli("ft", "read", "--address", "127.0.0.1:9", opt, value)
        assert code == 2 and opt in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
    with pytest.raises(InputError, match="counts_per_force"):
        NetFT("127.0.0.1", 9, counts_per_force=float(value), start=False)


def test_silent_sensor_times_out_quickly():
    with RdtResponder(silent=True) as srv, NetFT("127.0.0.1", srv.port, timeout=0.3) as ft:
        t0 = time.monotonic()
        w = ft.read()  # before the timeout: not fresh, no exception
        assert not w.fresh
        with pytest.raises(SensorTimeout, match="timeout"):
            ft.collect(10)
        time.sleep(0.05)
        with pytest.raises(SensorTimeout, match="timeout"):
            ft.read()
        assert time.monotonic() - t0 < 2.0


def test_sensor_that_stops_is_a_timeout():
    with RdtResponder(rate=1000) as srv, NetFT("127.0.0.1", srv.port, timeout=0.2) as ft:
        ft.collect(20)
        ft.stop()
        time.sleep(0.4)
        with pytest.raises(SensorTimeout, match="no new data"):
            ft.read()


def test_nobody_listening_says_so():
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()  # a free port: the kernel answers with port unreachable
    with NetFT("127.0.0.1", port, timeout=0.3) as ft:
        with pytest.raises(SensorTimeout, match="timeout"):
            ft.collect(5)


def test_addresses():
    assert parse_address("10.0.0.5") == ("10.0.0.5", 49152)
    assert parse_address("10.0.0.5:1234") == ("10.0.0.5", 1234)
    assert parse_address("[::1]:99") == ("::1", 99)
    assert parse_address("::1") == ("::1", 49152)
    for bad in ("", "host:", "host:abc", "host:70000", "[::1", ":49152", "[::1]x"):
        with pytest.raises(InputError):
            parse_address(bad)


def test_cli_read_json(run_cli):
    with RdtResponder(rate=1000) as srv:
        code, out, err = run_cli("ft", "read", "--address", f"127.0.0.1:{srv.port}", "--samples", "100", "--json")
    assert code == 0, err
    d = json.loads(out)
    assert d["samples"] == 100 and d["dropped"] == 0
    np.testing.assert_allclose(d["mean"], srv.wrench, atol=1e-6)
    assert 300 < d["rate_hz"] < 3000


def test_cli_silent_sensor_exit_1(run_cli):
    with RdtResponder(silent=True) as srv:
        t0 = time.monotonic()
        code, out, err = run_cli("ft", "read", "--address", f"127.0.0.1:{srv.port}", "--timeout", "0.2", "--json")
    assert code == 1 and "timeout" in err and out == ""
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert time.monotonic() - t0 < 3.0


def test_cli_bad_address_exit_2(run_cli):
    code, out, err = run_cli("ft", "read", "--address", "127.0.0.1:notaport")
    assert code == 2 and "--address" in err


from hypothesis import example, given, settings, strategies as st  # noqa: E402


@settings(max_examples=300, deadline=None)
@given(st.text(max_size=40))
@example("0:\u00b2")  # a superscript two is a digit to str.isdigit, not to int()
def test_parse_address_never_crashes(text):
    try:
        host, port = parse_address(text)
    except InputError as exc:
        assert str(exc).startswith("--address")
        return
    assert host and 0 < port < 65536
