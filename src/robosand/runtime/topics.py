"""The run's topics, their JSON Schemas and their message encoders: one place.

Every topic is JSON-encoded with a JSON Schema (MCAP ``message_encoding="json"``,
schema encoding ``"jsonschema"``), so a run opens in Foxglove as it is and reads
back with ``json.loads``. Three topics use Foxglove's well-known schemas in their
JSON form (schema name = the well-known name, bytes fields base64):
``/sander/pose`` is a ``foxglove.PoseInFrame``, ``/removal/depth`` a
``foxglove.Grid`` (float32 depth in m) and ``/scan/points`` a
``foxglove.PointCloud`` (float32 x, y, z and optionally normal_x/y/z).

The encoders here are used by both the run log (:mod:`.runlog`) and the live
view (:mod:`.liveview`), so a log and a live session look the same.
"""

from __future__ import annotations

import base64
import json
from dataclasses import dataclass
from typing import Any

import numpy as np

FRAME = "world"

FORCE = "/sander/force"
RPM = "/sander/rpm"
POSE = "/sander/pose"
JOINTS = "/robot/joints"
INPUT = "/teleop/input"
SAFETY = "/safety/state"
DEPTH = "/removal/depth"
SCAN = "/scan/points"

_FLOAT32 = 7  # foxglove.NumericType.FLOAT32


def _num(desc: str) -> dict:
    return {"type": "number", "description": desc}


