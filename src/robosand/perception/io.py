"""Point-cloud files: PLY (ASCII, binary little/big endian), PCD (ascii, binary) and NPY.

Readers are written with numpy (structured dtypes and ``np.frombuffer``), so a
1e6-point binary PLY reads in milliseconds and no point-cloud library is
needed. Every malformed input -- a wrong header, a truncated body, a count the
file cannot hold, a non-numeric value -- raises :class:`~robosand.errors.InputError`
naming the file and what is wrong; nothing else escapes the readers.

A scan keeps its organization as the integer vertex properties ``line`` and
``beam`` (PLY), or as the PCD's ``WIDTH x HEIGHT``, or as an (H, W, 3|6) array
(NPY). Points with a NaN or infinite coordinate are dropouts: they are not
returned as points, but an organized cloud keeps its grid shape.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..io import atomic_write_bytes

PLY_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1",
    "short": "i2", "int16": "i2", "ushort": "u2", "uint16": "u2",
    "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}
NORMAL_NAMES = (("nx", "ny", "nz"), ("normal_x", "normal_y", "normal_z"))
MAX_HEADER = 1 << 16


@dataclass
class Cloud:
    """A point cloud: ``points`` (N, 3) float64, optional ``normals`` (N, 3), and organization.

    ``line`` and ``beam`` (N,) give each point's place in an organized scan whose grid is
    ``shape = (lines, beams)``; they are None for an unorganized cloud.
    """

    points: np.ndarray
    normals: np.ndarray | None = None
    line: np.ndarray | None = None
    beam: np.ndarray | None = None
    shape: tuple[int, int] | None = None
    n_nonfinite: int = 0

    def __post_init__(self):
        self.points = np.asarray(self.points, dtype=np.float64).reshape(-1, 3)
        if self.line is not None and self.shape is None and len(self.line):
            self.shape = (int(self.line.max()) + 1, int(self.beam.max()) + 1)

    @property
    def organized(self) -> bool:
        return self.line is not None and self.beam is not None and self.shape is not None

    def __len__(self) -> int:
        return len(self.points)

    def subset(self, mask: np.ndarray) -> "Cloud":
        return Cloud(self.points[mask], None if self.normals is None else self.normals[mask],
                     None if self.line is None else self.line[mask], None if self.beam is None else self.beam[mask],
                     self.shape)


def _finish(name: str, pts: np.ndarray, nrm: np.ndarray | None, line, beam, shape=None) -> Cloud:
    """Drop non-finite points, check the organization, build the Cloud."""
    pts = np.asarray(pts, dtype=np.float64).reshape(-1, 3)
    ok = np.isfinite(pts[:, 0] + pts[:, 1] + pts[:, 2])  # (faster than isfinite(pts).all(axis=1))
    nbad = int((~ok).sum())
    if nrm is not None:
        nrm = np.asarray(nrm, dtype=np.float64).reshape(-1, 3)
    if line is not None:
        line = np.asarray(line)
        beam = np.asarray(beam)
        if line.size and (line.min() < 0 or beam.min() < 0):
            raise InputError(f"{name}: negative 'line' or 'beam' index")
        if line.size and (int(line.max()) >= 1 << 24 or int(beam.max()) >= 1 << 24):
            raise InputError(f"{name}: 'line'/'beam' index beyond 2^24")
        line = line.astype(np.int32)
        beam = beam.astype(np.int32)
        if shape is None and line.size:
            shape = (int(line.max()) + 1, int(beam.max()) + 1)
    if nbad:
        pts = pts[ok]
        nrm = None if nrm is None else nrm[ok]
        if line is not None:
            line, beam = line[ok], beam[ok]
    if line is not None and line.size:
        if shape[0] * shape[1] > max(8 * line.size, 1 << 20):
            # So sparse a grid is no organization worth keeping: treat the cloud as unorganized.
            line = beam = shape = None
        else:
            key = line.astype(np.int64) * shape[1] + beam   # grid of at most 8 cells per point: bincount
            if key.size > 1 and np.bincount(key, minlength=shape[0] * shape[1]).max() > 1:
                raise InputError(f"{name}: two points share the same (line, beam) cell")
    elif line is not None:
        line = beam = None
        shape = None
    return Cloud(pts, nrm, line, beam, shape if line is not None else None, nbad)


# ---------------------------------------------------------------------------------------------- PLY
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
            if len(tok) != 3 or not tok[2].isdigit():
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


def _atomic_write_parts(path: str | Path, header: bytes, body: np.ndarray) -> Path:
    """Like :func:`robosand.io.atomic_write_bytes` for header + array, without concatenating copies."""
    import os
    import tempfile

    p = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".tmp", dir=str(p.parent) or ".")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(header)
            fh.write(memoryview(np.ascontiguousarray(body)).cast("B"))
        os.replace(tmp, p)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise
    return p


# ---------------------------------------------------------------------------------------------- PCD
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


def _dense(cloud: Cloud) -> np.ndarray:
    """(N, 3|6) rows, or for an organized cloud (lines, beams, 3|6) with NaN where a point is missing."""
    cols = [cloud.points] + ([cloud.normals] if cloud.normals is not None else [])
    arr = np.column_stack(cols) if len(cloud.points) else np.empty((0, 3 * len(cols)))
    if not cloud.organized:
        return arr
    g = np.full((*cloud.shape, arr.shape[1]), np.nan)
    g[cloud.line, cloud.beam] = arr
    return g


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


# ---------------------------------------------------------------------------------------------- NPY
def read_npy(path: str | Path, data: bytes | None = None) -> Cloud:
    """Read an ``.npy`` of shape (N, 3), (N, 6) (xyz + normals) or organized (H, W, 3|6)."""
    import io

    name = str(path)
    if data is None:
        data = _read_bytes(path)
    try:
        arr = np.load(io.BytesIO(data), allow_pickle=False)
    except Exception as exc:  # numpy raises ValueError, EOFError, OSError, ... on a bad file
        raise InputError(f"{name}: not a readable .npy file ({type(exc).__name__})") from None
    if not isinstance(arr, np.ndarray) or arr.dtype.kind not in "fiu":
        raise InputError(f"{name}: .npy must hold a numeric array")
    if arr.ndim == 2 and arr.shape[1] in (3, 6):
        return _finish(name, arr[:, :3], arr[:, 3:6] if arr.shape[1] == 6 else None, None, None)
    if arr.ndim == 3 and arr.shape[2] in (3, 6):
        h, w, _ = arr.shape
        idx = np.arange(h * w)
        flat = arr.reshape(h * w, -1)
        return _finish(name, flat[:, :3], flat[:, 3:6] if arr.shape[2] == 6 else None, idx // w, idx % w, (h, w))
    raise InputError(f"{name}: .npy shape {arr.shape} is not (N, 3), (N, 6) or (H, W, 3|6)")


def write_npy(path: str | Path, cloud: Cloud) -> Path:
    """Write (N, 3) or, with normals, (N, 6) float64; an organized cloud as (lines, beams, 3|6), NaN for dropouts."""
    import io

    arr = _dense(cloud)
    buf = io.BytesIO()
    np.save(buf, np.ascontiguousarray(arr, dtype=np.float64))
    return atomic_write_bytes(path, buf.getvalue())


# ---------------------------------------------------------------------------------------------- dispatch
def _read_bytes(path: str | Path) -> bytes:
    p = Path(path)
    try:
        if p.is_dir():
            raise InputError(f"{p}: is a folder, expected a point-cloud file")
        return p.read_bytes()
    except FileNotFoundError:
        raise InputError(f"{p}: no such file") from None
    except OSError as exc:
        raise InputError(f"{p}: cannot read ({exc.strerror})") from None


def sniff_format(path: str | Path, data: bytes) -> str:
    """``ply``, ``pcd`` or ``npy`` from the magic bytes, else from the suffix."""
    if data.startswith(b"ply"):
        return "ply"
    if data.startswith(b"\x93NUMPY"):
        return "npy"
    head = data[:256].lstrip()
    if head.startswith(b"# .PCD") or head.startswith(b"VERSION") or head.startswith(b"FIELDS"):
        return "pcd"
    suf = Path(path).suffix.lower().lstrip(".")
    if suf in ("ply", "pcd", "npy"):
        return suf
    raise InputError(f"{path}: unknown point-cloud format (expected .ply, .pcd or .npy)")


def read_cloud(path: str | Path, data: bytes | None = None) -> Cloud:
    """Read a PLY, PCD or NPY point cloud (format from the magic bytes, else the suffix).

    Raises
    ------
    InputError
        For any file that is not a well-formed point cloud (one line naming the file).
    """
    if data is None:
        data = _read_bytes(path)
    if not data:
        raise InputError(f"{path}: empty file")
    fmt = sniff_format(path, data)
    reader = {"ply": read_ply, "pcd": read_pcd, "npy": read_npy}[fmt]
    try:
        return reader(path, data)
    except InputError:
        raise
    except (ValueError, TypeError, IndexError, KeyError, OverflowError, MemoryError) as exc:
        # A last guard: a reader must answer every malformed file with a one-line InputError.
        raise InputError(f"{path}: malformed {fmt.upper()} file ({type(exc).__name__}: {exc})") from None


def write_cloud(path: str | Path, cloud: Cloud, *, binary: bool = True) -> Path:
    """Write by suffix: ``.ply`` (default binary little endian), ``.pcd`` or ``.npy``."""
    suf = Path(path).suffix.lower()
    if suf == ".pcd":
        return write_pcd(path, cloud, binary=binary)
    if suf == ".npy":
        return write_npy(path, cloud)
    if suf in (".ply", ""):
        return write_ply(path, cloud, binary=binary)
    raise InputError(f"--out: {path}: unknown point-cloud suffix {suf!r} (use .ply, .pcd or .npy)")


__all__ = ["Cloud", "read_cloud", "write_cloud", "read_ply", "write_ply", "read_pcd", "write_pcd", "read_npy",
           "write_npy", "sniff_format"]
