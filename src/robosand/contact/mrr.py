"""Depth per pass and the constant-MRR force on a curved part (thesis 3.8, 6.2 and 8.1).

A pad moving at ``v_l`` along the unit direction ``u`` cuts, on its path's centreline, the depth

    h_c = (k_p vbar / v_l) I(F),   I(F) = integral over s of p(s u) ds                (C.1)

(Preston's law, Eq. 3.1, integrated over the time each point of the centreline spends under the
pad), with ``vbar`` the mean abrasive speed (Eq. 3.8, or Eq. 3.17) and ``p`` the contact pressure of
:mod:`robosand.contact.pad`. On a flat part ``I = 2 F / (pi R)``, so the centreline gets ``4 / pi``
times the depth per pass of Eq. 3.16 (its mean across the path). Closed forms on the paraboloid
``gap = kx x^2 / 2 + ky y^2 / 2`` with motion along x (swap the curvatures for y):

* full contact: ``I = 2 F / (pi R) + k R^3 ((kx + ky) / 4 - kx / 3)``, affine in F;
* partial contact (convex): ``I = (4/3) k a d`` with ``a = sqrt(2 d / kx)`` and
  ``d = sqrt(F sqrt(kx ky) / (pi k))``, so ``I`` grows as ``F^(3/4)``.

Elsewhere ``I`` is integrated numerically from the sampled contact. The contact-aware constant-MRR
law inverts C.1 for the force that keeps the centreline depth a flat part gets at the commanded
depth per pass, ``h_c = (4 / pi) h``, at the rpm model's orbit speed (the same fixed point as
:class:`robosand.control.mrr.MrrLaw`, which it equals on a flat part).
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import InputError
from ..model import mean_velocity, mean_velocity_simple
from .pad import paraboloid_approach, pressure, solve_approach
from .surface import Curvature

__all__ = ["centreline_integral", "line_integral", "lane_integrals", "line_pressure", "centreline_depth", "ContactMrrLaw", "PathContactMrrLaw", "SurfaceMrrLaw",
           "disk_points", "contact_area"]


def disk_points(R: float, n: int = 96) -> tuple[np.ndarray, np.ndarray]:
    """Midpoint quadrature of the disk on an ``n x n`` lattice: offsets (m, 2) and areas (m,)."""
    h = 2.0 * R / n
    s = -R + h * (np.arange(n) + 0.5)
    X, Y = np.meshgrid(s, s)
    inside = X * X + Y * Y <= R * R
    A = np.full(int(inside.sum()), h * h * (math.pi * R * R) / (h * h * inside.sum()))
    return np.column_stack([X[inside], Y[inside]]), A


def centreline_integral(F, k: float, R: float, kx: float, ky: float, n: int = 96, ns: int = 801) -> np.ndarray:
    """``I(F)`` of C.1 (N/m... Pa m) on the paraboloid, motion along x: closed forms where they hold."""
    F = np.atleast_1d(np.maximum(np.asarray(F, dtype=float), 0.0))
    out = np.empty(F.shape)
    todo = []
    for i, f in enumerate(F.ravel()):
        cf = paraboloid_approach(float(f), k, R, kx, ky)
        if cf is None:
            todo.append(i)
            continue
        d, case = cf
        if case == "full":
            out.flat[i] = 2 * f / (math.pi * R) + k * R ** 3 * ((kx + ky) / 4 - kx / 3)
        else:
            out.flat[i] = 4.0 / 3.0 * k * math.sqrt(2 * d / kx) * d
    if todo:
        idx = np.array(todo)
        out.flat[idx] = line_integral(Curvature(kx, ky), (0.0, 0.0), F.ravel()[idx], k, R, n=n, ns=ns)
    return out


def line_integral(surface, centre, F, k: float, R: float, heading: float = 0.0, n: int = 96,
                  ns: int = 801) -> np.ndarray:
    """``I(F)`` of C.1 at one pad position on any surface: the approach from the sampled disk
    (``n x n`` lattice), then the pressure along the line through the centre at ``heading``
    (rad from x) integrated by the trapezoidal rule on ``ns`` points. Vectorized over ``F``."""
    F = np.atleast_1d(np.maximum(np.asarray(F, dtype=float), 0.0))
    offs, A = disk_points(R, n)
    return _line_integrals(surface, centre, F, k, offs, A, np.linspace(-R, R, ns), (heading,), off=False)[..., 0]


def lane_integrals(surface, point, centres, F: float, k: float, R: float, heading: float = 0.0, n: int = 96,
                   ns: int = 401) -> np.ndarray:
    """C.1's integral off the centreline: for the pad pressed with ``F`` at each of ``centres`` (m, (L, 2)), the
    integral of its pressure (Pa m) along the line through ``point`` at ``heading`` (rad from x), the line a pass
    along that heading cuts at ``point`` from a lane through the centre (``J(q)``, ``q`` the point's distance from
    the lane; ``J(0)`` is C.1's ``I(F)``). The footprint is solved at each centre on the ``n x n`` disk, the line
    sampled on ``ns`` points inside the pad. ``surface`` None is the flat pad in full contact,
    ``J(q) = 2 F sqrt(R^2 - q^2) / (pi R^2)``; zero where the line misses the pad or the pad is off the part."""
    c = np.asarray(centres, dtype=float).reshape(-1, 2)
    u = np.array([math.cos(heading), math.sin(heading)])
    nrm = np.array([-u[1], u[0]])
    q = (np.asarray(point, dtype=float).reshape(1, 2) - c) @ nrm
    half = np.sqrt(np.maximum(R * R - q * q, 0.0))
    F = max(float(F), 0.0)
    if surface is None:
        return 2.0 * F * half / (math.pi * R * R)
    offs, A = disk_points(R, n)
    out = np.zeros(c.shape[0])
    t = np.linspace(-1.0, 1.0, ns)
    for j in np.flatnonzero(half > 0):
        s = half[j] * t
        line = q[j] * nrm[None, :] + s[:, None] * u[None, :]
        if isinstance(surface, Curvature):
            gap, gl = surface.gap(c[j], offs)[0], surface.gap(c[j], line)[0]
        else:  # the backing plane fitted to the disk alone, as in C.1
            both = surface.gap(c[j], np.vstack([offs, line]), area=np.concatenate([A, np.zeros(ns)]))[0]
            gap, gl = both[:A.size], both[A.size:]
        if not np.isfinite(gap).any():
            continue
        d = solve_approach(gap[None, :], A, np.array([F]), k)
        p = pressure(gl[None, :], d, k)[0]
        out[j] = np.trapezoid(p, s) if hasattr(np, "trapezoid") else np.trapz(p, s)
    return out


def line_pressure(surface, centre, F: float, k: float, R: float, heading: float = 0.0, s=None, n: int = 96):
    """W.1's pressure (Pa) along the line through the pad's centre at ``heading``, at the stations ``s`` (m, default
    201 points over ``[-R, R]``): the weight with which a pass through a point cuts it as the pad goes by.
    ``surface`` None: the flat pad's ``F / (pi R^2)`` under the disk."""
    s = np.linspace(-R, R, 201) if s is None else np.asarray(s, dtype=float)
    if surface is None:
        return np.where(np.abs(s) <= R, max(float(F), 0.0) / (math.pi * R * R), 0.0)
    offs, A = disk_points(R, n)
    return _line_pressures(surface, centre, np.array([max(float(F), 0.0)]), k, offs, A, s, (heading,), off=False)[0, 0]


def _line_integrals(surface, centre, F: np.ndarray, k: float, offs, A, s, headings, off: bool = True):
    """C.1's ``I(F)`` at one pad position along each of ``headings`` (rad from x), shape ``F.shape + (H,)``:
    the approach from the disk's points ``offs`` (areas ``A``), then the pressure along each line through the
    centre at the stations ``s`` (m), integrated by the trapezoidal rule. With ``off``: None where the pad is
    off the part (no finite gap under it)."""
    p = _line_pressures(surface, centre, F, k, offs, A, s, headings, off=off)
    if p is None:
        return None
    return np.trapezoid(p, s, axis=-1) if hasattr(np, "trapezoid") else np.trapz(p, s, axis=-1)


def _line_pressures(surface, centre, F: np.ndarray, k: float, offs, A, s, headings, off: bool = True):
    """W.1's pressure (Pa) along each line through the pad's centre at ``headings``, at the stations ``s`` (m),
    shape ``F.shape + (H, s.size)``; the approach from the disk's points ``offs`` (areas ``A``). With ``off``:
    None where the pad is off the part."""
    c = np.asarray(centre, dtype=float).reshape(1, 2)
    lines = np.concatenate([np.column_stack([s * math.cos(t), s * math.sin(t)]) for t in headings])
    if isinstance(surface, Curvature):
        gap, gl = surface.gap(c, offs)[0], surface.gap(c, lines)[0]
    else:  # the backing plane is fitted to the disk alone: the lines' points carry no weight
        both = surface.gap(c, np.vstack([offs, lines]), area=np.concatenate([A, np.zeros(len(lines))]))[0]
        gap, gl = both[:A.size], both[A.size:]
    if off and not np.isfinite(gap).any():
        return None
    d = solve_approach(np.broadcast_to(gap, F.shape + gap.shape), A, F, k)
    return pressure(np.broadcast_to(gl, F.shape + gl.shape), d, k).reshape(F.shape + (len(headings), s.size))


def centreline_depth(F, v_l, omega_m, k_p: float, R: float, E: float, k: float, surface=None, *,
                     exact: bool = True) -> np.ndarray:
    """C.1: depth (m) on the path's centreline per pass, motion along x (``surface`` None: flat)."""
    v = mean_velocity(omega_m, v_l, E) if exact else mean_velocity_simple(omega_m, E)
    if surface is None:
        I = 2.0 * np.maximum(np.asarray(F, dtype=float), 0.0) / (math.pi * R)
    elif isinstance(surface, Curvature):
        I = centreline_integral(F, k, R, surface.kx, surface.ky).reshape(np.shape(F))
    else:
        I = line_integral(surface, (0.0, 0.0), F, k, R).reshape(np.shape(F))
    vl = np.abs(np.asarray(v_l, dtype=float))
    with np.errstate(divide="ignore", invalid="ignore"):
        out = np.where(vl > 0, k_p * v * I / np.where(vl > 0, vl, 1.0), 0.0)
    return out if out.ndim else out[()]


class ContactMrrLaw:
    """Force reference for a depth per pass on a curved part, at the rpm model's orbit speed.

    Same call interface as :class:`robosand.control.mrr.MrrLaw` (``law(depth, v_l) -> force``,
    ``force``, ``omega``). The depth ``h`` is the thesis's depth per pass on a flat part (Eq. 3.16);
    on the curved part the law keeps the centreline depth that ``h`` gives on a flat one,
    ``(4 / pi) h``, solving ``k_p E omega(F) I(F) = (4 / pi) h v_l`` (C.1 with Eq. 3.17's speed,
    as :class:`MrrLaw` uses) on a table of ``I(F)`` for the surface's shape, monotone interpolation.
    """

    def __init__(self, rpm_model, k_p: float, R: float, E: float, k: float, surface=None,
                 f_max: float = math.inf, *, f_table_max: float | None = None, n_table: int = 400,
                 centre=(0.0, 0.0), heading: float = 0.0, n_disk: int = 96):
        if not (k > 0 and math.isfinite(k)):
            raise InputError(f"pad_stiffness: must be positive, got {k!r}")
        self.rpm_model = rpm_model
        self.k_p, self.R, self.E, self.k = float(k_p), float(R), float(E), float(k)
        self.surface, self.f_max = surface, float(f_max)
        top = f_table_max if f_table_max is not None else (f_max if math.isfinite(f_max) else 500.0)
        self._F = np.concatenate([[0.0], np.geomspace(top * 1e-6, top, n_table - 1)])
        if surface is None:
            I = 2.0 * self._F / (math.pi * self.R)
        elif isinstance(surface, Curvature) and heading == 0.0:
            I = centreline_integral(self._F, self.k, self.R, surface.kx, surface.ky)
        else:
            I = line_integral(surface, centre, self._F, self.k, self.R, heading, n=n_disk)
        om = np.asarray(rpm_model.omega(self._F), dtype=float)
        G = self.k_p * self.E * om * I  # = h_c v_l at F, increasing while the sander keeps its speed
        peak = int(np.argmax(G))
        self._G, self._Fg = G[:peak + 1], self._F[:peak + 1]
        self._I = I

    def __call__(self, depth: float, v_l: float) -> float:
        """Scalar force (N) for ``depth`` (m per pass) at path speed ``v_l`` (m/s)."""
        return float(self.force(depth, v_l))

    def force(self, depth, v_l) -> np.ndarray:
        """Vectorized :meth:`__call__`."""
        target = (4.0 / math.pi) * np.asarray(depth, dtype=float) * np.abs(np.asarray(v_l, dtype=float))
        f = np.interp(target, self._G, self._Fg)
        f = np.where(target > self._G[-1], self.f_max, f)
        f = np.where(target <= 0.0, 0.0, np.minimum(f, self.f_max))
        return f if f.ndim else f[()]

    def omega(self, force) -> np.ndarray:
        """Orbit speed (rad/s) the rpm model gives at ``force``."""
        return self.rpm_model.omega(force)


def contact_area(surface, centres, F, k: float, R: float, n: int = 64) -> np.ndarray:
    """Area (m^2) of the pad in contact (``p > 0``) at each pad centre and force; ``surface`` None is
    a flat part (the whole pad, ``pi R^2``, for any positive force)."""
    F = np.maximum(np.atleast_1d(np.asarray(F, dtype=float)), 0.0)
    offs, A = disk_points(R, n)
    if surface is None:
        return np.where(F > 0, A.sum(), 0.0)
    c = np.asarray(centres, dtype=float).reshape(-1, 2)
    gap = np.broadcast_to(surface.gap(c, offs), (F.size, offs.shape[0])) if c.shape[0] in (1, F.size) else None
    if gap is None:
        raise InputError(f"contact_area: {c.shape[0]} centres for {F.size} forces")
    d = solve_approach(gap, A, F, k)
    return (pressure(gap, d, k) > 0).astype(float) @ A


class PathContactMrrLaw:
    """:class:`ContactMrrLaw` along a path over a surface whose shape changes under the pad.

    One table of ``I(F)`` (C.1) per station ``centres`` (m, (P, 2)), one per distinct shape where the
    surface groups positions (``key``: a cylinder needs one); a sample takes the table of its
    nearest station. ``force(depth, v_l, xy)`` is the constant-MRR force at the rpm model's orbit
    speed (the fixed point of :class:`ContactMrrLaw`); :meth:`equivalent` maps a force on a flat
    part to the force that gives the same centreline integral on the surface (the same centreline
    depth at the same orbit speed, Eq. 3.8 or 3.17 alike, since C.1's speed factor cancels).
    """

    def __init__(self, rpm_model, k_p: float, R: float, E: float, k: float, surface, centres,
                 f_max: float = math.inf, *, f_table_max: float | None = None, n_table: int = 96,
                 heading: float = 0.0, n_disk: int = 64):
        self.centres = np.asarray(centres, dtype=float).reshape(-1, 2)
        self.R, self.f_max = float(R), float(f_max)
        if isinstance(surface, Curvature):  # one shape everywhere: one table
            group = np.zeros(self.centres.shape[0], dtype=np.int64)
        elif hasattr(surface, "key") and heading == 0.0:
            group = np.asarray(surface.key(self.centres, self.R), dtype=np.int64)
        else:
            group = np.arange(self.centres.shape[0])
        _, first, self._group = np.unique(group, return_index=True, return_inverse=True)
        self._group = self._group.ravel()
        self.laws = [ContactMrrLaw(rpm_model, k_p, R, E, k, surface, f_max, f_table_max=f_table_max,
                                   n_table=n_table, centre=tuple(self.centres[i]), heading=heading, n_disk=n_disk)
                     for i in first]

    def _station(self, xy) -> np.ndarray:
        p = np.asarray(xy, dtype=float).reshape(-1, 2)
        if len(self.laws) == 1:
            return np.zeros(p.shape[0], dtype=np.int64)
        from scipy.spatial import cKDTree

        return self._group[cKDTree(self.centres).query(p)[1]]

    def force(self, depth, v_l, xy) -> np.ndarray:
        """Constant-MRR force (N) at each sample (positions ``xy`` (n, 2), speeds ``v_l`` (n,))."""
        v = np.broadcast_to(np.asarray(v_l, dtype=float), (np.asarray(xy).reshape(-1, 2).shape[0],))
        h = np.broadcast_to(np.asarray(depth, dtype=float), v.shape)
        st = self._station(xy)
        out = np.empty(v.shape)
        for j in np.unique(st):
            m = st == j
            out[m] = self.laws[j].force(h[m], v[m])
        return out

    def equivalent(self, f_flat, xy) -> np.ndarray:
        """Force on the surface with the centreline integral ``2 f_flat / (pi R)`` of a flat part."""
        f0 = np.maximum(np.asarray(f_flat, dtype=float).ravel(), 0.0)
        st = self._station(xy)
        out = np.empty(f0.shape)
        for j in np.unique(st):
            m = st == j
            law = self.laws[j]
            target = 2.0 * f0[m] / (math.pi * self.R)
            f = np.interp(target, law._I, law._F)  # I(F) increases with F
            out[m] = np.where(target > law._I[-1], self.f_max, np.minimum(f, self.f_max))
        return out


class SurfaceMrrLaw:
    """Constant MRR anywhere on a surface the stack knows, along any heading (the operator's loop).

    :class:`PathContactMrrLaw` serves a path known beforehand; an operator goes where he likes. This law
    tabulates C.1 before the run on stations ``spacing`` apart over ``bounds`` (xmin, xmax, ymin, ymax) and
    on ``headings`` directions of motion in [0, pi) (the integral along a line through the centre does not
    see the sign of the motion): at each station the approach is solved once for all the table's forces
    (:func:`~robosand.contact.pad.solve_approach` on the pad's disk), and the pressure integrated along each
    heading's line. A tick reads the nearest station and interpolates linearly between the two headings
    around its motion. ``at(depth, v_l, x, y, vx, vy)`` is the force (N) of :class:`ContactMrrLaw` there
    (its rpm fixed point); ``__call__(depth, v_l)`` the flat part's (:class:`ContactMrrLaw` without a
    surface), as where the pad is off the stations.
    """

    def __init__(self, rpm_model, k_p: float, R: float, E: float, k: float, surface, bounds,
                 f_max: float = math.inf, *, spacing: float | None = None, headings: int = 8, n_table: int = 64,
                 n_disk: int = 48, ns: int = 241, f_table_max: float | None = None):
        if not (k > 0 and math.isfinite(k)):
            raise InputError(f"pad_stiffness: must be positive, got {k!r}")
        self.rpm_model = rpm_model
        self.k_p, self.R, self.E, self.k, self.f_max = float(k_p), float(R), float(E), float(k), float(f_max)
        self.surface = surface
        self.flat = ContactMrrLaw(rpm_model, k_p, R, E, k, None, f_max, f_table_max=f_table_max)
        step = self.R / 2 if spacing is None else float(spacing)
        x0, x1, y0, y1 = (float(b) for b in bounds)
        # one shape everywhere (a Curvature): one station, read wherever the pad is
        self.uniform = isinstance(surface, Curvature)
        self.xs = np.array([0.5 * (x0 + x1)]) if self.uniform else np.arange(x0, x1 + 0.5 * step, step)
        self.ys = np.array([0.5 * (y0 + y1)]) if self.uniform else np.arange(y0, y1 + 0.5 * step, step)
        self.step = step
        self.nh = int(headings)
        top = f_table_max if f_table_max is not None else (f_max if math.isfinite(f_max) else 500.0)
        self._F = np.concatenate([[0.0], np.geomspace(top * 1e-4, top, n_table - 1)])
        offs, A = disk_points(self.R, n_disk)
        s = np.linspace(-self.R, self.R, ns)
        th = math.pi * np.arange(self.nh) / self.nh
        X, Y = np.meshgrid(self.xs, self.ys)
        centres = np.column_stack([X.ravel(), Y.ravel()])
        om = np.asarray(rpm_model.omega(self._F), dtype=float)
        self._G = np.zeros((centres.shape[0], self.nh, self._F.size))
        self._ok = np.zeros(centres.shape[0], dtype=bool)
        for i, c in enumerate(centres):
            I = _line_integrals(surface, c, self._F, self.k, offs, A, s, th)
            if I is None:
                continue
            self._G[i] = self.k_p * self.E * om[None, :] * I.T  # = h_c v_l at F (C.1, Eq. 3.17's speed)
            self._ok[i] = True
        # past the sander's stall the product falls: keep each table's rising part
        self._top = np.argmax(self._G, axis=-1)

    def __call__(self, depth: float, v_l: float) -> float:
        """The flat part's constant-MRR force (N) (no position known)."""
        return self.flat(depth, v_l)

    def omega(self, force):
        return self.rpm_model.omega(force)

    def _invert(self, st: int, h: int, target: float) -> float:
        G, top = self._G[st, h], int(self._top[st, h])
        if target > G[top]:
            return self.f_max
        return float(min(np.interp(target, G[:top + 1], self._F[:top + 1]), self.f_max))

    def at(self, depth: float, v_l: float, x: float, y: float, vx: float, vy: float) -> float:
        """Constant-MRR force (N) for ``depth`` (m per pass on a flat part) at speed ``v_l`` (m/s), the pad at
        ``(x, y)`` moving along ``(vx, vy)``: the centreline depth a flat part gets, ``(4 / pi) depth``."""
        target = (4.0 / math.pi) * float(depth) * abs(float(v_l))
        if target <= 0.0:
            return 0.0
        i, j = (0, 0) if self.uniform else (int(round((x - self.xs[0]) / self.step)),
                                             int(round((y - self.ys[0]) / self.step)))
        if not (0 <= i < self.xs.size and 0 <= j < self.ys.size) or not self._ok[j * self.xs.size + i]:
            return self.flat(depth, v_l)
        st = j * self.xs.size + i
        u = (math.atan2(vy, vx) % math.pi) / math.pi * self.nh if vx * vx + vy * vy > 0 else 0.0
        h0 = int(math.floor(u)) % self.nh
        w = u - math.floor(u)
        f0 = self._invert(st, h0, target)
        return f0 if w == 0.0 else (1.0 - w) * f0 + w * self._invert(st, (h0 + 1) % self.nh, target)

    def force_at(self, depth, v_l, x, y, vx, vy) -> np.ndarray:
        """:meth:`at` over arrays (a path known beforehand: ``simulate target``'s constant MRR)."""
        b = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (depth, v_l, x, y, vx, vy)))
        out = np.fromiter((self.at(*row) for row in zip(*(a.ravel().tolist() for a in b))), float, b[0].size)
        return out.reshape(b[0].shape)

