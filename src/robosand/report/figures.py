"""Core figures: Fig. 3.2 (simplified velocity error) and Figs. 7.1-7.5 (stroke removal maps)."""

from __future__ import annotations

import numpy as np

from . import mpl


def fig_3_2(E: float, omega_range=(400.0, 700.0), vl_max: float = 0.18, n: int = 121):
    """Percent error of Eq. 3.17 against Eq. 3.8 over orbit speed and linear speed (Fig. 3.2)."""
    from ..model import simple_velocity_error

    plt = mpl()
    w = np.linspace(*omega_range, n)
    v = np.linspace(0.0, vl_max, n)
    W, V = np.meshgrid(w, v)
    err = 100.0 * simple_velocity_error(W, V, E)
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    cs = ax.contourf(V, W, err, levels=20, cmap="viridis")
    c2 = ax.contour(V, W, err, levels=[0.05, 0.1, 0.2], colors="w", linewidths=0.8)
    ax.clabel(c2, fmt="%.2f %%", fontsize=8)
    ax.axhline(600.0, color="r", lw=0.8, ls="--")
    ax.set_xlabel("linear velocity $v_l$ (m/s)")
    ax.set_ylabel(r"orbit speed $\omega_m$ (rad/s)")
    ax.set_title("Error of Eq. 3.17 vs Eq. 3.8 (%)")
    fig.colorbar(cs, ax=ax, label="error (%)")
    return fig


def depth_heatmap(grid, depth, title: str, figsize=(7.0, 2.6)):
    """A depth-removed map (um) on its grid: the one heatmap of Figs. 7.1-7.2, 7.4-7.7."""
    plt = mpl()
    fig, ax = plt.subplots(figsize=figsize)
    im = ax.imshow(depth * 1e6, origin="lower", extent=[e * 1e3 for e in grid.extent], cmap="magma",
                   aspect="equal", interpolation="nearest")
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.set_title(title)
    ax.grid(False)
    fig.colorbar(im, ax=ax, label="depth removed (um)", shrink=0.9)
    return fig, ax


def fig_removal_heatmap(result, title: str):
    """Heatmap of depth removed (um) over the swept band (Figs. 7.1, 7.2, 7.4, 7.5)."""
    return depth_heatmap(result.grid, result.depth, title)[0]


def fig_centerlines(results: dict, title: str = "Normalized depth on y = 0"):
    """Depth on the centreline, each normalized by its interior mean (Fig. 7.3)."""
    plt = mpl()
    fig, ax = plt.subplots(figsize=(7.0, 3.2))
    for label, r in results.items():
        x, d = r.centerline()
        mean = r.metrics["mean_depth_m"]
        ax.plot(x * 1e3, d / mean if mean > 0 else d, label=label)
    any_r = next(iter(results.values()))
    A, R = any_r.path.amplitude, any_r.extra.get("R")
    if R is not None:
        for s in (-1, 1):
            ax.axvline(s * (A - R) * 1e3, color="0.6", ls=":", lw=0.8)
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("depth / interior mean")
    ax.set_title(title)
    ax.legend()
    return fig
