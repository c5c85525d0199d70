"""ARX identification of the arm (thesis 5.1) and the bilinear (Tustin) transform back to continuous time.

The thesis centres the sweep's input and output by subtracting their means, fits a
discrete-time ARX model [3], converts it to continuous time with the bilinear
transformation [2] and simulates the continuous model on the sweep (Figs. 5.1-5.2).

ARX by plain least squares is biased when the output is noisy (the equation error is then
coloured), and on the twin's sweeps it puts the weakly excited fast poles anywhere (often a
spurious complex pair), which then spoils the controller design. :class:`ArxModel` offers:

* ``method="ls"``: the textbook ARX least squares;
* ``method="iv"``: least squares refined by instrumental variables (instruments: the model's
  own simulated output), consistent under output noise, but it can wander to unstable poles;
* ``method="oe"`` (default): the least-squares ARX polynomials refined to minimize the
  simulation error (an output-error fit of the same B/A by Levenberg-Marquardt), consistent
  under white output noise and exactly the criterion the thesis judges the model by (Fig. 5.2).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["ArxModel", "d2c_tustin", "fit_percent", "simulate_continuous", "select_order"]


def fit_percent(y, y_sim) -> float:
    """Normalized fit ``100 (1 - |y - y_sim| / |y - mean(y)|)`` (2-norms), in percent."""
    y = np.asarray(y, dtype=float)
    y_sim = np.asarray(y_sim, dtype=float)
    den = float(np.linalg.norm(y - y.mean()))
    if den == 0.0:
        return float("nan")
    return 100.0 * (1.0 - float(np.linalg.norm(y - y_sim)) / den)


def _regressors(u: np.ndarray, y: np.ndarray, na: int, nb: int, nk: int):
    """Rows k >= n0 of the ARX regression y[k] = -sum a_i y[k-i] + sum b_j u[k-nk-j+1]."""
    n0 = max(na, nk + nb - 1)
    N = y.size
    cols = [-y[n0 - i:N - i] for i in range(1, na + 1)]
    cols += [u[n0 - nk - j:N - nk - j] for j in range(nb)]
    return np.column_stack(cols), y[n0:], n0


def _lfilter(num_z, den_z, u):
    from scipy import signal

    return signal.lfilter(num_z, den_z, u)


class ArxModel:
    """Discrete ARX model ``A(q) y = B(q) u + e`` (thesis 5.1), scikit-learn style.

    Parameters
    ----------
    na, nb : int
        Orders of A (poles) and B (numerator coefficients).
    nk : int
        Input delay in samples (1: no direct feedthrough).
    method : {"oe", "iv", "ls"}
        ``"ls"``: least squares (the textbook ARX); ``"iv"``: least squares refined by
        ``iv_iterations`` instrumental-variable steps; ``"oe"``: least squares refined to
        minimize the simulation error (see the module docstring).
    center : bool
        Subtract the means of u and y before fitting (thesis 5.1).
    iv_iterations : int
        Number of IV refinements.
    strictly_proper : bool
        Constrain ``B(z = -1) = 0`` (needs ``nb >= 2``): the model has no gain at the Nyquist
        frequency, so its bilinear transform is strictly proper. A physical arm has no direct
        feedthrough from push depth to force; without the constraint the unexcited band near
        Nyquist leaves a spurious high-frequency gain in the continuous model, which can make
        a high-gain force loop unstable.

    Attributes
    ----------
    num_, den_ : ndarray
        The discrete transfer function in positive powers of z, of equal length.
    dt_ : float
    u_mean_, y_mean_ : float
    fit_percent_ : float
        Fit of the model's simulation to the (centred) training output.
    """

    def __init__(self, na: int = 3, nb: int = 3, nk: int = 1, *, method: str = "oe", center: bool = True,
                 iv_iterations: int = 4, strictly_proper: bool = True):
        self.strictly_proper = strictly_proper
        self.na = na
        self.nb = nb
        self.nk = nk
        self.method = method
        self.center = center
        self.iv_iterations = iv_iterations

    def fit(self, u, y, dt: float) -> "ArxModel":
        u = np.asarray(u, dtype=float).ravel()
        y = np.asarray(y, dtype=float).ravel()
        if u.shape != y.shape:
            raise ValueError("u and y must have the same length")
        if self.na < 1 or self.nb < 1 or self.nk < 0:
            raise ValueError("need na >= 1, nb >= 1, nk >= 0")
        if self.method not in ("oe", "iv", "ls"):
            raise ValueError(f"method must be 'oe', 'iv' or 'ls', got {self.method!r}")
        if not dt > 0:
            raise ValueError("dt must be positive")
        n_par = self.na + self.nb
        if y.size < 4 * n_par + max(self.na, self.nk + self.nb):
            raise ValueError(f"too few samples ({y.size}) for na={self.na}, nb={self.nb}")
        self.u_mean_ = float(u.mean()) if self.center else 0.0
        self.y_mean_ = float(y.mean()) if self.center else 0.0
        uc, yc = u - self.u_mean_, y - self.y_mean_
        # scale to unit variance for conditioning (the polynomials are rescaled afterwards)
        su = float(uc.std()) or 1.0
        sy = float(yc.std()) or 1.0
        un, yn = uc / su, yc / sy
        self._cons = bool(self.strictly_proper and self.nb >= 2)
        Phi, Y, n0 = self._regs(un, yn)
        theta = np.linalg.lstsq(Phi, Y, rcond=None)[0]
        if self.method == "iv":
            for _ in range(self.iv_iterations):
                num, den = self._polys(theta)
                x = _lfilter(num, den, un)
                if not np.all(np.isfinite(x)) or np.max(np.abs(x)) > 1e6 * (np.max(np.abs(yn)) + 1):
                    break  # an unstable intermediate model: keep the last estimate
                Z, _, _ = self._regs(un, x)
                try:
                    new = np.linalg.solve(Z.T @ Phi, Z.T @ Y)
                except np.linalg.LinAlgError:
                    break
                if np.any(np.abs(np.roots(self._polys(new)[1])) >= 1.0):
                    break  # IV moved a weakly excited pole outside the unit circle: keep the stable estimate
                theta = new
        elif self.method == "oe":
            theta = self._refine_oe(theta, un, yn)
        num, den = self._polys(theta)
        self.num_ = num * (sy / su)
        self.den_ = den
        self.dt_ = float(dt)
        self.theta_ = self._full(theta)
        self.fit_percent_ = fit_percent(yc, self.simulate(uc))
        return self

    def _regs(self, u, y):
        """Regressors; with the Nyquist constraint the last b is eliminated (b_L = -sum c_j b_j / c_L)."""
        Phi, Y, n0 = _regressors(u, y, self.na, self.nb, self.nk)
        if self._cons:
            L = self.na + self.nb - 1
            c = self._nyq()
            red = Phi[:, :L].copy()
            red[:, self.na:] -= np.outer(Phi[:, L], c[:-1] / c[-1])
            Phi = red
        return Phi, Y, n0

    def _nyq(self) -> np.ndarray:
        # B(q = -1) = sum_j b_j (-1)^(nk + j); the common sign (-1)^nk drops out
        return np.array([(-1.0) ** j for j in range(self.nb)])

    def _full(self, theta: np.ndarray) -> np.ndarray:
        if not getattr(self, "_cons", False) or theta.size == self.na + self.nb:
            return theta
        c = self._nyq()
        b = theta[self.na:]
        return np.r_[theta, -np.dot(c[:-1], b) / c[-1]]

    def _refine_oe(self, theta: np.ndarray, un: np.ndarray, yn: np.ndarray) -> np.ndarray:
        """Minimize ``|y - B/A u|`` from the least-squares start (Levenberg-Marquardt)."""
        from scipy import optimize

        if np.any(np.abs(np.roots(self._polys(theta)[1])) >= 1.0):
            return theta  # no stable start to refine from
        big = np.full(yn.size, 1e3)

        def resid(th):
            num, den = self._polys(th)
            if np.any(np.abs(np.roots(den)) >= 1.0):
                return big  # stay among stable models
            return _lfilter(num, den, un) - yn

        try:
            r = optimize.least_squares(resid, theta, method="lm", x_scale="jac", max_nfev=400)
        except (ValueError, np.linalg.LinAlgError):
            return theta
        if np.sum(resid(r.x) ** 2) <= np.sum(resid(theta) ** 2):
            return r.x
        return theta

    def _polys(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(num, den) in positive powers of z, padded to one length."""
        theta = self._full(np.asarray(theta, dtype=float))
        na, nb, nk = self.na, self.nb, self.nk
        n = max(na, nk + nb - 1)
        den = np.zeros(n + 1)
        den[0] = 1.0
        den[1:na + 1] = theta[:na]
        num = np.zeros(n + 1)
        num[nk:nk + nb] = theta[na:]
        return num, den

    def simulate(self, u) -> np.ndarray:
        """Simulated output for input ``u`` (same centring as the training data), from rest."""
        return _lfilter(self.num_, self.den_, np.asarray(u, dtype=float))

    @property
    def dcgain_(self) -> float:
        return float(np.sum(self.num_) / np.sum(self.den_))

    def to_continuous(self) -> tuple[np.ndarray, np.ndarray]:
        """The continuous model by the bilinear transform (thesis 5.1)."""
        return d2c_tustin(self.num_, self.den_, self.dt_)


