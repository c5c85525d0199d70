"""Figures of a run log's analysis (``robosand analyze --out``): Fig. 7.8 and the analogue of 7.6-7.7."""

from __future__ import annotations

from . import mpl


def plot_force_tracking(t, reference_n, measured_n, smoothed_n, window: float, title: str | None = None):
    """Desired and measured force with the measured force's moving average (Fig. 7.8)."""
    plt = mpl()
    fig, ax = plt.subplots(figsize=(7.0, 3.2))
    t0 = t[0] if t.size else 0.0
    ax.plot(t - t0, measured_n, lw=0.6, alpha=0.45, color="tab:gray", label="f measured (raw)")
    ax.plot(t - t0, reference_n, lw=1.4, color="tab:blue", label="f_ref desired")
    ax.plot(t - t0, smoothed_n, lw=1.4, color="tab:orange", label=f"f moving average ({window:g} s)")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("normal force (N)")
    if title:
        ax.set_title(title)
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    return fig


def fig_force_tracking(res):
    """Fig. 7.8 from a run log's analysis; the spans a fault made unreliable shaded (and left out of the RMSE)."""
    rmse = res.summary["force_tracking_rmse_n"]
    fig = plot_force_tracking(res.t, res.reference_n, res.measured_n, res.smoothed_n,
                              res.summary["moving_average_window_s"],
                              "Force tracking, RMSE " + ("-" if rmse is None else f"{rmse:.3g} N") + " while sanding")
    spans = res.summary.get("excluded", {}).get("spans", [])
    if spans and res.t.size:
        ax = fig.axes[0]
        t0 = res.t[0]
        for i, sp in enumerate(spans):
            ax.axvspan(sp["t_start_s"] - t0, sp["t_end_s"] - t0, color="tab:red", alpha=0.15, lw=0,
                       label="excluded: " + ", ".join(sp["faults"]) if i == 0 else None)
        ax.legend(loc="best", fontsize=8)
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
    from .figures import depth_heatmap

    g = res.grid
    w = g.extent[1] - g.extent[0]
    h = g.extent[3] - g.extent[2]
    r = res.summary["removal"]
    fig, _ = depth_heatmap(g, res.depth, f"Predicted depth removed (interior CoV {r['interior_cov']:.3g})",
                           figsize=(7.0, max(2.4, min(7.0, 7.0 * h / max(w, 1e-9) + 0.8))))
    fig.tight_layout()
    return fig
