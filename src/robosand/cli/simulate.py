"""``robosand simulate``: removal-map simulations (thesis ch. 7)."""

from __future__ import annotations

from pathlib import Path

import click

from ..control.laws import CONSTANT_MODES as STROKE_MODES
from . import lazy_group
from .common import Quantity, config_option, emit, json_option, load_cfg, out_option, table
from .common import FiniteRange  # float options: finite only
from .common import output_dir  # output folders and files: --overwrite


# what the library's errors call its parameters: this command's options
STROKE_OPTIONS = {"mode": "--mode", "force": "--force", "depth": "--depth", "periods": "--periods",
                  "amplitude": "--amplitude", "peak_speed": "--speed", "dx": "--grid", "rate": "--rate"}


@lazy_group("simulate", "Removal-map simulations (thesis ch. 7).")
def simulate():
    pass


@click.command(name="stroke")
@click.option("--mode", type=click.Choice(STROKE_MODES), default="constant-mrr", show_default=True,
              help="Force law: a constant force, or Eq. 3.19's force for a constant depth per pass.")
@click.option("--force", type=Quantity("force", nonnegative=True, hi=500.0, what="a sanding force"), default=None, help="Force for constant-force (default 20N).")
@click.option("--depth", type=Quantity("length", nonnegative=True, hi=1e-3, what="a depth per pass"), default=None, help="Depth per pass for constant-mrr (default 5um).")
@click.option("--periods", type=FiniteRange(min=0, max=1000, min_open=True), default=1.0, show_default=True, help="Stroke periods.")
@click.option("--amplitude", type=Quantity("length", positive=True), default=None, help="Stroke amplitude A (default 0.2m).")
@click.option("--speed", "peak_speed", type=Quantity("speed", positive=True), default=None, help="Peak speed (default 0.18m/s).")
@click.option("--grid", "dx", type=Quantity("length", positive=True), default=None, help="Cell size (default 1mm).")
@click.option("--rate", type=Quantity("frequency", positive=True, lo=1.0, hi=1e5, what="a loop rate"), default=None, help="Sample rate of the path (default 1kHz).")
@click.option("--ideal", is_flag=True, help="Force exactly as commanded, rpm constant (no force loop).")
@click.option("--simple", is_flag=True, help="Use the simplified speed Eq. 3.17/3.18 instead of Eq. 3.8/3.16.")
@click.option("--surface", "surface_spec", default="flat", show_default=True, metavar="SURFACE",
              help="The part under the pad: flat, curvature:KX,KY (1/m, positive where the part falls away "
                   "from the pad, as on a convex part) or panel:NAME (a test article's top surface).")
@click.option("--pad-stiffness", type=FiniteRange(min=0, max=1e10, min_open=True), default=None,
              help="Winkler modulus of the pad's compliant layer the stack plans with, Pa/m (default: the "
                   "profile's pad.json, else sander.pad_stiffness); the twin sands with its own pad.")
@click.option("--flat-law", is_flag=True,
              help="constant-mrr on a curved --surface: command the flat model's force (Eq. 3.19) instead of the "
                   "contact-aware law that keeps a flat part's centreline depth per pass (for comparison).")
@click.option("--memoryless", is_flag=True,
              help="constant-mrr on a curved --surface: the contact-aware law from the contact under the pad at the "
                   "centre's speed at each instant, instead of the force planned along the stroke (for comparison).")
@click.option("--profile", "profile_dir", type=click.Path(path_type=Path, file_okay=False), default=None,
              help="The cell profile (commission --out DIR) the stack runs on; default the thesis's values.")
