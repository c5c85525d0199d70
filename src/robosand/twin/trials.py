"""The twin's k_p trials: the 32 sanding tests of thesis App. A, as a real cell would log them.

For every trial of App. A (in its order) the twin makes what the thesis's cell
recorded (4.2): position, orbit speed and normal force every 0.01 s, and the
panel's mass before and after sanding. The physics is the thesis's own:

* path and force: the operator of :mod:`robosand.twin.operator` (a pseudo-random
  path at up to the trial's maximum speed, a trigger-like force up to its
  maximum force);
* orbit speed: :class:`robosand.twin.sander.SanderTwin` (falling with force;
  tachometer noise, spikes and start-up readings pinned at 6e7, which 4.3 cleans);
* normal force as an F/T sensor reads it (Gaussian noise);
* material removed: each trial's own constant ``k_p`` (drawn around the mean with
  the given sigma, as 4.3 treats each trial's constant as a sample) times the true
  work ``W/mu = sum f v dt`` (Eq. 4.8) with the true force, the true orbit speed and
  the true path speed through Eq. 3.8 (:func:`robosand.model.mean_velocity`);
  masses from ``dm = rho dV`` (Eq. 4.7), rounded to the scale's resolution.

The twin's truth (each trial's ``k_p`` and true ``W/mu``) goes to ``truth.json``
beside the manifest, so that tests can compare the calibration with it.

Panels (App. A: "flat", "moose nose", "sidewall") are the twin's panels of
:mod:`robosand.twin.panels`, the same geometry the LIDAR scan and the operator loop use.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..config import LBF, Config
from ..errors import InputError
from .operator import operator_paths, trigger_profiles
from .panels import get_panel

__all__ = ["APPENDIX_A", "PANELS", "TrialSpec", "appendix_a", "panel_height", "panel_gradient",
           "generate_trials", "write_trials", "TwinTrials"]

PANELS = ("flat", "moose-nose", "sidewall")

# Thesis App. A, in its order: (panel, max force in lbf, max speed in m/s).
APPENDIX_A: tuple[tuple[str, float, float], ...] = (
    ("flat", 6.0, 0.09), ("moose-nose", 4.5, 0.135), ("sidewall", 3.0, 0.09), ("flat", 3.0, 0.09),
    ("moose-nose", 3.0, 0.18), ("sidewall", 4.5, 0.18), ("flat", 4.5, 0.135), ("moose-nose", 6.0, 0.135),
    ("sidewall", 4.5, 0.135), ("flat", 4.5, 0.18), ("moose-nose", 3.0, 0.18), ("sidewall", 3.0, 0.09),
    ("flat", 4.5, 0.135), ("moose-nose", 3.0, 0.09), ("sidewall", 4.5, 0.09), ("flat", 6.0, 0.135),
    ("moose-nose", 4.5, 0.18), ("sidewall", 3.0, 0.18), ("flat", 3.0, 0.135), ("moose-nose", 6.0, 0.09),
    ("sidewall", 6.0, 0.18), ("flat", 3.0, 0.18), ("moose-nose", 6.0, 0.18), ("sidewall", 6.0, 0.09),
    ("flat", 4.5, 0.09), ("moose-nose", 4.5, 0.09), ("sidewall", 6.0, 0.18), ("flat", 6.0, 0.18),
    ("moose-nose", 3.0, 0.135), ("sidewall", 3.0, 0.135), ("moose-nose", 6.0, 0.09), ("sidewall", 6.0, 0.135),
)


@dataclass(frozen=True)
class TrialSpec:
    """One trial of App. A: its number (1-based), name, panel, maxima and role."""

    number: int
    name: str
    panel: str
    force_max_lbf: float
    velocity_max_mps: float
    role: str  # "train" or "validate"
    repeats: str | None = None  # for a validation trial: the training trial with the same parameters


def appendix_a(order=APPENDIX_A) -> list[TrialSpec]:
    """The trials of App. A with their roles, derived from the list itself.

    A trial whose (panel, force, speed) already appeared earlier in the list is a
    validation repeat (4.5: "tests run with the same parameters"); every other trial
    is a training trial. For the thesis's list this gives trials 11, 12, 13, 27 and 31
    as the five validation tests (two per curved panel, one for the flat one, as
    ch. 4 says), and the other 27 cover the 3 x 3 x 3 design once.
    """
    seen: dict[tuple, str] = {}
    out = []
    for i, (panel, f, v) in enumerate(order, start=1):
        name = f"T{i:02d}"
        key = (panel, float(f), float(v))
        if key in seen:
            out.append(TrialSpec(i, name, panel, float(f), float(v), "validate", seen[key]))
        else:
            seen[key] = name
            out.append(TrialSpec(i, name, panel, float(f), float(v), "train"))
    return out


def panel_height(panel: str, x, y, cfg: Config | None = None) -> np.ndarray:
    """Height ``z`` (m) of a panel's top surface at plan point ``(x, y)``: :mod:`robosand.twin.panels`."""
    return get_panel(panel).surface(x, y)[0]


