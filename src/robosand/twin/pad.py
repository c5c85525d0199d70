"""The twin's pad: a force-versus-approach sweep of its compliant layer (thesis 8.1).

The arm presses the pad, square to the part, onto a flat or a curved test part in steps of
approach ``delta`` (from first touch) and logs the F/T sensor's normal force at each. The twin's
force is the Winkler pad of :mod:`robosand.contact.pad` with the twin's own modulus
(``[twin.sander] pad_stiffness``), integrated numerically over a fine lattice of the pad's disk
(W.1 summed: no closed form is used, so a fit of the closed forms is checked against it), plus the
sensor's noise; the approach carries the arm's position noise.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..config import Config

__all__ = ["PadSweep", "pad_modulus", "pad_sweep_data"]


def pad_modulus(cfg: Config) -> float:
    """The twin pad's Winkler modulus (Pa/m): ``[twin.sander] pad_stiffness``."""
    return float(getattr(cfg.twin.sander, "pad_stiffness", cfg.sander.pad_stiffness))


@dataclass
class PadSweep:
    approach: np.ndarray   # m, from first touch, as the arm measured it
    force: np.ndarray      # N, as the F/T sensor measured it
    true_force: np.ndarray  # N, noise-free


def pad_sweep_data(cfg: Config, rng: np.random.Generator, *, surface=None, points: int = 20,
                   force_max: float = 40.0, noise: float | None = None, position_noise: float = 2e-7,
                   lattice: int = 400) -> PadSweep:
    """``points`` approaches up to the one that gives ``force_max`` (N) on ``surface`` (None: flat;
    a :class:`robosand.contact.Curvature` or any surface with ``gap``, pad centred at the origin)."""
    from ..contact.mrr import disk_points
    from ..contact.pad import pressure, solve_approach

    k = pad_modulus(cfg)
    R = cfg.sander.pad_radius
    offs, A = disk_points(R, lattice)
    gap = np.zeros(A.size) if surface is None else np.asarray(surface.gap(np.zeros((1, 2)), offs), float)[0]
    gap = gap - np.min(gap[np.isfinite(gap)])  # the approach counts from first touch
    d_top = float(solve_approach(gap, A, force_max, k))
    d = np.linspace(d_top / points, d_top, points)
    f_true = pressure(np.broadcast_to(gap, (points, gap.size)), d, k) @ A
    sigma = cfg.twin.plant.ft_noise if noise is None else float(noise)
    f = f_true + sigma * rng.standard_normal(points)
    dm = d + position_noise * rng.standard_normal(points)
    return PadSweep(dm, f, f_true)
