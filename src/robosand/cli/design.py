"""``robosand design``: the FF + PI force controller for a plant (thesis 6.1)."""

from __future__ import annotations

from pathlib import Path

import click

from .common import Quantity, config_option, emit, json_option, load_cfg, out_option, table
from .common import FiniteRange  # float options: finite only
from .common import output_dir  # output folders and files: --overwrite


@click.command(name="design")
@click.option("--plant", "plant_path", type=click.Path(path_type=Path), default=None,
              help="Plant JSON (from identify plant); default: the twin's plant from the configuration.")
@click.option("--settling", type=Quantity("time", positive=True), default=None,
              help="Settling target of FF + P (default 0.25s, thesis 6.1).")
@click.option("--band", type=FiniteRange(0, 0.5, min_open=True), default=None,
              help="Settling band as a fraction (default 0.05).")
@click.option("--k-p-gain", "k_p_gain", type=FiniteRange(min=0, max=1e6), default=None,
              help="Use this proportional gain K_P in units of K_ff (the thesis's 18) instead of designing it.")
@click.option("--k-i-gain", "k_i_gain", type=FiniteRange(min=0, max=1e6), default=None,
              help="Use this integral gain K_I in units of K_ff per second (the thesis's 15) instead of designing it.")
@click.option("--k-p", "old_k_p", type=FiniteRange(min=0, max=1e6), default=None, hidden=True,
              help="Deprecated spelling of --k-p-gain (k_p is Preston's constant).")
@click.option("--k-i", "old_k_i", type=FiniteRange(min=0, max=1e6), default=None, hidden=True,
              help="Deprecated spelling of --k-i-gain.")
@click.option("--save", type=click.Path(path_type=Path), default=None,
              help="Write controller.json (the gains and the plant's hash) into this profile folder "
                   "(or to this .json file).")
@config_option
@json_option
@out_option
def design(plant_path, settling, band, k_p_gain, k_i_gain, old_k_p, old_k_i, save, config_path, as_json, out):
    """Design K_ff (Eq. 6.1), K_P (settling target, Fig. 6.3) and K_I (Fig. 6.5) for a plant.

    \b
    Gains are SI: d = K_ff f_ref + K_P e + K_I sum(e) dt, d in m, e in N.
    With --out: gains.json and Figs. 6.1, 6.3, 6.4, 6.5.
    Examples:
      robosand design --plant plant.json --json
      robosand design --plant plant.json --settling 0.25s --out design/
      robosand design --k-p-gain 18 --k-i-gain 15   # the thesis's gains on the twin's plant
      robosand design --plant cell/plant.json --save cell/

    \b
    --k-p and --k-i still work for this release (deprecated: k_p is Preston's constant);
    the JSON keys k_p, k_i, k_p_normalized, k_i_normalized are deprecated copies of k_p_gain,
    k_i_gain, k_p_gain_normalized, k_i_gain_normalized.
    """
    from ..control.design import design_controller, feedforward_gain
    from ..errors import InputError
    from ..io import ensure_out_dir, write_json

    for old, new, old_value, new_value in (("--k-p", "--k-p-gain", old_k_p, k_p_gain),
                                           ("--k-i", "--k-i-gain", old_k_i, k_i_gain)):
        if old_value is None:
            continue
        if new_value is not None:
            raise InputError(f"{old}: deprecated spelling of {new}; give only {new}")
        click.echo(f"robosand design: {old} is deprecated, use {new} (k_p is Preston's constant)", err=True)
    k_p_gain = old_k_p if k_p_gain is None else k_p_gain
    k_i_gain = old_k_i if k_i_gain is None else k_i_gain
    cfg = load_cfg(config_path)
    if save is not None:
        from ..profile import check_save_target

        check_save_target(save)
    if plant_path is not None:
        from ..identification.readers import read_plant_json

        pl = read_plant_json(plant_path)["continuous"]
        num, den = pl["num"], pl["den"]
        src = str(plant_path)
    else:
        from ..profile import nominal_plant

        num, den = nominal_plant()  # the nominal plant the thesis's gains are quoted on
        src = "nominal plant (thesis defaults)"
    if out is not None:
        out = output_dir(out)
    c = cfg.controller
    try:
        kff = feedforward_gain(num, den)
        d = design_controller(num, den, settling=c.settling_target if settling is None else settling,
                              band=c.settling_band if band is None else band, scales=tuple(c.scales),
                              k_p_gain=None if k_p_gain is None else k_p_gain * kff,
                              k_i_gain=None if k_i_gain is None else k_i_gain * kff)
    except ValueError as exc:
        raise InputError(f"{plant_path or 'plant'}: cannot design: {exc}") from None
    res = d.to_json()
    res["plant_source"] = src
    if save is not None:
        from ..profile import controller_document, save as save_profile

        save_profile(save, "controller", controller_document(res, num, den))
    if out is not None:
        from ..report import save_figure
        from ..report.figures_control import fig_6_1, fig_6_3, fig_6_4, fig_6_5

        write_json(out / "gains.json", res)
        save_figure(fig_6_1(d), out, "fig_6_1")
        save_figure(fig_6_3(d), out, "fig_6_3")
        save_figure(fig_6_4(d), out, "fig_6_4")
        save_figure(fig_6_5(d), out, "fig_6_5")

    def human(x):
        rows = [("plant", x["plant_source"]),
                ("K_ff", f"{x['k_ff']:.6g} m/N"),
                ("K_P", f"{x['k_p_gain']:.6g} m/N  ({x['k_p_gain_normalized']:.2f} K_ff)"),
                ("K_I", f"{x['k_i_gain']:.6g} m/(N s)  ({x['k_i_gain_normalized']:.2f} K_ff /s)"),
                ("FF only settling", f"{x['ff_only']['settling_time_s']:.3f} s"),
                ("FF + P settling", f"{x['p_only']['settling_time_s']:.3f} s"),
                ("FF + PI settling", f"{x['settling_time_s']:.3f} s, overshoot {x['overshoot_percent']:.1f} %")]
        rows += [(f"  {r['scale']:g} x G", f"{r['settling_time_s']:.3f} s, {r['overshoot_percent']:.1f} %"
                  + ("" if r["stable"] else " UNSTABLE")) for r in x["robustness"]]
        table(rows, f"force controller (settling band {x['settling_band'] * 100:g} %)")

    emit(res, as_json, human)