def panel_gradient(panel: str, x, y, cfg: Config | None = None) -> np.ndarray:
    """Slope ``(dz/dx, dz/dy)`` of the panel's top surface, shape ``x.shape + (2,)``."""
    _, hx, hy = get_panel(panel).surface(x, y)
    return np.stack(np.broadcast_arrays(hx, hy), axis=-1)


@dataclass
class TwinTrials:
    """Generated trials: the logs, the manifest rows and the twin's truth."""

    specs: list[TrialSpec]
    t: np.ndarray                      # (N,) s
    xyz: np.ndarray                    # (B, N, 3) logged position, m
    rpm: np.ndarray                    # (B, N) logged tachometer, rpm
    force: np.ndarray                  # (B, N) logged normal force, N
    mass_before_g: np.ndarray          # (B,)
    mass_after_g: np.ndarray           # (B,)
    density: float                     # kg/m^3
    truth: dict = field(default_factory=dict)
    elapsed_s: float = 0.0


def generate_trials(cfg: Config, *, k_p: float | None = None, sigma: float | None = None, seed: int = 0,
                    duration: float | None = None, order=APPENDIX_A,
                    names: dict[str, str] | None = None) -> TwinTrials:
    """Simulate the trials of App. A (module docstring); nothing is written.

    Parameters
    ----------
    cfg : Config
    k_p, sigma : float, optional
        Mean and standard deviation of the trials' own constants (m s^2/kg); default the
        twin's truth ``[twin.material]`` (by default the thesis's 1.362e-9 and 2.263e-10, 4.4).
    seed : int
    duration : float, optional
        Length of each trial (s); default ``cfg.trials.duration``.
    names : dict, optional
        What an error calls ``k_p``, ``sigma`` and ``duration`` (a command passes its option names,
        e.g. ``{"k_p": "--k-p"}``); default the parameter's name.
    """
    from .sander import SanderTwin
    from ..model import mean_velocity

    t0 = time.perf_counter()
    k_p = cfg.twin.material.k_p if k_p is None else float(k_p)
    sigma = cfg.twin.material.k_p_sigma if sigma is None else float(sigma)
    duration = cfg.trials.duration if duration is None else float(duration)
    label = {"k_p": "k_p", "sigma": "sigma", "duration": "duration", **(names or {})}
    if not (np.isfinite(k_p) and k_p > 0):
        raise InputError(f"{label['k_p']}: must be a positive number, got {k_p!r}")
    if not (np.isfinite(sigma) and sigma >= 0):
        raise InputError(f"{label['sigma']}: must not be negative, got {sigma!r}")
    tt = cfg.twin.trials
    dt = 1.0 / cfg.motion.log_rate
    n = int(round(duration / dt))
    if n < 50 or duration < 4 * tt.lead_in:
        raise InputError(f"{label['duration']}: {duration:g} s is too short (at least {max(50 * dt, 4 * tt.lead_in):g} s)")
    specs = appendix_a(order)
    B = len(specs)
    rng = np.random.default_rng(seed)
    R, E = cfg.sander.pad_radius, cfg.sander.eccentricity
    geoms = {name: get_panel(name) for name in {sp.panel for sp in specs}}
    # the whole pad stays on the panel: the centre keeps R from every edge
    half = np.array([[geoms[sp.panel].half_length - R, geoms[sp.panel].half_width - R] for sp in specs])
    if np.any(half <= 0):
        raise InputError("twin trials: a panel is smaller than the pad")
    panels = [s.panel for s in specs]
    v_max = np.array([s.velocity_max_mps for s in specs])
    f_max = np.array([s.force_max_lbf for s in specs]) * LBF
    masks = {name: np.array([p == name for p in panels]) for name in geoms}

    def gradient(xy):  # the panels' slopes for the whole batch at once (called every step)
        g = np.zeros_like(xy)
        for name, m in masks.items():
            _, hx, hy = geoms[name].surface(xy[m, 0], xy[m, 1])
            g[m, 0], g[m, 1] = hx, hy
        return g

    xy, vxy = operator_paths(n, dt, v_max, cfg.motion.max_acceleration, half, rng,
                             speed_min_fraction=tt.speed_min_fraction, gradient=gradient)
    u = trigger_profiles(B, n, dt, rng, lead_in=tt.lead_in, time_constant=tt.trigger_time_constant,
                         min_fraction=tt.trigger_min_fraction, hold_min=tt.trigger_hold_min,
                         hold_max=tt.trigger_hold_max)
    f_true = f_max[:, None] * u
    sander = SanderTwin(cfg, rng)
    xyz = np.empty((B, n, 3))
    rpm = np.empty((B, n))
    work = np.empty(B)
    for b, spec in enumerate(specs):
        x, y = xy[b, :, 0], xy[b, :, 1]
        g = panel_gradient(spec.panel, x, y, cfg)
        vz = g[:, 0] * vxy[b, :, 0] + g[:, 1] * vxy[b, :, 1]
        v_l = np.sqrt(vxy[b, :, 0] ** 2 + vxy[b, :, 1] ** 2 + vz**2)  # speed along the surface
        omega = sander.true_omega(f_true[b])
        # Eq. 4.8 with the twin's true force, orbit speed and path speed (Eq. 3.8).
        work[b] = float(np.sum(f_true[b] * mean_velocity(omega, v_l, E)) * dt)
        xyz[b, :, 0], xyz[b, :, 1] = x, y
        xyz[b, :, 2] = panel_height(spec.panel, x, y, cfg)
        rpm[b] = sander.measure_rpm(f_true[b])
    xyz += tt.position_noise * rng.standard_normal(xyz.shape)
    force = f_true + tt.ft_noise * rng.standard_normal(f_true.shape)
    k_trial = k_p + sigma * rng.standard_normal(B)
    while np.any(k_trial <= 0):  # a removal constant is positive; redraw the (rare) non-physical ones
        bad = k_trial <= 0
        k_trial[bad] = k_p + sigma * rng.standard_normal(int(bad.sum()))
    rho = cfg.material.density
    volume = k_trial * work  # Eq. 4.7: dV = k_p W/mu
    res = tt.scale_resolution
    m0 = tt.panel_mass * rng.uniform(0.9, 1.1, B)
    m_before = np.round(m0 / res) * res
    m_after = np.round((m0 - rho * volume) / res) * res
    truth = {
        "k_p": k_p, "sigma": sigma, "seed": int(seed), "duration_s": n * dt, "density_kg_m3": rho,
        "trials": [{"trial": s.name, "number": s.number, "panel": s.panel, "role": s.role, "repeats": s.repeats,
                    "k_p": float(k_trial[b]), "work_over_mu_j": float(work[b]), "volume_m3": float(volume[b]),
                    "mass_removed_kg": float(rho * volume[b])}
                   for b, s in enumerate(specs)],
    }
    return TwinTrials(specs, np.arange(n) * dt, xyz, rpm, force, m_before * 1e3, m_after * 1e3, rho, truth,
                      time.perf_counter() - t0)


