"""The run log's writer process: reads the loop's records from stdin, writes the MCAP file.

Started by :class:`~robosand.runtime.runlog.RunLogger` as
``python -m robosand.runtime.runlog.service PARTIAL CHUNK_SECONDS CHUNK_BYTES COMPRESSION LIBRARY``.
It encodes each record with the topic encoders of :mod:`robosand.runtime.topics`,
flushes a chunk every ``CHUNK_SECONDS`` of wall time (so a ``kill -9`` of this
process loses at most that), and finishes the file (summary, indexes) when the
loop closes the log or when its pipe ends without a close (the loop's process
died): the file is then a complete, indexed MCAP at the partial name. It
ignores Ctrl-C (the loop handles it and closes the log) and finishes the file
on SIGTERM or SIGHUP.
"""

from __future__ import annotations

import marshal
import os
import pickle
import select
import signal
import sys
import time
from types import SimpleNamespace


class _Stop(Exception):
    pass


def _term(signum, frame):
    raise _Stop


def _normal_priority() -> None:
    """Never run under a real-time policy a parent passed on (a process inherits SCHED_FIFO; libfranka puts
    the thread that connects under SCHED_FIFO 99): the writer compresses a chunk every ``CHUNK_SECONDS``,
    and under a real-time policy it would hold off the loop and the arm's command stream while it does."""
    try:
        if os.sched_getscheduler(0) != os.SCHED_OTHER:
            os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    except (OSError, AttributeError):
        pass


