"""Reading a run log back, as far as it goes (see the package docstring)."""

from __future__ import annotations

import json
import os
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ...errors import InputError
from .. import topics as T
from .writer import TruncatedLogWarning


@dataclass
class ForceSeries:
    t: np.ndarray
    reference_n: np.ndarray
    measured_n: np.ndarray
    push_depth_m: np.ndarray


@dataclass
class RpmSeries:
    t: np.ndarray
    rpm: np.ndarray


@dataclass
class PoseSeries:
    t: np.ndarray
    position: np.ndarray  # (N, 3)
    quaternion: np.ndarray  # (N, 4) x, y, z, w


@dataclass
class JointSeries:
    t: np.ndarray
    names: list[str]
    q: np.ndarray  # (N, n_joints), NaN where a message had fewer joints


@dataclass
class InputSeries:
    t: np.ndarray
    stick_x: np.ndarray
    stick_y: np.ndarray
    trigger: np.ndarray
    connected: np.ndarray  # bool
    buttons: list[frozenset]


@dataclass
class SafetySeries:
    t: np.ndarray
    state: list[str]
    faults: list[list[str]]


@dataclass
class DepthFrame:
    t: float
    grid: Any  # robosand.removal.Grid
    depth: np.ndarray  # (ny, nx) m


@dataclass
class Scan:
    t: float
    points: np.ndarray  # (N, 3)
    normals: np.ndarray | None


def _empty(n: int = 0) -> np.ndarray:
    return np.zeros(n)


@dataclass
class Run:
    """A run log read back: one series per topic, the safety events, the grids and the scan.

    ``safety_events`` lists the changes of the safety state or faults
    (``{"t", "state", "faults"}``; the first message counts as a change).
    ``other`` holds the messages of topics not listed in :mod:`.topics` as
    ``(t, dict)`` lists. ``truncated`` is True when the log has no clean end
    (killed run) or a corrupt record; ``problem`` then says what stopped the read.
    """

    path: Path
    force: ForceSeries = field(default_factory=lambda: ForceSeries(_empty(), _empty(), _empty(), _empty()))
    rpm: RpmSeries = field(default_factory=lambda: RpmSeries(_empty(), _empty()))
    pose: PoseSeries = field(default_factory=lambda: PoseSeries(_empty(), np.zeros((0, 3)), np.zeros((0, 4))))
    joints: JointSeries = field(default_factory=lambda: JointSeries(_empty(), [], np.zeros((0, 0))))
    input: InputSeries = field(default_factory=lambda: InputSeries(_empty(), _empty(), _empty(), _empty(),
                                                                   np.zeros(0, bool), []))
    safety: SafetySeries = field(default_factory=lambda: SafetySeries(_empty(), [], []))
    safety_events: list[dict] = field(default_factory=list)
    depth: list[DepthFrame] = field(default_factory=list)
    scan: Scan | None = None
    other: dict[str, list[tuple[float, dict]]] = field(default_factory=dict)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    messages: int = 0
    bad_messages: int = 0
    truncated: bool = False
    problem: str | None = None

    @property
    def topics(self) -> dict[str, int]:
        """Message count per topic present in the log."""
        return dict(self._counts)

    @property
    def t_start(self) -> float:
        return self._t_range[0]

    @property
    def duration_s(self) -> float:
        """Time from the first to the last message (s)."""
        a, b = self._t_range
        return b - a if b >= a else 0.0

    _counts: dict[str, int] = field(default_factory=dict, repr=False)
    _t_range: tuple[float, float] = (0.0, -1.0)


def _records(fh, size: int):
    """Yield MCAP records, then a final ``(None, problem)`` describing how the stream ended."""
    from mcap.records import Footer
    from mcap.stream_reader import StreamReader

    reader = StreamReader(fh, validate_crcs=True, record_size_limit=max(size, 64))
    it = reader.records
    while True:
        try:
            rec = next(it)
        except StopIteration:
            yield None, None
            return
        except Exception as exc:  # EndOfFile, CRC errors, bad lengths, short reads, decompression errors
            yield None, _describe(exc, at_end=fh.tell() >= size)
            return
        yield rec, None
        if isinstance(rec, Footer):
            yield None, None
            return


