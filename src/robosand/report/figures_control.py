"""Figures of chapters 5 and 6: identification (Figs. 5.1-5.4, 6.9) and force control (Figs. 6.1-6.8)."""

from __future__ import annotations

import numpy as np

from . import mpl


def _thin(*arrays, n_max: int = 4000):
    """Every k-th sample so that a line plot has at most ``n_max`` points (keeps figures light)."""
    n = len(arrays[0])
    k = max(1, -(-n // n_max))
    return [np.asarray(a)[::k] for a in arrays]


def fig_5_1(t, d, force):
    """The sweep: push depth and the measured force (Fig. 5.1)."""
    plt = mpl()
    t, d, force = _thin(t, d, force)
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(7.0, 4.2), sharex=True)
    a1.plot(t, np.asarray(d) * 1e3, lw=0.6)
    a1.set_ylabel("push depth d (mm)")
    a1.set_title("Frequency sweep of the push depth")
    a2.plot(t, force, lw=0.6, color="C1")
    a2.set_ylabel("normal force (N)")
    a2.set_xlabel("time (s)")
    return fig


def fig_5_2(t, y, y_sim, fit: float):
    """Measured (centred) force and the continuous model's simulation (Fig. 5.2)."""
    plt = mpl()
    t, y, y_sim = _thin(t, y, y_sim)
    fig, ax = plt.subplots(figsize=(7.0, 3.2))
    ax.plot(t, y, lw=0.6, label="measured (centred)")
    ax.plot(t, y_sim, lw=0.8, label=f"continuous model (fit {fit:.1f} %)")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("force - mean (N)")
    ax.set_title("Identified model against the sweep")
    ax.legend(loc="upper right")
    return fig


def fig_5_3(fit):
    """Force (raw and low-passed) and rpm (measured, median-filtered, estimated) against time (Fig. 5.3)."""
    plt = mpl()
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(7.0, 4.4), sharex=True)
    k = fit.kept
    t, fr = _thin(fit.t, fit.force)
    a1.plot(t, fr, lw=0.4, color="0.6", label="measured")
    tk, ffil, rk, rfil = _thin(fit.t[k], fit.force_filtered, fit.rpm[k], fit.rpm_filtered)
    a1.plot(tk, ffil, lw=0.9, label="low-pass, 0.15 s")
    a1.set_ylabel("normal force (N)")
    a1.legend(loc="upper right")
    a2.plot(tk, np.clip(rk, 0, None), lw=0.4, color="0.6", label="measured")
    a2.plot(tk, rfil, lw=0.9, label="median, 31 samples")
    a2.plot(tk, fit.model.rpm(ffil), lw=0.9, ls="--", label="estimated from force")
    lo, hi = np.percentile(fit.rpm_filtered, [0.5, 99.5])
    a2.set_ylim(lo - 0.2 * (hi - lo), hi + 0.2 * (hi - lo))
    a2.set_ylabel("orbit speed (rpm)")
    a2.set_xlabel("time (s)")
    a2.legend(loc="upper right")
    return fig


def fig_5_4(fit):
    """Median-filtered rpm against low-passed force with the linear fit (Fig. 5.4)."""
    plt = mpl()
    fig, ax = plt.subplots(figsize=(5.6, 3.8))
    ff, rf = _thin(fit.force_filtered, fit.rpm_filtered)
    ax.plot(ff, rf, ".", ms=1.5, alpha=0.5, label="filtered data")
    f = np.linspace(fit.force_filtered.min(), fit.force_filtered.max(), 50)
    m = fit.model
    ax.plot(f, m.rpm(f), "C3", label=f"rpm = {m.intercept_rpm:.0f} {m.slope_rpm_per_n:+.2f} f  (R² {fit.r2:.3f})")
    ax.set_xlabel("low-passed normal force (N)")
    ax.set_ylabel("median-filtered orbit speed (rpm)")
    ax.legend()
    return fig


def fig_6_9(force, ax_, ay_, fit):
    """Normalization angle offsets against force with their lines (Fig. 6.9)."""
    plt = mpl()
    fig, ax = plt.subplots(figsize=(5.6, 3.8))
    f = np.linspace(np.min(force), np.max(force), 50)
    ox, oy = fit.offsets(f)
    ax.plot(force, np.degrees(ax_), "o", ms=4, label="about x")
    ax.plot(f, np.degrees(ox), "C0-", lw=1, label=f"fit, R² {fit.r2_x:.3f}")
    ax.plot(force, np.degrees(ay_), "s", ms=4, color="C1", label="about y")
    ax.plot(f, np.degrees(oy), "C1-", lw=1, label=f"fit, R² {fit.r2_y:.3f}")
    ax.set_xlabel("applied normal force (N)")
    ax.set_ylabel("angle offset (deg)")
    ax.legend()
    return fig


def _step(ax, t, y, label, **kw):
    ax.plot(t, y, label=label, **kw)


