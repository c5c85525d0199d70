"""Shared pieces of the point-cloud readers: the Cloud, checks on what was read, file access."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ...errors import InputError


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


def _read_bytes(path: str | Path) -> bytes:
    from ...io import read_input_bytes

    return read_input_bytes(path, expected="point-cloud file")


def _atomic_write_parts(path: str | Path, header: bytes, body: np.ndarray) -> Path:
    """:func:`robosand.io.atomic_write_bytes` for header + array, without concatenating copies."""
    from ...io import atomic_write_bytes

    return atomic_write_bytes(path, (header, memoryview(np.ascontiguousarray(body)).cast("B")))


def _dense(cloud: Cloud) -> np.ndarray:
    """(N, 3|6) rows, or for an organized cloud (lines, beams, 3|6) with NaN where a point is missing."""
    cols = [cloud.points] + ([cloud.normals] if cloud.normals is not None else [])
    arr = np.column_stack(cols) if len(cloud.points) else np.empty((0, 3 * len(cols)))
    if not cloud.organized:
        return arr
    g = np.full((*cloud.shape, arr.shape[1]), np.nan)
    g[cloud.line, cloud.beam] = arr
    return g