@config_option
@json_option
@out_option
def stroke(mode, force, depth, periods, amplitude, peak_speed, dx, rate, ideal, simple, surface_spec, pad_stiffness,
           flat_law, memoryless, profile_dir, config_path, as_json, out):
    """The sinusoidal stroke x = A sin(2 pi t / T) on y = 0 (thesis 6.2, 7.1).

    \b
    Examples:
      robosand simulate stroke --ideal --mode constant-force --force 20N
      robosand simulate stroke --ideal --mode constant-mrr --depth 5um --json
      robosand simulate stroke --ideal --out figs/      # Figs. 7.1-7.3, both modes
      robosand simulate stroke --ideal --mode constant-force --surface curvature:8,8 --json
      robosand simulate stroke --ideal --surface panel:sidewall --pad-stiffness 1.41e6
      robosand simulate stroke --ideal --surface curvature:8,8 --flat-law   # the flat model's force

    \b
    With --mode constant-mrr and a --surface other than flat, the force is the contact-aware law's
    (the force planned along the known stroke so that the centreline gets a flat part's depth per pass
    over the interior, thesis 8.1); --memoryless holds that depth at each instant from the contact under
    the pad; --flat-law keeps the flat model's Eq. 3.19 force.
    """
    from ..errors import InputError
    from ..io import ensure_out_dir

    from ..app.offline import simulate_twin_stroke
    from ..profile import knowledge

    cfg = load_cfg(config_path)
    know = knowledge(profile_dir, cfg)  # the stack's knowledge; the twin's truth sands the part

    def simulate_stroke(cfg, mode, **kw):
        return simulate_twin_stroke(cfg, mode, know, ideal=ideal, **kw)  # without --ideal: Fig. 6.6's loop
    k = pad_stiffness if pad_stiffness is not None else (
        know.pad_stiffness if getattr(know, "pad_stiffness", None) is not None else cfg.sander.pad_stiffness)
    if not (k > 0 and k < float("inf")):
        raise InputError(f"--pad-stiffness: must be positive (Pa/m), got {k!r}")
    surface = _parse_surface(surface_spec)
    if out is not None:
        out = output_dir(out)
    kw = dict(force=force, depth=depth, periods=periods, dx=dx, amplitude=amplitude, peak_speed=peak_speed,
              rate=rate, exact=not simple, names=STROKE_OPTIONS)
    from ..app.contoured import contact_stroke, realize_surface as _realize

    if surface is not None:
        from ..scenarios import stroke_grid

        surface = _realize(surface, stroke_grid(cfg.stroke.amplitude if amplitude is None else amplitude,
                                                cfg.sander.pad_radius, cfg.stroke.grid if dx is None else dx))

    def run(m):
        contact = m == "constant-mrr" and surface is not None and not flat_law
        r_ = (contact_stroke(cfg, surface, k, ideal, know=know, memoryless=memoryless, **kw) if contact
              else simulate_stroke(cfg, m, **kw))
        r_.extra["law"] = (("contact-memoryless" if memoryless else "contact") if contact
                           else ("flat" if m == "constant-mrr" else "constant-force"))
        return _on_surface(r_, cfg, surface, not simple)

    from .common import show_progress, stages

    with stages(show_progress(as_json), "simulate stroke") as tell:  # the mode named; a solve, no fraction
        tell(mode)
        r = run(mode)
        if out is not None:
            from ..report import save_figure
            from ..report.figures import fig_centerlines, fig_removal_heatmap

            other = "constant-force" if mode == "constant-mrr" else "constant-mrr"
            tell(other)
            r2 = run(other)
            tell("figures")
            both = {mode: r, other: r2}
            for res in both.values():
                res.extra["R"] = cfg.sander.pad_radius
            small = amplitude is not None and amplitude < cfg.stroke.amplitude
            names = {"constant-force": "fig_7_4" if small else "fig_7_1", "constant-mrr": "fig_7_5" if small else "fig_7_2"}
            for m_, res in both.items():
                save_figure(fig_removal_heatmap(res, m_.replace("-", " ")), out, names[m_])
            # the centre lines of another stroke than the thesis's own are another figure: named by its amplitude
            a = cfg.stroke.amplitude if amplitude is None else amplitude
            line_name = "fig_7_3" if a == cfg.stroke.amplitude else f"fig_7_3_amplitude_{a * 1e3:g}mm"
            save_figure(fig_centerlines({k.replace("-", " "): v for k, v in both.items()}), out, line_name)
    res = r.to_json()
    res["profile"] = know.source
    res["surface"] = surface_spec if surface is None or surface_spec == "flat" else _describe(surface_spec, surface)
    res["pad_stiffness"] = k
    res["law"] = r.extra["law"]

    def human(d):
        m = d["metrics"]
        table([("mode", d["mode"] + (" (ideal)" if d["ideal"] else " (closed loop)") + f", {d['law']} law"),
               ("grid", f"{d['grid']['nx']} x {d['grid']['ny']} cells of {d['grid']['dx'] * 1e3:g} mm"),
               ("interior mean depth", f"{m['mean_depth_m'] * 1e6:.4g} um"),
               ("interior CoV", f"{m['interior_cov']:.4g}"),
               ("peak / interior mean", f"{m['peak_over_interior_mean']:.4g}"),
               ("max force", f"{m['max_force_n']:.4g} N"),
               ("surface", f"{d['surface']} (pad {d['pad_stiffness']:.4g} Pa/m)"),
               ("mean contact area", f"{m['contact_area_m2'] * 1e4:.4g} cm^2"),
               ("elapsed", f"{d['elapsed_s']:.3f} s")] + ([("figures", str(out))] if out is not None else []))

    emit(res, as_json, human)


