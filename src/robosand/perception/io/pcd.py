"""PCD: ``DATA ascii`` and ``binary`` point clouds (organized when HEIGHT > 1)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ...errors import InputError
from ...io import atomic_write_bytes
from ._cloud import Cloud, _dense, _finish, _read_bytes

PCD_TYPES = {("F", 4): "f4", ("F", 8): "f8", ("I", 1): "i1", ("I", 2): "i2", ("I", 4): "i4", ("I", 8): "i8",
             ("U", 1): "u1", ("U", 2): "u2", ("U", 4): "u4", ("U", 8): "u8"}


def read_pcd(path: str | Path, data: bytes | None = None) -> Cloud:
    """Read a PCD file (``DATA ascii`` or ``binary``); ``HEIGHT > 1`` is an organized cloud."""
    name = str(path)
    if data is None:
        data = _read_bytes(path)
    hdr: dict[str, list[str]] = {}
    pos = 0
    body = None
    for _ in range(64):
        nl = data.find(b"\n", pos, pos + 4096)
        if nl < 0:
            raise InputError(f"{name}: PCD header is truncated or not text")
        try:
            line = data[pos:nl].decode("ascii").strip()
        except UnicodeDecodeError:
            raise InputError(f"{name}: PCD header is not ASCII text") from None
        pos = nl + 1
        if not line or line.startswith("#"):
            continue
        tok = line.split()
        hdr[tok[0].upper()] = tok[1:]
        if tok[0].upper() == "DATA":
            body = pos
            break
    if body is None:
        raise InputError(f"{name}: PCD header has no DATA line")
    for k in ("FIELDS", "SIZE", "TYPE", "WIDTH", "HEIGHT", "DATA"):
        if k not in hdr or not hdr[k]:
            raise InputError(f"{name}: PCD header has no {k} line")
    fields_ = hdr["FIELDS"]
    n = len(fields_)
    counts = hdr.get("COUNT", ["1"] * n)
    if not (len(hdr["SIZE"]) == len(hdr["TYPE"]) == len(counts) == n):
        raise InputError(f"{name}: PCD FIELDS, SIZE, TYPE and COUNT have different lengths")
    try:
        sizes = [int(s) for s in hdr["SIZE"]]
        counts = [int(c) for c in counts]
        width = int(hdr["WIDTH"][0])
        height = int(hdr["HEIGHT"][0])
        npts = int(hdr["POINTS"][0]) if "POINTS" in hdr else width * height
    except (ValueError, IndexError):
        raise InputError(f"{name}: PCD SIZE, COUNT, WIDTH, HEIGHT and POINTS must be whole numbers") from None
    if width < 0 or height < 0 or npts != width * height or min(counts, default=1) < 1:
        raise InputError(f"{name}: PCD POINTS ({npts}) must equal WIDTH x HEIGHT ({width} x {height})")
    dt = []
    for f, s, t, c in zip(fields_, sizes, hdr["TYPE"], counts):
        key = (t.upper(), s)
        if key not in PCD_TYPES:
            raise InputError(f"{name}: PCD field {f!r}: unsupported TYPE {t} SIZE {s}")
        if f == "_":
            f = f"_pad{len(dt)}"
        if any(d[0] == f for d in dt):
            raise InputError(f"{name}: PCD field {f!r} appears twice")
        dt.append((f, "<" + PCD_TYPES[key], (c,)) if c > 1 else (f, "<" + PCD_TYPES[key]))
    for c in "xyz":
        if c not in fields_:
            raise InputError(f"{name}: PCD has no field '{c}'")
    mode = hdr["DATA"][0].lower()
    dt = np.dtype(dt)
    if mode == "binary":
        have = (len(data) - body) // dt.itemsize
        if npts > have:
            raise InputError(f"{name}: truncated: header says {npts} points, the file holds {have}")
        rec = np.frombuffer(data, dtype=dt, count=npts, offset=body)
        get = lambda f: rec[f].astype(np.float64)  # noqa: E731
    elif mode == "ascii":
        tokens = data[body:].split()
        per = sum(counts)
        if len(tokens) < per * npts:
            raise InputError(f"{name}: truncated: header says {npts} points of {per} values, the file holds "
                             f"{len(tokens) // per if per else 0}")
        try:
            vals = np.array(tokens[:per * npts], dtype=np.float64).reshape(npts, per)
        except ValueError:
            raise InputError(f"{name}: PCD data holds a value that is not a number") from None
        col = {}
        j = 0
        for f, c in zip(fields_, counts):
            col[f] = vals[:, j]
            j += c
        get = col.__getitem__
    elif mode == "binary_compressed":
        raise InputError(f"{name}: PCD 'DATA binary_compressed' is not supported; save it as binary or ascii")
    else:
        raise InputError(f"{name}: PCD DATA must be ascii or binary, got {mode!r}")
    pts = np.stack([get(c) for c in "xyz"], axis=1) if npts else np.empty((0, 3))
    nrm = None
    for triple in (("normal_x", "normal_y", "normal_z"), ("nx", "ny", "nz")):
        if all(t in fields_ for t in triple):
            nrm = np.stack([get(t) for t in triple], axis=1)
            break
    line = beam = shape = None
    if height > 1 and width > 0:
        idx = np.arange(npts)
        line, beam, shape = idx // width, idx % width, (height, width)
    return _finish(name, pts, nrm, line, beam, shape)


def write_pcd(path: str | Path, cloud: Cloud, *, binary: bool = True) -> Path:
    """Write a PCD (normals as normal_x/y/z when present); an organized cloud as WIDTH beams x HEIGHT lines
    with NaN points for the dropouts (the PCD convention)."""
    fields = ["x", "y", "z"] + (["normal_x", "normal_y", "normal_z"] if cloud.normals is not None else [])
    dense = _dense(cloud)
    if dense.ndim == 3:
        height, width = dense.shape[:2]
    else:
        height, width = 1, len(dense)
    arr = dense.reshape(-1, len(fields)).astype("<f4")
    n = len(arr)
    head = ("# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\n"
            f"FIELDS {' '.join(fields)}\nSIZE {' '.join(['4'] * len(fields))}\nTYPE {' '.join(['F'] * len(fields))}\n"
            f"COUNT {' '.join(['1'] * len(fields))}\nWIDTH {width}\nHEIGHT {height}\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {n}\n"
            f"DATA {'binary' if binary else 'ascii'}\n").encode("ascii")
    if binary:
        return atomic_write_bytes(path, head + arr.tobytes())
    import io

    buf = io.StringIO()
    np.savetxt(buf, arr, fmt="%.9g")
    return atomic_write_bytes(path, head + buf.getvalue().encode("ascii"))


