"""ATI Net F/T force/torque sensor over RDT (Raw Data Transfer, UDP port 49152).

The sensor between the arm and the sander (thesis 2.1) measures the contact
force that the force loop (Fig. 6.6) tracks. RDT: the host sends 8-byte
requests ``!HHI`` (header 0x1234, command, sample count; 0 = until stopped):

====  =================================================
0     stop streaming
2     start high-speed real-time streaming
0x42  set software bias (the sensor tares itself)
====  =================================================

and the sensor answers with one 36-byte record ``!IIIiiiiii`` per datagram:
RDT sequence, F/T sequence, status, Fx Fy Fz Tx Ty Tz in counts (force =
counts / counts-per-force; the Net F/T's default is 1,000,000 for both).

:class:`NetFT` keeps the latest sample from a reader thread, so
:meth:`NetFT.read` never blocks the loop: it returns a
:class:`~robosand.ports.Wrench` with ``fresh=False`` when no new
sample came since the last read, and raises :class:`~robosand.devices.SensorTimeout`
when none came within ``timeout``. Sequence gaps (dropped datagrams),
malformed datagrams and stale reads are counted in :attr:`NetFT.stats`.

Examples
--------
>>> with NetFT("192.168.1.1") as ft:          # doctest: +SKIP
...     ft.tare()                             # software bias: mean of 100 samples
...     w = ft.read()                         # w.force, w.torque (N, N m), w.seq, w.fresh
"""

from __future__ import annotations

import collections
import socket
import struct
import threading
import time
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError, require_positive
from ..ports import Wrench
from . import DeviceError, SensorTimeout

__all__ = ["NetFT", "NetFTStats", "parse_record", "parse_records", "request", "parse_address",
           "RDT_PORT", "HEADER", "CMD_STOP", "CMD_START_REALTIME", "CMD_SET_BIAS", "RECORD"]

RDT_PORT = 49152
HEADER = 0x1234
CMD_STOP = 0x0000
CMD_START_REALTIME = 0x0002
CMD_SET_BIAS = 0x0042
REQUEST = struct.Struct("!HHI")
RECORD = struct.Struct("!IIIiiiiii")
RECORD_DTYPE = np.dtype([("rdt_seq", ">u4"), ("ft_seq", ">u4"), ("status", ">u4"), ("ft", ">i4", 6)])


def request(command: int, count: int = 0) -> bytes:
    """An RDT request datagram."""
    return REQUEST.pack(HEADER, command, count)


def parse_record(data: bytes) -> tuple:
    """(rdt_seq, ft_seq, status, fx, fy, fz, tx, ty, tz) of one 36-byte record (counts)."""
    if len(data) != RECORD.size:
        raise ValueError(f"RDT record must be {RECORD.size} bytes, got {len(data)}")
    return RECORD.unpack(data)


def parse_records(buf: bytes) -> np.ndarray:
    """Many concatenated records at once, as a structured array (for bulk data, benchmarks)."""
    if len(buf) % RECORD.size:
        raise ValueError(f"{len(buf)} bytes is not a whole number of {RECORD.size}-byte RDT records")
    return np.frombuffer(buf, dtype=RECORD_DTYPE)


def parse_address(address: str, default_port: int = RDT_PORT, option: str = "--address") -> tuple[str, int]:
    """``HOST``, ``HOST:PORT`` or ``[IPv6]:PORT`` -> (host, port); bad forms are InputErrors."""
    a = address.strip()
    if not a:
        raise InputError(f"{option}: empty address")
    port_s = None
    if a.startswith("["):
        host, sep, rest = a[1:].partition("]")
        if not sep:
            raise InputError(f"{option}: {address!r}: missing ']' after an IPv6 address")
        if rest:
            if not rest.startswith(":"):
                raise InputError(f"{option}: {address!r}: expected [HOST]:PORT")
            port_s = rest[1:]
    elif a.count(":") == 1:
        host, port_s = a.split(":")
    else:
        host = a  # a bare IPv6 address has several colons and no port
    if not host:
        raise InputError(f"{option}: {address!r}: missing host")
    port = default_port
    if port_s is not None:
        if not (port_s.isascii() and port_s.isdigit()) or not 0 < int(port_s) < 65536:  # '²'.isdigit() is True
            raise InputError(f"{option}: {address!r}: port must be a number in 1..65535")
        port = int(port_s)
    return host, port


@dataclass
class NetFTStats:
    """What the reader thread saw."""

    received: int = 0  # good records
    dropped: int = 0  # missing RDT sequence numbers (lost datagrams)
    malformed: int = 0  # datagrams that are not one 36-byte record
    stale_reads: int = 0  # read() calls with no new sample
    out_of_order: int = 0
    first_t: float | None = None
    last_t: float | None = None
    last_status: int = 0
    errors: list[str] = field(default_factory=list)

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
        Counts per N and per N m (the sensor's calibration page; default 1e6).
    timeout : float
        Seconds without a sample before :meth:`read` raises :class:`SensorTimeout`.
    clock : callable
        The loop's clock (s) used to stamp samples.
    buffer : int
        Samples kept for :meth:`collect` and :meth:`tare`.
    start : bool
        Start streaming at once (command 2).
    """

    def __init__(self, host: str, port: int = RDT_PORT, *, counts_per_force: float = 1e6,
                 counts_per_torque: float = 1e6, timeout: float = 0.5, clock=time.monotonic,
                 buffer: int = 65536, start: bool = True):
        if host.startswith("[") or host.count(":") == 1:
            host, port = parse_address(host, port)
        if not counts_per_force > 0 or not counts_per_torque > 0:
            raise InputError("counts per force and per torque must be positive")
        require_positive("timeout", timeout)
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
        last_seq = None
        st = self.stats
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
            t = self.clock()
            if len(data) != size:
                st.malformed += 1
                continue
            rec = unpack(data)
            seq = rec[0]
            if last_seq is not None:
                gap = (seq - last_seq) & 0xFFFFFFFF
                if gap == 0 or gap > 0x7FFFFFFF:
                    st.out_of_order += 1
                    continue  # a duplicate or a late datagram: keep the newer sample
                st.dropped += gap - 1
            last_seq = seq
            counts = np.array(rec[3:], dtype=float)
            st.received += 1
            self._last_wall = time.monotonic()
            if st.first_t is None:
                st.first_t = t
            st.last_t = t
            st.last_status = rec[2]
            sample = (t, seq, rec[2], counts)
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
            why = f": {self._error}" if self._error else ""
            what = "no data" if s is None else "no new data"
            raise SensorTimeout(f"Net F/T {self.host}:{self.port}: timeout, {what} within {self.timeout:g} s{why}")

    def collect(self, n: int, timeout: float | None = None) -> np.ndarray:
        """The next ``n`` samples as an (n, 7) array: t, fx, fy, fz, tx, ty, tz (SI, bias removed).

        Raises :class:`SensorTimeout` when a gap between samples exceeds ``timeout``.
        """
        if n < 1:
            raise InputError(f"--samples: must be at least 1, got {n}")
        timeout = self.timeout if timeout is None else timeout
        self._buf.clear()
        out = []
        last = time.monotonic()
        while len(out) < n:
            if self._buf:
                out.append(self._buf.popleft())
                last = time.monotonic()
                continue
            if time.monotonic() - last > timeout:
                why = f": {self._error}" if self._error else ""
                raise SensorTimeout(f"Net F/T {self.host}:{self.port}: timeout, got {len(out)} of {n} samples, "
                                    f"then none within {timeout:g} s{why}")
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