def _csv_block(cols: list[np.ndarray], fmts: list[str]) -> str:
    """Rows of a numeric CSV with one C-level format call (np.savetxt formats row by row in Python)."""
    n = cols[0].shape[0]
    row = ",".join(fmts) + "\n"
    flat = np.column_stack(cols).ravel().tolist()
    return (row * n) % tuple(flat)


def write_trials(tw: TwinTrials, out: str | Path) -> list[Path]:
    """Write ``manifest.csv``, one ``<trial>.csv`` per trial and ``truth.json`` into ``out``."""
    from ..io import atomic_write_text, ensure_out_dir, write_json

    out = ensure_out_dir(out, "OUT")
    files = []
    header = "t_s,x_m,y_m,z_m,rpm,force_n\n"
    for b, s in enumerate(tw.specs):
        body = _csv_block([tw.t, tw.xyz[b, :, 0], tw.xyz[b, :, 1], tw.xyz[b, :, 2], tw.rpm[b], tw.force[b]],
                          ["%.2f", "%.7f", "%.7f", "%.7f", "%.2f", "%.4f"])
        files.append(atomic_write_text(out / f"{s.name}.csv", header + body))
    rows = ["trial,panel,role,mass_before_g,mass_after_g,density_g_cm3,force_max_lbf,velocity_max_mps"]
    for b, s in enumerate(tw.specs):
        rows.append(f"{s.name},{s.panel},{s.role},{tw.mass_before_g[b]:.2f},{tw.mass_after_g[b]:.2f},"
                    f"{tw.density / 1e3:g},{s.force_max_lbf:g},{s.velocity_max_mps:g}")
    # The manifest last: a folder with a manifest is a complete one.
    files.append(write_json(out / "truth.json", tw.truth))
    files.append(atomic_write_text(out / "manifest.csv", "\n".join(rows) + "\n"))
    return files