def _describe(exc: Exception, at_end: bool) -> str:
    from mcap.exceptions import EndOfFile, RecordLengthLimitExceeded

    # a short read at the end of the file, or a record longer than the file: cut short
    if isinstance(exc, (EndOfFile, RecordLengthLimitExceeded)) or at_end:
        return "the log ends early (the run was killed or the file is truncated)"
    msg = str(exc) or type(exc).__name__
    return f"corrupt record ({type(exc).__name__}: {msg})"


def read_run(path: str | Path, *, warn: bool = True) -> Run:
    """Read a run log (any MCAP written by :class:`RunLogger` or with the same topics).

    A truncated or corrupt file is read up to the first bad record; ``Run.truncated``
    is then True and (``warn=True``) a :class:`TruncatedLogWarning` says where it
    stopped. A file that is not an MCAP at all is an :class:`~robosand.errors.InputError`.
    """
    from mcap.records import Channel, DataEnd, Footer, Message, Metadata, Schema

    p = Path(path)
    from ...io import check_input_file

    if p.exists():
        check_input_file(p, "run log", "run log (MCAP)")  # a FIFO or device would block or never end
    try:
        fh = open(p, "rb")
    except OSError as exc:
        raise InputError(f"{p}: cannot read the run log ({exc.strerror})") from None
    with fh:
        magic = fh.read(8)
        if magic != b"\x89MCAP0\r\n":
            raise InputError(f"{p}: not an MCAP run log (bad magic)")
        fh.seek(0)
        size = os.fstat(fh.fileno()).st_size
        channels: dict[int, str] = {}
        raw: dict[str, list[tuple[int, bytes]]] = {}
        run = Run(path=p)
        finished = False
        problem = None
        for rec, prob in _records(fh, size):
            if rec is None:
                problem = prob
                break
            if isinstance(rec, Message):
                topic = channels.get(rec.channel_id)
                if topic is None:
                    run.bad_messages += 1
                    continue
                raw.setdefault(topic, []).append((rec.log_time, rec.data))
            elif isinstance(rec, Channel):
                channels[rec.id] = rec.topic
            elif isinstance(rec, Metadata):
                run.metadata[rec.name] = dict(rec.metadata)
            elif isinstance(rec, (DataEnd, Footer)):
                finished = True  # all data is in; the summary after it holds nothing new
                break
            elif isinstance(rec, Schema):
                pass
    if not finished and problem is None:
        problem = "the log has no end record (the run was killed)"
    if not finished:
        run.truncated = True
        run.problem = problem
    _decode(run, raw)
    if run.truncated and warn:
        warnings.warn(f"{p}: {problem}; read {run.messages} messages up to t = {run.t_start + run.duration_s:.3f} s",
                      TruncatedLogWarning, stacklevel=2)
    return run


def _loads(run: Run, data: bytes) -> dict | None:
    try:
        m = json.loads(data)
    except (ValueError, UnicodeDecodeError):
        run.bad_messages += 1
        return None
    if not isinstance(m, dict):
        run.bad_messages += 1
        return None
    return m


def _num(m: dict, k: str) -> float:
    v = m.get(k)
    try:
        return float(v) if v is not None else float("nan")
    except (TypeError, ValueError):
        return float("nan")


