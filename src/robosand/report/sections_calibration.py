"""Report section for thesis ch. 4: k_p from the twin's sanding trials (Figs. 4.1-4.6)."""

from __future__ import annotations

from . import Section


def section_calibration(ctx) -> Section:
    """Generate the App. A trials on the twin, calibrate them, and compare with the thesis (ch. 4).

    Puts the estimate in ``ctx.cache["k_p"]`` (and ``ctx.cache["k_p_sigma"]``) for later sections.
    """
    import json

    from ..calibration import KpCalibration, fit_through_origin, load_trials
    from ..twin.trials import generate_trials, write_trials
    from .figures_calibration import CAPTIONS, calibration_figures

    cfg = ctx.cfg
    duration = 15.0 if ctx.quick else cfg.trials.duration
    folder = ctx.data_dir / "trials"
    tw = generate_trials(cfg, seed=ctx.seed, duration=duration)
    write_trials(tw, folder)
    cal = KpCalibration().fit(load_trials(folder))
    truth = json.loads((folder / "truth.json").read_text())
    W_true = {r["trial"]: r["work_over_mu_j"] for r in truth["trials"]}
    train = [r for r in cal.per_trial_ if r.role == "train"]
    k_truth = fit_through_origin([W_true[r.trial] for r in train], [r.volume_m3 for r in train])

    s = Section("Chapter 4: estimating k_p from sanding trials", "calibration",
                f"The 32 trials of App. A ({cal.n_train_} training, {cal.n_validate_} validation repeats) generated "
                f"by the twin, {duration:g} s each at 100 Hz, with each trial's own k_p drawn around the thesis's "
                "value, then calibrated as in 4.3: rpm pins -> 0 and a 7-sample median, v_l by central "
                "differences, Eq. 3.8, Eq. 4.8, dV = dm / rho and the fit through the origin.")
    for name, fig in calibration_figures(cal):
        cap, rep = CAPTIONS[name]
        s.figure(fig, name, ctx.fig_dir, cap, rep)
    m = cfg.material
    s.table(["", "k_p (m s^2/kg)", "sigma (m s^2/kg)"],
            [["thesis (4.4)", m.k_p, m.k_p_sigma],
             ["twin trials, calibrated", cal.k_p_, cal.sigma_],
             ["fit on the twin's true W/mu", k_truth, ""]],
            "The twin draws each trial's constant from N(thesis k_p, thesis sigma); the calibration should recover "
            "them within sigma / sqrt(27) and match the fit on the twin's true work.")
    s.table(["trial", "measured (cm^3)", "predicted (cm^3)", "z"],
            [[v.trial, v.measured_m3 * 1e6, v.predicted_m3 * 1e6, v.z] for v in cal.validation_],
            "Validation repeats against the fit: predicted dV = k_p W/mu, z = (k_trial - k_p) / sigma (4.5).")
    s.metrics.update({"k_p": cal.k_p_, "sigma": cal.sigma_, "k_p_true_work_fit": k_truth,
                      "relative_to_true_work_fit": cal.k_p_ / k_truth - 1.0,
                      "relative_to_thesis": cal.k_p_ / m.k_p - 1.0})
    ctx.cache["k_p"] = cal.k_p_
    ctx.cache["k_p_sigma"] = cal.sigma_
    return s
