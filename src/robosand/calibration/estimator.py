"""Estimating Preston's constant k_p from sanding trials (thesis 4.1-4.5).

The steps of thesis 4.3, each a small pure function:

1. :func:`clean_rpm`: tachometer readings pinned at 6e7 become 0, then a rolling
   median of 7 samples removes the spikes.
2. :func:`linear_speed`: the linear speed ``v_l`` by numerically differentiating the
   logged position (central differences, ``numpy.gradient``, second order also for
   uneven sampling; one-sided at the ends). Why no smoothing: noise ``n`` on ``v_l``
   enters Eq. 3.8 only through ``v ~ E w (1 + v_l^2 / (4 E^2 w^2))``, i.e. as a bias of
   ``E[n^2] / (4 E w)``; at 100 Hz and 20 um position noise, ``n`` is ~1.4 mm/s and the
   bias ~2e-7 of ``E w`` (about 3 m/s). Differentiating the position cannot hurt W/mu,
   and a smoothing filter would only risk lag at the path's turns.
3. Eq. 3.8 for the mean abrasive speed (:func:`robosand.model.mean_velocity`) and
   Eq. 4.8, ``W/mu = integral of f v dt`` (:func:`work_over_mu`, trapezoidal over ``t_s``).
4. Eq. 4.7, ``dV = dm / rho``, and the least-squares line through the origin,
   ``dV = k_p W/mu`` (:func:`fit_through_origin`).
5. sigma: each training trial's own constant ``k_i = dV_i / (W/mu)_i``, with the
   ordinary (sample, n - 1) standard deviation formula (4.3).
6. Fits per panel, per speed and per force (Figs. 4.2-4.4), and the validation
   trials against the overall fit (Figs. 4.5-4.6): predicted ``dV = k_p W/mu``,
   ``z = (k_i - k_p) / sigma``.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

from ..units import RPM
from ..errors import InputError, require_positive

__all__ = ["clean_rpm", "linear_speed", "work_over_mu", "fit_through_origin", "TrialResult", "GroupFit",
           "ValidationResult", "KpCalibration", "GROUP_KINDS"]

GROUP_KINDS = ("panel", "velocity", "force")


def clean_rpm(rpm, window: int = 7, pinned: float = 6e7) -> np.ndarray:
    """Thesis 4.3: readings pinned at ``pinned`` rpm -> 0, then a centred rolling median of ``window``.

    The median is centred (no lag) with the edge samples repeated (``mode="nearest"``);
    ``window <= 1`` skips it.
    """
    r = np.array(rpm, dtype=float)
    r[~np.isfinite(r) | (np.abs(r - pinned) <= 1e-9 * abs(pinned))] = 0.0  # a lost reading counts as a pin
    if window > 1 and r.size:
        from scipy.ndimage import median_filter

        r = median_filter(r, size=int(window), mode="nearest")
    return r


def linear_speed(t, xyz) -> np.ndarray:
    """Linear speed ``v_l`` (m/s) from logged positions ``xyz (N, 3)`` by central differences (4.3)."""
    t = np.asarray(t, dtype=float)
    v = np.gradient(np.asarray(xyz, dtype=float), t, axis=0)
    return np.sqrt(np.sum(v * v, axis=1))


def work_over_mu(t, force, omega_m, v_l, E: float) -> float:
    """Eq. 4.8: ``W/mu = integral f v(omega_m, v_l) dt`` (J), with ``v`` from Eq. 3.8."""
    from ..model import mean_velocity

    p = np.asarray(force, dtype=float) * mean_velocity(omega_m, v_l, E)
    t = np.asarray(t, dtype=float)
    return float(np.sum(0.5 * (p[1:] + p[:-1]) * np.diff(t)))


def fit_through_origin(x, y) -> float:
    """Least-squares slope of ``y = k x`` (Eq. 4.7's line through the origin): ``sum x y / sum x^2``."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    return float(np.dot(x, y) / np.dot(x, x))


def _std(k) -> float:
    k = np.asarray(k, dtype=float)
    return float(np.std(k, ddof=1)) if k.size > 1 else float("nan")


@dataclass
class TrialResult:
    """One trial through the pipeline."""

    trial: str
    panel: str
    role: str
    work_over_mu_j: float
    volume_m3: float
    k_p: float
    force_max_lbf: float | None = None
    velocity_max_mps: float | None = None

    def to_json(self) -> dict:
        return {k: getattr(self, k) for k in ("trial", "panel", "role", "work_over_mu_j", "volume_m3", "k_p")}


@dataclass
class GroupFit:
    """The line through the origin for one group of training trials, and its sigma (Figs. 4.2-4.4)."""

    k_p: float
    sigma: float
    n: int
    trials: list[str] = field(default_factory=list)


@dataclass
class ValidationResult:
    """A validation trial against the fit (Figs. 4.5-4.6)."""

    trial: str
    measured_m3: float
    predicted_m3: float
    z: float
    k_p: float
    training_match: list[str] = field(default_factory=list)

    def to_json(self) -> dict:
        d = asdict(self)
        d["z"] = _finite_or_none(d["z"])
        return d


def _group_key(kind: str, r: TrialResult) -> str | None:
    if kind == "panel":
        return r.panel
    if kind == "velocity":
        return None if r.velocity_max_mps is None else f"{r.velocity_max_mps:g}"
    return None if r.force_max_lbf is None else f"{r.force_max_lbf:g}"


class KpCalibration:
    """Estimate k_p and sigma from sanding trials (thesis ch. 4), in scikit-learn's style.

    Parameters
    ----------
    density : float, optional
        Density of the sanded material (kg/m^3) for every trial; ``None`` uses each
        trial's manifest value (default 1.13 g/cm^3, thesis 4.2).
    rpm_median_window : int
        Rolling-median window for the rpm (thesis 4.3: 7 samples).
    pinned_rpm : float
        The pinned reading replaced by 0 (thesis 4.3: 6e7 rpm).
    clean_rpm : bool
        Apply the rpm cleaning of 4.3 (``False`` shows what it is for).
    eccentricity : float, optional
        Orbit eccentricity E (m) for Eq. 3.8; default the configuration's 3/16 in (inferred from
        Fig. 3.2; the thesis does not state E).
    names : dict, optional
        What errors call ``density``, ``rpm_median_window`` and ``eccentricity`` (a command passes
        its option or configuration key, e.g. ``{"density": "--density"}``); default the parameter.

    Attributes
    ----------
    k_p_, sigma_ : float
        The fit through the origin and the standard deviation of the training trials' own constants.
    per_trial_ : list of TrialResult
        Every trial (training and validation), in manifest order.
    groups_ : dict
        ``{"panel" | "velocity" | "force": {value: GroupFit}}`` over the training trials.
    validation_ : list of ValidationResult
    n_train_, n_validate_ : int

    Examples
    --------
    >>> from robosand.calibration import KpCalibration, load_trials       # doctest: +SKIP
    >>> cal = KpCalibration().fit(load_trials("trials"))                  # doctest: +SKIP
    >>> cal.k_p_, cal.sigma_                                              # doctest: +SKIP
    """

    def __init__(self, density: float | None = None, rpm_median_window: int = 7, pinned_rpm: float = 6e7,
                 clean_rpm: bool = True, eccentricity: float | None = None, names: dict[str, str] | None = None):
        self.density = density
        self.names = dict(names or {})  # what errors call a parameter (a command's option), e.g. --density
        self.rpm_median_window = rpm_median_window
        self.pinned_rpm = pinned_rpm
        self.clean_rpm = clean_rpm
        self.eccentricity = eccentricity

    def _check_params(self) -> float:
        if self.density is not None and not (np.isfinite(self.density) and self.density > 0):
            raise InputError(f"{self.names.get('density', 'density')}: must be positive, got {self.density!r}")
        if int(self.rpm_median_window) != self.rpm_median_window or self.rpm_median_window < 1:
            raise InputError(f"{self.names.get('rpm_median_window', 'rpm_median_window')}: must be a whole number >= 1, got {self.rpm_median_window!r}")
        if self.eccentricity is None:
            from ..config import SanderConfig

            return SanderConfig().eccentricity
        require_positive(self.names.get("eccentricity", "eccentricity"), self.eccentricity)
        return float(self.eccentricity)

    def trial_work(self, trial) -> float:
        """Eq. 4.8 for one loaded trial, with this estimator's rpm cleaning."""
        E = self._check_params()
        rpm = clean_rpm(trial.rpm, int(self.rpm_median_window), self.pinned_rpm) if self.clean_rpm else trial.rpm
        return work_over_mu(trial.t, trial.force, rpm * RPM, linear_speed(trial.t, trial.xyz), E)

    def fit(self, trials) -> "KpCalibration":
        """Fit on ``trials`` (what :func:`~robosand.calibration.load_trials` returns, or a list of trials)."""
        self._check_params()
        trials = list(trials)
        results = []
        for tr in trials:
            rho = tr.density if self.density is None else float(self.density)
            W = self.trial_work(tr)
            where = tr.path if tr.path is not None else tr.name
            if not (np.isfinite(W) and W > 0):
                raise InputError(f"{where}: column 'force_n': no work done (W/mu = {W:g} J), cannot estimate k_p")
            dV = tr.mass_removed / rho  # Eq. 4.7
            results.append(TrialResult(tr.name, tr.panel, tr.role, W, dV, dV / W, tr.force_max_lbf, tr.velocity_max))
        train = [r for r in results if r.role == "train"]
        if len(train) < 2:
            raise InputError(f"manifest: column 'role': {len(train)} training trials, need at least 2")
        x = np.array([r.work_over_mu_j for r in train])
        y = np.array([r.volume_m3 for r in train])
        self.per_trial_ = results
        self.k_p_ = fit_through_origin(x, y)
        self.sigma_ = _std([r.k_p for r in train])  # 4.3: ordinary standard deviation of the k_i
        self.n_train_ = len(train)
        self.n_validate_ = len(results) - len(train)
        self.groups_ = {}
        for kind in GROUP_KINDS:
            groups: dict[str, list[TrialResult]] = {}
            for r in train:
                key = _group_key(kind, r)
                if key is not None:
                    groups.setdefault(key, []).append(r)
            self.groups_[kind] = {
                key: GroupFit(fit_through_origin([r.work_over_mu_j for r in g], [r.volume_m3 for r in g]),
                              _std([r.k_p for r in g]), len(g), [r.trial for r in g])
                for key, g in sorted(groups.items(), key=lambda kv: _sort_key(kv[0]))}
        self.validation_ = []
        for r in results:
            if r.role != "validate":
                continue
            match = [t.trial for t in train if t.panel == r.panel
                     and (r.force_max_lbf is None or t.force_max_lbf == r.force_max_lbf)
                     and (r.velocity_max_mps is None or t.velocity_max_mps == r.velocity_max_mps)]
            z = (r.k_p - self.k_p_) / self.sigma_ if self.sigma_ > 0 else float("nan")
            self.validation_.append(ValidationResult(r.trial, r.volume_m3, self.predict(r.work_over_mu_j), z,
                                                     r.k_p, match))
        return self

    def predict(self, work_over_mu):
        """Volume removed (m^3) for normalized work ``W/mu`` (J): ``k_p W/mu`` (Eq. 4.7)."""
        out = self.k_p_ * np.asarray(work_over_mu, dtype=float)
        return out if out.ndim else float(out)

    def to_json(self) -> dict:
        """The ``robosand calibrate --json`` result (stable keys)."""
        return {
            "k_p": self.k_p_, "sigma": _finite_or_none(self.sigma_), "n_train": self.n_train_, "n_validate": self.n_validate_,
            "trials": [r.to_json() for r in self.per_trial_],
            "groups": {kind: {k: g.k_p for k, g in gs.items()} for kind, gs in self.groups_.items()},
            "validation": [v.to_json() for v in self.validation_],
        }


def _finite_or_none(x: float):
    """NaN is not JSON: an undefined value (e.g. z when sigma = 0) is ``null``."""
    return float(x) if np.isfinite(x) else None


def _sort_key(key: str):
    try:
        return (0, float(key), key)
    except ValueError:
        return (1, 0.0, key)
