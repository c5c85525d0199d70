"""Figures of an operator-loop run: the removal heatmap (Figs. 7.6-7.7) and force tracking (Fig. 7.8)."""

from __future__ import annotations

import numpy as np

from . import mpl


def fig_run_heatmap(run, title: str):
    """Depth the twin removed during a run, over the part (the twin's analogue of Figs. 7.6-7.7)."""
    plt = mpl()
    g = run.backend.grid
    d = run.backend.removal.depth
    fig, ax = plt.subplots(figsize=(6.8, 4.0))
    im = ax.imshow(d * 1e6, origin="lower", extent=[e * 1e3 for e in g.extent], cmap="magma", aspect="equal",
                   interpolation="nearest")
    xmin, xmax, ymin, ymax = run.panel.bounds
    ax.plot(np.array([xmin, xmax, xmax, xmin, xmin]) * 1e3, np.array([ymin, ymin, ymax, ymax, ymin]) * 1e3,
            color="c", lw=0.8, label="part")
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.set_title(title)
    ax.grid(False)
    fig.colorbar(im, ax=ax, label="depth removed (um)", shrink=0.85)
    return fig


def fig_force_tracking(rec: dict, window: float):
    """Desired and measured force with the measured force's moving average (Fig. 7.8)."""
    from ..runtime.analysis import moving_average

    plt = mpl()
    t = rec["t"]
    fig, ax = plt.subplots(figsize=(7.0, 3.2))
    ax.plot(t, rec["f_meas"], color="0.75", lw=0.6, label="measured f")
    ax.plot(t, moving_average(t, rec["f_meas"], window), color="C0", lw=1.2, label=f"measured, {window:g} s moving average")
    ax.plot(t, rec["f_ref"], color="C3", lw=1.0, ls="--", label="desired f_ref")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("normal force (N)")
    ax.legend(loc="upper right", fontsize=8)
    return fig
