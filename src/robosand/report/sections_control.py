"""Report chapter 6 (force and MRR control) and chapter 7.1 under the closed loop's dynamics."""

from __future__ import annotations

import numpy as np

from . import Section


def _plant(ctx):
    """The identified plant from ``ctx.cache`` (section_identification), else the thesis's nominal plant."""
    p = ctx.cache.get("plant")
    if p is not None:
        return p["continuous"]["num"], p["continuous"]["den"], "identified (ch. 5)"
    from ..profile import nominal_plant

    num, den = nominal_plant()
    return num, den, "nominal"


def section_control(ctx) -> Section:
    """Figs. 6.1, 6.3, 6.4, 6.5 (design on the identified plant), 6.7, 6.8 (closed MRR loop), design table.

    Leaves ``ctx.cache["gains"]`` (:class:`~robosand.control.design.Design`).
    """
    from ..closedloop import CellModel, simulate_mrr
    from ..control.design import closed_loop, design_controller, step_metrics
    from ..scenarios import stroke_path
    from ..profile import thesis_defaults
    from ..twin.truth import truth_table
    from .figures_control import fig_6_1, fig_6_3, fig_6_4, fig_6_5, fig_6_7, fig_6_8

    cfg = ctx.cfg
    c = cfg.controller
    num, den, src = _plant(ctx)
    d = design_controller(num, den, settling=c.settling_target, band=c.settling_band, scales=tuple(c.scales))
    s = Section("Chapter 6: force and material removal rate control", "control",
                f"The FF + PI force controller of Fig. 6.2 designed on the {src} plant: K_ff = 1/dcgain(G) (Eq. 6.1), "
                f"K_P for a {c.settling_target:g} s settling time, K_I minimizing the worst settling time over the "
                f"plant scaled x{min(c.scales):g} ... x{max(c.scales):g}. Gains are SI; divided by K_ff they compare "
                "with the thesis's dimensionless K_P = 18 and K_I = 15. Settling band "
                f"{c.settling_band * 100:g} %.")
    s.figure(fig_6_1(d), "fig_6_1", ctx.fig_dir,
             f"Step response of feed-forward alone: it reaches the reference but settles in {d.ff_settling_time_s:.1f} s, "
             "much slower than desired.", "reproduces thesis Fig. 6.1, section 6.1")
    s.figure(fig_6_3(d), "fig_6_3", ctx.fig_dir,
             "Theoretical closed-loop settling time (each pole as a pole pair, ln(1/band)/|Re p|) against the "
             f"proportional gain; K_P = {d.k_p_gain_normalized:.1f} K_ff meets {c.settling_target:g} s (thesis: 18).",
             "reproduces thesis Fig. 6.3, section 6.1")
    s.figure(fig_6_4(d), "fig_6_4", ctx.fig_dir,
             f"Step response with feed-forward and proportional gains: settles in {d.p_settling_time_s:.3f} s "
             "without overshoot (all closed-loop poles real).", "reproduces thesis Fig. 6.4, section 6.1")
    s.figure(fig_6_5(d), "fig_6_5", ctx.fig_dir,
             "The full controller on the plant multiplied by constants: the integral removes the steady-state error of "
             "the mis-scaled plants; a few percent of overshoot, as the thesis found.",
             "reproduces thesis Fig. 6.5, section 6.1")
    rows = [["feed-forward only", "", "", d.ff_settling_time_s, ""],
            ["FF + P", d.k_p_gain_normalized, "", d.p_settling_time_s, d.p_overshoot_percent],
            ["FF + PI", d.k_p_gain_normalized, d.k_i_gain_normalized, d.settling_time_s, d.overshoot_percent]]
    rows += [[f"FF + PI on {r['scale']:g} x G", "", "", r["settling_time_s"], r["overshoot_percent"]] for r in d.robustness]
    # the same gains on the twin's true plant (the gains must hold on the real arm)
    truth = truth_table(cfg)  # the twin's truth, beside the design on the identified plant
    poles = np.asarray(truth["plant_poles"], dtype=float)
    t_den = np.poly(poles)
    t_num = [truth["plant_dc_gain"] * t_den[-1]]
    ts_true, os_true, _, _ = step_metrics(*closed_loop(t_num, t_den, d.k_ff, d.k_p_gain, d.k_i_gain), c.settling_band)
    rows.append(["FF + PI on the twin's true plant", "", "", ts_true, os_true])
    s.table(["loop", "K_P / K_ff", "K_I / K_ff (1/s)", "settling time (s)", "overshoot (%)"], rows,
            f"K_ff = {d.k_ff:.5g} m/N, K_P = {d.k_p_gain:.5g} m/N, K_I = {d.k_i_gain:.5g} m/(N s). Thesis: K_P = 18, K_I = 15, "
            "about 0.25 s in most cases, about 1 s worst case.")

    rpm_model = ctx.cache.get("rpm_model") or thesis_defaults(cfg).rpm
    path = stroke_path(cfg.stroke.amplitude, cfg.stroke.peak_speed, 2.0, c.rate)
    # Fig. 6.7 as the thesis simulates it: the designed loop on the plant it was designed on
    model = CellModel(tuple(num), tuple(den), rpm_model, cfg.material.k_p, cfg.controller.ft_noise)
    res = simulate_mrr(cfg, path.t, path.v_l, rpm_model=rpm_model, design=d, cell=model, seed=ctx.seed)
    s.figure(fig_6_7(res, path.xy[:, 0]), "fig_6_7", ctx.fig_dir,
             f"The closed MRR loop of Fig. 6.6 on the sinusoidal stroke for {cfg.stroke.depth * 1e6:g} um per pass: "
             f"position, speed, commanded and controlled force (1 kHz, {src} plant, F/T noise), orbit speed.",
             "reproduces thesis Fig. 6.7, section 6.2")
    s.figure(fig_6_8(res, cfg), "fig_6_8", ctx.fig_dir,
             "Desired and simulated depth per pass (Eq. 3.18): spikes where the pad slows down, since v_l divides "
             "the force error there, small elsewhere.", "reproduces thesis Fig. 6.8, section 6.2")
    err = res.force - res.f_ref
    s.metrics.update({"k_ff": d.k_ff, "k_p_normalized": d.k_p_gain_normalized, "k_i_normalized": d.k_i_gain_normalized,
                      "p_settling_time_s": d.p_settling_time_s, "settling_time_s": d.settling_time_s,
                      "worst_settling_time_s": max(r["settling_time_s"] for r in d.robustness),
                      "true_plant_settling_time_s": ts_true, "true_plant_overshoot_percent": os_true,
                      "mrr_force_error_rms_n": float(np.sqrt(np.mean(err**2)))})
    ctx.cache["gains"] = d
    return s


