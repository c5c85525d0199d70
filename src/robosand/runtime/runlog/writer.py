"""The run log writer: the loop enqueues, a writer process encodes and writes (see the package docstring)."""

from __future__ import annotations

import marshal
import os
import pickle
import struct
import subprocess
import sys
import time
from pathlib import Path

from ...errors import InputError, RobosandError, require_positive
from .. import topics as T
from ..topics import TopicSink

PROFILE = "robosand"

# record codes on the pipe to the writer process (robosand.runtime.runlog.service decodes them)
FORCE, RPM, POSE, JOINTS, INPUT, SAFETY, DEPTH, SCAN, RAW, META, CLOSE = range(11)
# the loop's ticks (RunLogger.log_tick): a block of packed rows, the rows' layout (joint names), and the codes that
# stand for a tick's strings (its safety state, buttons, fault kinds) in its row
TICKS, LAYOUT, INTERN = 11, 12, 13
TICK_TOPICS = 6  # the messages a tick row holds: force, rpm, pose, joints, input, safety
TICK_FLOATS = 15  # t, f_ref, f_meas, d, rpm, position (3), quaternion (x, y, z, w), stick x, stick y, trigger


def tick_row(nq: int) -> struct.Struct:
    """A tick's row: :data:`TICK_FLOATS` doubles, the ``nq`` joints, the codes of its state, buttons and
    faults (uint16) and whether the input is connected (uint8): 8 (15 + nq) + 7 bytes."""
    return struct.Struct(f"<{TICK_FLOATS + nq}d3HB")
FRAME = struct.Struct("<IB")  # body length, body kind
MARSHAL, PICKLE = 0, 1
SEND_SECONDS = 0.02  # the loop hands its queue to the writer at least this often (the most a kill -9 of the loop loses)
START_TIMEOUT = 60.0  # s for the writer process to start (it imports mcap; slow on a loaded machine)
MAX_PENDING = 256 << 20  # bytes the writer may fall behind before messages are dropped (and counted)


class TruncatedLogWarning(UserWarning):
    """A run log ended early (killed run) or has a corrupt record; it was read up to there."""


class LogWriterError(RobosandError):
    """The writer process failed (CLI: one line, exit status 1); the partial log is kept."""

    exit_code = 1


def partial_path(path: str | Path) -> Path:
    """Where a run's log is written until its clean close: ``RUN.partial.mcap`` beside ``RUN.mcap``."""
    p = Path(path)
    return p.with_name(f"{p.stem}.partial{p.suffix or '.mcap'}")


_mono = time.monotonic
BATCH = 1024  # records: a longer queue goes to the writer at once
TICK_BATCH = 256  # tick rows the loop's buffer holds: a fuller one goes to the writer at once


class _Closed(list):
    """The queue of a closed log: appending is an error."""

    def append(self, rec):
        raise RuntimeError("the run log is closed")


def _floats(v) -> list:
    tl = getattr(v, "tolist", None)  # a numpy array (the loop's poses and joints)
    return tl() if tl is not None else [float(x) for x in v]


