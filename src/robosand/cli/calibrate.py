"""``robosand calibrate``: estimate k_p and sigma from sanding trials (thesis ch. 4)."""

from __future__ import annotations

from pathlib import Path

import click

from .common import Quantity, config_option, emit, json_option, load_cfg, out_option, table
from .common import output_dir  # output folders and files: --overwrite


@click.command(name="calibrate")
@click.argument("directory", type=click.Path(path_type=Path))
@click.option("--density", type=Quantity("density", positive=True), default=None,
              help="Density of the sanded material for every trial, e.g. 1.13g/cm^3 "
                   "(default: the manifest's density_g_cm3, else 1.13 g/cm^3, thesis 4.2).")
@click.option("--save", type=click.Path(path_type=Path), default=None,
              help="Write calibration.json into this profile folder (or to this .json file).")
@config_option
@json_option
@out_option
def calibrate(directory, density, save, config_path, as_json, out):
    """Estimate k_p (Eq. 4.7 fit through the origin) and sigma from the trials in DIRECTORY.

    DIRECTORY holds manifest.csv (trial, panel, role, mass_before_g, mass_after_g
    [, density_g_cm3, force_max_lbf, velocity_max_mps]) and one <trial>.csv per trial
    (t_s, x_m, y_m, z_m, rpm, force_n). --out writes Figs. 4.1-4.6 (PNG and SVG).
    --config gives the sander's eccentricity (Eq. 3.8) and the rpm cleaning (4.3:
    trials.rpm_pinned, trials.rpm_median_window).

    \b
    Examples:
      robosand calibrate trials/
      robosand calibrate trials/ --density 1.13g/cm^3 --json
      robosand calibrate trials/ --out figs/
      robosand calibrate trials/ --save cell/     # cell/calibration.json + cell/profile.json
    """
    import warnings

    from ..calibration import KpCalibration, load_trials
    from ..io import ensure_out_dir

    cfg = load_cfg(config_path)
    if out is not None and out.exists() and not out.is_dir():
        output_dir(out)  # raises: --out is a file, or already holds files (without --overwrite)
    if save is not None:
        from ..profile import check_save_target

        check_save_target(save)
    from .common import busy

    with busy(as_json, "calibrate", f"reading {directory}") as tell:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            trials = load_trials(directory)
        for w in caught:
            click.echo(f"robosand: warning: {w.message}", err=True)
        tell("fitting k_p")
        cal = KpCalibration(density=density, rpm_median_window=cfg.trials.rpm_median_window,
                            pinned_rpm=cfg.trials.rpm_pinned, eccentricity=cfg.sander.eccentricity,
                            names={"density": "--density", "rpm_median_window": "trials.rpm_median_window",
                                   "eccentricity": "sander.eccentricity"}).fit(trials)
    res = cal.to_json()
    if save is not None:
        from ..profile import calibration_document, save as save_profile

        res["saved"] = str(save_profile(save, "calibration", calibration_document(res)))
    if out is not None:
        from ..report import save_figure
        from ..report.figures_calibration import calibration_figures

        out = ensure_out_dir(out)
        for name, fig in calibration_figures(cal):
            save_figure(fig, out, name)

    def human(d):
        rows = [("k_p", f"{d['k_p']:.4g} m s^2/kg"), ("sigma", f"{d['sigma']:.4g}"),
                ("trials", f"{d['n_train']} training, {d['n_validate']} validation")]
        for kind, g in d["groups"].items():
            if g:
                rows.append((f"by {kind}", ", ".join(f"{k}: {v:.4g}" for k, v in g.items())))
        for v in d["validation"]:
            rows.append((f"validate {v['trial']}", f"measured {v['measured_m3'] * 1e6:.4g} cm^3, predicted "
                                                  f"{v['predicted_m3'] * 1e6:.4g} cm^3, z = {v['z']:+.2f}"))
        if out is not None:
            rows.append(("figures", str(out)))
        table(rows)

    emit(res, as_json, human)
