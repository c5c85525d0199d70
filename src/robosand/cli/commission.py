"""``robosand commission``: run the thesis's procedures on a cell and write its profile (ch. 4-6)."""

from __future__ import annotations

from pathlib import Path

import click

from .common import Quantity, config_option, emit, franka_cell_options, json_option, load_cfg, show_progress, table
from .common import stages  # one bar on a terminal, the step named


@click.command(name="commission")
@click.option("--backend", type=click.Choice(["twin", "franka"]), default="twin", show_default=True,
              help="The cell to commission: the digital twin of --config, or the arm of a Franka FR3 cell "
                   "(--robot-ip; the plant sweep and the design only).")
@config_option
@click.option("--out", type=click.Path(path_type=Path), required=True,
              help="Profile folder: calibration.json, plant.json, controller.json, rpm.json, normalization.json, pad.json, "
                   "profile.json, and report.html with its figures.")
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True, help="Random seed of the twin's data.")
@franka_cell_options
@click.option("--ft", "ft_spec", default="twin", show_default=True, metavar="twin|netft:HOST[:PORT]",
              help="franka: the force sensor of the sweep (the twin's part at the arm's measured pose, or an ATI "
                   "Net F/T at the flange).")
@click.option("--profile", "base_profile", type=click.Path(path_type=Path, file_okay=False), default=None,
              help="franka: the profile whose sander knowledge (calibration, rpm, normalization, pad) the arm's "
                   "profile keeps; default the thesis's values.")
@click.option("--sweep-duration", type=Quantity("time", positive=True), default=None,
              help="franka: the sweep's length (default [identification] sweep_duration, 120 s).")
@click.option("--sweep-f0", type=Quantity("frequency", positive=True), default=None,
              help="franka: the sweep's start frequency (default [identification] sweep_f0).")
@json_option
def commission(backend, config_path, out, seed, robot_ip, ft_spec, panel_at, base_profile, sweep_duration, sweep_f0,
               as_json):
    """Commission a cell: trials -> calibrate (ch. 4), sweep -> identify plant (5.1) -> design (6.1),
    rpm log -> identify rpm (5.2), normalizations -> identify normalization (6.3), pad sweep -> identify pad (8.1).

    \b
    Each step uses only the data the cell gives; the profile is what the
    calibrate / identify / design --save options write. The report sets every
    identified value beside the twin's truth.
    --backend franka runs the push-depth sweep on the arm (the arm's motion
    is part of the plant the force loop runs on), identifies the plant and
    designs on it; the sander's knowledge comes from --profile.
    Examples:
      robosand commission --backend twin --out cell/
      robosand commission --config cell.toml --out cell/ --seed 3 --json
      robosand commission --backend franka --robot-ip 172.16.0.2 --profile cell/ --out arm-cell/
    """
    if backend == "franka":
        return _commission_franka(config_path, out, seed, robot_ip, ft_spec, panel_at, base_profile, sweep_duration,
                                  sweep_f0, as_json)
    from ..errors import InputError

    for opt, val in (("--robot-ip", robot_ip), ("--panel-at", panel_at), ("--profile", base_profile),
                     ("--sweep-duration", sweep_duration), ("--sweep-f0", sweep_f0)):
        if val is not None:
            raise InputError(f"{opt}: only with --backend franka (the twin is commissioned from scratch)")
    if ft_spec != "twin":
        raise InputError("--ft: only with --backend franka")
    from ..app.commission import commission_twin, twin_truth
    from ..report.commission import write_commission_report

    cfg = load_cfg(config_path)
    with stages(show_progress(as_json), "commission") as tell:  # one bar, the step named
        res = commission_twin(cfg, out, seed=seed, progress=tell)
        identified = res.to_json()
        truth = twin_truth(cfg) if backend == "twin" else None
        tell("report")
        report = write_commission_report(res, identified, truth, Path(out))
    identified["timings_s"] = dict(res.timings)
    result = {**identified, "report": str(report), "truth": truth}

    def human(r):
        c = r["controller"]
        t = r["truth"] or {}
        rows = [("profile", r["profile"]),
                ("k_p", f"{r['k_p']:.4g} m s^2/kg (twin {t.get('k_p', float('nan')):.4g})"),
                ("plant DC gain", f"{r['plant']['dc_gain']:.5g} N/m (twin {t.get('plant_dc_gain', float('nan')):.5g}), "
                                  f"fit {r['plant']['fit_percent']:.1f} %"),
                ("K_ff, K_P, K_I", f"{c['k_ff']:.4g} m/N, {c['k_p_normalized']:.2f} K_ff, {c['k_i_normalized']:.2f} K_ff/s "
                                   f"(settling {c['settling_time_s']:.3f} s)"),
                ("rpm(f)", f"{r['rpm']['intercept_rpm']:.1f} {r['rpm']['slope_rpm_per_n']:+.3f} f "
                           f"(twin {t.get('rpm_intercept', float('nan')):.1f} {t.get('rpm_slope', float('nan')):+.3f} f)"),
                ("report", r["report"]),
                ("time", ", ".join(f"{k} {v:.2f} s" for k, v in r["timings_s"].items()))]
        table(rows, "commissioned cell")

    emit(result, as_json, human)


def _commission_franka(config_path, out, seed, robot_ip, ft_spec, panel_at, base_profile, sweep_duration, sweep_f0,
                       as_json):
    from ..app.commission_arm import commission_arm
    from ..app.franka import parse_ft, parse_panel_at
    from ..errors import InputError

    if not robot_ip:
        raise InputError("--backend franka: give --robot-ip HOST")
    parse_ft(ft_spec)  # a malformed spec is named before anything runs (--ft franka: by the sweep, before it moves)
    arm_at = parse_panel_at(panel_at)
    cfg = load_cfg(config_path)
    with stages(show_progress(as_json), "commission arm") as tell:  # one bar, the step named
        res = commission_arm(cfg, robot_ip, out, base=base_profile, ft=ft_spec, panel_at=arm_at,
                             duration=sweep_duration, f0=sweep_f0, seed=seed, progress=tell)
    result = res.to_json()

    def human(r):
        c = r["controller"]
        rows = [("profile", r["profile"]), ("sander knowledge", r["base_profile"] or "the thesis's values"),
                ("plant DC gain", f"{r['plant']['dc_gain']:.5g} N/m, fit {r['plant']['fit_percent']:.1f} %"),
                ("K_ff, K_P, K_I", f"{c['k_ff']:.4g} m/N, {c['k_p_normalized']:.2f} K_ff, {c['k_i_normalized']:.2f} K_ff/s "
                                   f"(settling {c['settling_time_s']:.3f} s)"),
                ("sweep", f"{r['sweep']['duration_s']:.1f} s at {r['sweep']['rate_hz']:g} Hz, "
                          f"force {r['sweep']['force_mean_n']:.1f} +- {r['sweep']['force_std_n']:.1f} N, "
                          f"{r['sweep']['overruns']} late ticks"),
                ("time", ", ".join(f"{k} {v:.2f} s" for k, v in r["timings_s"].items()))]
        table(rows, "commissioned arm")

    emit(result, as_json, human)
