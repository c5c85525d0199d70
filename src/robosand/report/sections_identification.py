"""Report chapter 5 (and 6.3): identification of the twin's arm, sander rpm and normalization."""

from __future__ import annotations

import numpy as np

from . import Section


def _csv(path, header, cols):
    from ..io import atomic_write_text

    arr = np.column_stack(cols)
    atomic_write_text(path, ",".join(header) + "\n" + "\n".join(",".join(f"{v:.10g}" for v in r) for r in arr) + "\n")


def section_identification(ctx) -> Section:
    """Figs. 5.1-5.4 and 6.9 from twin data written to ``ctx.data_dir`` and read back as a user would.

    Leaves ``ctx.cache["plant"]`` (the identified plant's JSON dict) and
    ``ctx.cache["rpm_model"]`` (:class:`~robosand.rpm.RpmModel`) for later sections.
    """
    from ..identification.normalization import fit_normalization
    from ..identification.plant import identify_plant
    from ..identification.readers import read_normalization, read_rpm_log, read_sweep
    from ..identification.rpm import fit_rpm
    from ..io import write_json
    from ..twin.plant import normalization_data, rpm_log_data, sweep_data
    from ..twin.truth import truth_table
    from .figures_control import fig_5_1, fig_5_2, fig_5_3, fig_5_4, fig_6_9

    cfg = ctx.cfg
    truth = truth_table(cfg)  # the twin's truth, shown beside what was identified
    rng = np.random.default_rng(ctx.seed)
    s = Section("Chapter 5: system identification", "identification",
                "A sinusoidal sweep of the push depth identifies the series-elastic arm (ARX, bilinear transform to "
                "continuous time, 5.1); a force and rpm log gives the sander's orbit speed against force (5.2); "
                "manual normalizations give the angle offsets against force (6.3). All data come from the twin and "
                "are read back from CSV files, as real logs would be.")
    dd = ctx.data_dir
    sw = sweep_data(cfg, rng, duration=60.0 if ctx.quick else None)
    _csv(dd / "sweep.csv", ("t_s", "d_m", "force_n"), (sw.t, sw.d, sw.force))
    t, d, f, dt = read_sweep(dd / "sweep.csv")
    ident = identify_plant(t, d, f, dt)
    plant_json = ident.to_json()
    write_json(dd / "plant.json", plant_json)
    true_dc = truth["plant_dc_gain"]
    s.figure(fig_5_1(t, d, f), "fig_5_1", ctx.fig_dir,
             f"Push depth swept from {cfg.identification.sweep_f0:g} to {cfg.identification.sweep_f1:g} Hz about "
             f"{cfg.identification.sweep_offset * 1e3:g} mm, and the normal force the twin's F/T sensor measures.",
             "reproduces thesis Fig. 5.1, section 5.1")
    s.figure(fig_5_2(t, ident.y, ident.y_sim, ident.fit_percent), "fig_5_2", ctx.fig_dir,
             "The continuous model (ARX 3/3, bilinear transform) simulated on the centred sweep input, against "
             f"the centred measured force: fit {ident.fit_percent:.1f} %.",
             "reproduces thesis Fig. 5.2, section 5.1")
    poles = ", ".join(f"{p.real:.4g}" + (f"{p.imag:+.3g}j" if p.imag else "") for p in np.roots(ident.den))
    s.table(["quantity", "identified", "twin (true)"],
            [["DC gain (N/m)", ident.dc_gain, true_dc],
             ["fit of the continuous model (%)", ident.fit_percent, ""],
             ["poles (1/s)", poles, ", ".join(f"{x:.4g}" for x in truth["plant_poles"])]],
            "ARX by least squares refined on the simulation error (see docs); the fast poles are weakly excited.")

    lg = rpm_log_data(cfg, rng, duration=30.0 if ctx.quick else None)
    _csv(dd / "rpm_log.csv", ("t_s", "force_n", "rpm"), (lg.t, lg.force, lg.rpm))
    fit = fit_rpm(*read_rpm_log(dd / "rpm_log.csv"), tau=cfg.controller.rpm_force_tau,
                  window=cfg.controller.rpm_median_window, pinned=cfg.trials.rpm_pinned)
    s.figure(fig_5_3(fit), "fig_5_3", ctx.fig_dir,
             "Measured and low-passed (0.15 s) normal force; measured, median-filtered (31 samples) and "
             "force-estimated orbit speed of the twin's sander.",
             "reproduces thesis Fig. 5.3, section 5.2")
    m = fit.model
    s.figure(fig_5_4(fit), "fig_5_4", ctx.fig_dir,
             f"Median-filtered rpm against low-passed force and its line rpm = {m.intercept_rpm:.0f} "
             f"{m.slope_rpm_per_n:+.2f} f (twin: {truth['rpm_intercept']:.0f} {truth['rpm_slope']:+.2f} f).",
             "reproduces thesis Fig. 5.4, section 5.2")

    nd = normalization_data(cfg, rng)
    _csv(dd / "normalization.csv", ("force_n", "angle_x_rad", "angle_y_rad"), (nd.force, nd.angle_x, nd.angle_y))
    fn, ax, ay = read_normalization(dd / "normalization.csv")
    nfit = fit_normalization(fn, ax, ay)
    s.figure(fig_6_9(fn, ax, ay, nfit), "fig_6_9", ctx.fig_dir,
             "Angle offsets that re-normalize the sander at each force (manual, with scatter) and their lines, "
             "used to normalize at any force instead of a slow integral torque loop.",
             "reproduces thesis Fig. 6.9, section 6.3")
    s.metrics.update({"plant_fit_percent": ident.fit_percent, "plant_dc_gain": ident.dc_gain,
                      "plant_dc_gain_error_percent": 100 * (ident.dc_gain / true_dc - 1),
                      "rpm_intercept": m.intercept_rpm, "rpm_slope": m.slope_rpm_per_n, "rpm_r2": fit.r2,
                      "normalization": nfit.to_json()})
    ctx.cache["plant"] = plant_json
    ctx.cache["rpm_model"] = m
    ctx.cache["normalization"] = nfit
    return s
