"""PLY: ASCII and binary (either byte order) point clouds, read with numpy structured dtypes."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ...errors import InputError
from ...io import atomic_write_bytes
from ._cloud import Cloud, _atomic_write_parts, _finish, _read_bytes

PLY_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1",
    "short": "i2", "int16": "i2", "ushort": "u2", "uint16": "u2",
    "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}
NORMAL_NAMES = (("nx", "ny", "nz"), ("normal_x", "normal_y", "normal_z"))
MAX_HEADER = 1 << 16


def _ply_header(name: str, data: bytes):
    if not data.startswith(b"ply"):
        raise InputError(f"{name}: not a PLY file (it must start with 'ply')")
    end = -1
    for m in (b"\nend_header\n", b"\nend_header\r\n", b"\rend_header\r"):
        e = data.find(m, 0, MAX_HEADER)
        if e >= 0 and (end < 0 or e < end):
            end, body = e + 1, e + len(m)
    if end < 0:
        raise InputError(f"{name}: PLY header has no 'end_header' line (truncated or wrong header)")
    try:
        text = data[:end].decode("ascii")
    except UnicodeDecodeError:
        raise InputError(f"{name}: PLY header is not ASCII text") from None
    fmt = None
    elements: list[list] = []  # [name, count, [(prop, type) | (prop, "list", ct, it)]]
    for i, raw in enumerate(text.splitlines()[1:], start=2):
        tok = raw.split()
        if not tok or tok[0] in ("comment", "obj_info"):
            continue
        key = tok[0]
        if key == "format":
            if len(tok) != 3 or tok[1] not in ("ascii", "binary_little_endian", "binary_big_endian"):
                raise InputError(f"{name}: header line {i}: bad format line {raw.strip()!r}")
            fmt = tok[1]
        elif key == "element":
            if len(tok) != 3 or not (tok[2].isascii() and tok[2].isdigit()):
                raise InputError(f"{name}: header line {i}: bad element line {raw.strip()!r}")
            elements.append([tok[1], int(tok[2]), []])
        elif key == "property":
            if not elements:
                raise InputError(f"{name}: header line {i}: property before any element")
            if len(tok) == 5 and tok[1] == "list":
                if tok[2] not in PLY_TYPES or tok[3] not in PLY_TYPES:
                    raise InputError(f"{name}: header line {i}: unknown list type in {raw.strip()!r}")
                elements[-1][2].append((tok[4], "list", PLY_TYPES[tok[2]], PLY_TYPES[tok[3]]))
            elif len(tok) == 3 and tok[1] in PLY_TYPES:
                if any(p[0] == tok[2] for p in elements[-1][2]):
                    raise InputError(f"{name}: header line {i}: duplicate property {tok[2]!r}")
                elements[-1][2].append((tok[2], PLY_TYPES[tok[1]]))
            else:
                raise InputError(f"{name}: header line {i}: bad property line {raw.strip()!r}")
        else:
            raise InputError(f"{name}: header line {i}: unknown keyword {key!r}")
    if fmt is None:
        raise InputError(f"{name}: PLY header has no 'format' line")
    return fmt, elements, body


def read_ply(path: str | Path, data: bytes | None = None) -> Cloud:
    """Read the ``vertex`` element of a PLY file (ASCII or binary, either byte order)."""
    name = str(path)
    if data is None:
        data = _read_bytes(path)
    fmt, elements, off = _ply_header(name, data)
    vi = next((k for k, e in enumerate(elements) if e[0] == "vertex"), None)
    if vi is None:
        raise InputError(f"{name}: PLY has no 'vertex' element")
    _, count, props = elements[vi]
    if any(len(p) != 2 for p in props):
        raise InputError(f"{name}: 'vertex' has a list property, which point clouds do not use")
    names = [p[0] for p in props]
    for c in "xyz":
        if c not in names:
            raise InputError(f"{name}: 'vertex' has no property '{c}'")
    if fmt == "ascii":
        rec = _ply_ascii(name, data, off, elements, vi)
    else:
        bo = "<" if fmt == "binary_little_endian" else ">"
        for e in elements[:vi]:
            if any(len(p) != 2 for p in e[2]):
                raise InputError(f"{name}: element {e[0]!r} with list properties before 'vertex' is not supported")
            size = np.dtype([(p[0], bo + p[1]) for p in e[2]]).itemsize if e[2] else 0
            off += size * e[1]
        dt = np.dtype([(p[0], bo + p[1]) for p in props])
        have = max(0, len(data) - off) // dt.itemsize if dt.itemsize else 0
        if count > have:
            raise InputError(f"{name}: truncated: header says {count} vertices, the file holds {have}")
        rec = np.frombuffer(data, dtype=dt, count=count, offset=off)
        rec = {n: rec[n] for n in names}
    pts = np.stack([rec[c].astype(np.float64) for c in "xyz"], axis=1) if count else np.empty((0, 3))
    nrm = None
    for triple in NORMAL_NAMES:
        if all(t in rec for t in triple):
            nrm = np.stack([rec[t].astype(np.float64) for t in triple], axis=1)
            break
    line = beam = None
    if "line" in rec and "beam" in rec:
        for k in ("line", "beam"):
            v = rec[k]
            if v.dtype.kind == "f":
                if not np.all(np.isfinite(v)) or np.any(v != np.round(v)):
                    raise InputError(f"{name}: property '{k}' must hold whole numbers")
        line, beam = rec["line"], rec["beam"]
    return _finish(name, pts, nrm, line, beam)


def _ply_ascii(name, data, off, elements, vi):
    before = sum(e[1] for e in elements[:vi])
    _, count, props = elements[vi]
    body = data[off:]
    if before + count == 0:
        return {p[0]: np.empty(0) for p in props}
    lines = body.split(b"\n", before + count)
    if len(lines) < before + count or (len(lines) == before + count and not lines[-1].strip() and count):
        raise InputError(f"{name}: truncated: header says {count} vertices after {before} other rows, "
                         f"the file holds {max(0, len(lines) - before)}")
    rows = lines[before:before + count]
    tokens = b" ".join(rows).split()
    p = len(props)
    if len(tokens) != p * count:
        for k, r in enumerate(rows):
            if len(r.split()) != p:
                raise InputError(f"{name}: vertex row {k + 1}: expected {p} values, found {len(r.split())}")
    try:
        vals = np.array(tokens, dtype=np.float64).reshape(count, p)
    except ValueError:
        for k, r in enumerate(rows):
            for j, t in enumerate(r.split()):
                try:
                    float(t)
                except ValueError:
                    raise InputError(f"{name}: vertex row {k + 1}, property '{props[j][0]}': "
                                     f"not a number {t[:20]!r}") from None
        raise InputError(f"{name}: vertex rows hold non-numeric values") from None
    return {pr[0]: vals[:, j] for j, pr in enumerate(props)}


def write_ply(path: str | Path, cloud: Cloud, *, binary: bool = True) -> Path:
    """Write ``x y z`` (float32), ``nx ny nz`` when present and ``line beam`` (int32) when organized."""
    pts = cloud.points
    fields = [("x", "<f4"), ("y", "<f4"), ("z", "<f4")]
    cols = [pts[:, 0], pts[:, 1], pts[:, 2]]
    if cloud.normals is not None:
        fields += [("nx", "<f4"), ("ny", "<f4"), ("nz", "<f4")]
        cols += [cloud.normals[:, 0], cloud.normals[:, 1], cloud.normals[:, 2]]
    if cloud.organized:
        fields += [("line", "<i4"), ("beam", "<i4")]
        cols += [cloud.line, cloud.beam]
    ply_t = {"<f4": "float", "<i4": "int"}
    head = ["ply", f"format {'binary_little_endian' if binary else 'ascii'} 1.0", "comment robosand point cloud"]
    if cloud.organized:
        head.append(f"comment organized {cloud.shape[0]} lines x {cloud.shape[1]} beams")
    head.append(f"element vertex {len(pts)}")
    head += [f"property {ply_t[t]} {n}" for n, t in fields]
    head.append("end_header")
    header = ("\n".join(head) + "\n").encode("ascii")
    if binary:
        rec = np.empty(len(pts), dtype=fields)
        for (n, _), c in zip(fields, cols):
            rec[n] = c
        return _atomic_write_parts(path, header, rec)
    fmt = " ".join("%.9g" if t == "<f4" else "%d" for _, t in fields)
    import io

    buf = io.StringIO()
    np.savetxt(buf, np.column_stack(cols) if len(pts) else np.empty((0, len(fields))), fmt=fmt)
    return atomic_write_bytes(path, header + buf.getvalue().encode("ascii"))


