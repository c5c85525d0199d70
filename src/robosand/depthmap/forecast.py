r"""Coverage forecasts: where the pad will go in the whole job, from the operator's plan.

A **coverage forecast** ``tau_tot`` is the time the pad centre is expected to spend
over each cell of the part in the whole job (s per cell), from the operator's plan
(a raster's area, lane spacing, speed and coverages; a stroke's amplitude, speed and
periods), never from the path itself: :func:`raster_forecast`, :func:`stroke_forecast`.
Split by the direction of motion (``by_direction=True``) it is a :class:`Forecast`,
one layer per direction, for a force loop whose rates differ with the direction the
force changes in along the motion (:class:`~robosand.depthmap.plan.ForceField`).
Also here: the plan's speed over each cell (:func:`stroke_speed`) and the grid
helpers the plan uses (a coarse grid, block means).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..removal import Grid
from ..scenarios import stroke_period

__all__ = ["Forecast", "as_forecast", "raster_forecast", "raster_lanes", "raster_moves", "stroke_forecast", "stroke_speed", "coarse_of",
           "block_mean", "AXES"]

AXES = ((1.0, 0.0), (-1.0, 0.0), (0.0, 1.0), (0.0, -1.0))  # +x, -x, +y, -y


@dataclass(frozen=True)
class Forecast:
    """Pad-centre time per cell split by the direction the pad moves in (s per cell).

    ``time[l]`` is the time expected while moving along ``directions[l]`` (a unit vector;
    ``None``: any direction). A force loop that slews can follow a field that rises and
    falls along the motion only as fast as its rates allow, and that differs with the
    direction: the field is then planned per direction (:class:`ForceField`).
    """

    time: np.ndarray  # (L, ny, nx)
    directions: tuple
    lanes: dict | None = None  # a raster plan whose time lies on its lanes (raster_forecast's arguments)

    def __post_init__(self):
        if self.time.ndim != 3 or self.time.shape[0] != len(self.directions):
            raise ValueError(f"forecast: expected {len(self.directions)} layers, got shape {self.time.shape}")

    @property
    def total(self) -> np.ndarray:
        """Time per cell over every direction (s)."""
        return self.time.sum(axis=0)


def as_forecast(fc) -> Forecast:
    """A :class:`Forecast` from a forecast or a plain time-per-cell array (one layer, any direction)."""
    if isinstance(fc, Forecast):
        return fc
    a = np.asarray(fc, dtype=float)
    return Forecast(a[None], (None,))


def coarse_of(grid: Grid, cell: float) -> tuple[Grid, int]:
    """A coarse grid of cells ``k * grid.dx`` (``k = round(cell / dx) >= 1``) covering ``grid``."""
    k = max(1, int(round(cell / grid.dx)))
    nx, ny = -(-grid.nx // k), -(-grid.ny // k)
    dxc = grid.dx * k
    x0 = grid.x0 + 0.5 * (k - 1) * grid.dx
    y0 = grid.y0 + 0.5 * (k - 1) * grid.dx
    return Grid(x0, y0, dxc, nx, ny), k


def block_mean(a: np.ndarray, k: int, shape: tuple[int, int]) -> np.ndarray:
    """Mean of ``k x k`` blocks of ``a`` (edge blocks over their cells)."""
    if k == 1:
        return np.asarray(a, dtype=float).copy()
    ny, nx = shape
    p = np.full((ny * k, nx * k), np.nan)
    p[:a.shape[0], :a.shape[1]] = a
    return np.nanmean(p.reshape(ny, k, nx, k), axis=(1, 3))


def raster_lanes(half: float, lane: float) -> np.ndarray:
    """The lanes' offsets from a raster's centre (m): ``floor(2 half / lane) + 1`` lanes ``lane`` apart,
    symmetric about the centre (:func:`~.paths.raster_path` runs them)."""
    n = int(math.floor(2 * half / lane + 1e-9)) + 1
    return (np.arange(n) - 0.5 * (n - 1)) * lane


def _on_lines(coord: np.ndarray, x0: float, d: float, lines: np.ndarray) -> np.ndarray:
    """Weights (len(lines), len(coord)) that put each line at ``x0 + f d`` on its two nearest rows (linear)."""
    w = np.zeros((lines.size, coord.size))
    f = (lines - x0) / d
    j = np.floor(f).astype(int)
    a = f - j
    for jj, ww in ((j, 1.0 - a), (j + 1, a)):
        ok = (jj >= 0) & (jj < coord.size)
        w[np.flatnonzero(ok), jj[ok]] += ww[ok]
    return w


def raster_moves(center, half: float, lane: float, coverages: int) -> list:
    """The raster's moves between coverages (:func:`~.paths.raster_path`): ``(start, end)`` pairs (m), from the
    last lane's end of each coverage to the first lane's start of the next."""
    cx, cy = float(center[0]), float(center[1])
    offs = raster_lanes(half, lane)
    b = half if (offs.size - 1) % 2 == 0 else -half  # where the last lane of a coverage ends
    out = []
    for c in range(coverages - 1):
        if c % 2 == 0:  # x lanes, then y lanes from -half
            out.append(((cx + b, cy + offs[-1]), (cx + offs[0], cy - half)))
        else:
            out.append(((cx + offs[-1], cy + b), (cx - half, cy + offs[0])))
    return out


def _on_segment(grid: Grid, a, b, speed: float) -> np.ndarray:
    """``1 / speed`` per metre of the segment ``a -> b`` laid on the grid's cells (bilinear, so that its centroid is
    on the line), s per cell."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    L = float(np.hypot(*(b - a)))
    n = max(1, int(math.ceil(8 * L / grid.dx)))
    s = (np.arange(n) + 0.5) / n
    p = a[None] + s[:, None] * (b - a)[None]
    out = np.zeros(grid.shape)
    fx, fy = (p[:, 0] - grid.x0) / grid.dx, (p[:, 1] - grid.y0) / grid.dx
    ix, iy = np.floor(fx).astype(int), np.floor(fy).astype(int)
    ax, ay = fx - ix, fy - iy
    w = L / n / speed
    for dx_, dy_, ww in ((0, 0, (1 - ax) * (1 - ay)), (1, 0, ax * (1 - ay)), (0, 1, (1 - ax) * ay), (1, 1, ax * ay)):
        i, j = ix + dx_, iy + dy_
        ok = (i >= 0) & (i < grid.nx) & (j >= 0) & (j < grid.ny)
        np.add.at(out, (j[ok], i[ok]), w * ww[ok])
    return out


