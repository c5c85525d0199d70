"""The Net F/T driver: a connected UDP socket and a reader thread keeping the latest sample
(see :mod:`robosand.devices.netft`)."""

from __future__ import annotations

import collections
import socket
import threading
import time
from dataclasses import dataclass, field

import numpy as np

from ...errors import InputError, require_positive
from ...ports import Wrench
from .. import DeviceError, SensorTimeout
from .protocol import (CMD_SET_BIAS, CMD_START_REALTIME, CMD_STOP, LATE_WINDOW, RDT_PORT, RECORD, check_counts,
                       parse_address, request, status_bits)

@dataclass
class NetFTStats:
    """What the reader thread saw."""

    received: int = 0  # records taken (in sequence)
    dropped: int = 0  # RDT sequence numbers skipped and never seen (lost datagrams)
    malformed: int = 0  # datagrams that are not one 36-byte record
    late: int = 0  # behind the newest record taken (reordered or duplicated): not taken
    out_of_window: int = 0  # too far from the stream (wild, or a reboot before the resync): not taken
    resyncs: int = 0  # times the driver followed a new sequence (a sensor reboot)
    stale_reads: int = 0  # read() calls with no new sample
    status_faults: int = 0  # records taken with a status word != 0
    status_seen: int = 0  # OR of the nonzero status words
    last_seq: int | None = None
    first_t: float | None = None
    last_t: float | None = None
    last_status: int = 0
    errors: list[str] = field(default_factory=list)

    @property
    def out_of_order(self) -> int:
        """Datagrams not taken for their sequence number (late + out of the window)."""
        return self.late + self.out_of_window

    def summary(self) -> str:
        """``5 taken, 4 malformed, 3 late, ...``: what arrived, for error messages."""
        parts = [f"{self.received} taken"]
        for n, what in ((self.malformed, "malformed"), (self.late, "late (behind the newest)"),
                        (self.out_of_window, "out of the sequence window"), (self.dropped, "lost in sequence"),
                        (self.resyncs, "resynchronisations")):
            if n:
                parts.append(f"{n} {what}")
        if self.status_faults:
            parts.append(f"{self.status_faults} with sensor status {status_bits(self.status_seen)}")
        return ", ".join(parts)

    @property
    def rate_hz(self) -> float:
        if self.first_t is None or self.last_t is None or self.received < 2 or self.last_t <= self.first_t:
            return 0.0
        return (self.received - 1) / (self.last_t - self.first_t)


