"""``robosand simulate target``: sand toward a target depth map (beyond the thesis)."""

from __future__ import annotations

import click

from ..depthmap.runs import MODES
from .common import Quantity, config_option, emit, json_option, load_cfg, out_option, table
from .common import FiniteRange  # float options: finite only
from .common import output_dir  # output folders and files: --overwrite

# what the library's errors call its parameters: this command's options
OPTIONS = {"mode": "--mode", "max_force": "--max-force", "depth": "--target", "periods": "--periods",
           "height": "--bump-height", "sigma": "--bump-sigma", "scan": "--scan", "passes": "--passes",
           "lane": "--lane", "speed": "--speed", "dx": "--grid", "pad_stiffness": "--pad-stiffness"}


def _xy(value: str) -> tuple[float, float]:
    from ..errors import InputError
    from ..units import parse_quantity

    parts = value.split(",")
    if len(parts) != 2:
        raise InputError(f"--bump-at: expected X,Y (e.g. 0,0 or 20mm,-10mm), got {value!r}")
    return tuple(parse_quantity(p.strip(), "length", name="--bump-at") for p in parts)


@click.command(name="target")
@click.option("--scenario", type=click.Choice(["stroke", "bump", "scan"]), default="bump", show_default=True,
              help="stroke: the thesis's stroke; bump: a Gaussian Bondo bump; scan: a scanned part (--scan).")
@click.option("--mode", "modes", type=click.Choice([*MODES, "all"]), multiple=True, default=("all",),
              show_default=True,
              help="Force law(s); repeat, or 'all'. optimum-loop: the optimum under the force loop's slew limits "
                   "(in 'all' without --ideal).")
@click.option("--ideal", is_flag=True, help="Force exactly as commanded, rpm constant (IdealForceLoop).")
@click.option("--max-force", type=Quantity("force", positive=True), default=None, help="Force bound (default 35N).")
@click.option("--target", "target_depth", type=Quantity("length", positive=True, hi=5e-3, what="a depth to sand"), default=None,
              help="stroke: uniform depth over the swept band (default 25um).")
@click.option("--periods", type=FiniteRange(min=0, max=1000, min_open=True), default=None, help="stroke: periods (default 4).")
@click.option("--bump-height", type=Quantity("length", positive=True, hi=0.02, what="a filler bump's height"), default=None, help="bump: height (default 50um).")
@click.option("--bump-sigma", type=Quantity("length", positive=True), default=None, help="bump: Gaussian sigma (default 60mm).")
@click.option("--bump-at", default="0,0", show_default=True, help="bump: centre X,Y (m, or with units).")
@click.option("--scan", "scan_path", type=click.Path(dir_okay=False), default=None,
              help="scan: the part's scan before sanding (PLY, PCD or NPY points in metres, z up).")
@click.option("--nominal", "nominal_path", type=click.Path(dir_okay=False), default=None,
              help="scan: the nominal contour (a CAD surface as points); default a robust fit to the scan.")
@click.option("--passes", type=click.IntRange(min=1), default=None, help="bump, scan: raster coverages (default 2, or as many as the job estimate says the target needs).")
@click.option("--lane", type=Quantity("length", positive=True), default=None,
              help="bump, scan: lane spacing (default 30mm).")
@click.option("--speed", type=Quantity("speed", positive=True), default=None,
              help="Path speed (stroke peak default 0.18m/s; raster default 0.15m/s).")
@click.option("--grid", "dx", type=Quantity("length", positive=True), default=None, help="Cell size (default 1mm).")
@click.option("--surface", "surface_spec", default="flat", show_default=True, metavar="SURFACE",
              help="The part under the pad: flat, curvature:KX,KY (1/m, positive where the part falls away "
                   "from the pad, as on a convex part) or panel:NAME (a test article's top surface).")
@click.option("--pad-stiffness", type=FiniteRange(min=0, max=1e10, min_open=True), default=None,
              help="Winkler modulus of the pad's compliant layer the stack plans with, Pa/m (default: the "
                   "profile's pad.json, else sander.pad_stiffness).")
