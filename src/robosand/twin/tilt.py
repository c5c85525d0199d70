"""The series-elastic deflection that tilts the twin's pad under load (thesis 6.3, Fig. 6.9; 8.1).

The arm's series elastic actuators deflect when the pad presses, and the geometry of the arm turns
that deflection into a tilt of the sander off the commanded axis. The thesis corrected it with
angle offsets linear in force, found by normalizing the sander by hand at a range of forces
(6.3). The twin's truth for it is ``[twin.normalization]``: at normal force ``f`` the offsets
that put the pad square are ``a(f) = slope f + intercept`` about world x and y (the rotation
``R_y(a_y) R_x(a_x)`` of :func:`robosand.kinematics.tilt_axis`), so the deflection is the inverse
rotation ``R_x(-a_x) R_y(-a_y)`` applied to whatever axis the stack commands. Commanding the right
offsets cancels it; commanding none leaves the pad tilted by ``a(f)``.

A rigid backing tilted on the compliant pad no longer presses evenly: the backing's distance from
the part grows linearly across the disk, ``gap = g . r`` with ``g = -t / (a . n)`` (``t`` the pad
axis ``a``'s component along the part, ``n`` the part's normal), and the one contact model of
:mod:`robosand.contact` (W.1, W.2) gives the pressure. In full contact it is the mean pressure
plus a gradient, ``p = F / (pi R^2) - k g . r``, whose moment ``k |g| pi R^4 / 4`` moves the
pressure's centroid by ``k |g| R^2 / (4 F / (pi R^2))``; once ``k |g| R`` passes the mean pressure
the rim lifts (partial contact).

:class:`TiltedFootprints` gives the removal footprint of a tilted pad through
:func:`robosand.removal.contact_footprint`: in full contact the footprint is affine in
``k g / F`` (W.1 with a linear gap), so it is the flat footprint plus two moment footprints, both
solved once by the contact model at a small tilt (summed, one stamp a tick, no solve); in partial
contact each footprint is the contact model's W.1 and W.2 on the tilted plane's gap, exact in the
slope's magnitude (one sort of the gap per direction, kept; a bisection per tick) and linear between
direction nodes half a degree apart. A direction's sort costs about 0.3 ms (0.5-1.5 ms in a tick beside the arm's
simulator), and a press-in on the arm visits dozens of new directions while the pressure's tilt swings through zero
(93 nodes over 46 degrees in one, 137 sorts with 32 kept): a real-time run sorts every direction before its clock
starts (:meth:`TiltedFootprints.warm`; the same sorts, so the same footprints bit for bit).
"""

from __future__ import annotations

import math
from collections import OrderedDict

import numpy as np

from ..config import Config
from ..normalization import tilt_axis
from ..contact.pad import SortedGap
from ..removal import RemovalMap, contact_footprint, pad_kernel

_DIRECTION_STEP = math.pi / 360  # rad: the direction nodes of the partial-contact footprints (half a degree)
#: The most memory (bytes) :meth:`TiltedFootprints.warm` keeps for the direction nodes (0.5 MB each on a 127 mm pad
#: in 1 mm cells: 370 MB for all 721)
WARM_BYTES = 1 << 30

__all__ = ["PadDeflection", "TiltPlane", "TiltedFootprints", "TiltedRemovalMap", "backing_slope"]


class PadDeflection:
    """The twin arm's deflection tilt: truth ``[twin.normalization]`` (slopes rad/N, intercepts rad).

    ``enabled`` is ``[twin.normalization] tilts``: False makes a rigid arm (the pad goes where it is
    commanded)."""

    def __init__(self, cfg: Config):
        n = cfg.twin.normalization
        self.slope_x, self.intercept_x = float(n.slope_x), float(n.intercept_x)
        self.slope_y, self.intercept_y = float(n.slope_y), float(n.intercept_y)
        self.enabled = bool(n.tilts)

    def offsets(self, force: float) -> tuple[float, float]:
        """The angle offsets (rad) that square the pad at normal force ``force`` (N)."""
        return self.slope_x * force + self.intercept_x, self.slope_y * force + self.intercept_y

    def axis(self, commanded, force: float) -> np.ndarray:
        """The pad's real axis under ``force`` (N) when the joints point it along ``commanded``:
        ``R_x(-a_x) R_y(-a_y) commanded``, the inverse of the offsets' rotation (6.3,
        :func:`robosand.kinematics.tilt_axis`)."""
        return tilt_axis(commanded, *self.offsets(force), inverse=True)


def backing_slope(axis, normal) -> tuple[float, float]:
    """The gap's slope ``g`` (m/m) across the pad when its axis is ``axis`` on a part of unit ``normal``:
    the backing plane is perpendicular to the axis, so it comes closer to the part on the side the axis
    leans to, ``gap(r) = g . r`` with ``g = -t / (a . n)``, ``t = a - (a . n) n`` (per metre of the
    part's x and y)."""
    ax, ay, az = (float(v) for v in axis)
    nx, ny, nz = (float(v) for v in normal)
    c = ax * nx + ay * ny + az * nz
    if not c > 1e-6:
        return 0.0, 0.0  # the pad is not facing the part
    return -(ax - c * nx) / c, -(ay - c * ny) / c


