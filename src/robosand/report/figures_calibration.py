"""Figures of thesis ch. 4: volume removed against normalized work (Figs. 4.1-4.5) and the PDF of k_p (4.6).

Each function takes a fitted :class:`robosand.calibration.KpCalibration`.
"""

from __future__ import annotations

import numpy as np

from . import mpl

__all__ = ["fig_4_1", "fig_4_groups", "fig_4_5", "fig_4_6", "calibration_figures", "CAPTIONS"]

_CM3 = 1e6  # m^3 -> cm^3
_KIND = {"panel": ("Fig. 4.2", "panel geometry"), "velocity": ("Fig. 4.3", "maximum speed (m/s)"),
         "force": ("Fig. 4.4", "maximum force (lbf)")}

CAPTIONS = {
    "fig_4_1": ("Measured volume removed against normalized work W/mu (Eq. 4.8) for the training trials, with the "
                "fit through the origin (Eq. 4.7) and a shaded one-sigma band.", "reproduces thesis Fig. 4.1, section 4.4"),
    "fig_4_2": ("The training trials coloured by panel, each panel with its own fit and one-sigma band, beside the "
                "overall fit (black).", "reproduces thesis Fig. 4.2, section 4.4"),
    "fig_4_3": ("The training trials coloured by maximum speed, each speed with its own fit and one-sigma band, "
                "beside the overall fit.", "reproduces thesis Fig. 4.3, section 4.4"),
    "fig_4_4": ("The training trials coloured by maximum force, each force with its own fit and one-sigma band, "
                "beside the overall fit.", "reproduces thesis Fig. 4.4, section 4.4"),
    "fig_4_5": ("The validation trials (stars) beside the training trials run with the same parameters (circles, "
                "same colour), with the overall fit and one-sigma band.", "reproduces thesis Fig. 4.5, section 4.5"),
    "fig_4_6": ("Normal PDF of k_p (mean and sigma of the fit) with each validation trial's own constant (stars) "
                "and its training twin's (circles).", "reproduces thesis Fig. 4.6, section 4.5"),
}


def _train(cal):
    return [r for r in cal.per_trial_ if r.role == "train"]


def _xmax(cal) -> float:
    return 1.08 * max(r.work_over_mu_j for r in cal.per_trial_)


def _band(ax, k, s, xmax, color, label=None, alpha=0.15, lw=1.2):
    x = np.array([0.0, xmax])
    ax.plot(x, k * x * _CM3, color=color, lw=lw, label=label)
    if np.isfinite(s):
        ax.fill_between(x, (k - s) * x * _CM3, (k + s) * x * _CM3, color=color, alpha=alpha, lw=0)


def _axes(ax, title):
    ax.set_xlabel("normalized work W/mu (J)")
    ax.set_ylabel("volume removed (cm$^3$)")
    ax.set_xlim(left=0)
    ax.set_ylim(bottom=0)
    ax.set_title(title)


def fig_4_1(cal):
    """Fig. 4.1: training data, fit through the origin and one-sigma band."""
    plt = mpl()
    fig, ax = plt.subplots(figsize=(6.0, 4.0))
    tr = _train(cal)
    _band(ax, cal.k_p_, cal.sigma_, _xmax(cal), "C0",
          f"fit: k_p = {cal.k_p_:.4g}, sigma = {cal.sigma_:.3g}")
    ax.plot([r.work_over_mu_j for r in tr], [r.volume_m3 * _CM3 for r in tr], "o", color="k", ms=4,
            label=f"training trials ({len(tr)})")
    _axes(ax, "Volume removed vs normalized work (training)")
    ax.legend(loc="upper left")
    return fig