class NetFT:
    """An ATI Net F/T over RDT; implements :class:`~robosand.ports.ForceSensor`.

    Parameters
    ----------
    host : str
        The sensor's address (or ``HOST:PORT``).
    port : int
        RDT port (49152).
    counts_per_force, counts_per_torque : float
        Counts per N and per N m (the sensor's calibration page; default 1e6); finite, in 1..1e9.
    timeout : float
        Seconds without a sample before :meth:`read` raises :class:`SensorTimeout`.
    clock : callable
        The loop's clock (s) used to stamp samples.
    buffer : int
        Samples kept for :meth:`collect` and :meth:`tare`.
    window : int
        Sequence numbers ahead of the newest record that are still the same stream.
    resync : int
        Consecutive out-of-window records (in sequence among themselves) that make a new stream.
    start : bool
        Start streaming at once (command 2).
    """

    def __init__(self, host: str, port: int = RDT_PORT, *, counts_per_force: float = 1e6,
                 counts_per_torque: float = 1e6, timeout: float = 0.5, clock=time.monotonic,
                 buffer: int = 65536, start: bool = True, window: int = 10_000, resync: int = 3):
        if host.startswith("[") or host.count(":") == 1:
            host, port = parse_address(host, port)
        counts_per_force = check_counts(counts_per_force, "counts_per_force")
        counts_per_torque = check_counts(counts_per_torque, "counts_per_torque")
        require_positive("timeout", timeout)
        if int(window) < 1 or int(resync) < 2:
            raise InputError(f"window, resync: need window >= 1 and resync >= 2, got {window!r}, {resync!r}")
        self.window, self.resync = int(window), int(resync)
        self.host, self.port = host, int(port)
        self.counts_per_force = float(counts_per_force)
        self.counts_per_torque = float(counts_per_torque)
        self.timeout = float(timeout)
        self.clock = clock
        self.stats = NetFTStats()
        self.bias = np.zeros(6)
        self._scale = np.array([1 / self.counts_per_force] * 3 + [1 / self.counts_per_torque] * 3)
        try:
            infos = socket.getaddrinfo(host, self.port, type=socket.SOCK_DGRAM)
        except (socket.gaierror, UnicodeError, ValueError) as exc:
            raise InputError(f"--address: cannot resolve {host!r} ({exc})") from None
        fam, _, _, _, addr = infos[0]
        self._sock = socket.socket(fam, socket.SOCK_DGRAM)
        self._sock.settimeout(0.05)  # the reader wakes up to check for close()
        try:
            self._sock.connect(addr)  # also filters out datagrams from other hosts
        except OSError as exc:
            self._sock.close()
            raise DeviceError(f"Net F/T {host}:{self.port}: cannot connect ({exc.strerror or exc})") from None
        self._latest: tuple | None = None  # (t, seq, status, counts(6,))
        self._read_seq: int | None = None
        self._buf: collections.deque = collections.deque(maxlen=int(buffer))
        self._candidates: list[int] = []  # out-of-window sequence numbers that may be a new stream
        self._missing: set[int] = set()  # sequence numbers counted lost (a late one removes itself)
        self._stop = threading.Event()
        self._error: str | None = None
        self._started_at: float | None = None
        self._last_wall = 0.0  # monotonic time of the last datagram (liveness, whatever the loop's clock)
        self._thread = threading.Thread(target=self._reader, name=f"netft-{host}:{self.port}", daemon=True)
        self._thread.start()
        if start:
            self.start()

    # -- commands
    def _send(self, command: int, count: int = 0) -> None:
        try:
            self._sock.send(request(command, count))
        except OSError as exc:
            raise DeviceError(f"Net F/T {self.host}:{self.port}: cannot send ({exc.strerror or exc})") from None

    def start(self, count: int = 0) -> None:
        """Start high-speed real-time streaming (``count`` samples, 0 = until :meth:`stop`)."""
        self._started_at = time.monotonic()
        self._send(CMD_START_REALTIME, count)

    def stop(self) -> None:
        """Stop streaming."""
        self._send(CMD_STOP, 0)

    def sensor_bias(self) -> None:
        """Ask the sensor to tare itself (command 0x42, its own software bias)."""
        self._send(CMD_SET_BIAS, 0)

    # -- reader thread
    def _reader(self) -> None:
        size = RECORD.size
        unpack = RECORD.unpack
        while not self._stop.is_set():
            try:
                data = self._sock.recv(2048)
            except socket.timeout:
                continue
            except ConnectionRefusedError:
                # ICMP port unreachable: nothing listens at that address
                self._error = "connection refused (no RDT server at that address and port)"
                continue
            except OSError as exc:
                if self._stop.is_set():
                    return
                self._error = f"receive failed ({exc.strerror or exc})"
                time.sleep(0.01)
                continue
            if len(data) != size:
                self.stats.malformed += 1
                continue
            self._take(self.clock(), unpack(data))

    def _take(self, t: float, rec: tuple) -> None:
        """Sort one record by its sequence number (see the module docstring) and keep it if it is in sequence."""
        st = self.stats
        seq = rec[0]
        last = st.last_seq
        if last is not None:
            ahead = (seq - last) & 0xFFFFFFFF
            if ahead == 0 or ahead > 0x7FFFFFFF:  # at or behind the newest: late (reordered) or a duplicate
                behind = (last - seq) & 0xFFFFFFFF
                if behind <= LATE_WINDOW:
                    st.late += 1
                    if seq in self._missing:  # it was counted lost; it only came late
                        self._missing.discard(seq)
                        st.dropped -= 1
                    return
            if not 0 < ahead <= self.window:
                cand = self._candidates
                if cand and 0 < (seq - cand[-1]) & 0xFFFFFFFF <= self.window:
                    cand.append(seq)
                else:
                    cand[:] = [seq]
                if len(cand) < self.resync:
                    st.out_of_window += 1
                    return
                st.resyncs += 1  # a new stream (the sensor rebooted): follow it from this record on
                cand.clear()
                self._missing.clear()
                last = None
            else:
                self._candidates.clear()
                if ahead > 1:
                    st.dropped += ahead - 1
                    if len(self._missing) < 4 * self.window:
                        self._missing.update((last + k) & 0xFFFFFFFF for k in range(1, ahead))
        st.last_seq = seq
        status = rec[2]
        counts = np.array(rec[3:], dtype=float)
        if status:
            st.status_faults += 1
            st.status_seen |= status
            counts[:] = np.nan  # the sensor says its reading is not valid: the force is unknown
        st.received += 1
        self._last_wall = time.monotonic()
        if st.first_t is None:
            st.first_t = t
        st.last_t = t
        st.last_status = status
        sample = (t, seq, status, counts)
        self._latest = sample  # one reference assignment: atomic for the loop's thread
        self._buf.append(sample)
        self._error = None

    # -- reading
    def read(self) -> Wrench:
        """The latest sample, bias removed (never blocks).

        ``fresh`` is False when no new sample came since the last call. Raises
        :class:`SensorTimeout` when no sample came for ``timeout`` seconds.
        """
        s = self._latest
        if s is None:
            self._raise_if_late(None)
            self.stats.stale_reads += 1
            return Wrench(self.clock(), np.zeros(3), np.zeros(3), seq=0, fresh=False)
        self._raise_if_late(s)
        t, seq, status, counts = s
        fresh = seq != self._read_seq
        if not fresh:
            self.stats.stale_reads += 1
        self._read_seq = seq
        v = counts * self._scale - self.bias
        return Wrench(t, v[:3], v[3:], seq=int(seq), fresh=fresh, status=int(status))

    def _raise_if_late(self, s) -> None:
        now = time.monotonic()
        if s is None:
            since = self._started_at if self._started_at is not None else now
            late = now - since > self.timeout
        else:
            late = now - self._last_wall > self.timeout
        if late:
            what = "no data" if s is None else "no new data"
            raise SensorTimeout(f"Net F/T {self.host}:{self.port}: timeout, {what} within {self.timeout:g} s"
                                f"{self._why()}")

    def _why(self) -> str:
        """What arrived (by kind) and the last socket error, for a timeout's message."""
        st = self.stats
        arrived = st.received + st.malformed + st.late + st.out_of_window
        s = f" ({st.summary()})" if arrived else " (no datagram arrived)"
        return s + (f": {self._error}" if self._error else "")

    def collect(self, n: int, timeout: float | None = None) -> np.ndarray:
        """The next ``n`` samples as an (n, 7) array: t, fx, fy, fz, tx, ty, tz (SI, bias removed).

        Raises :class:`SensorTimeout` when a gap between samples exceeds ``timeout``.
        """
        if n < 1:
            raise InputError(f"--samples: must be at least 1, got {n}")
        timeout = self.timeout if timeout is None else timeout
        # the next samples: what arrived within the last timeout counts (a stream that has just
        # started may already have delivered its first ones), older ones are stale
        now = self.clock()
        while self._buf and self._buf[0][0] < now - timeout:
            self._buf.popleft()
        out = []
        last = time.monotonic()
        while len(out) < n:
            if self._buf:
                out.append(self._buf.popleft())
                last = time.monotonic()
                continue
            if time.monotonic() - last > timeout:
                raise SensorTimeout(f"Net F/T {self.host}:{self.port}: timeout, got {len(out)} of {n} samples, "
                                    f"then none within {timeout:g} s{self._why()}")
            time.sleep(0.0005)
        t = np.array([s[0] for s in out])
        v = np.array([s[3] for s in out]) * self._scale - self.bias
        return np.column_stack([t, v])

    def tare(self, n: int = 100, *, sensor: bool = False) -> np.ndarray:
        """Zero the sensor: the bias becomes the mean of the next ``n`` samples (software).

        ``sensor=True`` first sends the sensor's own bias command (0x42). Returns the bias
        (fx, fy, fz, tx, ty, tz) in N and N m.
        """
        if sensor:
            self.sensor_bias()
        old = self.bias
        self.bias = np.zeros(6)
        try:
            data = self.collect(n)
        except Exception:
            self.bias = old
            raise
        if not np.isfinite(data[:, 1:]).all():
            self.bias = old
            raise DeviceError(f"Net F/T {self.host}:{self.port}: cannot tare, the sensor reports status "
                              f"{status_bits(self.stats.status_seen)}")
        self.bias = data[:, 1:].mean(axis=0)
        return self.bias.copy()

    def close(self) -> None:
        """Stop streaming and the reader thread; close the socket. Safe to call twice."""
        if self._stop.is_set():
            return
        try:
            self._sock.send(request(CMD_STOP, 0))
        except OSError:
            pass
        self._stop.set()
        self._thread.join(timeout=1.0)
        self._sock.close()

    def __enter__(self) -> "NetFT":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
