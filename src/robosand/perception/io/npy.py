"""NPY: (N, 3), (N, 6) or organized (H, W, 3|6) arrays."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ...errors import InputError
from ...io import atomic_write_bytes
from ._cloud import Cloud, _dense, _finish, _read_bytes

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


