"""The series-elastic deflection that tilts the twin's pad under load (thesis 6.3, Fig. 6.9; 8.1).

The arm's series elastic actuators deflect when the pad presses, and the geometry of the arm turns
that deflection into a tilt of the sander off the commanded axis. The thesis corrected it with
angle offsets linear in force, found by normalizing the sander by hand at a range of forces
(6.3). The twin's truth for it is ``[twin.normalization]``: at normal force ``f`` the offsets
that put the pad square are ``a(f) = slope f + intercept`` about world x and y (the rotation
``R_y(a_y) R_x(a_x)`` of :func:`robosand.normalization.tilt_axis`), so the deflection is the inverse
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
direction nodes half a degree apart. The disk's lattice has the square's eight symmetries, so the first
octant's 91 nodes serve every direction (mirrored cell indices), and each node keeps the cumulative sums of
its sorted cells' areas and first moments: a footprint's volume and centroid (the F/T torque) cost two
bisections and no work per cell; only the stamp itself visits the cells in contact. A real-time run sorts the
91 nodes before its clock starts (:meth:`TiltedFootprints.warm`, about 0.1-0.2 s) and stamps in a worker
process (:meth:`TiltedRemovalMap.start_worker`; the same stamps in the same order, so the same map bit for bit).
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
_OCTANT = 90  # the direction nodes in 45 degrees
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
        :func:`robosand.normalization.tilt_axis`)."""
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


def _reduce(i: int):
    """Direction node ``i`` (``atan2`` over the step: -360..360) as a node ``c`` of the first octant (0..90) and the
    signed permutation ``T = (a, b, c, d)`` (the matrix ``[[a, b], [c, d]]``) of the pad's lattice with
    ``u_i(r) = u_c(T r)``: the disk's lattice is symmetric under the square's eight symmetries, so eight directions
    share one node's sort (``-t``: y mirrored; ``pi - t``: x mirrored; ``pi/2 - t``: x and y swapped)."""
    a, b, c, d = 1, 0, 0, 1
    k = int(i)
    if k < 0:
        k, (a, b, c, d) = -k, (a, b, -c, -d)
    if k > 2 * _OCTANT:
        k, (a, b, c, d) = 4 * _OCTANT - k, (-a, -b, c, d)
    if k > _OCTANT:
        k, (a, b, c, d) = 2 * _OCTANT - k, (c, d, a, b)
    return k, (a, b, c, d)


class _Node:
    """One first-octant direction node: the contact model's W.2 on the unit gap ``u . r`` over the disk's cells
    (:class:`~robosand.contact.pad.SortedGap`: the sorted gaps ``gs``, the cumulative areas ``S`` and area-weighted
    gaps ``G``, the breakpoint forces ``Fb``), and in the same order the cells' kernel indices and areas and the
    cumulative first moments ``Mx = sum A x``, ``Nx = sum A u x`` (and y): a footprint's volume and centroid at
    any approach are a few of these sums at its segment, no work per cell."""

    __slots__ = ("gs", "S", "G", "Fb", "As", "idx", "Mx", "My", "Nx", "Ny")

    def __init__(self, u, area, cells, xy, k: float):
        solver = SortedGap(u, area, k)
        order = np.argsort(u, kind="stable")  # SortedGap's own order (every cell of the disk has area)
        self.gs, self.S, self.G, self.Fb = solver.gs, solver.S, solver.G, solver.Fb
        self.As, self.idx = area[order], cells[order]
        ax, ay = self.As * xy[order, 0], self.As * xy[order, 1]
        self.Mx, self.My = np.cumsum(ax), np.cumsum(ay)
        self.Nx, self.Ny = np.cumsum(ax * self.gs), np.cumsum(ay * self.gs)


