"""The removal map's regular grid of square cells, and binning points onto it."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InputError


@dataclass(frozen=True)
class Grid:
    """A regular grid: cell centres at ``x0 + i*dx`` (i < nx), ``y0 + j*dx`` (j < ny).

    Maps on the grid are arrays of shape ``(ny, nx)``.
    """

    x0: float
    y0: float
    dx: float
    nx: int
    ny: int

    def __post_init__(self):
        if not (self.dx > 0 and math.isfinite(self.dx)):
            raise InputError(f"grid: cell size must be positive, got {self.dx!r}")
        if self.nx < 1 or self.ny < 1:
            raise InputError(f"grid: needs at least one cell, got {self.nx} x {self.ny}")

    @classmethod
    def covering(cls, xmin: float, xmax: float, ymin: float, ymax: float, dx: float) -> "Grid":
        """The grid of cell size ``dx`` whose cells cover the rectangle, centred on it."""
        nx = max(1, int(math.ceil((xmax - xmin) / dx - 1e-9)))
        ny = max(1, int(math.ceil((ymax - ymin) / dx - 1e-9)))
        cx, cy = 0.5 * (xmin + xmax), 0.5 * (ymin + ymax)
        return cls(cx - 0.5 * (nx - 1) * dx, cy - 0.5 * (ny - 1) * dx, dx, nx, ny)

    @property
    def x(self) -> np.ndarray:
        return self.x0 + self.dx * np.arange(self.nx)

    @property
    def y(self) -> np.ndarray:
        return self.y0 + self.dx * np.arange(self.ny)

    @property
    def shape(self) -> tuple[int, int]:
        return (self.ny, self.nx)

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """(left, right, bottom, top) of the cells' edges, for ``imshow``."""
        h = 0.5 * self.dx
        return (self.x0 - h, self.x0 + (self.nx - 1) * self.dx + h,
                self.y0 - h, self.y0 + (self.ny - 1) * self.dx + h)

    def to_dict(self) -> dict:
        return {"x0": self.x0, "y0": self.y0, "dx": self.dx, "nx": self.nx, "ny": self.ny}


def bin_points(grid: Grid, xy, values, *, clamp: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Per cell of ``grid``: how many of the points ``xy`` (N, 2) fall in it (nearest cell centre) and
    the sums of their ``values`` (K, N); shapes ``(ny, nx)`` and ``(K, ny, nx)``.

    Points off the grid are dropped, or with ``clamp`` put in the nearest edge cell (for a grid
    made to cover the points, where only round-off can push one out).
    """
    P = np.asarray(xy, dtype=float).reshape(-1, 2)
    V = np.asarray(values, dtype=float).reshape(-1, P.shape[0])
    ix = np.floor((P[:, 0] - (grid.x0 - 0.5 * grid.dx)) / grid.dx).astype(np.int64)  # from the cells' edges
    iy = np.floor((P[:, 1] - (grid.y0 - 0.5 * grid.dx)) / grid.dx).astype(np.int64)
    if clamp:
        ix = np.clip(ix, 0, grid.nx - 1)
        iy = np.clip(iy, 0, grid.ny - 1)
        ok = slice(None)
    else:
        ok = (ix >= 0) & (ix < grid.nx) & (iy >= 0) & (iy < grid.ny)
    k = iy[ok] * grid.nx + ix[ok]
    M = grid.nx * grid.ny
    cnt = np.bincount(k, minlength=M).reshape(grid.shape)
    sums = np.stack([np.bincount(k, v[ok], M) for v in V]).reshape((V.shape[0],) + grid.shape)
    return cnt, sums