def fig_4_groups(cal, kind: str):
    """Figs. 4.2-4.4: training data by panel, speed or force, each group with its fit and band."""
    plt = mpl()
    fig, ax = plt.subplots(figsize=(6.0, 4.0))
    xmax = _xmax(cal)
    by = {r.trial: r for r in cal.per_trial_}
    for i, (key, g) in enumerate(cal.groups_.get(kind, {}).items()):
        c = f"C{i}"
        _band(ax, g.k_p, g.sigma, xmax, c, f"{key}: {g.k_p:.4g}", alpha=0.12)
        ax.plot([by[t].work_over_mu_j for t in g.trials], [by[t].volume_m3 * _CM3 for t in g.trials], "o",
                color=c, ms=4)
    ax.plot([0, xmax], [0, cal.k_p_ * xmax * _CM3], color="k", lw=1.6, ls="--", label=f"overall: {cal.k_p_:.4g}")
    fig_no, what = _KIND[kind]
    _axes(ax, f"By {what}")
    ax.legend(loc="upper left", title=what)
    return fig


def _pairs(cal):
    by = {r.trial: r for r in cal.per_trial_}
    return [(by[v.trial], [by[t] for t in v.training_match]) for v in cal.validation_]


def fig_4_5(cal):
    """Fig. 4.5: validation trials and their same-parameter training trials against the overall fit."""
    plt = mpl()
    fig, ax = plt.subplots(figsize=(6.0, 4.0))
    _band(ax, cal.k_p_, cal.sigma_, _xmax(cal), "0.3", "overall fit", alpha=0.15)
    for i, (v, match) in enumerate(_pairs(cal)):
        c = f"C{i}"
        ax.plot([v.work_over_mu_j], [v.volume_m3 * _CM3], "*", color=c, ms=11, label=f"{v.trial} ({v.panel})")
        ax.plot([m.work_over_mu_j for m in match], [m.volume_m3 * _CM3 for m in match], "o", color=c, ms=6,
                mfc="none", mew=1.5)
    _axes(ax, "Validation (stars) and same-parameter training (circles)")
    ax.legend(loc="upper left", fontsize=8)
    return fig


def fig_4_6(cal):
    """Fig. 4.6: the normal PDF of k_p with the validation constants and their training twins."""
    plt = mpl()
    fig, ax = plt.subplots(figsize=(6.0, 4.0))
    k, s = cal.k_p_, cal.sigma_
    ks = [r.k_p for r in cal.per_trial_]
    lo, hi = min(min(ks), k - 3.5 * s), max(max(ks), k + 3.5 * s)
    x = np.linspace(lo, hi, 400)
    pdf = lambda q: np.exp(-0.5 * ((np.asarray(q) - k) / s) ** 2) / (s * np.sqrt(2 * np.pi))  # noqa: E731
    ax.plot(x, pdf(x), color="k", lw=1.2, label=f"normal PDF, k_p = {k:.4g}, sigma = {s:.3g}")
    ax.axvspan(k - s, k + s, color="0.5", alpha=0.12, lw=0)
    for i, (v, match) in enumerate(_pairs(cal)):
        c = f"C{i}"
        ax.plot([v.k_p], [pdf(v.k_p)], "*", color=c, ms=11, label=v.trial)
        ax.plot([m.k_p for m in match], pdf([m.k_p for m in match]), "o", color=c, ms=6, mfc="none", mew=1.5)
    ax.set_xlabel("k_p (m s$^2$/kg)")
    ax.set_ylabel("probability density")
    ax.set_title("PDF of k_p with the validation trials")
    ax.set_ylim(0, 1.35 * pdf(k))
    ax.legend(loc="upper left", fontsize=7, ncol=2)
    return fig


def calibration_figures(cal) -> list[tuple[str, object]]:
    """All six figures of ch. 4 as ``(name, figure)`` (names ``fig_4_1`` ... ``fig_4_6``)."""
    figs = [("fig_4_1", fig_4_1(cal))]
    figs += [(f"fig_4_{i}", fig_4_groups(cal, kind)) for i, kind in zip((2, 3, 4), ("panel", "velocity", "force"))]
    figs += [("fig_4_5", fig_4_5(cal)), ("fig_4_6", fig_4_6(cal))]
    return figs
