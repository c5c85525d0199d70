"""Constant MRR along a known stroke on a curved part: the force planned over the stroke's phase (thesis 6.2, 8.1).

:class:`~robosand.contact.mrr.ContactMrrLaw` holds C.1 at each instant; where the speed changes under the pad and the
pressure sits at its rim (a part concave along the motion, the sine stroke's reversal) that leaves the interior
uneven, and :class:`StrokeForcePlan` plans the force over the whole known stroke instead (C.2).
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import InputError
from ..model import mean_velocity, mean_velocity_simple
from .mrr import ContactMrrLaw, _line_pressures, disk_points
from .surface import Curvature

__all__ = ["StrokeForcePlan"]


class StrokeForcePlan:
    """Constant MRR along a known stroke: the force planned as a function of the stroke's position.

    :class:`ContactMrrLaw` holds C.1 at each instant (memoryless: the force from the contact under the pad
    and the centre's speed). C.1 assumes the force stays the same while the pad passes over a point; where
    the pressure sits at the pad's rim (concave along the motion) and the speed changes under the pad (the
    sine stroke's reversal), the rim deposits what the centre's speed does not see. The stroke's path is
    known before it runs (``x = A sin(2 pi t / T)``, ``T = 2 pi A / v_max``, Eq. of the thesis's stroke, 6.2),
    so this plan solves for a force profile ``F(x)`` (nodes even in the stroke's phase, ``node`` metres apart at
    its centre and denser toward the reversals, linear in phase between them; the same on both passes, whose
    speeds agree at each x) such that the centreline depth one pass cuts,

        h(X) = sum over the pass's instants of k_p vbar(F) dt p(X - x(t); F)             (C.2)

    (Preston's law, Eq. 3.1, with the contact pressure W.1-W.2 along the line of motion through the pad's
    centre, ``vbar`` from Eq. 3.17 or Eq. 3.8 at the orbit speed ``omega(F)``), is the flat part's
    ``(4 / pi) h`` at every interior point ``|X| <= A - R``: bounded least squares on the relative error
    (:func:`_bounded_gauss_newton`, stopping once the RMS error is ``depth_tol`` with the slew met), force within
    ``[0, f_max]``, its rate along the stroke within ``rate_max`` (N/s) by a penalty on the excess, and a small
    smoothness term. The pressure along the line comes from tables
    of W.1-W.2 on the stations ``station`` apart along the stroke (one table for a :class:`Curvature`),
    linear in force between ``n_table`` forces. Started from the memoryless law's force.

    ``force(x)`` gives the plan at stroke positions; ``predicted`` the plan's C.2 depth per pass on ``X``.
    """

    def __init__(self, rpm_model, k_p: float, R: float, E: float, k: float, surface, amplitude: float,
                 peak_speed: float, depth: float, f_max: float, *, rate_max: float = math.inf, omega=None,
                 exact: bool = False, node: float = 2e-3, station: float = 4e-3, n_pass: int = 1200,
                 n_table: int = 96, n_disk: int = 64, ns: int = 255, smooth: float = 1e-3, max_iter: int = 40, depth_tol: float = 1e-4):
        if not (k > 0 and math.isfinite(k)):
            raise InputError(f"pad_stiffness: must be positive, got {k!r}")
        if not (f_max > 0 and math.isfinite(f_max)):
            raise InputError(f"f_max: the plan needs a finite positive force bound, got {f_max!r}")
        self.R, self.A, self.depth, self.f_max = float(R), float(amplitude), float(depth), float(f_max)
        A, R = self.A, self.R
        w = float(peak_speed) / A  # the stroke's angular frequency, 2 pi / T
        # one pass, x from -A to A, in equal steps of phase (time); each step's force at its midpoint
        ph = -0.5 * math.pi + math.pi * (np.arange(n_pass) + 0.5) / n_pass
        x, v = A * np.sin(ph), A * w * np.cos(ph)
        xe = A * np.sin(-0.5 * math.pi + math.pi * np.arange(n_pass + 1) / n_pass)  # the steps' ends
        dt = math.pi / w / n_pass
        # the force's nodes even in phase (time), every ``node`` metres at the stroke's centre, denser toward
        # the reversals, where the speed and the memoryless law's force change fastest along x
        J = max(3, int(round(math.pi * A / node)) + 1)
        self.ph_nodes = np.linspace(-0.5 * math.pi, 0.5 * math.pi, J)
        self.x_nodes = A * np.sin(self.ph_nodes)
        seg = np.clip(np.searchsorted(self.ph_nodes, ph) - 1, 0, J - 2)
        a = (ph - self.ph_nodes[seg]) / (self.ph_nodes[seg + 1] - self.ph_nodes[seg])
        Wn = np.zeros((n_pass, J))
        Wn[np.arange(n_pass), seg], Wn[np.arange(n_pass), seg + 1] = 1.0 - a, a
        # the interior's points on the centreline
        half = A - R
        self.X = np.linspace(-half, half, max(3, int(round(2 * half / 1e-3)) + 1)) if half > 0 else np.zeros(1)
        # W.1-W.2 tables: pressure along the line of motion (x) through the pad's centre at each station
        Ft = np.unique(np.concatenate([[0.0], np.geomspace(self.f_max * 1e-3, self.f_max, n_table // 2),
                                       np.linspace(0.0, self.f_max, n_table - n_table // 2)]))
        s = np.linspace(-R, R, ns)
        offs, Ad = disk_points(R, n_disk)
        if isinstance(surface, Curvature) or surface is None:
            st_x = np.zeros(1)
        else:
            st_x = np.arange(-A, A + 0.5 * station, station)
        P = np.empty((st_x.size, Ft.size, ns))
        for i, cx in enumerate(st_x):
            if surface is None:
                P[i] = Ft[:, None] / (math.pi * R * R) * np.ones(ns)
                continue
            p = _line_pressures(surface, (cx, 0.0), Ft, k, offs, Ad, s, (0.0,), off=False)
            P[i] = p[:, 0, :]
        # the pressure's integral along the line from the pad's trailing rim, Q(s) = int_{-R}^{s} p: a step's
        # deposit at X is (k_p vbar dt / (x_b - x_a)) (Q(X - x_a) - Q(X - x_b)), exact for the pad moving
        # evenly over the step (the pressure's rim, a jump where the motion sees no curvature, kept exactly)
        ds = s[1] - s[0]
        Q = np.concatenate([np.zeros(P.shape[:2] + (1,)), np.cumsum(0.5 * ds * (P[..., 1:] + P[..., :-1]), axis=-1)], -1)
        st = np.zeros(n_pass, dtype=np.int64) if st_x.size == 1 else np.clip(
            np.round((x + A) / station).astype(np.int64), 0, st_x.size - 1)
        # the pairs (step, interior point) where the pad's line crosses the point during the step
        nn, ii = np.nonzero((self.X[None, :] >= xe[:-1, None] - R) & (self.X[None, :] <= xe[1:, None] + R))
        span = (xe[1:] - xe[:-1])[nn]

        def lookup(sv):
            u = np.clip((sv + R) / ds, 0.0, ns - 1 - 1e-9)
            i0 = np.floor(u).astype(np.int64)
            return st[nn] * (Ft.size * ns) + i0, u - i0

        at_a, bu_a = lookup(self.X[ii] - xe[:-1][nn])
        at_b, bu_b = lookup(self.X[ii] - xe[1:][nn])
        Qr = Q.ravel()

        def on_pairs(jn):  # (Q(X - x_a) - Q(X - x_b)) / (x_b - x_a) at the force index jn of each pair
            o = jn * ns
            qa = (1 - bu_a) * Qr[at_a + o] + bu_a * Qr[at_a + o + 1]
            qb = (1 - bu_b) * Qr[at_b + o] + bu_b * Qr[at_b + o + 1]
            return (qa - qb) / span
        rate_omega = (lambda f: np.full(np.shape(f), float(omega))) if omega is not None else rpm_model.omega
        vl = v
        from scipy.sparse import csr_matrix

        def vbar(f):
            om = rate_omega(f)
            return mean_velocity(om, vl, E) if exact else mean_velocity_simple(om, E)

        target = (4.0 / math.pi) * self.depth if self.depth > 0 else 1.0  # no depth: no force (below)
        nI = self.X.size

        def removal(Fn, jac: bool):
            f = np.clip(Wn @ Fn, 0.0, self.f_max)
            j = np.clip(np.searchsorted(Ft, f, side="right") - 1, 0, Ft.size - 2)
            b = (f - Ft[j]) / (Ft[j + 1] - Ft[j])
            L0, L1 = on_pairs(j[nn]), on_pairs(j[nn] + 1)  # the mean of p(X - x; F) over the step
            bn = b[nn]
            pl = (1 - bn) * L0 + bn * L1
            vb = vbar(f)
            c = k_p * dt * vb
            h = np.bincount(ii, weights=c[nn] * pl, minlength=nI)
            if not jac:
                return h, None
            df = 1e-3 * self.f_max
            dvb = (vbar(f + df) - vb) / df
            dp = (L1 - L0) / (Ft[j + 1] - Ft[j])[nn]
            vals = k_p * dt * (dvb[nn] * pl + vb[nn] * dp)
            M = csr_matrix((vals, (ii, nn)), shape=(nI, n_pass))
            return h, np.asarray((M @ Wn))  # (I, J)

        # the force's rate along the stroke between nodes, and its smoothness
        dtn = np.diff(self.ph_nodes) / w
        lam = 10.0

        def resid(Fn):
            h, _ = removal(Fn, False)
            r = [h / target - 1.0, smooth * np.diff(Fn) / self.f_max]
            if math.isfinite(rate_max):
                r.append(lam * np.maximum(np.abs(np.diff(Fn)) / dtn / rate_max - 1.0, 0.0))
            return np.concatenate(r)

        D = np.diff(np.eye(J), axis=0)

        def jac(Fn):
            _, Jh = removal(Fn, True)
            out = [Jh / target, smooth * D / self.f_max]
            if math.isfinite(rate_max):
                q = np.diff(Fn) / dtn / rate_max
                g = np.where(np.abs(q) > 1.0, np.sign(q), 0.0) * lam / (dtn * rate_max)
                out.append(g[:, None] * D)
            return np.vstack(out)

        law = ContactMrrLaw(rpm_model, k_p, R, E, k, surface, self.f_max, n_table=200, n_disk=n_disk)
        vn = A * w * np.sqrt(np.maximum(1.0 - (self.x_nodes / A) ** 2, 0.0))
        F0 = law.force(self.depth, vn)
        F0 = np.clip(np.nan_to_num(F0), 1e-6 * self.f_max, self.f_max * (1 - 1e-9))
        self.start = removal(F0, False)[0]
        if not self.depth > 0:
            self.F_nodes, self.iterations, self.predicted = np.zeros(J), 0, np.zeros(nI)
            return
        from threadpoolctl import threadpool_limits

        with threadpool_limits(limits=1, user_api="blas"):  # small dense solves: threads only contend for the cores
            self.F_nodes, self.iterations = _bounded_gauss_newton(
                resid, jac, F0, 0.0, self.f_max, max_iter,
                enough=lambda r: float(np.sqrt(np.mean(r[:nI] ** 2))) <= depth_tol
                and float(np.max(r[nI + J - 1:], initial=0.0)) <= lam * 2e-3)  # the slew met to 0.2 %
        self.predicted = removal(self.F_nodes, False)[0]

    def force(self, x) -> np.ndarray:
        """The planned force (N) at stroke positions ``x`` (m)."""
        return np.interp(np.arcsin(np.clip(np.asarray(x, dtype=float) / self.A, -1.0, 1.0)), self.ph_nodes, self.F_nodes)


def _bounded_gauss_newton(resid, jac, x0, lo: float, hi: float, max_iter: int, tol: float = 1e-3, enough=None):
    """Levenberg-Marquardt on ``0.5 |resid(x)|^2`` within ``lo <= x <= hi``: each step solves the damped normal
    equations on the variables not held at a bound by their gradient, and is clipped to the bounds; a step that
    does not lower the cost is retried with more damping; it stops when a step lowers the cost by less than
    ``tol`` of it, or ``enough(residual)`` holds. Returns ``(x, iterations)``."""
    x = np.clip(np.asarray(x0, dtype=float), lo, hi)
    r = resid(x)
    cost = 0.5 * float(r @ r)
    Jm = jac(x)
    mu = None
    it = 0
    for it in range(1, max_iter + 1):
        if enough is not None and enough(r):
            it -= 1
            break
        g = Jm.T @ r
        held = ((x <= lo) & (g > 0)) | ((x >= hi) & (g < 0))
        free = ~held
        H = Jm[:, free].T @ Jm[:, free]
        if mu is None:
            mu = 1e-6 * float(np.trace(H)) / max(1, H.shape[0])
        accepted = False
        for _ in range(12):
            step = np.zeros_like(x)
            step[free] = -np.linalg.solve(H + mu * np.eye(H.shape[0]), g[free])
            xt = np.clip(x + step, lo, hi)
            rt = resid(xt)
            ct = 0.5 * float(rt @ rt)
            if ct < cost:
                accepted = True
                break
            mu *= 4.0
        if not accepted:
            break
        done = cost - ct <= tol * max(cost, 1e-300)
        x, r, cost = xt, rt, ct
        mu = max(mu / 3.0, 1e-12)
        if done:
            break
        Jm = jac(x)
    return x, it