def fig_6_1(design):
    """Step response with feed-forward only (Fig. 6.1)."""
    from ..control.design import step_response

    plt = mpl()
    num, den = design.plant["num"], design.plant["den"]
    t, y = step_response(np.polymul([design.k_ff], num), den)
    fig, ax = plt.subplots(figsize=(6.0, 3.4))
    ax.plot(t, y, label="feed-forward only")
    ax.axhline(1.0, color="0.5", lw=0.8, ls=":")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("force / reference")
    ax.set_title(f"Feed-forward only: settles in {design.ff_settling_time_s:.2f} s")
    ax.legend(loc="lower right")
    return fig


def fig_6_3(design, k_max_normalized: float = 60.0):
    """Theoretical closed-loop settling time against K_P (Fig. 6.3)."""
    from ..control.design import settling_curve

    plt = mpl()
    num, den = design.plant["num"], design.plant["den"]
    g = np.linspace(0.5, k_max_normalized, 400)
    ts = settling_curve(num, den, g * design.k_ff, design.band)
    fig, ax = plt.subplots(figsize=(6.0, 3.4))
    ax.plot(g, ts)
    ax.axvline(design.k_p_gain_normalized, color="C3", ls="--", lw=0.8, label=f"K_P = {design.k_p_gain_normalized:.1f} K_ff")
    ax.set_yscale("log")
    ax.set_xlabel("proportional gain K_P / K_ff")
    ax.set_ylabel("theoretical settling time (s)")
    ax.legend()
    return fig


def fig_6_4(design):
    """Step response with feed-forward and proportional gains (Fig. 6.4)."""
    from ..control.design import closed_loop, step_response

    plt = mpl()
    num, den = design.plant["num"], design.plant["den"]
    t, y = step_response(*closed_loop(num, den, design.k_ff, design.k_p_gain, 0.0), t_end=1.0)
    fig, ax = plt.subplots(figsize=(6.0, 3.4))
    ax.plot(t, y, label=f"FF + P (K_P = {design.k_p_gain_normalized:.1f} K_ff)")
    for b in (1 - design.band, 1 + design.band):
        ax.axhline(b, color="0.6", lw=0.6, ls=":")
    ax.axvline(design.p_settling_time_s, color="C3", lw=0.8, ls="--",
               label=f"settles at {design.p_settling_time_s:.3f} s")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("force / reference")
    ax.legend(loc="lower right")
    return fig


def fig_6_5(design, scales=None, t_end: float = 3.0):
    """Step responses of the full controller on scaled plants (Fig. 6.5)."""
    from ..control.design import closed_loop, step_response

    plt = mpl()
    num, den = design.plant["num"], design.plant["den"]
    scales = [r["scale"] for r in design.robustness] if scales is None else scales
    fig, ax = plt.subplots(figsize=(6.4, 3.6))
    for a in scales:
        t, y = step_response(*closed_loop(num, den, design.k_ff, design.k_p_gain, design.k_i_gain, a), t_end=t_end)
        ax.plot(t, y, label=f"{a:g} x G")
    for b in (1 - design.band, 1 + design.band):
        ax.axhline(b, color="0.6", lw=0.6, ls=":")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("force / reference")
    ax.set_title(f"FF + PI, K_P = {design.k_p_gain_normalized:.1f} K_ff, K_I = {design.k_i_gain_normalized:.1f} K_ff /s")
    ax.legend(loc="lower right", ncol=2)
    return fig


def fig_6_7(res, x):
    """Position, speed, commanded and controlled force, orbit speed against time (Fig. 6.7)."""
    plt = mpl()
    fig, axs = plt.subplots(4, 1, figsize=(7.0, 6.4), sharex=True)
    t, x, v_l, f_ref, force, omega = _thin(res.t, x, res.v_l, res.f_ref, res.force, res.omega_m)
    axs[0].plot(t, np.asarray(x) * 1e3)
    axs[0].set_ylabel("x (mm)")
    axs[1].plot(t, v_l)
    axs[1].set_ylabel("v_l (m/s)")
    axs[2].plot(t, f_ref, label="commanded f_ref")
    axs[2].plot(t, force, lw=0.8, label="controlled f")
    axs[2].set_ylabel("force (N)")
    axs[2].legend(loc="upper right", fontsize=7)
    axs[3].plot(t, omega)
    axs[3].set_ylabel("omega_m (rad/s)")
    axs[3].set_xlabel("time (s)")
    return fig


def fig_6_8(res, cfg):
    """Desired and simulated depth per pass (Fig. 6.8)."""
    plt = mpl()
    t, h = _thin(res.t, res.depth_per_pass(cfg))
    fig, ax = plt.subplots(figsize=(7.0, 3.2))
    ax.plot(t, h * 1e6, lw=0.8, label="simulated")
    ax.axhline(res.depth_ref * 1e6, color="C3", ls="--", lw=0.9, label="desired")
    ax.set_ylim(0, 3 * res.depth_ref * 1e6)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("depth per pass (um)")
    ax.legend(loc="upper right")
    return fig
