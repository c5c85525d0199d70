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

from pathlib import Path

from ...errors import InputError
from ._cloud import Cloud, _read_bytes
from .npy import read_npy, write_npy
from .pcd import read_pcd, write_pcd
from .ply import read_ply, write_ply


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


FORMATS = ("ply", "pcd", "npy")
"""The point-cloud formats the writers write (and the readers read)."""


def cloud_format(path: str | Path, fmt: str | None = None, option: str = "--out") -> str:
    """The format to write ``path`` in: ``fmt`` when given (a file name ending in another format's suffix
    is an error: the name would lie), else the suffix (``.ply``, ``.pcd``, ``.npy``)."""
    suf = Path(path).suffix.lower().lstrip(".")
    if fmt is not None:
        if fmt not in FORMATS:
            raise InputError(f"--format: {fmt!r}: use one of {', '.join(FORMATS)}")
        if suf in FORMATS and suf != fmt:
            raise InputError(f"{option}: {path}: the name says {suf.upper()} but --format is {fmt}; "
                             f"name it .{fmt} or drop --format")
        return fmt
    if suf in FORMATS:
        return suf
    raise InputError(f"{option}: {path}: use a .ply, .pcd or .npy file name (or give --format)")


def write_cloud(path: str | Path, cloud: Cloud, *, binary: bool = True, fmt: str | None = None) -> Path:
    """Write by suffix, or in ``fmt`` (:func:`cloud_format`): PLY (default binary little endian), PCD
    (``DATA binary`` or ``ascii``) or NPY."""
    suf = "." + cloud_format(path, fmt) if fmt is not None else Path(path).suffix.lower()
    if suf == ".pcd":
        return write_pcd(path, cloud, binary=binary)
    if suf == ".npy":
        return write_npy(path, cloud)
    if suf in (".ply", ""):
        return write_ply(path, cloud, binary=binary)
    raise InputError(f"--out: {path}: unknown point-cloud suffix {suf!r} (use .ply, .pcd or .npy)")


__all__ = ["Cloud", "FORMATS", "cloud_format", "read_cloud", "write_cloud", "read_ply", "write_ply", "read_pcd", "write_pcd", "read_npy",
           "write_npy", "sniff_format"]