class TiltPlane:
    """The gap under a tilted backing on a flat part, ``g . r`` (a surface for :mod:`robosand.contact`)."""

    def __init__(self, gx: float, gy: float):
        self.gx, self.gy = float(gx), float(gy)

    def gap(self, centres, offsets) -> np.ndarray:
        o = np.asarray(offsets, dtype=float)
        g = o[:, 0] * self.gx + o[:, 1] * self.gy
        return np.broadcast_to(g, (np.asarray(centres).reshape(-1, 2).shape[0], g.size))


class TiltedFootprints:
    """Removal footprints of a pad of radius ``R`` tilted by slope ``g`` (:func:`backing_slope`), on
    ``dx`` cells, for a compliant layer of modulus ``k`` (Pa/m): see the module."""

    def __init__(self, R: float, dx: float, k: float, cache: int = 32):
        self.R, self.dx, self.k = float(R), float(dx), float(k)
        f0 = 1.0
        self.flat = contact_footprint(TiltPlane(0.0, 0.0), (0.0, 0.0), f0, self.R, self.dx, self.k)
        h = self.flat.shape[0] // 2
        off = (np.arange(self.flat.shape[0]) - h) * self.dx
        X, Y = np.meshgrid(off, off)
        inside = self.flat > 0
        self.r_max = float(np.sqrt(X[inside] ** 2 + Y[inside] ** 2).max())
        # full contact while k |g| r_max <= F / (pi R^2): beta = k g / F below this
        self.beta_full = 1.0 / (math.pi * self.R ** 2 * self.r_max)
        eps = 0.1 * self.beta_full * f0 / self.k  # a tilt well inside full contact
        # the footprint per unit of k g / F about x and y (W.1 is affine in the gap in full contact)
        self.moment_x = (contact_footprint(TiltPlane(eps, 0.0), (0.0, 0.0), f0, self.R, self.dx, self.k)
                         - self.flat) * f0 / (self.k * eps)
        self.moment_y = (contact_footprint(TiltPlane(0.0, eps), (0.0, 0.0), f0, self.R, self.dx, self.k)
                         - self.flat) * f0 / (self.k * eps)
        s0 = float(self.flat.sum())
        # the centroid per unit of k g / F in full contact (the lattice's second moment over the area)
        self._cxx = float(self.moment_x.sum(0) @ off) / s0
        self._cyy = float(self.moment_y.sum(1) @ off) / s0
        self._off = off
        # partial contact: the disk's cells and areas, and the W.2 solver of the unit gap u . r per direction
        self._cells = inside
        self._xy = np.column_stack([X[inside], Y[inside]])
        self._area = pad_kernel(self.R, self.dx)[inside] * self.dx * self.dx
        self._dirs: OrderedDict = OrderedDict()
        self._last = None  # the last partial footprint, by its k g / F
        self._cache_size = self._cache = int(cache)

    def full_contact(self, gx: float, gy: float, force: float) -> bool:
        """Whether the whole disk presses at slope ``(gx, gy)`` and ``force`` (N)."""
        return self.k * math.hypot(gx, gy) <= self.beta_full * force

    def _direction(self, i: int):
        """The unit gap ``u . r`` of direction node ``i`` over the disk's cells, and its W.2 solver (kept for
        the last ``cache`` directions, or all of them after :meth:`warm`)."""
        hit = self._dirs.get(i)
        if hit is None:
            a = i * _DIRECTION_STEP
            u = self._xy @ np.array([math.cos(a), math.sin(a)])
            hit = (u, SortedGap(u, self._area, self.k))
            self._dirs[i] = hit
            if len(self._dirs) > self._cache_size:
                self._dirs.popitem(last=False)
        else:
            self._dirs.move_to_end(i)
        return hit

    def warm(self, on: bool = True) -> bool:
        """Sort every direction node a partial footprint can ask for (``atan2`` over the step: -360..360) and keep
        them all, so no tick sorts one (about 0.2 s on a 127 mm pad in 1 mm cells; at most :data:`WARM_BYTES` of
        memory, else nothing is done and False returned); ``on=False`` keeps the last ``cache`` again."""
        if not on:
            self._cache_size = self._cache
            while len(self._dirs) > self._cache_size:
                self._dirs.popitem(last=False)
            return True
        n = int(math.ceil(math.pi / _DIRECTION_STEP))
        if (2 * n + 1) * 5 * self._xy.shape[0] * 8 > WARM_BYTES:  # u and the solver's four arrays per node
            return False
        self._cache_size = max(self._cache, 2 * n + 1)
        for i in range(-n, n + 1):
            if i not in self._dirs:  # warm already: nothing to do
                self._direction(i)
        return True

    def _partial_at(self, i: int, b: float) -> np.ndarray:
        """The footprint's cell values at direction node ``i`` and ``|k g / F|`` = ``b`` (1/m): W.1 on the gap
        ``(b / k) u . r`` at 1 N, normalized to ``pi R^2 / dx^2``."""
        u, solver = self._direction(i)
        # the gap (b/k) u at 1 N is the unit gap u at (k/b) N scaled by b/k: the same footprint
        p = np.maximum(float(solver.approach(self.k / b)) - u, 0.0) * self._area
        return p * (math.pi * self.R ** 2 / (self.dx * self.dx) / p.sum())

    def partial(self, gx: float, gy: float, force: float) -> np.ndarray:
        """The footprint in partial contact, solved by the contact model (W.1, W.2) for the slope's magnitude
        exactly and interpolated linearly between direction nodes ``_DIRECTION_STEP`` apart (the footprint
        depends on ``k g / F`` only; each node's sort is kept, so a tick costs two bisections). The last one is
        kept and returned again for the same ``k g / F`` (do not modify it)."""
        bx, by = self.k * gx / force, self.k * gy / force
        if self._last is not None and self._last[0] == (bx, by):  # the tick's removal and its moment: one solve
            return self._last[1]
        a = math.atan2(by, bx) / _DIRECTION_STEP
        i = math.floor(a)
        w = a - i
        b = math.hypot(bx, by)
        cells = (1.0 - w) * self._partial_at(i, b) + w * self._partial_at(i + 1, b) if w else self._partial_at(i, b)
        K = np.zeros(self.flat.shape)
        K[self._cells] = cells
        self._last = ((bx, by), K)
        return K

    def footprint(self, gx: float, gy: float, force: float) -> np.ndarray:
        """The relative footprint (sums to ``pi R^2 / dx^2``) at slope ``(gx, gy)`` and ``force`` (N > 0)."""
        if self.full_contact(gx, gy, force):
            return self.flat + (self.k / force) * (gx * self.moment_x + gy * self.moment_y)
        return self.partial(gx, gy, force)

    def centroid(self, gx: float, gy: float, force: float) -> tuple[float, float]:
        """The pressure's centroid (m) from the pad's centre at slope ``(gx, gy)`` and ``force`` (N > 0)."""
        if self.full_contact(gx, gy, force):
            c = self.k / force
            return c * gx * self._cxx, c * gy * self._cyy
        K = self.partial(gx, gy, force)
        s = float(K.sum())
        return float(K.sum(0) @ self._off) / s, float(K.sum(1) @ self._off) / s

    def moment(self, gx: float, gy: float, force: float) -> tuple[float, float]:
        """The moment (N m) about the pad's centre, x and y, of the part's pressure on the pad pressed with
        ``force`` (N, along the pad's +z) at slope ``(gx, gy)``: ``r x (0, 0, p)`` summed, ``(F c_y, -F c_x)``."""
        if not force > 0.0:
            return 0.0, 0.0
        cx, cy = self.centroid(gx, gy, force)
        return force * cy, -force * cx


