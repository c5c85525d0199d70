"""``robosand analyze RUN.mcap``: force tracking, predicted removal and safety events of a run."""

from __future__ import annotations

from pathlib import Path

import click

from .common import Quantity, config_option, emit, json_option, load_cfg, out_option, table
from .common import output_dir  # output folders and files: --overwrite


@click.command(name="analyze")
@click.argument("run_path", metavar="RUN.mcap", type=click.Path(path_type=Path))
@click.option("--window", type=Quantity("time", positive=True), default=None,
              help="Moving-average window of the measured force, Fig. 7.8 (default 0.5s, "
                   "config devices.force_average_window).")
@click.option("--grid", "dx", type=Quantity("length", positive=True), default=None,
              help="Removal-map cell size (default: config stroke.grid, 1mm).")
@click.option("--contact-force", type=Quantity("force", nonnegative=True), default="0N", show_default=True,
              help="Measured forces at or below this count as off the surface.")
@click.option("--profile", "profile_dir", type=click.Path(path_type=Path, file_okay=False), default=None,
              help="Predict the removal with this cell profile's k_p (default: the k_p the run's log records, "
                   "else config material.k_p).")
@config_option
@json_option
@out_option
def analyze(run_path, window, dx, contact_force, profile_dir, config_path, as_json, out):
    """Analyze a run log (MCAP, from the twin or the cell).

    Force tracking (reference, measured, moving average: Fig. 7.8), the removal
    map predicted from the logged path, force and rpm (the analogue of Figs.
    7.6-7.7) with its uniformity, and the safety events. A killed or truncated
    log is read as far as it goes ("truncated": true).

    The force tracking RMSE and the removed depth are teleop's, from the
    same samples: force tracking while sanding; removal while the pad
    presses; both without the spans a fault made unreliable (an F/T, rpm or
    loop-timing fault, from the first sample it spoiled to the end of the
    retract it caused), which are listed ("excluded").

    \b
    Examples:
      robosand analyze run.mcap
      robosand analyze run.mcap --json
      robosand analyze run.mcap --window 0.25s --out figs/
    """
    import warnings

    from ..io import ensure_out_dir
    from ..runtime.analysis import analyze_run
    from ..runtime.runlog import read_run

    cfg = load_cfg(config_path)
    k_p = None
    if profile_dir is not None:
        from ..profile import knowledge

        k_p = knowledge(profile_dir, cfg).k_p
    if out is not None:
        out = output_dir(out)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # reported in the result instead
        run = read_run(run_path)
    window = cfg.devices.force_average_window if window is None else window
    res = analyze_run(run, cfg, window=window, dx=dx, contact_force=contact_force, k_p=k_p)
    d = res.to_json()
    if out is not None:
        from ..report import save_figure
        from ..report.logfigures import fig_force_tracking, fig_rpm, fig_run_removal

        save_figure(fig_force_tracking(res), out, "fig_7_8_force_tracking")
        if res.rpm.size:
            save_figure(fig_rpm(res), out, "rpm")
        if res.depth is not None:
            save_figure(fig_run_removal(res), out, "removal_heatmap")
        d["figures"] = str(out)

    def human(d):
        r = d["removal"]
        rows = [("log", d["path"] + ("  (TRUNCATED: " + d["problem"] + ")" if d["truncated"] else "")),
                ("duration", f"{d['duration_s']:.3f} s, {d['messages']} messages"),
                ("force tracking RMSE", "- (no sanding samples)" if d["force_tracking_rmse_n"] is None else
                 f"{d['force_tracking_rmse_n']:.4g} N raw, {d['force_tracking_rmse_smoothed_n']:.4g} N smoothed "
                 f"({d['moving_average_window_s']:g} s moving average; {d['tracking_samples']} samples while "
                 "sanding)"),
                ("max force", f"{d['max_force_n']:.4g} N (reference max {d['max_reference_n']:.4g} N)")]
        if r.get("available"):
            rows += [("removed volume", f"{r['volume_m3'] * 1e9:.4g} mm^3, max depth {r['max_depth_m'] * 1e6:.4g} um "
                                         f"(k_p {r['k_p']:.4g}, {r['k_p_source']})"),
                     ("interior CoV", f"{r['interior_cov']:.4g} over {r['interior_cells']} track cells"),
                     ("peak / interior mean", f"{r['peak_over_interior_mean']:.4g}")]
        else:
            rows.append(("removal", r.get("reason", "not available")))
        x = d["excluded"]
        rows.append(("excluded", "nothing" if not x["spans"] else
                     f"{x['seconds']:.3f} s the faults made unreliable: " + ", ".join(
                         f"{sp['t_start_s']:.2f}-{sp['t_end_s']:.2f} s [{', '.join(sp['faults'])}]" for sp in x["spans"])))
        rows.append(("safety events", ", ".join(f"{e['t']:.2f}s {e['state']}" + (f" [{'; '.join(e['faults'])}]"
                                                                                  if e["faults"] else "")
                                                for e in d["safety_events"]) or "none"))
        if "figures" in d:
            rows.append(("figures", d["figures"]))
        table(rows)

    emit(d, as_json, human)