def raster_forecast(grid: Grid, center, half: float, lane: float, speed: float, coverages: int, *,
                    by_direction: bool = False, lanes: bool = False, moves: bool = False):
    """Pad-centre time per cell (s) of a raster plan: ``coverages / (lane speed)`` per m^2 over the square.

    A raster of lanes ``lane`` apart at ``speed`` spends ``1 / (lane speed)`` seconds per
    square metre of the area it covers, per coverage (the turnarounds' slow-downs are
    not in the forecast: the law corrects for them from the measured map). With
    ``by_direction`` a :class:`Forecast` over +x, -x, +y, -y: coverages alternate
    between lanes along x (the first) and along y, each lane direction half the time.
    With ``lanes`` the time lies on the plan's lanes (:func:`raster_lanes`; ``1 / speed`` per metre of
    lane, shared linearly between the two rows nearest each, so that its centroid is on the lane; the first
    lane of a coverage toward +x or +y and the next back) instead of spread evenly between them, and the
    :class:`Forecast` keeps the plan (``lanes``), so that a coarser grid lays the lanes on its own cells the
    same way (:class:`~.choice.FieldChoice`): a curved part's contact (docs/target.md "Curved parts").
    With ``lanes`` and ``moves`` the moves between coverages (:func:`raster_moves`) more than 30 degrees off every
    lane get layers of their own, one per direction, their time (``1 / speed`` per metre) laid on their own line:
    the plan then plans the field the pad reads along them and counts what they sand (docs/target.md "Bumps").
    """
    cx, cy = float(center[0]), float(center[1])
    d = grid.dx

    def overlap(c, lo, hi):  # length of each cell's span inside [lo, hi]
        return np.clip(np.minimum(c + d / 2, hi) - np.maximum(c - d / 2, lo), 0.0, d)

    ox = overlap(grid.x, cx - half, cx + half)
    oy = overlap(grid.y, cy - half, cy + half)
    if lanes:
        offs = raster_lanes(half, lane)
        wy = _on_lines(grid.y, grid.y0, d, cy + offs)  # lanes along x, on their rows
        wx = _on_lines(grid.x, grid.x0, d, cx + offs)  # lanes along y, on their columns
        layers = np.zeros((4,) + grid.shape)
        for c in range(coverages):
            if c % 2 == 0:  # along x: even lanes toward +x, odd back
                layers[0] += wy[0::2].sum(0)[:, None] * ox[None, :] / speed
                layers[1] += wy[1::2].sum(0)[:, None] * ox[None, :] / speed
            else:
                layers[2] += oy[:, None] * wx[0::2].sum(0)[None, :] / speed
                layers[3] += oy[:, None] * wx[1::2].sum(0)[None, :] / speed
        plan = {"center": (cx, cy), "half": float(half), "lane": float(lane), "speed": float(speed),
                "coverages": int(coverages)}
        dirs = list(AXES)
        if moves:
            plan["moves"] = True
            extra = []
            for a, b in raster_moves((cx, cy), half, lane, coverages):
                u = np.subtract(b, a) / max(float(np.hypot(*np.subtract(b, a))), 1e-300)
                if max(abs(u[0]), abs(u[1])) >= math.cos(math.radians(30.0)):
                    continue  # along a lane's direction: read (and booked) as that lane's layer
                key = (round(float(u[0]), 6), round(float(u[1]), 6))
                if key not in dirs:
                    dirs.append(key)
                    extra.append(np.zeros(grid.shape))
                extra[dirs.index(key) - len(AXES)] += _on_segment(grid, a, b, speed)
            if extra:
                layers = np.concatenate([layers, np.stack(extra)])
        return Forecast(layers, tuple(dirs), plan) if by_direction else layers.sum(0)
    per = oy[:, None] * ox[None, :] / (lane * speed)  # one coverage
    if not by_direction:
        return coverages * per
    nx_, ny_ = (coverages + 1) // 2, coverages // 2  # coverages along x, along y
    return Forecast(np.stack([0.5 * nx_ * per, 0.5 * nx_ * per, 0.5 * ny_ * per, 0.5 * ny_ * per]), AXES)