def section_stroke_closed_loop(ctx) -> Section:
    """Chapter 7.1 under the force loop's dynamics (Figs. 7.1-7.3) and at the physical test's amplitude (7.4-7.5)."""
    from . import Section as _S
    from .sections import stroke_section

    ctx = _SubdirContext(ctx, "closed_loop")  # keep the ideal section's fig_7_*.png beside these
    a = stroke_section(ctx, ideal=False, title="Chapter 7.1: constant force vs constant MRR (closed loop)",
                       anchor="stroke-closed-loop",
                       intro="The stroke of 7.1 with the forces from the closed loop of Fig. 6.6 (FF + PI at 1 kHz on the "
                             "twin's plant, F/T noise) and the orbit speed from the rpm model.")
    b = stroke_section(ctx, ideal=False, amplitude=ctx.cfg.stroke.physical_amplitude, figs=("7.4", "7.5"),
                       title="small amplitude", anchor="stroke-small",
                       intro="")
    out = _S(a.title, a.anchor, a.intro)
    out.blocks = a.blocks
    out.text(f"At the amplitude of the physical test (7.2, A = {ctx.cfg.stroke.physical_amplitude * 1e3:g} mm):")
    out.blocks += b.blocks
    out.metrics = {"full": a.metrics, "physical_amplitude": b.metrics}
    return out


class _SubdirContext:
    """``ctx`` with figures in a subfolder (the closed-loop Figs. 7.x share names with the ideal ones)."""

    def __init__(self, ctx, sub: str):
        self._ctx = ctx
        self._sub = sub

    def __getattr__(self, name):
        return getattr(self._ctx, name)

    @property
    def fig_dir(self):
        from ..io import ensure_out_dir

        return ensure_out_dir(self._ctx.fig_dir / self._sub)