class TiltedRemovalMap(RemovalMap):
    """The twin's removal map: a square pad stamps the flat footprint (as :class:`RemovalMap`), a tilted
    one the footprint of :class:`TiltedFootprints` (one stamp a tick)."""

    def __init__(self, grid, R: float, pad_stiffness: float):
        super().__init__(grid, R)
        self.tilted = TiltedFootprints(R, grid.dx, pad_stiffness)
        # below this slope the moment stamps change the map by < 1e-9 of its depth: not stamped
        self._g_min = 1e-9 * self.tilted.beta_full / pad_stiffness
        self._combined = np.empty_like(self.kernel)

    def touch(self) -> None:
        """Write every page of the map's buffer once (its values unchanged: the depths are >= 0), so the first
        stamps on each part of the map do not take the page faults of a freshly allocated buffer (about 130 a
        stamp on a part of the map not stamped before, 1 mm cells)."""
        self._buf += 0.0

    def add_tilted(self, x: float, y: float, w: float, force: float, gx: float, gy: float) -> None:
        """Add depth ``w`` (m, the flat pad's mean) under the pad at ``(x, y)`` pressing with ``force`` (N)
        at backing slope ``(gx, gy)``."""
        if not w or not force > 0.0:
            return
        tf = self.tilted
        if abs(gx) + abs(gy) <= self._g_min * force:
            self.stamp(x, y, w, self.kernel)
        elif tf.full_contact(gx, gy, force):
            # W.1 affine in the slope: the flat footprint plus the two moment footprints, summed first, one stamp
            K, c = self._combined, tf.k / force
            np.multiply(tf.moment_x, c * gx, out=K)
            K += self.kernel
            K += (c * gy) * tf.moment_y
            self.stamp(x, y, w, K)
        else:
            self.stamp(x, y, w, tf.partial(gx, gy, force))
        self.total_weight += w