def stroke_forecast(grid: Grid, amplitude: float, peak_speed: float, periods: float, y: float = 0.0, *,
                    by_direction: bool = False):
    """Pad-centre time per cell (s) of the stroke ``x = A sin(2 pi t / P)`` repeated ``periods`` times.

    The centre spends ``(P / pi) (asin(x2 / A) - asin(x1 / A))`` per period between
    ``x1`` and ``x2`` (``P = 2 pi A / v_peak``), on the line ``y``; with ``by_direction``
    a :class:`Forecast` over +x and -x (half the time each).
    """
    A = float(amplitude)
    P = stroke_period(A, float(peak_speed))
    d = grid.dx
    lo = np.clip((grid.x - d / 2) / A, -1.0, 1.0)
    hi = np.clip((grid.x + d / 2) / A, -1.0, 1.0)
    along = periods * P / math.pi * (np.arcsin(hi) - np.arcsin(lo))
    out = np.zeros(grid.shape)
    fy = (y - grid.y0) / d
    j = math.floor(fy)
    a = fy - j
    for jj, ww in ((j, 1 - a), (j + 1, a)):
        if 0 <= jj < grid.ny:
            out[jj] += ww * along
    if by_direction:
        return Forecast(np.stack([0.5 * out, 0.5 * out]), AXES[:2])
    return out


def stroke_speed(grid: Grid, amplitude: float, peak_speed: float, floor: float = 1e-3) -> np.ndarray:
    """The stroke's speed over each cell (m/s): ``v_peak sqrt(1 - (x / A)^2)``, at least ``floor v_peak``.

    The time the pad takes across a cell, ``dx / v``, grows toward the turnarounds, where the
    pad dwells and a force loop that slews has time to change the force.
    """
    v = float(peak_speed) * np.sqrt(np.clip(1.0 - (grid.x / float(amplitude)) ** 2, floor * floor, 1.0))
    return np.broadcast_to(v[None, :], grid.shape).copy()
