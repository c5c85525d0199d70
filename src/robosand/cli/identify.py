"""``robosand identify plant | rpm | normalization | pad``: system identification (thesis 5.1, 5.2, 6.3, 8.1)."""

from __future__ import annotations

from pathlib import Path

import click

from . import lazy_group
from .common import Quantity, config_option, emit, json_option, load_cfg, out_option, table
from .common import output_dir  # output folders and files: --overwrite
from .common import busy  # a spinner on a terminal while it fits


@lazy_group("identify", "System identification: plant, rpm model, normalization, pad (ch. 5, 6.3, 8.1).")
def identify():
    pass


def _value_error(path, exc: Exception):
    from ..errors import InputError

    return InputError(f"{path}: cannot identify: {exc}")


@click.command(name="plant")
@click.argument("sweep", type=click.Path(path_type=Path))
@click.option("--na", type=click.IntRange(1, 10), default=3, show_default=True, help="Poles of the ARX model.")
@click.option("--nb", type=click.IntRange(1, 10), default=3, show_default=True, help="Numerator coefficients.")
@click.option("--nk", type=click.IntRange(0, 10), default=1, show_default=True, help="Input delay (samples).")
@click.option("--method", type=click.Choice(["oe", "iv", "ls"]), default="oe", show_default=True,
              help="ls: plain ARX least squares; iv: + instrumental variables; oe: + simulation-error refinement.")
@click.option("--select", type=click.Choice(["none", "aic", "validation"]), default="none", show_default=True,
              help="Choose na, nb (<= 4) by Akaike's criterion or a 70/30 validation split instead.")
@click.option("--save", type=click.Path(path_type=Path), default=None,
              help="Write plant.json into this profile folder (or to this .json file).")
@json_option
@out_option
def plant(sweep, na, nb, nk, method, select, save, as_json, out):
    """Identify the arm G (push depth -> force) from a sweep CSV (t_s, d_m, force_n), thesis 5.1.

    \b
    Centres input and output, fits ARX, converts to continuous time by the bilinear
    transform and simulates it on the sweep. With --out: plant.json, Figs. 5.1, 5.2.
    Examples:
      robosand identify plant sweep.csv --json
      robosand identify plant sweep.csv --select aic --out ident/
      robosand identify plant sweep.csv --save plant.json && robosand design --plant plant.json
    """
    from ..identification.plant import identify_plant
    from ..identification.readers import read_sweep
    from ..io import ensure_out_dir, write_json
    from ..profile import check_save_target, plant_document, save as save_profile

    t, d, f, dt = read_sweep(sweep)
    if save is not None:
        check_save_target(save)
    if out is not None:
        out = output_dir(out)
    try:
        with busy(as_json, "identify plant", f"fitting {method.upper()}"):
            r = identify_plant(t, d, f, dt, na=na, nb=nb, nk=nk, method=method,
                               select=None if select == "none" else select)
    except (ValueError, ArithmeticError) as exc:
        raise _value_error(sweep, exc) from None
    res = r.to_json()
    if save is not None:
        save_profile(save, "plant", plant_document(res))
    if out is not None:
        from ..report import save_figure
        from ..report.figures_control import fig_5_1, fig_5_2

        write_json(out / "plant.json", res)
        save_figure(fig_5_1(t, d, f), out, "fig_5_1")
        save_figure(fig_5_2(t, r.y, r.y_sim, r.fit_percent), out, "fig_5_2")

    def human(x):
        table([("order", f"na={x['na']}, nb={x['nb']}, nk={x['nk']} ({x['method']})"),
               ("DC gain", f"{x['dc_gain']:.6g} N/m"),
               ("fit (continuous)", f"{x['fit_percent']:.2f} %"),
               ("poles (1/s)", ", ".join(f"{p[0]:.4g}{p[1]:+.3g}j" if p[1] else f"{p[0]:.4g}" for p in x["poles"]))]
              + ([("figures", str(out))] if out is not None else []), "identified plant")

    emit(res, as_json, human)


@click.command(name="rpm")
@click.argument("log", type=click.Path(path_type=Path))
@click.option("--tau", type=Quantity("time", positive=True), default=None, help="Force low-pass time constant (default 0.15s).")
@click.option("--window", type=click.IntRange(min=1), default=None, help="rpm median window (default 31).")
@click.option("--save", type=click.Path(path_type=Path), default=None,
              help="Write rpm.json into this profile folder (or to this .json file).")