class RunLogger(TopicSink):
    """Write a run log (MCAP, JSON messages with JSON Schemas) from a writer process.

    The loop's ``log_*`` calls only append the call's numbers to a list (well
    under a microsecond each); every ``SEND_SECONDS`` (20 ms) the list goes down
    a pipe, without ever blocking, to a writer process
    (:mod:`robosand.runtime.runlog.service`) that encodes the JSON messages,
    writes MCAP chunks (flushed every ``chunk_seconds``) and the summary. The
    loop's thread never encodes, compresses or writes a file, so the log adds
    no jitter to the loop.

    The log is written to :func:`partial_path` (``RUN.partial.mcap``) and
    renamed over ``path`` only at a clean :meth:`close`: one called while an
    exception propagates (a bad option, a failed run) leaves an existing
    ``path`` untouched (the failed run's messages, if any, stay in the partial
    file, finished and indexed). If the loop's process is killed, the writer
    process sees its pipe close, writes what it received (all but the last
    ``SEND_SECONDS``) and finishes the partial file as an indexed MCAP. If both
    are killed, the partial file is a valid MCAP prefix (at most
    ``chunk_seconds`` lost) that :func:`~robosand.runtime.runlog.read_run`
    reads and ``robosand log recover`` rewrites.

    Parameters
    ----------
    path : str or Path
        The ``.mcap`` file to write (its folder must exist).
    chunk_seconds : float
        Wall time between chunk flushes in the writer: the most a ``kill -9`` of the writer loses.
    chunk_bytes : int
        A chunk is also flushed when it grows past this size.
    compression : {"zstd", "lz4", "none"}
        Chunk compression.
    metadata : dict of str, optional
        Written as the MCAP metadata record ``robosand`` (e.g. the config used).

    Notes
    -----
    Times are the loop's clock in seconds, stored as integer nanoseconds (log
    time = publish time). Call it from one thread (the loop's).
    """

    def __init__(self, path: str | Path, *, chunk_seconds: float = 0.5, chunk_bytes: int = 1 << 20,
                 compression: str = "zstd", metadata: dict[str, str] | None = None):
        from ...io import check_output_file

        require_positive("chunk_seconds", chunk_seconds)
        if compression not in ("zstd", "lz4", "none"):
            raise InputError(f"compression: expected one of zstd, lz4, none, got {compression!r}")
        self.path = check_output_file(path, "run log")
        self.partial = partial_path(self.path)
        if self.partial.exists():
            raise InputError(f"{self.partial}: holds the log of a run that did not finish; recover it first "
                             f"(robosand log recover {self.path}) or move it away")
        try:
            open(self.partial, "xb").close()
        except OSError as exc:
            raise InputError(f"{self.partial}: cannot write the run log ({exc.strerror})") from None
        self.chunk_seconds = float(chunk_seconds)
        self.messages = 0
        self.dropped = 0  # messages dropped because the writer fell MAX_PENDING behind
        self.closed = False
        self.kept_as: Path | None = None  # the partial file, when a failed run's close kept it
        from ... import __version__ as ver

        args = [sys.executable, "-m", "robosand.runtime.runlog.service", str(self.partial),
                f"{self.chunk_seconds!r}", str(int(chunk_bytes)), compression, f"robosand {ver}"]
        try:
            self._proc = subprocess.Popen(args, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                          stderr=subprocess.PIPE, close_fds=True)
        except OSError as exc:
            self.partial.unlink(missing_ok=True)
            raise LogWriterError(f"{self.path}: cannot start the log writer ({exc.strerror or exc})") from None
        # wait until the writer has the file open with its header written: from here on, what the loop logs
        # survives a kill of the loop's process
        import select

        ready, _, _ = select.select([self._proc.stdout], [], [], START_TIMEOUT)
        line = self._proc.stdout.readline() if ready else b""
        self._proc.stdout.close()
        if line.strip() != b"ready":
            self._proc.kill()
            self._proc.wait()
            err = self._proc.stderr.read().decode(errors="replace").strip().splitlines()
            self.partial.unlink(missing_ok=True)
            raise LogWriterError(f"{self.path}: the log writer did not start within {START_TIMEOUT:g} s"
                                 f"{' (' + err[-1] + ')' if err else ''}")
        self._fd = self._proc.stdin.fileno()
        os.set_blocking(self._fd, False)
        self._q: list = []
        self._out = bytearray()
        self._lost = False
        # the ticks' rows, packed in place into one preallocated buffer (no Python object per tick)
        self._row = None  # the rows' struct (tick_row), once the first tick gave the joints' count
        self._names = None  # the joint names of the rows' layout (the object the loop passes, checked by identity)
        self._nq = -1
        self._rows = bytearray()
        self._nrows = 0
        self._codes: tuple[dict, dict, dict] = ({}, {}, {})  # state, buttons, faults -> code
        self._next_send = time.monotonic() + SEND_SECONDS
        if metadata:
            self._q.append((META, {str(k): str(v) for k, v in metadata.items()}))
        self._send()

    # -- the loop's side: append, and now and then hand the list to the writer
    def _cut(self) -> None:
        """The rows packed so far become one record of the queue (before a record that must follow them)."""
        n = self._nrows
        if n:
            self._q.append((TICKS, n, bytes(memoryview(self._rows)[:n * self._row.size])))
            self._nrows = 0

    def _send(self) -> None:
        self._cut()
        q = self._q
        self._q = []
        self._next_send = _mono() + SEND_SECONDS
        if not q:
            return
        n_msgs = sum(1 if r[0] < META else (TICK_TOPICS * r[1] if r[0] == TICKS else 0) for r in q)
        self.messages += n_msgs
        if self._lost:
            return
        try:
            body, kind = marshal.dumps(q), MARSHAL
        except ValueError:  # a numpy scalar or an object marshal does not know
            body, kind = pickle.dumps(q, protocol=pickle.HIGHEST_PROTOCOL), PICKLE
        if len(self._out) > MAX_PENDING:
            self.dropped += n_msgs
        else:
            self._out += FRAME.pack(len(body), kind)
            self._out += body
        self._write()

    def _write(self) -> None:
        out = self._out
        while out:
            try:
                n = os.write(self._fd, out)
            except BlockingIOError:
                return  # the pipe is full: the rest goes next time
            except OSError:  # the writer is gone (BrokenPipeError)
                self._lost = True
                out.clear()
                return
            del out[:n]

    # The log_* calls below are the loop's whole cost: a tuple appended to a list (after close the list is
    # a _Closed that raises), or for log_tick one row packed in place, and every SEND_SECONDS one marshal + os.write.
    def log_force(self, t, reference_n, measured_n, push_depth_m=0.0) -> None:
        if self._nrows:
            self._cut()  # after the ticks' rows so far
        q = self._q
        q.append((FORCE, float(t), float(reference_n), float(measured_n), float(push_depth_m)))
        if len(q) >= BATCH or _mono() >= self._next_send:
            self._send()

    def log_rpm(self, t, rpm) -> None:
        if self._nrows:
            self._cut()  # after the ticks' rows so far
        q = self._q
        q.append((RPM, float(t), float(rpm)))
        if len(q) >= BATCH or _mono() >= self._next_send:
            self._send()

    def log_pose(self, t, position, quaternion=(0.0, 0.0, 0.0, 1.0)) -> None:
        if self._nrows:
            self._cut()  # after the ticks' rows so far
        q = self._q
        q.append((POSE, float(t), _floats(position), _floats(quaternion)))
        if len(q) >= BATCH or _mono() >= self._next_send:
            self._send()

    def log_joints(self, t, names, q_) -> None:
        if self._nrows:
            self._cut()  # after the ticks' rows so far
        q = self._q
        q.append((JOINTS, float(t), tuple(names), _floats(q_)))
        if len(q) >= BATCH or _mono() >= self._next_send:
            self._send()

    def log_input(self, t, inp) -> None:
        if self._nrows:
            self._cut()  # after the ticks' rows so far
        q = self._q
        q.append((INPUT, float(t), float(inp.stick_x), float(inp.stick_y), float(inp.trigger),
                  tuple(inp.buttons), bool(inp.connected)))
        if len(q) >= BATCH or _mono() >= self._next_send:
            self._send()

    def log_safety(self, t, state, faults=()) -> None:
        if self._nrows:
            self._cut()  # after the ticks' rows so far
        q = self._q
        q.append((SAFETY, float(t), str(state), tuple(faults) if faults else ()))
        if len(q) >= BATCH or _mono() >= self._next_send:
            self._send()

    def log_tick(self, t, reference_n, measured_n, push_depth_m, rpm, position, quaternion, names, q_, inp, state,
                 faults=()) -> None:
        """One tick's six messages (force, rpm, pose, joints, input, safety; the same as the six ``log_*`` calls in
        that order), packed as one row into the loop's preallocated buffer: one ``struct.pack_into``, no Python
        object kept per tick. The strings (state, buttons, fault kinds) go as small codes, each new one sent once."""
        if self.closed:
            raise RuntimeError(f"{self.path}: the run log is closed")
        qs = _floats(q_)
        row = self._row
        if row is None or len(qs) != self._nq or (names is not self._names and not self._same_names(names)):
            row = self._layout(names, len(qs))
        cs, cb, cf = self._codes
        c_state = cs.get(state)
        if c_state is None:
            c_state = self._intern(0, state, str(state))
        buttons = inp.buttons
        c_buttons = cb.get(buttons)
        if c_buttons is None:
            c_buttons = self._intern(1, buttons, tuple(sorted(str(b) for b in buttons)))
        if faults:
            faults = tuple(faults)
            c_faults = cf.get(faults)
            if c_faults is None:
                c_faults = self._intern(2, faults, tuple(str(k) for k in faults))
        else:
            c_faults = 0
        p = position.tolist() if hasattr(position, "tolist") else position
        i = self._nrows
        row.pack_into(self._rows, i * row.size, t, reference_n, measured_n, push_depth_m, rpm, p[0], p[1], p[2],
                      quaternion[0], quaternion[1], quaternion[2], quaternion[3], inp.stick_x, inp.stick_y,
                      inp.trigger, *qs, c_state, c_buttons, c_faults, bool(inp.connected))
        self._nrows = i + 1
        if i + 1 >= TICK_BATCH or _mono() >= self._next_send:
            self._send()

    def _same_names(self, names) -> bool:
        if tuple(names) != self._names_t:
            return False
        self._names = names  # the same names in another object: checked by identity from now on
        return True

    def _layout(self, names, nq: int) -> struct.Struct:
        """The rows' layout for these joint names and count: the rows so far go first, then the layout record."""
        self._cut()
        self._row = row = tick_row(nq)
        self._names, self._names_t, self._nq = names, tuple(names), nq
        self._rows = bytearray(row.size * TICK_BATCH)
        self._q.append((LAYOUT, tuple(str(n) for n in names), int(nq)))
        return row

    def _intern(self, kind: int, key, value) -> int:
        """A new state / buttons / faults value: its code (faults' 0 is none), sent before the row that uses it."""
        codes = self._codes[kind]
        code = len(codes) + (1 if kind == 2 else 0)
        if code > 0xFFFF:
            raise RuntimeError("the run log: more than 65,535 distinct tick strings")
        self._cut()
        self._q.append((INTERN, kind, code, value))
        codes[key] = code
        return code

    def _check_open(self) -> None:
        if self.closed:
            raise RuntimeError(f"{self.path}: the run log is closed")

    def log_depth(self, t, grid, depth) -> None:
        import numpy as np

        self._check_open()
        d = np.ascontiguousarray(np.asarray(depth, dtype="<f4"))
        if d.shape != (grid.ny, grid.nx):
            raise InputError(f"{T.DEPTH}: depth shape {d.shape} does not match the grid ({grid.ny}, {grid.nx})")
        self._cut()
        self._q.append((DEPTH, float(t), float(grid.x0), float(grid.y0), float(grid.dx), int(grid.nx), int(grid.ny),
                   d.tobytes()))

    def log_scan(self, t, points, normals=None) -> None:
        import numpy as np

        self._check_open()
        p = np.ascontiguousarray(np.asarray(points, dtype="<f8"))
        if p.ndim != 2 or p.shape[1] != 3:
            raise InputError(f"{T.SCAN}: points must have shape (N, 3), got {p.shape}")
        n = None
        if normals is not None:
            nn = np.ascontiguousarray(np.asarray(normals, dtype="<f8"))
            if nn.shape != p.shape:
                raise InputError(f"{T.SCAN}: normals shape {nn.shape} does not match points {p.shape}")
            n = nn.tobytes()
        self._cut()
        self._q.append((SCAN, float(t), p.tobytes(), n))

    def _emit(self, topic: str, t_ns: int, payload: bytes) -> None:
        """An encoded message (the generic :meth:`log`, and :class:`~robosand.runtime.topics.Tee`)."""
        self._check_open()
        self._cut()
        self._q.append((RAW, str(topic), int(t_ns), bytes(payload)))

    def flush(self) -> None:
        """Hand everything queued to the writer process now."""
        if not self.closed:
            self._send()

    # -- closing
    def close(self, ok: bool | None = None) -> None:
        """Finish the log and rename it over ``path``; safe to call twice.

        ``ok=None``: a clean close unless an exception (other than the operator's
        Ctrl-C) is propagating; then the existing ``path`` is left untouched, and
        the partial file is kept (finished) if the run logged anything, else removed.
        """
        if self.closed:
            return
        if ok is None:
            exc = sys.exc_info()[1]
            ok = exc is None or isinstance(exc, KeyboardInterrupt)
        self._send()
        self.closed = True
        self._q = _Closed()
        proc = self._proc
        try:
            if not self._lost:
                os.set_blocking(self._fd, True)
                body = marshal.dumps([(CLOSE, bool(ok))])
                self._out += FRAME.pack(len(body), MARSHAL) + body
                self._write()
            proc.stdin.close()
        except OSError:
            self._lost = True
        try:
            proc.wait(timeout=120)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        err = proc.stderr.read()
        proc.stderr.close()
        if proc.returncode != 0 or self._lost:
            why = (err or b"").decode(errors="replace").strip().splitlines()
            raise LogWriterError(f"{self.path}: the log writer failed ({why[-1] if why else f'exit {proc.returncode}'})"
                                 f"; what it wrote is in {self.partial}")
        if ok:
            os.replace(self.partial, self.path)
        elif self.messages == 0:
            self.partial.unlink(missing_ok=True)
        else:
            self.kept_as = self.partial

    def __enter__(self) -> "RunLogger":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.close(ok=exc_type is None or issubclass(exc_type, KeyboardInterrupt))

    def __del__(self):  # an abandoned logger: let the writer finish the partial file
        proc = getattr(self, "_proc", None)
        if proc is not None and not self.closed:
            try:
                proc.stdin.close()
            except OSError:
                pass