def _decode(run: Run, raw: dict[str, list[tuple[int, bytes]]]) -> None:
    from ...removal import Grid

    tmin, tmax = float("inf"), float("-inf")
    for topic, items in raw.items():
        items.sort(key=lambda it: it[0])  # stable: equal times keep their order
        run._counts[topic] = len(items)
        run.messages += len(items)
        if items:
            tmin = min(tmin, items[0][0] * 1e-9)
            tmax = max(tmax, items[-1][0] * 1e-9)
        msgs = [(ns * 1e-9, _loads(run, d)) for ns, d in items]
        msgs = [(t, m) for t, m in msgs if m is not None]
        t = np.array([t for t, _ in msgs], dtype=float)
        if topic == T.FORCE:
            run.force = ForceSeries(t, *(np.array([_num(m, k) for _, m in msgs], dtype=float)
                                         for k in ("reference_n", "measured_n", "push_depth_m")))
        elif topic == T.RPM:
            run.rpm = RpmSeries(t, np.array([_num(m, "rpm") for _, m in msgs], dtype=float))
        elif topic == T.POSE:
            pos = np.full((len(msgs), 3), np.nan)
            quat = np.full((len(msgs), 4), np.nan)
            for i, (_, m) in enumerate(msgs):
                try:
                    pp, qq = m["pose"]["position"], m["pose"]["orientation"]
                    pos[i] = [pp["x"], pp["y"], pp["z"]]
                    quat[i] = [qq["x"], qq["y"], qq["z"], qq["w"]]
                except (KeyError, TypeError, ValueError):
                    run.bad_messages += 1
            run.pose = PoseSeries(t, pos, quat)
        elif topic == T.JOINTS:
            names: list[str] = []
            for _, m in msgs:
                if len(m.get("name", [])) > len(names):
                    names = [str(n) for n in m["name"]]
            q = np.full((len(msgs), len(names)), np.nan)
            for i, (_, m) in enumerate(msgs):
                v = m.get("position", [])
                q[i, :len(v)] = v
            run.joints = JointSeries(t, names, q)
        elif topic == T.INPUT:
            run.input = InputSeries(t, *(np.array([_num(m, k) for _, m in msgs], dtype=float)
                                         for k in ("stick_x", "stick_y", "trigger")),
                                    np.array([bool(m.get("connected", True)) for _, m in msgs], dtype=bool),
                                    [frozenset(m.get("buttons", ())) for _, m in msgs])
        elif topic == T.SAFETY:
            states = [str(m.get("state", "")) for _, m in msgs]
            faults = [[str(f) for f in m.get("faults", [])] for _, m in msgs]
            run.safety = SafetySeries(t, states, faults)
            prev = None
            for ti, s, f in zip(t, states, faults):
                if (s, f) != prev:
                    run.safety_events.append({"t": float(ti), "state": s, "faults": f})
                    prev = (s, f)
        elif topic == T.DEPTH:
            for ti, m in msgs:
                try:
                    cols = T.decode_packed(m, "cell_stride")
                    nx = int(m["column_count"])
                    dx = float(m["cell_size"]["x"])
                    d = cols["depth"]
                    ny = d.size // nx
                    pp = m["pose"]["position"]
                    g = Grid(float(pp["x"]) + 0.5 * dx, float(pp["y"]) + 0.5 * dx, dx, nx, ny)
                    run.depth.append(DepthFrame(float(ti), g, d[:nx * ny].reshape(ny, nx)))
                except (KeyError, TypeError, ValueError, ZeroDivisionError, InputError):
                    run.bad_messages += 1
        elif topic == T.SCAN:
            for ti, m in msgs:
                try:
                    cols = T.decode_packed(m, "point_stride")
                    pts = np.column_stack([cols["x"], cols["y"], cols["z"]])
                    nrm = (np.column_stack([cols["normal_x"], cols["normal_y"], cols["normal_z"]])
                           if "normal_x" in cols else None)
                    run.scan = Scan(float(ti), pts, nrm)
                except (KeyError, TypeError, ValueError):
                    run.bad_messages += 1
        else:
            run.other[topic] = msgs
    if run.messages:
        run._t_range = (tmin, tmax)