@config_option
@json_option
@out_option
def rpm(log, tau, window, save, config_path, as_json, out):
    """Fit the orbit speed against force from a log CSV (t_s, force_n, rpm), thesis 5.2.

    \b
    With --out: rpm_model.json, Figs. 5.3, 5.4.
    Examples:
      robosand identify rpm log.csv --json
      robosand identify rpm log.csv --out ident/
      robosand identify rpm log.csv --save cell/
    """
    from ..identification.readers import read_rpm_log
    from ..identification.rpm import fit_rpm
    from ..io import ensure_out_dir, write_json
    from ..profile import check_save_target, rpm_document, save as save_profile

    cfg = load_cfg(config_path)
    t, f, r = read_rpm_log(log)
    if save is not None:
        check_save_target(save)
    if out is not None:
        out = output_dir(out)
    try:
        with busy(as_json, "identify rpm", "fitting"):
            fit = fit_rpm(t, f, r, tau=cfg.controller.rpm_force_tau if tau is None else tau,
                          window=cfg.controller.rpm_median_window if window is None else window,
                          pinned=cfg.trials.rpm_pinned)
    except ValueError as exc:
        raise _value_error(log, exc) from None
    res = fit.to_json()
    if save is not None:
        save_profile(save, "rpm", rpm_document(res))
    if out is not None:
        from ..report import save_figure
        from ..report.figures_control import fig_5_3, fig_5_4

        write_json(out / "rpm_model.json", res)
        save_figure(fig_5_3(fit), out, "fig_5_3")
        save_figure(fig_5_4(fit), out, "fig_5_4")
    emit(res, as_json, lambda x: table([("rpm(f)", f"{x['intercept_rpm']:.1f} {x['slope_rpm_per_n']:+.3f} * f"),
                                        ("R^2", f"{x['r2']:.4f}"), ("samples", x["samples"])], "rpm model"))


@click.command(name="normalization")
@click.argument("data", type=click.Path(path_type=Path))
@click.option("--save", type=click.Path(path_type=Path), default=None,
              help="Write normalization.json into this profile folder (or to this .json file).")
@json_option
@out_option
def normalization(data, save, as_json, out):
    """Fit the normalization angle offsets against force (force_n, angle_x_rad, angle_y_rad), thesis 6.3.

    \b
    With --out: normalization.json, Fig. 6.9.
    Examples:
      robosand identify normalization norm.csv --json
      robosand identify normalization norm.csv --save cell/
    """
    from ..identification.normalization import fit_normalization
    from ..identification.readers import read_normalization
    from ..io import ensure_out_dir, write_json
    from ..profile import check_save_target, normalization_document, save as save_profile

    f, ax, ay = read_normalization(data)
    if save is not None:
        check_save_target(save)
    if out is not None:
        out = output_dir(out)
    try:
        with busy(as_json, "identify normalization", "fitting"):
            fit = fit_normalization(f, ax, ay)
    except ValueError as exc:
        raise _value_error(data, exc) from None
    res = fit.to_json()
    if save is not None:
        save_profile(save, "normalization", normalization_document(res))
    if out is not None:
        from ..report import save_figure
        from ..report.figures_control import fig_6_9

        write_json(out / "normalization.json", res)
        save_figure(fig_6_9(f, ax, ay, fit), out, "fig_6_9")
    emit(res, as_json, lambda x: table([
        ("about x", f"{x['x']['intercept_rad']:.4g} rad {x['x']['slope_rad_per_n']:+.4g} rad/N * f (R^2 {x['x']['r2']:.3f})"),
        ("about y", f"{x['y']['intercept_rad']:.4g} rad {x['y']['slope_rad_per_n']:+.4g} rad/N * f (R^2 {x['y']['r2']:.3f})")],
        "normalization offsets"))


identify.add_command(plant)
identify.add_command(rpm)
identify.add_command(normalization)


@click.command(name="pad")
@click.argument("sweep", type=click.Path(path_type=Path))
@click.option("--surface", "surface_spec", default="flat", show_default=True, metavar="SURFACE",
              help="The test part of the sweep: flat or curvature:KX,KY (1/m, convex).")
@click.option("--save", type=click.Path(path_type=Path), default=None,
              help="Write pad.json into this profile folder (or to this .json file).")
@config_option
@json_option
def pad(sweep, surface_spec, save, config_path, as_json):
    """Fit the pad's Winkler modulus (Pa/m) to a force-versus-approach sweep (approach_m, force_n), 8.1.

    \b
    The approach counts from first touch; the pad radius is sander.pad_radius.
    Examples:
      robosand twin pad-sweep pad.csv && robosand identify pad pad.csv --save cell/
      robosand identify pad curved.csv --surface curvature:8,8 --json
    """
    from ..contact.pad import fit_pad_sweep
    from ..identification.readers import read_columns
    from ..profile import check_save_target, pad_document, save as save_profile
    from .twin_ident import _sweep_surface

    cfg = load_cfg(config_path)
    surface = _sweep_surface(surface_spec)
    cols = read_columns(sweep, ("approach_m", "force_n"), min_rows=2)
    if save is not None:
        check_save_target(save)
    with busy(as_json, "identify pad", "fitting"):
        res = fit_pad_sweep(cols["approach_m"], cols["force_n"], cfg.sander.pad_radius, surface, str(sweep))
    if save is not None:
        save_profile(save, "pad", pad_document(res))
    emit(res, as_json, lambda x: table([
        ("pad modulus", f"{x['pad_stiffness']:.4g} Pa/m"),
        ("test part", f"{x['surface']} ({x['contact']} contact)"),
        ("rows fitted", f"{x['rows_fitted']} of {x['rows']}"),
        ("rms residual", f"{x['rms_residual_n']:.3g} N")], "pad modulus"))


identify.add_command(pad)