class TiltedFootprints:
    """Removal footprints of a pad of radius ``R`` tilted by slope ``g`` (:func:`backing_slope`), on
    ``dx`` cells, for a compliant layer of modulus ``k`` (Pa/m): see the module."""

    def __init__(self, R: float, dx: float, k: float, cache: int = 32):
        self.R, self.dx, self.k = float(R), float(dx), float(k)
        f0 = 1.0
        self.flat = contact_footprint(TiltPlane(0.0, 0.0), (0.0, 0.0), f0, self.R, self.dx, self.k)
        n = self.flat.shape[0]
        h = n // 2
        off = (np.arange(n) - h) * self.dx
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
        # partial contact: the disk's cells (kernel indices), their places and areas
        self._cells = inside
        self._cell_idx = np.flatnonzero(inside)
        self._xy = np.column_stack([X[inside], Y[inside]])
        self._area = pad_kernel(self.R, self.dx)[inside] * self.dx * self.dx
        self._volume = math.pi * self.R ** 2 / (self.dx * self.dx)  # a footprint's sum
        self._n = n
        # the lattice's symmetries (index maps of the kernel's cells), by T: the disk must be symmetric for them
        k_ = pad_kernel(self.R, self.dx)
        self._symmetric = bool(np.array_equal(k_, k_.T) and np.array_equal(k_, k_[::-1]))
        self._perms: dict = {}
        self._dirs: OrderedDict = OrderedDict()
        self._last = None  # the last partial footprint's terms, by its k g / F
        self._cache_size = self._cache = int(cache)

    def full_contact(self, gx: float, gy: float, force: float) -> bool:
        """Whether the whole disk presses at slope ``(gx, gy)`` and ``force`` (N)."""
        return self.k * math.hypot(gx, gy) <= self.beta_full * force

    def _perm(self, T):
        """Kernel index of the cell ``T^T r'`` for each kernel index of ``r'`` (node ``c``'s cells seen from node
        ``i``: :func:`_reduce`)."""
        p = self._perms.get(T)
        if p is None:
            a, b, c, d = T
            n, h = self._n, self._n // 2
            rr, cc = np.divmod(np.arange(n * n), n)
            xs, ys = cc - h, rr - h
            x, y = a * xs + c * ys, b * xs + d * ys
            p = self._perms[T] = (y + h) * n + (x + h)
        return p

    def _node(self, c: int) -> _Node:
        """First-octant node ``c`` (kept for the last ``cache`` nodes, or all 91 after :meth:`warm`)."""
        return self._cached(c, c)

    def _direction(self, i: int):
        """Direction node ``i`` as ``(node, T)``: :func:`_reduce` (the octant's symmetry; on a lattice without it,
        node ``i`` itself)."""
        if not self._symmetric:
            return self._cached(("any", i), i), (1, 0, 0, 1)
        c, T = _reduce(i)
        return self._node(c), T

    def _cached(self, key, i: int) -> _Node:
        """The node of direction ``i`` (``i`` half degrees), sorted once and kept under ``key`` (least recently used
        out past ``cache``)."""
        hit = self._dirs.get(key)
        if hit is None:
            a = i * _DIRECTION_STEP
            u = self._xy @ np.array([math.cos(a), math.sin(a)])
            hit = self._dirs[key] = _Node(u, self._area, self._cell_idx, self._xy, self.k)
            if len(self._dirs) > self._cache_size:
                self._dirs.popitem(last=False)
        else:
            self._dirs.move_to_end(key)
        return hit

    def warm(self, on: bool = True) -> bool:
        """Sort every direction node a partial footprint can ask for and keep them all, so no tick sorts one: the
        first octant's 91 nodes (the other seven are its mirror images), about 0.05 s and 90 MB on a 127 mm pad in
        1 mm cells; at most :data:`WARM_BYTES` of memory, else nothing is done and False returned. ``on=False``
        keeps the last ``cache`` again."""
        if not on:
            self._cache_size = self._cache
            while len(self._dirs) > self._cache_size:
                self._dirs.popitem(last=False)
            return True
        if self._symmetric:
            keys = range(_OCTANT + 1)
        else:
            n = int(math.ceil(math.pi / _DIRECTION_STEP))
            keys = range(-n, n + 1)
        if len(keys) * 10 * self._xy.shape[0] * 8 > WARM_BYTES:  # a node's ten arrays
            return False
        self._cache_size = max(self._cache, len(keys))
        for key in keys:
            if self._symmetric:
                self._node(key)
            else:
                self._node_any(key)
        for T in {_reduce(i)[1] for i in range(-4 * _OCTANT, 4 * _OCTANT + 1)} if self._symmetric else ():
            self._perm(T)
        return True

    def _solve(self, i: int, b: float):
        """Node ``i`` at ``|k g / F|`` = ``b`` (1/m): W.2 on the gap ``(b / k) u . r`` at 1 N (the unit gap ``u`` at
        ``k / b`` N scaled by ``b / k``: the same footprint), from the node's sums. Returns ``(node, T, d, m, P)``:
        the approach, the cells in contact (the first ``m`` in the node's order) and their volume
        ``sum A (d - u)``."""
        node, T = self._direction(i)
        F = self.k / b
        j = int(np.searchsorted(node.Fb, F, side="right")) - 1
        j = min(max(j, 0), node.gs.size - 1)
        d = (F / self.k + float(node.G[j])) / float(node.S[j])  # SortedGap.approach's segment
        P = d * float(node.S[j]) - float(node.G[j])
        return node, T, d, j + 1, P

    def _terms(self, gx: float, gy: float, force: float):
        """The partial footprint's two direction nodes and weights, and its centroid (m; one solve a ``k g / F``)."""
        bx, by = self.k * gx / force, self.k * gy / force
        last = self._last
        if last is not None and last[0] == (bx, by):
            return last[1]
        a = math.atan2(by, bx) / _DIRECTION_STEP
        i = math.floor(a)
        w = a - i
        b = math.hypot(bx, by)
        nodes = [(1.0, self._solve(i, b))] if not w else [(1.0 - w, self._solve(i, b)), (w, self._solve(i + 1, b))]
        cx = cy = 0.0
        for wt, (node, T, d, m, P) in nodes:
            # the node's centroid sum A (d - u) r / sum A (d - u), in its octant's frame, turned back by T^T
            ux = (d * float(node.Mx[m - 1]) - float(node.Nx[m - 1])) / P
            uy = (d * float(node.My[m - 1]) - float(node.Ny[m - 1])) / P
            ta, tb, tc, td = T
            cx += wt * (ta * ux + tc * uy)
            cy += wt * (tb * ux + td * uy)
        terms = (nodes, (cx, cy))
        self._last = ((bx, by), terms)
        return terms

    def partial(self, gx: float, gy: float, force: float) -> np.ndarray:
        """The footprint in partial contact, solved by the contact model (W.1, W.2) for the slope's magnitude
        exactly and interpolated linearly between direction nodes ``_DIRECTION_STEP`` apart (the footprint
        depends on ``k g / F`` only; each node's sort is kept, so a footprint costs two bisections and its cells
        in contact)."""
        nodes, _ = self._terms(gx, gy, force)
        K = np.zeros(self._n * self._n)
        first = True
        for wt, (node, T, d, m, P) in nodes:
            v = (d - node.gs[:m]) * node.As[:m]
            v *= self._volume / P
            if wt != 1.0:
                v *= wt
            idx = node.idx[:m] if T == (1, 0, 0, 1) else self._perm(T)[node.idx[:m]]
            if first:
                K[idx] = v
                first = False
            else:
                K[idx] += v
        return K.reshape(self._n, self._n)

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
        return self._terms(gx, gy, force)[1]

    def moment(self, gx: float, gy: float, force: float) -> tuple[float, float]:
        """The moment (N m) about the pad's centre, x and y, of the part's pressure on the pad pressed with
        ``force`` (N, along the pad's +z) at slope ``(gx, gy)``: ``r x (0, 0, p)`` summed, ``(F c_y, -F c_x)``."""
        if not force > 0.0:
            return 0.0, 0.0
        cx, cy = self.centroid(gx, gy, force)
        return force * cy, -force * cx