@click.option("--save-maps", type=click.Path(dir_okay=False), default=None, help="Write x, y, depth, target (.npz).")
@click.option("--profile", "profile_dir", type=click.Path(file_okay=False), default=None,
              help="The cell profile (commission --out DIR) the stack runs on; default the thesis's values.")
@config_option
@json_option
@out_option
def target(scenario, modes, ideal, max_force, target_depth, periods, bump_height, bump_sigma, bump_at, scan_path,
           nominal_path, passes, lane, speed, dx, surface_spec, pad_stiffness, save_maps, profile_dir, config_path,
           as_json, out):
    """Sand toward a target depth map: constant force, constant MRR, the map-aware law, the optimum.

    \b
    Examples:
      robosand simulate target --scenario bump --ideal --json
      robosand simulate target --scenario stroke --target 25um --mode map-aware --mode optimum
      robosand simulate target --scenario bump --bump-height 30um --bump-at 20mm,0 --out figs/ --save-maps m.npz
      robosand simulate target --scenario scan --scan part.ply --nominal cad.ply --mode map-aware --mode optimum
      robosand simulate target --scenario bump --surface panel:sidewall --mode map-aware --mode optimum
      robosand simulate target --scenario bump --surface curvature:4,4 --pad-stiffness 1.2e6 --ideal

    \b
    With a --surface other than flat, the laws and the optimums use the pad's contact footprints on it
    (thesis 8.1) and the twin sands with its own pad on its own article.
    """
    from pathlib import Path

    from ..errors import InputError
    from ..depthmap.scenarios import bump_scenario, scan_scenario, stroke_scenario
    from ..depthmap.runs import IDEAL_MODES

    from ..app.offline import simulate_twin_target
    from ..profile import knowledge

    from .simulate import _describe, _parse_surface

    cfg = load_cfg(config_path)
    know = knowledge(profile_dir, cfg)  # the stack's knowledge; the twin's truth sands the part
    k = pad_stiffness if pad_stiffness is not None else (
        know.pad_stiffness if getattr(know, "pad_stiffness", None) is not None else cfg.sander.pad_stiffness)
    if not (k > 0 and k < float("inf")):
        raise InputError(f"--pad-stiffness: must be positive (Pa/m), got {k!r}")
    surface = _parse_surface(surface_spec)
    contact = None
    if surface is not None:  # the job estimate's coverages on the part's known surface, through the loop
        from ..app.contoured import estimate_contact

        contact = estimate_contact(cfg, surface, know, k, ideal=ideal, max_force=max_force)
    if save_maps is not None and not str(save_maps).endswith(".npz"):
        raise InputError(f"--save-maps: expected a .npz file name, got {save_maps!r}")
    if scenario != "scan" and (scan_path is not None or nominal_path is not None):
        raise InputError("--scan, --nominal: apply to --scenario scan")
    if scenario == "stroke":
        sc = stroke_scenario(cfg, depth=target_depth, periods=periods, speed=speed, dx=dx, names=OPTIONS)
    elif target_depth is not None:
        raise InputError(f"--target: applies to --scenario stroke; the {scenario}'s target is its excess")
    elif scenario == "scan":
        if scan_path is None:
            raise InputError("--scenario scan: give the part's scan, --scan FILE")
        from .common import busy

        with busy(as_json, "simulate target", f"the part from {scan_path}"):  # the scan's surface and target
            sc = scan_scenario(cfg, scan_path, nominal=nominal_path, lane=lane, speed=speed, passes=passes, dx=dx,
                               names=OPTIONS, know=know, max_force=max_force, contact=contact, ideal=ideal)
    else:
        sc = bump_scenario(cfg, height=bump_height, sigma=bump_sigma, at=_xy(bump_at), lane=lane, speed=speed,
                           passes=passes, dx=dx, names=OPTIONS, know=know, max_force=max_force, contact=contact, ideal=ideal)
    chosen = ((IDEAL_MODES if ideal else MODES) if "all" in modes else tuple(m for m in MODES if m in modes))
    from ..depthmap.estimate import estimate_text, job_estimate, scenario_plan

    estimate = job_estimate(sc.target, scenario_plan(sc, cfg), k_p=know.k_p, rpm=know.rpm, R=cfg.sander.pad_radius,
                            E=cfg.sander.eccentricity,
                            max_force=cfg.target.max_force if max_force is None else max_force, **(contact or {}))
    if not as_json:  # before the run: what the job holds and needs
        click.echo("\n".join(estimate_text(estimate)), err=True)
    if out is not None:
        out = output_dir(out)
    from .common import show_progress, stages

    with stages(show_progress(as_json), "simulate target") as tell:  # one bar, the mode named
        if surface is None:
            res = simulate_twin_target(cfg, sc, chosen, know, ideal=ideal, max_force=max_force, names=OPTIONS,
                                       progress=tell)
        else:
            from ..app.contoured import contoured_target

            res, _ = contoured_target(cfg, sc, chosen, know, surface, k, ideal=ideal, max_force=max_force,
                                      names=OPTIONS, progress=tell)
    if surface is None:  # the flat pad touches with its whole disk whenever it presses
        from ..depthmap.runs import mean_contact_area

        for r in res.values():
            r.metrics["contact_area_m2"] = mean_contact_area(None, k, sc.path.t, sc.path.xy, r.force,
                                                             cfg.sander.pad_radius)
    if save_maps is not None:
        import io as _io

        import numpy as np

        from ..io import atomic_write_bytes

        buf = _io.BytesIO()
        arrays = {"x": sc.grid.x, "y": sc.grid.y, "target": sc.target.depth,
                  "depth": res["map-aware" if "map-aware" in res else chosen[0]].depth}
        arrays.update({f"depth_{m.replace('-', '_')}": r.depth for m, r in res.items()})
        np.savez_compressed(buf, **arrays)
        atomic_write_bytes(Path(save_maps), buf.getvalue())
    if out is not None:
        from ..report import save_figure
        from ..report.sections_target import fig_target_centerlines, fig_target_forces, fig_target_maps

        save_figure(fig_target_maps(sc, res), out, f"target_{scenario}_maps")
        save_figure(fig_target_centerlines(sc, res), out, f"target_{scenario}_centerlines")
        save_figure(fig_target_forces(sc, res), out, f"target_{scenario}_forces")
    result = {"scenario": scenario, "ideal": bool(ideal), "profile": know.source, "grid": sc.grid.to_dict(), "info": sc.info,
              "surface": "flat" if surface is None else _describe(surface_spec, surface), "pad_stiffness": k,
              "job_estimate": estimate, "modes": {m: r.to_json() for m, r in res.items()}}
    if len(res) == 1:
        result["metrics"] = next(iter(res.values())).metrics
    else:
        result["metrics"] = {m: r.metrics for m, r in res.items()}

    def human(d):
        rows = []
        for m, r in d["modes"].items():
            mm = r["metrics"]
            rel = mm.get("rms_over_optimum")
            rows.append((m, f"rms {mm['rms_error_m'] * 1e6:.3g} um, left {mm['residual_max_m'] * 1e6:.3g} um, "
                            f"over {mm['oversand_max_m'] * 1e6:.3g} um, max {mm['max_force_n']:.3g} N"
                            + (f", x{rel:.2f} optimum" if rel is not None else "")
                            + (f", x{mm['rms_over_loop_optimum']:.2f} loop's optimum" if "rms_over_loop_optimum" in mm
                               else "") + f" ({r['elapsed_s']:.2f} s)"))
        table(rows, f"{d['scenario']} ({'ideal force loop' if d['ideal'] else 'the twin closed force loop'})")

    emit(result, as_json, human)
