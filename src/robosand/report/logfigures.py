"""Figures of a run log's analysis (``robosand analyze --out``): Fig. 7.8 and the analogue of 7.6-7.7."""

from __future__ import annotations

from . import mpl


def fig_force_tracking(res):
    """Desired and measured force with the measured force's moving average (Fig. 7.8)."""
    plt = mpl()
    fig, ax = plt.subplots(figsize=(7.0, 3.2))
    t0 = res.t[0] if res.t.size else 0.0
    ax.plot(res.t - t0, res.measured_n, lw=0.6, alpha=0.45, color="tab:gray", label="f measured (raw)")
    ax.plot(res.t - t0, res.reference_n, lw=1.4, color="tab:blue", label="f_ref desired")
    ax.plot(res.t - t0, res.smoothed_n, lw=1.4, color="tab:orange",
            label=f"f moving average ({res.summary['moving_average_window_s']:g} s)")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("normal force (N)")
    ax.set_title(f"Force tracking, RMSE {res.summary['force_tracking_rmse_n']:.3g} N")
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    return fig


def fig_rpm(res):
    """Cleaned orbit speed over the run (thesis 4.3's cleaning)."""
    plt = mpl()
    fig, ax = plt.subplots(figsize=(7.0, 2.4))
    t0 = res.t[0] if res.t.size else (res.rpm_t[0] if res.rpm_t.size else 0.0)
    ax.plot(res.rpm_t - t0, res.rpm, lw=0.9)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("orbit speed (rpm)")
    fig.tight_layout()
    return fig


def fig_run_removal(res):
    """Depth removed predicted from the logged path, force and rpm (analogue of Figs. 7.6-7.7)."""
    plt = mpl()
    g = res.grid
    w = g.extent[1] - g.extent[0]
    h = g.extent[3] - g.extent[2]
    fig, ax = plt.subplots(figsize=(7.0, max(2.4, min(7.0, 7.0 * h / max(w, 1e-9) + 0.8))))
    im = ax.imshow(res.depth * 1e6, origin="lower", extent=[e * 1e3 for e in g.extent], cmap="magma",
                   aspect="equal", interpolation="nearest")
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    r = res.summary["removal"]
    ax.set_title(f"Predicted depth removed (interior CoV {r['interior_cov']:.3g})")
    ax.grid(False)
    fig.colorbar(im, ax=ax, label="depth removed (um)", shrink=0.9)
    fig.tight_layout()
    return fig