_TIME = {"type": "object", "title": "time",
         "properties": {"sec": {"type": "integer", "minimum": 0},
                        "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999}}}
_VEC3 = {"title": "foxglove.Vector3", "type": "object",
         "properties": {k: _num(f"{k} (m)") for k in "xyz"}, "required": ["x", "y", "z"]}
_QUAT = {"title": "foxglove.Quaternion", "type": "object",
         "properties": {k: _num(f"{k} value") for k in "xyzw"}, "required": ["x", "y", "z", "w"]}
_POSE = {"title": "foxglove.Pose", "type": "object", "properties": {"position": _VEC3, "orientation": _QUAT},
         "required": ["position", "orientation"]}
_NUMERIC_TYPE = {"title": "foxglove.NumericType",
                 "oneOf": [{"title": n, "const": i} for i, n in enumerate(
                     ["UNKNOWN", "UINT8", "INT8", "UINT16", "INT16", "UINT32", "INT32", "FLOAT32", "FLOAT64"])]}
_FIELDS = {"type": "array", "items": {
    "title": "foxglove.PackedElementField", "type": "object",
    "properties": {"name": {"type": "string"}, "offset": {"type": "integer", "minimum": 0}, "type": _NUMERIC_TYPE},
    "required": ["name", "offset", "type"]}}
_B64 = {"type": "string", "contentEncoding": "base64"}


def _custom(name: str, desc: str, props: dict, required: list[str]) -> dict:
    return {"title": name, "description": desc, "type": "object", "properties": props, "required": required}


@dataclass(frozen=True)
class Topic:
    """A topic: its name, schema name and JSON Schema."""

    name: str
    schema_name: str
    schema: dict
    description: str

    @property
    def schema_bytes(self) -> bytes:
        return json.dumps(self.schema, separators=(",", ":")).encode()


TOPICS: dict[str, Topic] = {t.name: t for t in [
    Topic(FORCE, "robosand.SanderForce", _custom(
        "robosand.SanderForce", "Force loop (Fig. 6.6): reference, measured normal force and push depth",
        {"reference_n": _num("f_ref: MRR law force reference (N)"), "measured_n": _num("f: measured normal force (N)"),
         "push_depth_m": _num("d: push depth along the normal (m)")},
        ["reference_n", "measured_n", "push_depth_m"]), "force reference, measured force, push depth"),
    Topic(RPM, "robosand.SanderRpm", _custom(
        "robosand.SanderRpm", "Sander orbit speed omega_m from the tachometer",
        {"rpm": _num("orbit speed (rpm)")}, ["rpm"]), "orbit speed (rpm)"),
    Topic(POSE, "foxglove.PoseInFrame", {
        "title": "foxglove.PoseInFrame", "description": "Sander pad centre pose", "type": "object",
        "properties": {"timestamp": _TIME, "frame_id": {"type": "string"}, "pose": _POSE},
        "required": ["timestamp", "frame_id", "pose"]}, "pad centre pose (world frame)"),
    Topic(JOINTS, "robosand.JointPositions", _custom(
        "robosand.JointPositions", "Robot joint positions (gantry m, arm rad)",
        {"name": {"type": "array", "items": {"type": "string"}},
         "position": {"type": "array", "items": {"type": "number"}}}, ["name", "position"]), "joint positions"),
    Topic(INPUT, "robosand.TeleopInput", _custom(
        "robosand.TeleopInput", "Operator controller, normalized",
        {"stick_x": _num("path velocity command x in [-1, 1]"), "stick_y": _num("path velocity command y in [-1, 1]"),
         "trigger": _num("force/depth command in [0, 1]"),
         "buttons": {"type": "array", "items": {"type": "string"}}, "connected": {"type": "boolean"}},
        ["stick_x", "stick_y", "trigger", "buttons", "connected"]), "operator input"),
    Topic(SAFETY, "robosand.SafetyState", _custom(
        "robosand.SafetyState", "Safety supervisor state and active faults",
        {"state": {"type": "string"}, "faults": {"type": "array", "items": {"type": "string"}},
         "fault_count": {"type": "integer", "minimum": 0}}, ["state", "faults"]), "safety state"),
    Topic(DEPTH, "foxglove.Grid", {
        "title": "foxglove.Grid", "description": "Predicted depth removed (m, float32)", "type": "object",
        "properties": {"timestamp": _TIME, "frame_id": {"type": "string"}, "pose": _POSE,
                       "column_count": {"type": "integer", "minimum": 0},
                       "cell_size": {"title": "foxglove.Vector2", "type": "object",
                                     "properties": {"x": _num("m"), "y": _num("m")}},
                       "row_stride": {"type": "integer", "minimum": 0}, "cell_stride": {"type": "integer", "minimum": 0},
                       "fields": _FIELDS, "data": _B64},
        "required": ["timestamp", "frame_id", "pose", "column_count", "cell_size", "row_stride", "cell_stride",
                     "fields", "data"]}, "removal map (depth, m)"),
    Topic(SCAN, "foxglove.PointCloud", {
        "title": "foxglove.PointCloud", "description": "The workpiece scan (2.2.1)", "type": "object",
        "properties": {"timestamp": _TIME, "frame_id": {"type": "string"}, "pose": _POSE,
                       "point_stride": {"type": "integer", "minimum": 0}, "fields": _FIELDS, "data": _B64},
        "required": ["timestamp", "frame_id", "pose", "point_stride", "fields", "data"]}, "scan points (+ normals)"),
]}

GENERIC_SCHEMA = {"type": "object", "description": "a generic JSON message"}


def topic_schema(topic: str) -> tuple[str, bytes]:
    """(schema name, JSON Schema bytes) of a topic; unknown topics get a generic object schema."""
    tp = TOPICS.get(topic)
    if tp is None:
        return ("robosand.Generic", json.dumps(GENERIC_SCHEMA).encode())
    return (tp.schema_name, tp.schema_bytes)


# ---------------------------------------------------------------- encoders
# Hot-path encoders build the JSON text directly (``repr`` of a float is valid
# JSON and round-trips exactly) -- a few microseconds instead of json.dumps'.

def _f(x: float) -> str:
    x = float(x)
    return repr(x) if x == x and x not in (float("inf"), float("-inf")) else "null"


def stamp(t_ns: int) -> dict:
    return {"sec": t_ns // 1_000_000_000, "nsec": t_ns % 1_000_000_000}


def encode_force(reference_n: float, measured_n: float, push_depth_m: float) -> bytes:
    return (f'{{"reference_n":{_f(reference_n)},"measured_n":{_f(measured_n)},'
            f'"push_depth_m":{_f(push_depth_m)}}}').encode()


def encode_rpm(rpm: float) -> bytes:
    return f'{{"rpm":{_f(rpm)}}}'.encode()


def encode_pose(t_ns: int, position, quaternion) -> bytes:
    """``quaternion`` is (x, y, z, w), Foxglove's order."""
    p = position
    q_ = quaternion
    return (f'{{"timestamp":{{"sec":{t_ns // 1_000_000_000},"nsec":{t_ns % 1_000_000_000}}},"frame_id":"{FRAME}",'
            f'"pose":{{"position":{{"x":{_f(p[0])},"y":{_f(p[1])},"z":{_f(p[2])}}},'
            f'"orientation":{{"x":{_f(q_[0])},"y":{_f(q_[1])},"z":{_f(q_[2])},"w":{_f(q_[3])}}}}}}}').encode()


def encode_joints(names, q) -> bytes:
    return json.dumps({"name": [str(n) for n in names], "position": [float(v) for v in q]}).encode()


def encode_input(inp) -> bytes:
    """A :class:`~robosand.ports.TeleopInput` (its ``t`` is the message's log time)."""
    return json.dumps({"stick_x": float(inp.stick_x), "stick_y": float(inp.stick_y), "trigger": float(inp.trigger),
                       "buttons": sorted(str(b) for b in inp.buttons), "connected": bool(inp.connected)}).encode()


def encode_safety(state: str, faults) -> bytes:
    f = [str(x) for x in (faults or ())]
    return json.dumps({"state": str(state), "faults": f, "fault_count": len(f)}).encode()


def encode_depth(t_ns: int, grid, depth: np.ndarray) -> bytes:
    """A ``foxglove.Grid`` of float32 depth on a :class:`~robosand.removal.Grid` (rows = y)."""
    d = np.ascontiguousarray(np.asarray(depth, dtype="<f4"))
    if d.shape != (grid.ny, grid.nx):
        from ..errors import InputError

        raise InputError(f"{DEPTH}: depth shape {d.shape} does not match the grid ({grid.ny}, {grid.nx})")
    h = 0.5 * grid.dx  # Grid.pose is the corner of cell (0, 0); robosand's x0, y0 are cell centres
    msg = {"timestamp": stamp(t_ns), "frame_id": FRAME,
           "pose": {"position": {"x": grid.x0 - h, "y": grid.y0 - h, "z": 0.0},
                    "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}},
           "column_count": grid.nx, "cell_size": {"x": grid.dx, "y": grid.dx},
           "row_stride": 4 * grid.nx, "cell_stride": 4,
           "fields": [{"name": "depth", "offset": 0, "type": _FLOAT32}],
           "data": base64.b64encode(d.tobytes()).decode("ascii")}
    return json.dumps(msg).encode()


def encode_scan(t_ns: int, points, normals=None) -> bytes:
    """A ``foxglove.PointCloud`` of float32 x, y, z (+ normal_x, normal_y, normal_z)."""
    from ..errors import InputError

    p = np.asarray(points, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3:
        raise InputError(f"{SCAN}: points must have shape (N, 3), got {p.shape}")
    names = ["x", "y", "z"]
    cols = [p]
    if normals is not None:
        n = np.asarray(normals, dtype=float)
        if n.shape != p.shape:
            raise InputError(f"{SCAN}: normals shape {n.shape} does not match points {p.shape}")
        names += ["normal_x", "normal_y", "normal_z"]
        cols.append(n)
    data = np.ascontiguousarray(np.hstack(cols).astype("<f4"))
    msg = {"timestamp": stamp(t_ns), "frame_id": FRAME,
           "pose": {"position": {"x": 0.0, "y": 0.0, "z": 0.0}, "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}},
           "point_stride": 4 * len(names),
           "fields": [{"name": nm, "offset": 4 * i, "type": _FLOAT32} for i, nm in enumerate(names)],
           "data": base64.b64encode(data.tobytes()).decode("ascii")}
    return json.dumps(msg).encode()


def encode_generic(msg: dict[str, Any]) -> bytes:
    from ..io import dumps

    return dumps(msg).encode()


# ---------------------------------------------------------------- decoders (for read_run)

def decode_packed(msg: dict, stride_key: str) -> dict[str, np.ndarray]:
    """Columns of a PointCloud/Grid message's packed float32 data, by field name."""
    raw = base64.b64decode(msg["data"])
    stride = int(msg[stride_key])
    if stride <= 0 or len(raw) % stride:
        raise ValueError(f"packed data of {len(raw)} bytes does not divide into records of {stride}")
    n = len(raw) // stride
    out = {}
    for f in msg["fields"]:
        if int(f["type"]) != _FLOAT32:
            raise ValueError(f"field {f['name']!r}: only FLOAT32 is read")
        a = np.ndarray((n,), dtype="<f4", buffer=raw, offset=int(f["offset"]), strides=(stride,))
        out[f["name"]] = a.astype(float)
    return out


class TopicSink:
    """Typed ``log_*`` methods for every topic over one ``_emit(topic, t_ns, payload)``.

    Shared by :class:`~robosand.runtime.runlog.RunLogger` and
    :class:`~robosand.runtime.liveview.LiveView` (and :class:`Tee`), so the loop
    writes the same calls to a log and to the live view. Times ``t`` are seconds
    on the loop's clock; they become integer nanoseconds.
    """

    def _emit(self, topic: str, t_ns: int, payload: bytes) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def _wants(self, topic: str) -> bool:
        """False when nobody would see the message (the live view with no subscriber)."""
        return True

    def log_force(self, t: float, reference_n: float, measured_n: float, push_depth_m: float = 0.0) -> None:
        if self._wants(FORCE):
            self._emit(FORCE, int(t * 1e9), encode_force(reference_n, measured_n, push_depth_m))

    def log_rpm(self, t: float, rpm: float) -> None:
        if self._wants(RPM):
            self._emit(RPM, int(t * 1e9), encode_rpm(rpm))

    def log_pose(self, t: float, position, quaternion=(0.0, 0.0, 0.0, 1.0)) -> None:
        """``position`` (x, y, z) m, ``quaternion`` (x, y, z, w)."""
        if self._wants(POSE):
            ns = int(t * 1e9)
            self._emit(POSE, ns, encode_pose(ns, position, quaternion))

    def log_joints(self, t: float, names, q) -> None:
        if self._wants(JOINTS):
            self._emit(JOINTS, int(t * 1e9), encode_joints(names, q))

    def log_input(self, t: float, inp) -> None:
        if self._wants(INPUT):
            self._emit(INPUT, int(t * 1e9), encode_input(inp))

    def log_safety(self, t: float, state: str, faults=()) -> None:
        if self._wants(SAFETY):
            self._emit(SAFETY, int(t * 1e9), encode_safety(state, faults))

    def log_tick(self, t: float, reference_n: float, measured_n: float, push_depth_m: float, rpm: float, position,
                 quaternion, names, q, inp, state: str, faults=()) -> None:
        """One tick of the loop: its force, rpm, pose, joints, input and safety messages, in that order (the run
        log packs them into one row: :meth:`robosand.runtime.runlog.RunLogger.log_tick`)."""
        self.log_force(t, reference_n, measured_n, push_depth_m)
        self.log_rpm(t, rpm)
        self.log_pose(t, position, quaternion)
        self.log_joints(t, names, q)
        self.log_input(t, inp)
        self.log_safety(t, state, faults)

    def log_depth(self, t: float, grid, depth) -> None:
        if self._wants(DEPTH):
            ns = int(t * 1e9)
            self._emit(DEPTH, ns, encode_depth(ns, grid, depth))

    def log_scan(self, t: float, points, normals=None) -> None:
        if self._wants(SCAN):
            ns = int(t * 1e9)
            self._emit(SCAN, ns, encode_scan(ns, points, normals))

    def log(self, topic: str, t: float, msg: dict) -> None:
        """Any JSON-able dict on any topic (known topics keep their schema)."""
        if self._wants(topic):
            self._emit(topic, int(t * 1e9), encode_generic(msg))


class Tee(TopicSink):
    """Send every message to several sinks (e.g. the run log and the live view)."""

    def __init__(self, *sinks: TopicSink):
        self.sinks = [s for s in sinks if s is not None]

    def _emit(self, topic, t_ns, payload):
        for s in self.sinks:
            if s._wants(topic):
                s._emit(topic, t_ns, payload)

    def _wants(self, topic):
        return any(s._wants(topic) for s in self.sinks)

    def log_tick(self, *args, **kwargs) -> None:
        for s in self.sinks:
            s.log_tick(*args, **kwargs)

    def close(self) -> None:
        for s in self.sinks:
            s.close()


class Snapshot(TopicSink):
    """The loop's latest state for a live panel, read from another thread.

    Each tick the loop's ``log_tick`` (or its ``log_force``, ``log_rpm``, ``log_pose`` and ``log_safety``) copies a
    few floats here (one tuple each, no encoding); every call is passed on to ``inner`` (the run log, the
    live view, a :class:`Tee`, or None). A reader takes ``force`` (t, reference N, measured N),
    ``rpm``, ``position`` (t, x, y of the pad centre, m), ``state`` and ``faults`` (every fault kind
    the supervisor reported so far, in order) as they are: each is replaced whole, never mutated.
    """

    def __init__(self, inner: TopicSink | None = None):
        nan = float("nan")
        self.inner = inner
        self.force = (nan, nan, nan)
        self.rpm = nan
        self.position = (nan, nan, nan)
        self.state = "idle"
        self.faults: tuple[str, ...] = ()

    def log_force(self, t, reference_n, measured_n, push_depth_m=0.0):
        self.force = (t, reference_n, measured_n)
        if self.inner is not None:
            self.inner.log_force(t, reference_n, measured_n, push_depth_m)

    def log_rpm(self, t, rpm):
        self.rpm = rpm
        if self.inner is not None:
            self.inner.log_rpm(t, rpm)

    def log_pose(self, t, position, quaternion=(0.0, 0.0, 0.0, 1.0)):
        self.position = (t, position[0], position[1])
        if self.inner is not None:
            self.inner.log_pose(t, position, quaternion)

    def _note(self, faults) -> None:
        """Add the faults not seen before, in the order they came."""
        new = tuple(k for k in faults if k not in self.faults)
        if new:
            self.faults = self.faults + new

    def log_safety(self, t, state, faults=()):
        self.state = state
        if faults:
            self._note(faults)
        if self.inner is not None:
            self.inner.log_safety(t, state, faults)

    def log_joints(self, t, names, q):
        if self.inner is not None:
            self.inner.log_joints(t, names, q)

    def log_tick(self, t, reference_n, measured_n, push_depth_m, rpm, position, quaternion, names, q, inp, state,
                 faults=()):
        self.force = (t, reference_n, measured_n)
        self.rpm = rpm
        self.position = (t, position[0], position[1])
        self.state = state
        if faults:
            self._note(faults)
        if self.inner is not None:
            self.inner.log_tick(t, reference_n, measured_n, push_depth_m, rpm, position, quaternion, names, q, inp,
                                state, faults)

    def log_input(self, t, inp):
        if self.inner is not None:
            self.inner.log_input(t, inp)

    def log_depth(self, t, grid, depth):
        if self.inner is not None:
            self.inner.log_depth(t, grid, depth)

    def log_scan(self, t, points, normals=None):
        if self.inner is not None:
            self.inner.log_scan(t, points, normals)

    def log(self, topic, t, msg):
        if self.inner is not None:
            self.inner.log(topic, t, msg)

    def _wants(self, topic):
        return self.inner is not None and self.inner._wants(topic)

    def _emit(self, topic, t_ns, payload):
        if self.inner is not None:
            self.inner._emit(topic, t_ns, payload)

    def close(self) -> None:
        if self.inner is not None:
            self.inner.close()
