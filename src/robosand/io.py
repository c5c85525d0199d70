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


MAX_INPUT_BYTES = 2 * 1024**3  # 2 GiB: no input of robosand is larger (a 1000 x 1000 scan is 12-24 MB)


def check_input_file(path: str | Path, what: str = "file", expected: str | None = None,
                     max_bytes: int = MAX_INPUT_BYTES) -> int:
    """Check an input before reading it: a regular file (not a FIFO, device or socket, which could
    block or never end) of at most ``max_bytes``; returns its size. Raises InputError naming it."""
    import stat

    p = Path(path)
    try:
        st = p.stat()
    except FileNotFoundError:
        raise InputError(f"{p}: no such {what}") from None
    except OSError as exc:
        raise InputError(f"{str(p)[:200]}: cannot read {what} ({exc.strerror or exc.__class__.__name__})") from None
    if stat.S_ISDIR(st.st_mode):
        raise InputError(f"{p}: is a folder, expected a {expected or what}")
    if not stat.S_ISREG(st.st_mode):
        kind = ("a FIFO" if stat.S_ISFIFO(st.st_mode) else "a device" if stat.S_ISCHR(st.st_mode) or
                stat.S_ISBLK(st.st_mode) else "a socket" if stat.S_ISSOCK(st.st_mode) else "not a regular file")
        raise InputError(f"{p}: is {kind}, expected a {expected or what} (a regular file)")
    if st.st_size > max_bytes:
        raise InputError(f"{p}: {st.st_size / 1e6:.0f} MB is larger than any {expected or what} "
                         f"({max_bytes / 1e6:.0f} MB at most)")
    return int(st.st_size)


def read_input_bytes(path: str | Path, what: str = "file", expected: str | None = None,
                     max_bytes: int = MAX_INPUT_BYTES) -> bytes:
    """The bytes of an input file, or an InputError naming it: ``no such {what}``, ``is a folder,
    expected a {expected}`` (default ``what``), a FIFO or device, too large, or why it cannot be read."""
    p = Path(path)
    check_input_file(p, what, expected, max_bytes)
    try:
        return p.read_bytes()
    except FileNotFoundError:
        raise InputError(f"{p}: no such {what}") from None
    except IsADirectoryError:
        raise InputError(f"{p}: is a folder, expected a {expected or what}") from None
    except OSError as exc:
        raise InputError(f"{p}: cannot read {what} ({exc.strerror or exc.__class__.__name__})") from None


def read_input_text(path: str | Path, what: str = "file", encoding: str = "utf-8",
                    expected: str | None = None, max_bytes: int = MAX_INPUT_BYTES) -> str:
    """An input text file (see :func:`read_input_bytes`); undecodable text names the row where it breaks."""
    data = read_input_bytes(path, what, expected, max_bytes)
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


def ensure_out_dir(path: str | Path, option: str = "--out", overwrite: bool | None = None) -> Path:
    """Create (if needed) and return an output folder; an existing file there is an error.

    ``overwrite=False``: a folder that already holds files (written before this run) is an error
    naming ``--overwrite``; ``None`` (the library's default) or ``True`` writes into it.
    """
    p = Path(path)
    try:
        exists, is_dir = p.exists(), p.is_dir()
    except OSError as exc:
        raise InputError(f"{option}: {str(p)[:80]}: {exc.strerror}") from None
    if exists and not is_dir:
        raise InputError(f"{option}: {p} exists and is not a folder")
    if overwrite is False and p.is_dir():
        try:
            held = next(iter(p.iterdir()), None)
        except OSError as exc:
            raise InputError(f"{option}: cannot read folder {p} ({exc.strerror})") from None
        if held is not None:
            raise InputError(f"{option}: {p} already holds files ({held.name}, ...); give --overwrite to "
                             "write into it, or another folder")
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


def _finite(obj: Any) -> Any:
    """``obj`` with every NaN or infinity replaced by None (JSON has no NaN)."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite(v) for v in obj]
    try:
        import numpy as np
    except ImportError:  # pragma: no cover
        return obj
    if isinstance(obj, np.ndarray):
        return _finite(obj.tolist())
    if isinstance(obj, np.generic):
        return _finite(obj.item())
    return obj


def dumps(obj: Any) -> str:
    """JSON text for ``--json`` output (numpy arrays and scalars become lists and numbers; NaN and
    infinities become null: the text is always valid JSON)."""
    return json.dumps(_finite(obj), default=_json_default, allow_nan=False)


def check_output_file(path: str | Path, option: str, overwrite: bool | None = None) -> Path:
    """An output file's folder must exist and the path must not be a folder; with ``overwrite=False``
    an existing file is an error naming ``--overwrite``."""
    p = Path(path)
    if len(p.name.encode()) > 255 or len(str(p).encode()) > 4095:
        raise InputError(f"{option}: file name too long ({len(p.name.encode())} bytes; at most 255, and 4095 "
                         "for the whole path)")
    try:
        if p.is_dir():
            raise InputError(f"{option}: {p} is a folder, expected a file name")
        if not p.parent.exists():
            raise InputError(f"{option}: folder {p.parent} does not exist")
        if not p.parent.is_dir():
            raise InputError(f"{option}: {p.parent} is not a folder")
    except OSError as exc:
        raise InputError(f"{option}: {str(p)[:80]}: {exc.strerror}") from None
    if overwrite is False and (p.exists() or p.is_symlink()):
        raise InputError(f"{option}: {p} already exists; give --overwrite to replace it")
    return p