def d2c_tustin(num_z, den_z, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Inverse of the bilinear transform: ``G(s) = G(z)`` at ``z = (1 + s dt/2) / (1 - s dt/2)``.

    The exact inverse of ``control.sample_system(G, dt, method='tustin')``. ``num_z``,
    ``den_z`` are in positive powers of z. Returns (num, den) in s, den monic, num with
    leading (numerically) zero coefficients removed.
    """
    num_z = np.atleast_1d(np.asarray(num_z, dtype=float))
    den_z = np.atleast_1d(np.asarray(den_z, dtype=float))
    n = max(num_z.size, den_z.size) - 1
    num_z = np.concatenate([np.zeros(n + 1 - num_z.size), num_z])
    den_z = np.concatenate([np.zeros(n + 1 - den_z.size), den_z])
    h = dt / 2.0
    p = np.array([h, 1.0])    # 1 + s h  (highest power first)
    m = np.array([-h, 1.0])   # 1 - s h

    def sub(c):
        # sum_i c_i z^(n-i)  ->  sum_i c_i (1 + s h)^(n-i) (1 - s h)^i
        out = np.zeros(n + 1)
        for i, ci in enumerate(c):
            term = np.array([ci])
            for _ in range(n - i):
                term = np.polymul(term, p)
            for _ in range(i):
                term = np.polymul(term, m)
            out[n + 1 - term.size:] += term
        return out

    num_s, den_s = sub(num_z), sub(den_z)
    lead = np.flatnonzero(np.abs(den_s) > 1e-12 * np.max(np.abs(den_s)))[0]
    den_s = den_s[lead:]
    num_s = num_s[max(0, np.flatnonzero(np.abs(num_s) > 1e-12 * (np.max(np.abs(num_s)) or 1))[0]):] \
        if np.any(num_s) else np.array([0.0])
    a0 = den_s[0]
    return num_s / a0, den_s / a0


def simulate_continuous(num, den, t, u) -> np.ndarray:
    """Response of the continuous model ``num/den`` to samples ``u`` at times ``t``, from rest."""
    from scipy import signal

    t = np.asarray(t, dtype=float)
    u = np.asarray(u, dtype=float)
    num = np.atleast_1d(np.asarray(num, dtype=float))
    den = np.atleast_1d(np.asarray(den, dtype=float))
    if num.size > den.size:
        raise ValueError("improper continuous model")
    A, B, C, D = signal.tf2ss(num, den)
    dt = float(np.median(np.diff(t)))
    # first-order hold (linear input between samples), as lsim with interp=True, without its Python loop
    Ad, Bd, Cd, Dd, _ = signal.cont2discrete((A, B, C, D), dt, method="foh")
    _, y, _ = signal.dlsim((Ad, Bd, Cd, Dd, dt), u)
    return np.asarray(y).ravel()


@dataclass
class OrderChoice:
    na: int
    nb: int
    score: float
    table: list


def select_order(u, y, dt: float, *, how: str = "aic", max_order: int = 4, method: str = "oe",
                 train_fraction: float = 0.7) -> OrderChoice:
    """Pick (na, nb) with nb <= na <= max_order by Akaike's criterion or a validation split.

    ``aic``: ``N log(V) + 2 (na + nb)`` with V the simulation error variance on the data.
    ``validation``: fit on the first ``train_fraction`` of the samples, score the fit (%)
    of the simulation over all of them.
    """
    u = np.asarray(u, dtype=float)
    y = np.asarray(y, dtype=float)
    rows = []
    for na in range(1, max_order + 1):
        for nb in range(1, na + 1):
            try:
                if how == "aic":
                    m = ArxModel(na, nb, method=method).fit(u, y, dt)
                    r = (y - m.y_mean_) - m.simulate(u - m.u_mean_)
                    V = float(np.mean(r**2))
                    score = y.size * math.log(V) + 2 * (na + nb) if V > 0 else -math.inf
                elif how == "validation":
                    k = int(train_fraction * y.size)
                    m = ArxModel(na, nb, method=method).fit(u[:k], y[:k], dt)
                    score = -fit_percent(y - m.y_mean_, m.simulate(u - m.u_mean_))
                else:
                    raise ValueError(f"unknown order selection {how!r}")
            except (ValueError, np.linalg.LinAlgError):
                continue
            if np.isfinite(score):
                rows.append((na, nb, score))
    if not rows:
        raise ValueError("no model order could be fitted")
    na, nb, score = min(rows, key=lambda r: r[2])
    return OrderChoice(na, nb, score, rows)