def _describe(spec, surface) -> str:
    return spec if spec.startswith("panel:") else surface.describe()


def _parse_surface(spec: str):
    """``flat`` -> None; ``curvature:KX,KY`` -> Curvature; ``panel:NAME`` -> the panel's name (a string)."""
    from ..contact import parse_curvature
    from ..errors import InputError

    if spec == "flat":
        return None
    kind, sep, arg = spec.partition(":")
    if kind == "curvature" and sep:
        return parse_curvature(arg)
    if kind == "panel" and sep:
        from ..twin.panels import get_panel

        try:
            return get_panel(arg)
        except InputError:
            from ..twin.panels import PANEL_NAMES

            raise InputError(f"--surface: unknown panel {arg!r} (known: {', '.join(PANEL_NAMES)})") from None
    raise InputError(f"--surface: expected flat, curvature:KX,KY or panel:NAME, got {spec!r}")


def _on_surface(r, cfg, surface, exact: bool):
    """The stroke's removal map redone as the twin sands: the contact pressure on ``surface`` under the twin's
    own pad (``[twin.sander] pad_stiffness``) and its k_p, at the forces and orbit speeds the run delivered; its
    metrics, and the twin pad's mean contact area over the run."""
    import numpy as np

    from ..contact.mrr import contact_area
    from ..removal import removal_map
    from ..scenarios import stroke_metrics

    R, E = cfg.sander.pad_radius, cfg.sander.eccentricity
    from ..app.contoured import realize_surface, twin_k_p, twin_pad_stiffness

    k = twin_pad_stiffness(cfg)

    p = r.path
    surface = realize_surface(surface, r.grid)
    if surface is not None:
        r.depth = removal_map(r.grid, p.t, p.xy, r.force, r.omega_m, twin_k_p(cfg), R, E, exact=exact,
                              surface=surface, pad_stiffness=k)
        r.metrics = stroke_metrics(r.grid, r.depth, p.amplitude, R, r.force)
    # mean contact area over the run: time-weighted over at most 400 evenly spaced samples
    dt = np.diff(p.t)
    idx = np.unique(np.linspace(0, dt.size - 1, min(400, dt.size)).round().astype(int))
    f = np.asarray(r.force, dtype=float)[idx]
    if surface is None or not hasattr(surface, "key_rows") or surface.__class__.__name__ == "Curvature":
        a = contact_area(surface, np.zeros((1, 2)), f, k, R)
    else:  # one contact per sample, solved together
        a = contact_area(surface, p.xy[idx], f, k, R)
    r.metrics["contact_area_m2"] = float(np.sum(a * dt[idx]) / np.sum(dt[idx])) if np.sum(dt[idx]) > 0 else 0.0
    return r


simulate.add_command(stroke)
