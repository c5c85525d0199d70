"""Small file helpers shared by every command: atomic writes and output folders.

Outputs are written to a temporary file beside the target and renamed into
place, so a failure never leaves a half-written file and never destroys the
previous one.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from pathlib import Path
from typing import Any

from .errors import InputError

_UMASK = os.umask(0)
os.umask(_UMASK)


def read_input_bytes(path: str | Path, what: str = "file", expected: str | None = None) -> bytes:
    """The bytes of an input file, or an InputError naming it: ``no such {what}``, ``is a folder,
    expected a {expected}`` (default ``what``), or why it cannot be read."""
    p = Path(path)
    try:
        return p.read_bytes()
    except FileNotFoundError:
        raise InputError(f"{p}: no such {what}") from None
    except IsADirectoryError:
        raise InputError(f"{p}: is a folder, expected a {expected or what}") from None
    except OSError as exc:
        raise InputError(f"{p}: cannot read {what} ({exc.strerror or exc.__class__.__name__})") from None


def read_input_text(path: str | Path, what: str = "file", encoding: str = "utf-8",
                    expected: str | None = None) -> str:
    """An input text file (see :func:`read_input_bytes`); undecodable text names the row where it breaks."""
    data = read_input_bytes(path, what, expected)
    try:
        return data.decode(encoding)
    except UnicodeDecodeError as exc:
        line = data[: exc.start].count(b"\n") + 1
        raise InputError(f"{Path(path)}: row {line}: not {encoding.split('-sig')[0].upper()} text") from None


def parse_cell(path, row: int, col: str, cell: str) -> float:
    """A CSV cell as a finite float, or an InputError naming the file, row and column."""
    s = cell.strip()
    if s == "":
        raise InputError(f"{path}: row {row}, column '{col}': empty cell")
    try:
        x = float(s)
    except ValueError:
        raise InputError(f"{path}: row {row}, column '{col}': {s[:40]!r} is not a number") from None
    if not math.isfinite(x):
        raise InputError(f"{path}: row {row}, column '{col}': {s[:40]!r} is not a finite number")
    return x


def ensure_out_dir(path: str | Path, option: str = "--out") -> Path:
    """Create (if needed) and return an output folder; an existing file there is an error."""
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise InputError(f"{option}: {p} exists and is not a folder")
    try:
        p.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"{option}: cannot create folder {p} ({exc.strerror})") from None
    return p


def atomic_write_bytes(path: str | Path, data) -> Path:
    """Write ``data`` (bytes, or an iterable of bytes-like chunks) to ``path`` through a temporary file
    and a rename: a failure never leaves a half-written file or destroys the old one."""
    p = Path(path)
    chunks = (data,) if isinstance(data, (bytes, bytearray, memoryview)) else data
    fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".tmp", dir=str(p.parent) or ".")
    try:
        with os.fdopen(fd, "wb") as fh:
            for c in chunks:
                fh.write(c)
        # mkstemp makes the file 0600; give it the mode a plain open() would (0666 less the umask)
        os.chmod(tmp, 0o666 & ~_UMASK)
        os.replace(tmp, p)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise
    return p


def atomic_write_text(path: str | Path, text: str) -> Path:
    return atomic_write_bytes(path, text.encode("utf-8"))


def write_json(path: str | Path, obj: Any) -> Path:
    return atomic_write_text(path, json.dumps(obj, indent=2, default=_json_default) + "\n")


def _json_default(o: Any) -> Any:
    import numpy as np

    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON serializable: {type(o).__name__}")


def dumps(obj: Any) -> str:
    """JSON text for ``--json`` output (numpy arrays and scalars become lists and numbers)."""
    return json.dumps(obj, default=_json_default, allow_nan=True)


def check_output_file(path: str | Path, option: str) -> Path:
    """An output file's folder must exist and the path must not be a folder."""
    p = Path(path)
    if p.is_dir():
        raise InputError(f"{option}: {p} is a folder, expected a file name")
    if not p.parent.exists():
        raise InputError(f"{option}: folder {p.parent} does not exist")
    return p
