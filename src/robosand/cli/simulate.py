"""``robosand simulate``: removal-map simulations (thesis ch. 7)."""

from __future__ import annotations

import click

from . import lazy_group
from .common import Quantity, config_option, emit, json_option, load_cfg, out_option, table


@lazy_group("simulate", "Removal-map simulations (thesis ch. 7).")
def simulate():
    pass


@click.command(name="stroke")
@click.option("--mode", type=click.Choice(["constant-force", "constant-mrr"]), default="constant-mrr", show_default=True,
              help="Force law: a constant force, or Eq. 3.19's force for a constant depth per pass.")
@click.option("--force", type=Quantity("force", nonnegative=True), default=None, help="Force for constant-force (default 20N).")
@click.option("--depth", type=Quantity("length", nonnegative=True), default=None, help="Depth per pass for constant-mrr (default 5um).")
@click.option("--periods", type=click.FloatRange(min=0, min_open=True), default=1.0, show_default=True, help="Stroke periods.")
@click.option("--amplitude", type=Quantity("length", positive=True), default=None, help="Stroke amplitude A (default 0.2m).")
@click.option("--speed", "peak_speed", type=Quantity("speed", positive=True), default=None, help="Peak speed (default 0.18m/s).")
@click.option("--grid", "dx", type=Quantity("length", positive=True), default=None, help="Cell size (default 1mm).")
@click.option("--rate", type=Quantity("frequency", positive=True), default=None, help="Sample rate of the path (default 1kHz).")
@click.option("--ideal", is_flag=True, help="Force exactly as commanded, rpm constant (no force loop).")
@click.option("--simple", is_flag=True, help="Use the simplified speed Eq. 3.17/3.18 instead of Eq. 3.8/3.16.")
@config_option
@json_option
@out_option
def stroke(mode, force, depth, periods, amplitude, peak_speed, dx, rate, ideal, simple, config_path, as_json, out):
    """The sinusoidal stroke x = A sin(2 pi t / T) on y = 0 (thesis 6.2, 7.1).

    \b
    Examples:
      robosand simulate stroke --ideal --mode constant-force --force 20N
      robosand simulate stroke --ideal --mode constant-mrr --depth 5um --json
      robosand simulate stroke --ideal --out figs/      # Figs. 7.1-7.3, both modes
    """
    from ..io import ensure_out_dir

    if ideal:
        from ..scenarios import simulate_stroke
    else:
        from ..closedloop import simulate_stroke  # the closed force loop of Fig. 6.6

    cfg = load_cfg(config_path)
    if out is not None:
        out = ensure_out_dir(out)
    kw = dict(force=force, depth=depth, periods=periods, dx=dx, amplitude=amplitude, peak_speed=peak_speed,
              rate=rate, exact=not simple)
    r = simulate_stroke(cfg, mode, **kw)
    if out is not None:
        from ..report import save_figure
        from ..report.figures import fig_centerlines, fig_removal_heatmap

        other = "constant-force" if mode == "constant-mrr" else "constant-mrr"
        r2 = simulate_stroke(cfg, other, **kw)
        both = {mode: r, other: r2}
        for res in both.values():
            res.extra["R"] = cfg.sander.pad_radius
        small = amplitude is not None and amplitude < cfg.stroke.amplitude
        names = {"constant-force": "fig_7_4" if small else "fig_7_1", "constant-mrr": "fig_7_5" if small else "fig_7_2"}
        for m_, res in both.items():
            save_figure(fig_removal_heatmap(res, m_.replace("-", " ")), out, names[m_])
        save_figure(fig_centerlines({k.replace("-", " "): v for k, v in both.items()}), out, "fig_7_3")
    res = r.to_json()

    def human(d):
        m = d["metrics"]
        table([("mode", d["mode"] + (" (ideal)" if d["ideal"] else " (closed loop)")),
               ("grid", f"{d['grid']['nx']} x {d['grid']['ny']} cells of {d['grid']['dx'] * 1e3:g} mm"),
               ("interior mean depth", f"{m['mean_depth_m'] * 1e6:.4g} um"),
               ("interior CoV", f"{m['interior_cov']:.4g}"),
               ("peak / interior mean", f"{m['peak_over_interior_mean']:.4g}"),
               ("max force", f"{m['max_force_n']:.4g} N"),
               ("elapsed", f"{d['elapsed_s']:.3f} s")] + ([("figures", str(out))] if out is not None else []))

    emit(res, as_json, human)


simulate.add_command(stroke)
