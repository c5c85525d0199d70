"""``robosand commission``: run the thesis's procedures on a cell and write its profile (ch. 4-6)."""

from __future__ import annotations

from pathlib import Path

import click

from .common import config_option, emit, json_option, load_cfg, show_progress, table


@click.command(name="commission")
@click.option("--backend", type=click.Choice(["twin"]), default="twin", show_default=True,
              help="The cell to commission (the digital twin of --config).")
@config_option
@click.option("--out", type=click.Path(path_type=Path), required=True,
              help="Profile folder: calibration.json, plant.json, controller.json, rpm.json, normalization.json, pad.json, "
                   "profile.json, and report.html with its figures.")
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True, help="Random seed of the twin's data.")
@json_option
def commission(backend, config_path, out, seed, as_json):
    """Commission a cell: trials -> calibrate (ch. 4), sweep -> identify plant (5.1) -> design (6.1),
    rpm log -> identify rpm (5.2), normalizations -> identify normalization (6.3), pad sweep -> identify pad (8.1).

    \b
    Each step uses only the data the cell gives; the profile is what the
    calibrate / identify / design --save options write. The report sets every
    identified value beside the twin's truth.
    Examples:
      robosand commission --backend twin --out cell/
      robosand commission --config cell.toml --out cell/ --seed 3 --json
    """
    from ..app.commission import commission_twin, twin_truth
    from ..report.commission import write_commission_report

    cfg = load_cfg(config_path)
    say = show_progress(as_json)
    res = commission_twin(cfg, out, seed=seed, progress=(lambda m: click.echo(f"  {m}", err=True)) if say else None)
    identified = res.to_json()
    truth = twin_truth(cfg) if backend == "twin" else None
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
