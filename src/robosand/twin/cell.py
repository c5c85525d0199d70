"""The twin's force dynamics as a :class:`~robosand.closedloop.CellModel`: its true plant (5.1),
its sander's true rpm curve (5.2), its Bondo's mean k_p (4.4) and its F/T sensor's noise.

What the simulations (``simulate stroke``, ``simulate target`` without ``--ideal``) close the
stack's controller on, and remove material with: the stack plans with its own knowledge.
"""

from __future__ import annotations

from ..closedloop import CellModel
from ..config import Config
from .plant import SeaPlant
from .sander import SanderTwin


def twin_cell(cfg: Config) -> CellModel:
    """The twin's truth as a simulated cell."""
    import numpy as np

    sp = SeaPlant(cfg)
    rpm = SanderTwin(cfg, np.random.default_rng(0))  # its true rpm curve (5.2), not the stack's line
    return CellModel(tuple(float(x) for x in sp.num), tuple(float(x) for x in sp.den), rpm, cfg.twin.material.k_p,
                     cfg.twin.plant.ft_noise)


def twin_design(cfg: Config):
    """The FF + PI design (6.1) on the twin's true plant: what a perfect identification would give
    (for comparisons and tests; the stack designs on what it identified)."""
    from ..control.design import design_controller

    sp, c = SeaPlant(cfg), cfg.controller
    return design_controller(sp.num, sp.den, settling=c.settling_target, band=c.settling_band, scales=tuple(c.scales))


def twin_force_loop(cfg: Config, dt: float = 0.01, seed: int = 0, rate_feedforward: bool = True):
    """The twin's closed force loop with the controller designed on its true plant (:func:`twin_design`)."""
    from ..depthmap.forceloop import ClosedForceLoop

    return ClosedForceLoop(cfg, twin_design(cfg), twin_cell(cfg), dt, seed, rate_feedforward)
