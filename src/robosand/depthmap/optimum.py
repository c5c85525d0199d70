"""The yardstick: the best force profile for a path known in advance (bounded least squares).

The removal map is linear in the force (Eqs. 3.1, 3.9 at a fixed orbit speed):
with the force held constant over segments of the path (``segment`` seconds),
``depth = M f`` where column ``j`` of ``M`` is the footprint, per newton, of the
samples of segment ``j`` (``removal.sample_weights`` at unit force, deposited
bilinearly and convolved with the pad, as :func:`robosand.removal.removal_map`
does). The best any force profile within ``0 <= f <= f_max`` can do against a
target ``T`` over the swept cells is

    min_f || M f - T ||^2   subject to 0 <= f <= f_max,

a bounded least squares on a sparse ``M``, solved as a quadratic program by OSQP
(:func:`_bounded_lsq` says why not ``scipy.optimize.lsq_linear``). ``M`` is built on a grid
coarsened so that it stays small (a few 10^4 rows); the resulting force profile is
then evaluated on the full grid by :func:`~robosand.removal.removal_map`, so the
optimum's metrics come from the same map as every other mode's. The optimum has no
force-rate or bandwidth limit and an ideal force loop: it bounds every causal law.

A force loop that slews cannot follow every profile: :func:`slew_limited_optimum`
solves the same problem with the loop's rates as constraints between consecutive
segments (a quadratic program, OSQP), the best any force profile *that loop can
deliver* could do. The rates come from the loop's measured
:class:`~robosand.depthmap.forceloop.LoopResponse`, fitted as a saturating loop's
``rise = a_r - b_r f`` and ``fall = a_f + b_f f`` over the middle of the range
(where a full step is slewing; exact for a first-order plant behind a saturating
command, as the twin's: ``a_r = K d_max / tau_1``, ``b = 1 / tau_1``).

On a curved part (``surface``, :mod:`robosand.contact`) each column is the segment's contact
footprint (the pad's relative pressure on the local shape, :func:`~robosand.removal.contact_footprints`)
instead of the flat disk. The footprint's pressure is affine in the force in full contact
(``F / (pi R^2)`` plus a force-free part ``k (d0 - gap)`` of zero volume) and not linear in partial
contact, where it narrows as the force falls: the map is linearized around the planned force,
``P(f) ~ P(f0_j) + P'(f0_j) (f - f0_j)`` per segment (``P'`` by a central difference of +-5 %; exact in
full contact), column ``j`` being ``P'`` and the affine remainder moved to the target's side. The
planned force is the flat-pad optimum first; then the problem is solved again around its own
solution (``relinearize`` times, Gauss-Newton).
"""

from __future__ import annotations

import math

import numpy as np

from ..removal import Grid, pad_kernel, sample_weights

__all__ = ["optimum_forces", "slew_limited_optimum", "coarse_grid", "affine_rates"]


