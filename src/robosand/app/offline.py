"""Offline simulations on the twin: the thesis's stroke and the target scenarios, the laws planning with
the stack's knowledge, the twin's closed loop (or the force as commanded) and the twin's k_p removing.

Used by ``robosand simulate stroke``/``simulate target``, the report, and the contoured-part runs
(:mod:`robosand.app.contoured`).
"""

from __future__ import annotations

import numpy as np

from ..config import Config

__all__ = ["simulate_twin_stroke", "simulate_twin_target"]


def simulate_twin_stroke(cfg: Config, mode: str, know, *, ideal: bool = False, **kw):
    """The thesis's stroke on the twin: the laws plan with the stack's knowledge ``know``; the part is
    sanded with the twin's k_p, through the twin's closed loop (the stack's controller on the twin's
    plant and sander) or, with ``ideal``, with the force as commanded."""
    from ..twin.cell import twin_cell

    cell = twin_cell(cfg)
    if ideal:
        from ..scenarios import simulate_stroke

        return simulate_stroke(cfg, mode, ideal=True, k_p_plan=know.k_p, k_p_removal=cell.k_p, **kw)
    from ..closedloop import simulate_stroke

    return simulate_stroke(cfg, mode, know=know, cell=cell, **kw)


def simulate_twin_target(cfg: Config, sc, modes, know, *, ideal: bool = False, **kw):
    """The target scenarios on the twin: the laws plan with the stack's knowledge ``know`` (the map-aware
    law measures the stack's model of its loop); the run steps the twin's closed loop (the stack's
    controller on the twin's plant and sander; ``ideal``: the force as commanded) and the twin's k_p
    removes."""
    from ..closedloop import knowledge_design
    from ..depthmap.forceloop import ClosedForceLoop
    from ..depthmap.runs import run_modes
    from ..twin.cell import twin_cell

    cell = twin_cell(cfg)
    loop = None
    if not ideal:
        dt0 = float(np.median(np.diff(sc.path.t)))
        loop = ClosedForceLoop(cfg, knowledge_design(know, cfg), cell, dt0)
    return run_modes(cfg, sc, modes, ideal=ideal, loop=loop, know=know, k_p_removal=cell.k_p, **kw)