class TiltedRemovalMap(RemovalMap):
    """The twin's removal map: a square pad stamps the flat footprint (as :class:`RemovalMap`), a tilted
    one the footprint of :class:`TiltedFootprints` (one stamp a tick).

    In a real-time run (:meth:`start_worker`) the stamps are made by a worker process into the map's cells, shared
    with it: the tick only writes ``(x, y, w, force, gx, gy)`` into a ring in shared memory (the worker makes the
    same stamps, in the same order, with the same arithmetic: the map is the per-tick one bit for bit). Reading
    :attr:`depth` waits for the stamps posted; :attr:`depth_now` is the map as far as the worker has come (a live
    preview, a few ticks behind at most on an idle core)."""

    def __init__(self, grid, R: float, pad_stiffness: float):
        super().__init__(grid, R)
        self.tilted = TiltedFootprints(R, grid.dx, pad_stiffness)
        # below this slope the moment stamps change the map by < 1e-9 of its depth: not stamped
        self._g_min = 1e-9 * self.tilted.beta_full / pad_stiffness
        self._combined = np.empty_like(self.kernel)
        self._worker = None

    def touch(self) -> None:
        """Write every page of the map's buffer once (its values unchanged: the depths are >= 0), so the first
        stamps on each part of the map do not take the page faults of a freshly allocated buffer (about 130 a
        stamp on a part of the map not stamped before, 1 mm cells)."""
        self._buf += 0.0

    @property
    def depth(self) -> np.ndarray:
        """The accumulated depth map (a view: do not modify), every stamp posted made."""
        if self._worker is not None:
            self._worker.sync()
        return super().depth

    @property
    def depth_now(self) -> np.ndarray:
        """The map as the stamps made so far have it (never waits: for a live preview)."""
        p = self._pad
        return self._buf[p:p + self.grid.ny, p:p + self.grid.nx]

    def add(self, x: float, y: float, w: float, force: float | None = None) -> None:
        if self._worker is not None and w:
            self._worker.post(x, y, w, 0.0, 0.0, 0.0)
            self.total_weight += w
            return
        super().add(x, y, w, force)

    def add_tilted(self, x: float, y: float, w: float, force: float, gx: float, gy: float) -> None:
        """Add depth ``w`` (m, the flat pad's mean) under the pad at ``(x, y)`` pressing with ``force`` (N)
        at backing slope ``(gx, gy)``."""
        if not w or not force > 0.0:
            return
        if self._worker is not None:
            self._worker.post(x, y, w, force, gx, gy)
        else:
            self._stamp_tilted(x, y, w, force, gx, gy)
        self.total_weight += w

    def _stamp_tilted(self, x: float, y: float, w: float, force: float, gx: float, gy: float) -> None:
        """The stamp of :meth:`add_tilted` (``force`` 0: the flat pad's, as :meth:`add`)."""
        tf = self.tilted
        if not force > 0.0 or abs(gx) + abs(gy) <= self._g_min * force:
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

    def start_worker(self, nice: int = 0) -> None:
        """Stamp in a worker process from now on (:class:`~.stamps.StampWorker`); :meth:`stop_worker` ends it."""
        if self._worker is None:
            from .stamps import StampWorker

            self._worker = StampWorker(self, nice=nice)

    def stop_worker(self) -> dict | None:
        """Every stamp made, the worker ended, the map's cells in its own array again; the worker's numbers."""
        w, self._worker = self._worker, None
        return None if w is None else w.stop()
