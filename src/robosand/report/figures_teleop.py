"""Figures of an operator-loop run: the removal heatmap (Figs. 7.6-7.7) and force tracking (Fig. 7.8)."""

from __future__ import annotations

import numpy as np

from .figures import depth_heatmap
from .logfigures import plot_force_tracking


def fig_run_heatmap(run, title: str):
    """Depth the twin removed during a run, over the part (the twin's analogue of Figs. 7.6-7.7)."""
    fig, ax = depth_heatmap(run.backend.grid, run.backend.removal.depth, title, figsize=(6.8, 4.0))
    xmin, xmax, ymin, ymax = run.panel.bounds
    ax.plot(np.array([xmin, xmax, xmax, xmin, xmin]) * 1e3, np.array([ymin, ymin, ymax, ymax, ymin]) * 1e3,
            color="c", lw=0.8, label="part")
    return fig


def fig_force_tracking(rec: dict, window: float):
    """Desired and measured force of a loop's record with the measured force's moving average (Fig. 7.8)."""
    from ..runtime.analysis import moving_average

    t = rec["t"]
    return plot_force_tracking(t, rec["f_ref"], rec["f_meas"], moving_average(t, rec["f_meas"], window), window)