def coarse_grid(grid: Grid, max_cells: int = 40_000) -> tuple[Grid, int]:
    """A grid whose cells are every ``k``-th cell of ``grid`` (k >= 1), with at most ``max_cells``."""
    k = max(1, int(math.ceil(math.sqrt(grid.nx * grid.ny / max_cells))))
    return Grid(grid.x0, grid.y0, grid.dx * k, (grid.nx - 1) // k + 1, (grid.ny - 1) // k + 1), k


def _footprints(grid: Grid, target: np.ndarray, swept: np.ndarray, t, xy, omega_m: float, k_p: float,
                R: float, E: float, segment: float, exact: bool, max_cells: int, surface=None,
                pad_stiffness: float | None = None, f_plan=None):
    """The sparse ``M`` (swept coarse cells x segments, depth per newton), the target ``b`` on those
    cells, each sample's segment, the sample count, the samples per segment and the coarse grid."""
    import scipy.sparse as sp
    from scipy.signal import oaconvolve

    t = np.asarray(t, dtype=float)
    xy = np.asarray(xy, dtype=float)
    cg, k = coarse_grid(grid, max_cells)
    Tc = np.asarray(target)[::k, ::k]
    Sc = np.asarray(swept)[::k, ::k]
    w = sample_weights(t, xy, 1.0, omega_m, k_p, R, E, exact=exact)  # depth per newton of each sample
    n = w.size
    dt_mean = float(np.mean(np.diff(t))) if n else 1.0
    per = max(1, int(round(segment / dt_mean)))
    seg = np.arange(n) // per
    nseg = int(seg[-1]) + 1 if n else 0
    K = pad_kernel(float(R), float(cg.dx))
    h = K.shape[0] // 2
    fx = (xy[:-1, 0] - cg.x0) / cg.dx
    fy = (xy[:-1, 1] - cg.y0) / cg.dx
    Ks = Kr = None
    if surface is not None:  # each segment's footprint linearized at its planned force (the tangent)
        from ..removal import contact_footprints

        centres = np.array([xy[j * per:min((j + 1) * per, n)].mean(axis=0) for j in range(nseg)]).reshape(-1, 2)
        f0 = np.maximum(np.broadcast_to(np.asarray(f_plan, dtype=float), (nseg,)), 1e-3)
        args = (float(R), float(cg.dx), float(pad_stiffness))
        hi, lo = 1.05 * f0, 0.95 * f0
        P0 = f0[:, None, None] * contact_footprints(surface, centres, f0, *args)  # absolute footprint (per unit rho)
        Ks = (hi[:, None, None] * contact_footprints(surface, centres, hi, *args)
              - lo[:, None, None] * contact_footprints(surface, centres, lo, *args)) / (hi - lo)[:, None, None]
        Kr = P0 - Ks * f0[:, None, None]  # the affine part: zero volume (the footprint's volume is the force)
    rest = np.zeros(cg.nx * cg.ny)
    rows, cols, vals = [], [], []
    for j in range(nseg):
        idx = slice(j * per, min((j + 1) * per, n))
        ax, ay, ww = fx[idx], fy[idx], w[idx]
        ix0, iy0 = int(math.floor(ax.min())), int(math.floor(ay.min()))
        ix1, iy1 = int(math.floor(ax.max())) + 1, int(math.floor(ay.max())) + 1
        patch = np.zeros((iy1 - iy0 + 1, ix1 - ix0 + 1))
        ix, iy = np.floor(ax).astype(int), np.floor(ay).astype(int)
        bx, by = ax - ix, ay - iy
        for dx_, dy_, f in ((0, 0, (1 - bx) * (1 - by)), (1, 0, bx * (1 - by)), (0, 1, (1 - bx) * by), (1, 1, bx * by)):
            np.add.at(patch, (iy + dy_ - iy0, ix + dx_ - ix0), ww * f)
        foot = oaconvolve(patch, K if Ks is None else Ks[j])  # footprint of the segment per newton
        foot[np.abs(foot) < 1e-12 * np.abs(foot).max()] = 0.0  # FFT round-off outside the footprint
        jj, ii = np.nonzero(foot)
        gy, gx = jj + iy0 - h, ii + ix0 - h
        ok = (gx >= 0) & (gx < cg.nx) & (gy >= 0) & (gy < cg.ny)
        if Kr is not None:  # the depth the linearization's affine part adds whatever the force
            fr = oaconvolve(patch, Kr[j])
            oy, ox = iy0 - h, ix0 - h
            y0_, x0_ = max(oy, 0), max(ox, 0)
            y1_, x1_ = min(oy + fr.shape[0], cg.ny), min(ox + fr.shape[1], cg.nx)
            if y0_ < y1_ and x0_ < x1_:
                rv = rest.reshape(cg.ny, cg.nx)
                rv[y0_:y1_, x0_:x1_] += fr[y0_ - oy:y1_ - oy, x0_ - ox:x1_ - ox]
        gy, gx = gy[ok], gx[ok]
        keep = Sc[gy, gx]
        rows.append(gy[keep] * cg.nx + gx[keep])
        cols.append(np.full(int(keep.sum()), j))
        vals.append(foot[jj[ok][keep], ii[ok][keep]])
    cells = np.flatnonzero(Sc.ravel())
    remap = -np.ones(cg.nx * cg.ny, dtype=np.int64)
    remap[cells] = np.arange(cells.size)
    r = remap[np.concatenate(rows)] if rows else np.zeros(0, int)
    M = sp.csr_matrix((np.concatenate(vals) if vals else np.zeros(0), (r, np.concatenate(cols) if cols else r)),
                      shape=(cells.size, nseg))
    b = Tc.ravel()[cells] - rest[cells]  # what the force must add beyond the affine part
    return M, b, seg, n, per, cg


def _per_sample(fseg: np.ndarray, seg: np.ndarray, n: int) -> np.ndarray:
    force = np.empty(n + 1)
    force[:n] = fseg[seg]
    force[n] = force[n - 1] if n else 0.0
    return force


def _bounded_lsq(M, b, max_force: float, rows=()) -> tuple[np.ndarray, dict]:
    """``min ||M f - b||^2`` over ``0 <= f <= max_force`` and ``lo <= A f <= hi`` for each ``(A, lo, hi)`` of
    ``rows``: a quadratic program (``P = M^T M``, sparse) solved by OSQP on unit-norm columns.

    OSQP rather than ``scipy.optimize.lsq_linear``: on the default bump (1565 segments) it takes
    1.4 s instead of 13.8 s for lsq_linear on the Cholesky-reduced problem (62 s on the sparse M
    itself), and ends 3 % lower in cost; and the slew-limited optimum needs the rows anyway.
    """
    import osqp
    import scipy.sparse as sp

    nseg = M.shape[1]
    cs = np.sqrt(np.asarray(M.multiply(M).sum(axis=0)).ravel())
    cs[cs == 0] = 1.0
    inv = sp.diags(1.0 / cs)
    Ms = (M @ inv).tocsr()  # unknowns u = cs f: columns of unit norm (depths are ~1e-6 m per N)
    P = (Ms.T @ Ms).tocsc()
    q = -(Ms.T @ b)
    scale = 1.0 / max(float(P.diagonal().mean()), 1e-300)
    A = [inv] + [Ar @ inv for Ar, _, _ in rows]
    lo = [np.zeros(nseg)] + [np.asarray(r[1], dtype=float) for r in rows]
    hi = [np.full(nseg, float(max_force))] + [np.asarray(r[2], dtype=float) for r in rows]
    solver = osqp.OSQP()
    solver.setup(P=P * scale, q=q * scale, A=sp.vstack(A).tocsc(), l=np.concatenate(lo), u=np.concatenate(hi),
                 verbose=False, eps_abs=1e-8, eps_rel=1e-8, max_iter=200_000, polishing=True)
    res = solver.solve(raise_error=False)  # the status goes into info
    fseg = np.clip(np.asarray(res.x, dtype=float) / cs, 0.0, max_force)
    return fseg, {"status": str(res.info.status), "iterations": int(res.info.iter)}


def optimum_forces(grid: Grid, target: np.ndarray, swept: np.ndarray, t, xy, omega_m: float, k_p: float,
                   R: float, E: float, max_force: float, segment: float = 0.05, *, exact: bool = True,
                   max_cells: int = 20_000, surface=None, pad_stiffness: float | None = None,
                   relinearize: int = 2) -> tuple[np.ndarray, dict]:
    """Per-sample force (N samples, piecewise constant over segments) minimising the squared error.

    ``surface`` / ``pad_stiffness``: the part's shape and the pad's Winkler modulus (Pa/m); the footprints
    are then the contact footprints, linearized around the planned force (module docstring).
    Returns ``(force, info)``; ``info`` has the coarse grid, the segment count and the solver's status.
    """
    return _solve(grid, target, swept, t, xy, omega_m, k_p, R, E, max_force, segment, exact, max_cells, surface,
                  pad_stiffness, relinearize, None)


def _solve(grid, target, swept, t, xy, omega_m, k_p, R, E, max_force, segment, exact, max_cells, surface,
           pad_stiffness, relinearize, rows_of):
    """The flat-pad problem, then (with a surface) ``relinearize`` solves around the last solution."""
    args = (grid, target, swept, t, xy, omega_m, k_p, R, E, segment, exact, max_cells)
    M, b, seg, n, per, cg = _footprints(*args)
    fseg, sol = _bounded_lsq(M, b, max_force, () if rows_of is None else rows_of(M.shape[1], per, t))
    changes = []
    if surface is not None:
        for _ in range(max(int(relinearize), 1)):
            M, b, seg, n, per, cg = _footprints(*args, surface=surface, pad_stiffness=pad_stiffness,
                                                f_plan=np.maximum(fseg, 0.02 * max_force))
            new, sol = _bounded_lsq(M, b, max_force, () if rows_of is None else rows_of(M.shape[1], per, t))
            changes.append(float(np.sqrt(np.mean((new - fseg) ** 2))))
            fseg = new
    info = {"coarse_dx_m": cg.dx, "segments": int(M.shape[1]), "rows": int(M.shape[0]), "nnz": int(M.nnz), **sol}
    if surface is not None:
        info["relinearized_change_rms_n"] = changes
    return _per_sample(fseg, seg, n), info


def affine_rates(response, max_force: float, band=(0.2, 0.8)) -> tuple[float, float, float, float]:
    """``(a_r, b_r, a_f, b_f)`` of ``rise = a_r - b_r f``, ``fall = a_f + b_f f`` (N/s) fitted to a measured
    :class:`~robosand.depthmap.forceloop.LoopResponse` over ``band`` of the force range (least squares).

    Near the ends of the range a full step is ending, not slewing, so the measured rates drop there;
    the middle is the slew. ``b`` is clipped at 0 (a rate that grows toward its own end is not a slew).
    """
    lv = np.asarray(response.levels, dtype=float)
    sel = (lv >= band[0] * max_force) & (lv <= band[1] * max_force)
    if sel.sum() < 2:
        sel = np.ones(lv.size, bool)
    A = np.column_stack([np.ones(int(sel.sum())), lv[sel]])
    (ar, sr), *_ = np.linalg.lstsq(A, np.asarray(response.rise, dtype=float)[sel], rcond=None)
    (af, sf), *_ = np.linalg.lstsq(A, np.asarray(response.fall, dtype=float)[sel], rcond=None)
    return float(ar), float(max(-sr, 0.0)), float(af), float(max(sf, 0.0))


def slew_limited_optimum(grid: Grid, target: np.ndarray, swept: np.ndarray, t, xy, omega_m: float, k_p: float,
                         R: float, E: float, max_force: float, response, segment: float = 0.05, *,
                         exact: bool = True, max_cells: int = 20_000, surface=None,
                         pad_stiffness: float | None = None, relinearize: int = 2) -> tuple[np.ndarray, dict]:
    """The optimum a loop with ``response``'s rates could deliver: :func:`optimum_forces` with

        f_{j+1} - f_j <=  D (a_r - b_r f_j),    f_j - f_{j+1} <= D (a_f + b_f f_j)

    between consecutive segments of duration ``D`` (:func:`affine_rates`), a quadratic program solved
    by OSQP. Without slew limits (``response.limited`` false) it is :func:`optimum_forces`. On a
    ``surface`` the footprints are linearized around the planned force as there.
    """
    if not response.limited:
        return optimum_forces(grid, target, swept, t, xy, omega_m, k_p, R, E, max_force, segment, exact=exact,
                              max_cells=max_cells, surface=surface, pad_stiffness=pad_stiffness,
                              relinearize=relinearize)
    import scipy.sparse as sp

    ar, br, af, bf = affine_rates(response, max_force)
    meta = {}

    def rows_of(nseg, per, t):
        ts = np.asarray(t, dtype=float)
        D = float(np.mean(np.diff(ts))) * per if ts.size > 1 else float(segment)
        meta["D"] = D
        m1 = nseg - 1

        def step(bb):  # rows f_{j+1} - (1 - D bb) f_j
            return sp.diags([-(1.0 - D * bb) * np.ones(m1), np.ones(m1)], [0, 1], shape=(m1, nseg))

        return ((step(br), np.full(m1, -np.inf), np.full(m1, D * ar)),
                (step(bf), np.full(m1, -D * af), np.full(m1, np.inf)))

    f, info = _solve(grid, target, swept, t, xy, omega_m, k_p, R, E, max_force, segment, exact, max_cells, surface,
                     pad_stiffness, relinearize, rows_of)
    info.pop("rows", None)
    info.pop("nnz", None)
    info = {"coarse_dx_m": info.pop("coarse_dx_m"), "segments": info.pop("segments"), "segment_s": meta["D"],
            "rates": {"a_r": ar, "b_r": br, "a_f": af, "b_f": bf}, **info}
    return f, info
