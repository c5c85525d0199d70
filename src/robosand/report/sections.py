"""Core report sections: the model (ch. 3) and the stroke simulations (ch. 7.1)."""

from __future__ import annotations

from . import Section
from .figures import fig_3_2, fig_centerlines, fig_removal_heatmap


def section_model(ctx) -> Section:
    """Chapter 3: the MRR model and the accuracy of the simplified velocity (Fig. 3.2)."""
    from ..model import force_for_depth, mean_velocity, simple_velocity_error

    cfg = ctx.cfg
    sd = cfg.sander
    s = Section("Chapter 3: the material removal rate model", "model",
                "Preston's equation with the orbital sander's mean abrasive speed (Eqs. 3.1-3.19), "
                "inverted to give the force that keeps the depth per pass constant.")
    s.figure(fig_3_2(sd.eccentricity, vl_max=cfg.motion.max_speed), "fig_3_2", ctx.fig_dir,
             "Error of the simplified mean speed E*omega_m (Eq. 3.17) against the exact Eq. 3.8 over the "
             "thesis's range of orbit and linear speeds; the dashed line is 600 rad/s.",
             "reproduces thesis Fig. 3.2, section 3.7")
    err = 100 * float(simple_velocity_error(600.0, cfg.motion.max_speed, sd.eccentricity))
    rows = []
    for v in (0.0, 0.09, 0.135, 0.18):
        rows.append([v, float(mean_velocity(sd.orbit_speed, v, sd.eccentricity)),
                     float(force_for_depth(cfg.stroke.depth, v, sd.orbit_speed, cfg.material.k_p,
                                           sd.pad_radius, sd.eccentricity)) ])
    s.table(["v_l (m/s)", "mean speed, Eq. 3.8 (m/s)", f"force for {cfg.stroke.depth * 1e6:g} um/pass (N)"], rows,
            f"At {sd.orbit_speed * 60 / 6.283185307:.0f} rpm, R = {sd.pad_radius * 1e3:g} mm, "
            f"k_p = {cfg.material.k_p:.4g} m s^2/kg.")
    s.text(f"Error of Eq. 3.17 at 600 rad/s and {cfg.motion.max_speed} m/s: {err:.3f} % (thesis 3.7: about 0.1 %).")
    s.metrics["simple_error_percent_600rad_s"] = err
    return s


def stroke_section(ctx, *, ideal: bool, amplitude: float | None = None, figs=("7.1", "7.2", "7.3"),
                   title: str, anchor: str, intro: str) -> Section:
    """Both modes of the stroke on one configuration: two heatmaps, the centrelines, a metrics table."""
    from ..app.offline import simulate_twin_stroke
    from ..profile import knowledge

    cfg = ctx.cfg
    know = ctx.cache.get("knowledge") or knowledge(None, cfg)  # the stack plans with its knowledge

    def simulate(cfg, mode, **kw):  # on the twin: its k_p removes; without ideal, its closed loop (Fig. 6.6)
        return simulate_twin_stroke(cfg, mode, know, ideal=ideal, **kw)

    s = Section(title, anchor, intro)
    res = {}
    for mode in ("constant-force", "constant-mrr"):
        r = simulate(cfg, mode, amplitude=amplitude)
        r.extra["R"] = cfg.sander.pad_radius
        res[mode] = r
    A = res["constant-force"].path.amplitude
    cap_f = (f"Depth removed by one period of the stroke (A = {A * 1e3:g} mm, peak "
             f"{cfg.stroke.peak_speed} m/s) at a constant {cfg.stroke.force:g} N; the ends, where the pad slows "
             "to a stop, are sanded deepest.")
    cap_m = (f"The same stroke with the force of Eq. 3.19 for {cfg.stroke.depth * 1e6:g} um per pass at every "
             "instant: even in the interior, shallower within a pad radius of the ends.")
    kind = "ideal force and rpm" if ideal else "closed force loop and rpm model"
    s.figure(fig_removal_heatmap(res["constant-force"], f"Constant force ({kind})"), f"fig_{figs[0].replace('.', '_')}",
             ctx.fig_dir, cap_f, f"reproduces thesis Fig. {figs[0]}, section 7.1")
    s.figure(fig_removal_heatmap(res["constant-mrr"], f"Constant MRR ({kind})"), f"fig_{figs[1].replace('.', '_')}",
             ctx.fig_dir, cap_m, f"reproduces thesis Fig. {figs[1]}, section 7.1")
    if len(figs) > 2:
        s.figure(fig_centerlines({"constant force": res["constant-force"], "constant MRR": res["constant-mrr"]}),
                 f"fig_{figs[2].replace('.', '_')}", ctx.fig_dir,
                 "Depth on the centreline y = 0, each normalized by its interior mean (dotted: |x| = A - R): constant "
                 "force peaks at the stroke ends, constant MRR is flat and falls off within R of them.",
                 f"reproduces thesis Fig. {figs[2]}, section 7.1")
    rows = []
    for mode, r in res.items():
        m = r.metrics
        rows.append([mode, m["interior_cov"], m["peak_over_interior_mean"], m["mean_depth_m"] * 1e6, m["max_force_n"],
                     r.elapsed_s])
    s.table(["mode", "interior CoV", "peak / interior mean", "interior mean depth (um)", "max force (N)", "time (s)"],
            rows, "Interior: |x| <= A - R on y = 0. CoV: standard deviation over mean.")
    s.metrics.update({mode: r.metrics for mode, r in res.items()})
    return s


def section_stroke_ideal(ctx) -> Section:
    return stroke_section(ctx, ideal=True, title="Chapter 7.1: constant force vs constant MRR (ideal)",
                          anchor="stroke-ideal",
                          intro="The thesis's sinusoidal stroke simulated with the force exactly as commanded and the "
                                "orbit speed constant (--ideal).")