def main(argv: list[str]) -> int:
    from mcap.writer import CompressionType, Writer

    from .. import topics as T
    from .writer import (CLOSE, DEPTH, FORCE, FRAME, INPUT, INTERN, JOINTS, LAYOUT, MARSHAL, META, POSE, PROFILE, RAW,
                         RPM, SAFETY, SCAN, TICK_FLOATS, TICKS, tick_row)

    partial, chunk_seconds, chunk_bytes, compression, library = argv
    chunk_seconds = float(chunk_seconds)
    comp = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}[compression]
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _normal_priority()
    signal.signal(signal.SIGTERM, _term)
    signal.signal(signal.SIGHUP, _term)

    fh = open(partial, "r+b")
    fh.truncate(0)
    w = Writer(fh, chunk_size=int(chunk_bytes), compression=comp)
    w.start(profile=PROFILE, library=library)
    fh.flush()
    sys.stdout.write("ready\n")
    sys.stdout.close()
    channels: dict[str, int] = {}
    seqs: dict[int, int] = {}
    layout = {"row": None, "names": (), "nq": 0}  # the tick rows' layout (RunLogger.log_tick)
    strings: tuple[dict, dict, dict] = ({}, {}, {0: ()})  # state, buttons, faults: code -> value

    def ticks(body: bytes) -> None:
        """A block of tick rows: each row's six messages, in the order of the six log_* calls."""
        names, nq = layout["names"], layout["nq"]
        states, buttons, faults = strings
        k = TICK_FLOATS
        for r in layout["row"].iter_unpack(body):
            ns = int(r[0] * 1e9)
            emit(T.FORCE, ns, T.encode_force(r[1], r[2], r[3]))
            emit(T.RPM, ns, T.encode_rpm(r[4]))
            emit(T.POSE, ns, T.encode_pose(ns, r[5:8], r[8:12]))
            emit(T.JOINTS, ns, T.encode_joints(names, r[k:k + nq]))
            inp = SimpleNamespace(stick_x=r[12], stick_y=r[13], trigger=r[14], buttons=buttons[r[k + nq + 1]],
                                  connected=bool(r[k + nq + 3]))
            emit(T.INPUT, ns, T.encode_input(inp))
            emit(T.SAFETY, ns, T.encode_safety(states[r[k + nq]], faults[r[k + nq + 2]]))

    def emit(topic: str, t_ns: int, payload: bytes) -> None:
        cid = channels.get(topic)
        if cid is None:
            name, data = T.topic_schema(topic)
            sid = w.register_schema(name=name, encoding="jsonschema", data=data)
            cid = channels[topic] = w.register_channel(topic=topic, message_encoding="json", schema_id=sid)
            seqs[cid] = 0
        seq = seqs[cid]
        seqs[cid] = seq + 1
        w.add_message(cid, t_ns, payload, t_ns, seq)

    def handle(rec) -> bool:
        code = rec[0]
        if code == FORCE:
            emit(T.FORCE, int(rec[1] * 1e9), T.encode_force(rec[2], rec[3], rec[4]))
        elif code == RPM:
            emit(T.RPM, int(rec[1] * 1e9), T.encode_rpm(rec[2]))
        elif code == POSE:
            ns = int(rec[1] * 1e9)
            emit(T.POSE, ns, T.encode_pose(ns, rec[2], rec[3]))
        elif code == JOINTS:
            emit(T.JOINTS, int(rec[1] * 1e9), T.encode_joints(rec[2], rec[3]))
        elif code == INPUT:
            inp = SimpleNamespace(stick_x=rec[2], stick_y=rec[3], trigger=rec[4], buttons=rec[5], connected=rec[6])
            emit(T.INPUT, int(rec[1] * 1e9), T.encode_input(inp))
        elif code == SAFETY:
            emit(T.SAFETY, int(rec[1] * 1e9), T.encode_safety(rec[2], rec[3]))
        elif code == DEPTH:
            import numpy as np

            _, t, x0, y0, dx, nx, ny, raw = rec
            ns = int(t * 1e9)
            grid = SimpleNamespace(x0=x0, y0=y0, dx=dx, nx=nx, ny=ny)
            emit(T.DEPTH, ns, T.encode_depth(ns, grid, np.frombuffer(raw, dtype="<f4").reshape(ny, nx)))
        elif code == SCAN:
            import numpy as np

            _, t, pts, nrm = rec
            ns = int(t * 1e9)
            p = np.frombuffer(pts, dtype="<f8").reshape(-1, 3)
            n = None if nrm is None else np.frombuffer(nrm, dtype="<f8").reshape(-1, 3)
            emit(T.SCAN, ns, T.encode_scan(ns, p, n))
        elif code == TICKS:
            ticks(rec[2])
        elif code == LAYOUT:
            layout.update(row=tick_row(rec[2]), names=rec[1], nq=rec[2])
        elif code == INTERN:
            strings[rec[1]][rec[2]] = rec[3]
        elif code == RAW:
            emit(rec[1], rec[2], rec[3])
        elif code == META:
            w.add_metadata("robosand", rec[1])
        elif code == CLOSE:
            return True
        return False

    fd = sys.stdin.buffer.fileno()
    buf = bytearray()
    closed = False
    dirty = False
    next_flush = time.monotonic() + chunk_seconds
    try:
        while not closed:
            wait = max(next_flush - time.monotonic(), 0.0)
            ready, _, _ = select.select([fd], [], [], wait)
            if ready:
                data = os.read(fd, 1 << 20)
                if not data:
                    break  # the loop's process is gone (or closed the pipe): finish what we have
                buf += data
                off = 0
                while len(buf) - off >= FRAME.size:
                    n, kind = FRAME.unpack_from(buf, off)
                    if len(buf) - off - FRAME.size < n:
                        break
                    body = bytes(buf[off + FRAME.size:off + FRAME.size + n])
                    off += FRAME.size + n
                    for rec in (marshal.loads(body) if kind == MARSHAL else pickle.loads(body)):
                        if handle(rec):
                            closed = True
                    dirty = True
                del buf[:off]
            if time.monotonic() >= next_flush:
                if dirty:
                    w.flush()
                    dirty = False
                next_flush = time.monotonic() + chunk_seconds
    except _Stop:
        pass
    finally:
        if not closed:
            w.add_metadata("robosand.end", {"reason": "the loop stopped without closing the log"})
        w.finish()
        fh.close()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
