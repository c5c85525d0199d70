"""The incremental removal map of a running loop: one footprint stamped per tick."""

from __future__ import annotations

import math

import numpy as np

from ..errors import InputError
from ..model import mean_velocity, mean_velocity_simple, pad_area, removal_rate
from .flat import pad_kernel
from .footprints import DEFAULT_PAD_STIFFNESS, _force_nodes, contact_footprint
from .grid import Grid

_CACHE_BYTES = 128 * 2 ** 20  # the contact footprints kept per map: at most this much memory (and 4096 of them)


class RemovalMap:
    """A removal map that accumulates footprints as a loop sands (one stamp per tick).

    ``add(x, y, w)`` adds depth ``w`` (m) under the pad centred at ``(x, y)``,
    bilinearly split over the four neighbouring cells exactly as
    :func:`removal_map` deposits it, so an accumulated map equals the batch map
    of the same samples (up to round-off). The cost per call is a few
    ``(2h+1)^2`` window additions (about 16,000 cells for a 5 in pad on 1 mm).
    """

    def __init__(self, grid: Grid, R: float, *, surface=None, pad_stiffness: float = DEFAULT_PAD_STIFFNESS,
                 force_step: float = 0.1):
        self.grid = grid
        self.R = float(R)
        self.surface = surface
        if surface is not None and not (pad_stiffness > 0 and math.isfinite(pad_stiffness)):
            raise InputError(f"--pad-stiffness: must be positive, got {pad_stiffness!r}")
        self.pad_stiffness, self.force_step = float(pad_stiffness), float(force_step)
        self._footprints: dict = {}
        self.kernel = pad_kernel(self.R, float(grid.dx))
        self._cache_max = int(min(4096, max(_CACHE_BYTES // self.kernel.nbytes, 16)))
        self.h = self.kernel.shape[0] // 2
        p = self.h + 1
        self._pad = p
        self._buf = np.zeros((grid.ny + 2 * p, grid.nx + 2 * p))
        self.total_weight = 0.0
        self._queue: list = []  # a curved map's stamps not yet made (made when the depth is read: flush)
        self.peak_force = 0.0  # N: the largest force node x relative peak of the footprints solved (pi R^2 x peak pressure)

    @property
    def depth(self) -> np.ndarray:
        """The accumulated depth map, shape ``(ny, nx)`` (a view: do not modify); a curved map's queued stamps are
        made first (:meth:`flush`)."""
        if self._queue:
            self.flush()
        p = self._pad
        return self._buf[p:p + self.grid.ny, p:p + self.grid.nx]

    def flush(self) -> None:
        """Make the queued stamps of a curved map, in the order they came (the same map as stamping each at once)."""
        q, self._queue = self._queue, []
        for x, y, w, force in q:
            self._stamp_contact(x, y, w, force)

    def add(self, x: float, y: float, w: float, force: float | None = None) -> None:
        """Add depth ``w`` under the pad centred at ``(x, y)``; off-grid parts are dropped.

        With a surface, ``force`` (N) selects the contact footprint: the pad's relative pressure
        at the two force nodes ``(1 + force_step)^-j`` N around it, split linearly, one footprint
        solved per node and shape (cached). A curved stamp is queued until the depth is next read (:meth:`flush`): a
        map that the loop's tick books but does not read (the plan's coarse removal while the field is followed as
        planned) costs the tick nothing."""
        if not w:
            return
        if self.surface is not None:
            if force is None or not force > 0:
                return
            self._queue.append((x, y, w, force))
            self.total_weight += w
            return
        self.stamp(x, y, w, self.kernel)
        self.total_weight += w

    def _stamp_contact(self, x: float, y: float, w: float, force: float) -> None:
        """The contact footprint's stamp of :meth:`add` (its weight booked there)."""
        (j1, F1, c1), (j2, F2, c2) = _force_nodes(np.array([float(force)]), 1.0, self.force_step, 1e-6)
        row = self.surface.key_rows(np.array([[x, y]]), self.R)[0].tobytes()
        nodes = [(int(j), float(Fn), float(c)) for j, Fn, c in ((j1[0], F1[0], c1[0]), (j2[0], F2[0], c2[0]))
                 if c != 0.0]
        new = [(j, Fn) for j, Fn, _ in nodes if (row, j) not in self._footprints]
        if new:  # the missing nodes' footprints in one call: one gap of the shape under the pad for both
            if len(self._footprints) + len(new) > self._cache_max + 1:  # full: start over (this tick's nodes solved anew)
                self._footprints.clear()
                new = [(j, Fn) for j, Fn, _ in nodes]
            Ks = contact_footprint(self.surface, (x, y), np.array([Fn for _, Fn in new]), self.R, self.grid.dx,
                                   self.pad_stiffness)
            for (j, Fn), K in zip(new, Ks):
                self._footprints[(row, j)] = K
                self.peak_force = max(self.peak_force, Fn * float(K.max()))
        for j, _, c in nodes:
            self.stamp(x, y, w * c, self._footprints[(row, j)])

    def stamp(self, x: float, y: float, w: float, K: np.ndarray) -> None:
        """Add ``w`` times the footprint ``K`` (odd square, centred) under the pad at ``(x, y)``, bilinearly split
        over the four neighbouring cells; the weight is not booked (:meth:`add` books it)."""
        g = self.grid
        fx = (x - g.x0) / g.dx + self._pad
        fy = (y - g.y0) / g.dx + self._pad
        ix, iy = math.floor(fx), math.floor(fy)
        ax, ay = fx - ix, fy - iy
        n = K.shape[0]
        H, W = self._buf.shape
        for ddx, ddy, ww in ((0, 0, (1 - ax) * (1 - ay)), (1, 0, ax * (1 - ay)),
                             (0, 1, (1 - ax) * ay), (1, 1, ax * ay)):
            if ww == 0.0:
                continue
            cx, cy = ix + ddx - self.h, iy + ddy - self.h  # window corner in the buffer
            x0, y0 = max(cx, 0), max(cy, 0)
            x1, y1 = min(cx + n, W), min(cy + n, H)
            if x0 >= x1 or y0 >= y1:
                continue
            self._buf[y0:y1, x0:x1] += (w * ww) * K[y0 - cy:y1 - cy, x0 - cx:x1 - cx]

    def window(self, x: float, y: float) -> tuple[slice, slice]:
        """Slices of :attr:`depth` that the pad centred at ``(x, y)`` can touch."""
        g = self.grid
        i = int(round((x - g.x0) / g.dx))
        j = int(round((y - g.y0) / g.dx))
        h = self.h + 1
        return (slice(max(j - h, 0), max(min(j + h + 1, g.ny), 0)),
                slice(max(i - h, 0), max(min(i + h + 1, g.nx), 0)))


def tick_depth(force: float, omega_m: float, v_l: float, dt: float, k_p: float, R: float, E: float, *,
               exact: bool = True) -> float:
    """Depth (m) removed under the pad over one tick held at ``force`` (N), orbit speed ``omega_m``
    (rad/s) and path speed ``v_l`` (m/s): one sample of :func:`sample_weights` on plain floats,
    ``k_p (f / pi R^2) v dt`` (Eqs. 3.1, 3.9; ``v`` from Eq. 3.8, or Eq. 3.17 when not ``exact``)."""
    if not force > 0.0:  # a pad pulled off the surface removes nothing
        return 0.0
    v = mean_velocity(omega_m, v_l, E) if exact else mean_velocity_simple(omega_m, E)
    return float(removal_rate(k_p, force / float(pad_area(R)), v)) * dt
