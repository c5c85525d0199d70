"""The RDT wire format of the ATI Net F/T: requests, records, status words, addresses and the
counts-per-unit calibration (see :mod:`robosand.devices.netft`)."""

from __future__ import annotations

import math
import struct

import numpy as np

from ...errors import InputError

RDT_PORT = 49152
HEADER = 0x1234
CMD_STOP = 0x0000
CMD_START_REALTIME = 0x0002
CMD_SET_BIAS = 0x0042
REQUEST = struct.Struct("!HHI")
RECORD = struct.Struct("!IIIiiiiii")
LATE_WINDOW = 64  # a datagram at most this far behind the newest came late (reordered); further is out of window
COUNTS_RANGE = (1.0, 1e9)  # counts per N or N m: ATI calibrations are 1e6 (Net F/T default) up to a few 1e6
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


def check_counts(value, option: str) -> float:
    """A counts-per-force/torque value: finite and within :data:`COUNTS_RANGE`, else an InputError naming ``option``."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{option}: expected a number of counts per unit, got {value!r}") from None
    lo, hi = COUNTS_RANGE
    if not (math.isfinite(v) and lo <= v <= hi):
        raise InputError(f"{option}: {value!r} counts per unit is not plausible (expected a finite value in "
                         f"{lo:g}..{hi:g}; the Net F/T's default is 1e6)")
    return v


def status_bits(status: int) -> str:
    """``0x80010000 (bits 31, 16)``: an RDT status word and the numbers of its set bits."""
    bits = [b for b in range(31, -1, -1) if status >> b & 1]
    return f"0x{status:08x} (bit{'s' if len(bits) > 1 else ''} {', '.join(map(str, bits))})"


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
