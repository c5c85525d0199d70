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

Sequence numbers: a datagram is taken only when its RDT sequence number is
ahead of the newest one taken by at most ``window``. One at most
:data:`LATE_WINDOW` behind it arrived late (reordered or duplicated: never
taken, and a gap it fills is no longer counted as lost); one further away is
out of the window (a wild datagram, or a
sensor that rebooted with its sequence back at 1) and is never taken either.
``resync`` consecutive out-of-window datagrams that follow one another within
the window are a new stream: the driver resynchronises on it (a reboot), so a
single wild datagram never reaches the loop and a reboot costs ``resync - 1``
samples. A record whose RDT status word is not 0 is a sensor fault: it reads
as NaN (the force is unknown; the supervisor's non-finite-sample fault
retracts) with the status in :attr:`Wrench.status <robosand.ports.Wrench>`.

Examples
--------
>>> with NetFT("192.168.1.1") as ft:          # doctest: +SKIP
...     ft.tare()                             # software bias: mean of 100 samples
...     w = ft.read()                         # w.force, w.torque (N, N m), w.seq, w.fresh
"""

from __future__ import annotations

from .protocol import (CMD_SET_BIAS, CMD_START_REALTIME, CMD_STOP, COUNTS_RANGE, HEADER, LATE_WINDOW, RDT_PORT,
                       RECORD, RECORD_DTYPE, REQUEST, check_counts, parse_address, parse_record, parse_records,
                       request, status_bits)
from .sensor import NetFT, NetFTStats

__all__ = ["NetFT", "NetFTStats", "parse_record", "parse_records", "request", "parse_address", "check_counts",
           "status_bits",
           "RDT_PORT", "HEADER", "CMD_STOP", "CMD_START_REALTIME", "CMD_SET_BIAS", "RECORD"]
