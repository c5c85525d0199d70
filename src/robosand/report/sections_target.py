"""Beyond the thesis: sanding toward a target depth map (map-aware force law vs the optimum)."""

from __future__ import annotations

import numpy as np

from . import Section, mpl


def fig_target_maps(sc, results: dict):
    """Error maps (depth - target) of every mode, and the target."""
    plt = mpl()
    n = len(results) + 1
    fig, axes = plt.subplots(1, n, figsize=(3.0 * n, 2.8 if sc.name == "bump" else 1.6), squeeze=False)
    ext = [e * 1e3 for e in sc.grid.extent]
    ax = axes[0, 0]
    im = ax.imshow(sc.target.depth * 1e6, origin="lower", extent=ext, cmap="magma", interpolation="nearest")
    ax.set_title("target (um)")
    fig.colorbar(im, ax=ax, shrink=0.8)
    lim = max(1e-9, max(float(np.nanmax(np.abs(np.where(sc.swept, r.depth - sc.target.depth, 0)))) for r in results.values()))
    lim = min(lim, 2 * sc.target.max) * 1e6
    for ax, (m, r) in zip(axes[0, 1:], results.items()):
        e = np.where(sc.swept, r.depth - sc.target.depth, np.nan) * 1e6
        im = ax.imshow(e, origin="lower", extent=ext, cmap="RdBu_r", vmin=-lim, vmax=lim, interpolation="nearest")
        ax.set_title(f"{m}: depth - target", fontsize=8)
        fig.colorbar(im, ax=ax, shrink=0.8)
    for ax in axes[0]:
        ax.grid(False)
        ax.set_xlabel("x (mm)")
    return fig


def fig_target_centerlines(sc, results: dict):
    """Depth and target on the row through the target's peak (y = 0 on the stroke)."""
    plt = mpl()
    j = int(np.unravel_index(np.argmax(sc.target.depth), sc.grid.shape)[0]) if sc.name == "bump" else \
        int(np.argmin(np.abs(sc.grid.y)))
    fig, ax = plt.subplots(figsize=(7.0, 3.0))
    x = sc.grid.x * 1e3
    ax.plot(x, sc.target.depth[j] * 1e6, "k--", lw=1.2, label="target")
    for m, r in results.items():
        ax.plot(x, r.depth[j] * 1e6, lw=1, label=m)
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("depth (um)")
    ax.set_title(f"{sc.name}: depth on y = {sc.grid.y[j] * 1e3:.0f} mm")
    ax.legend(fontsize=7)
    return fig


def fig_target_forces(sc, results: dict):
    """Actual normal force of every mode over the run."""
    plt = mpl()
    fig, ax = plt.subplots(figsize=(7.0, 2.8))
    for m, r in results.items():
        ax.plot(sc.path.t, r.force, lw=0.6, label=m)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("force (N)")
    ax.set_title(f"{sc.name}: normal force")
    ax.legend(fontsize=7)
    return fig


def section_target(ctx) -> Section:
    """The four modes side by side on the stroke and the bump (coarser grid with ctx.quick)."""
    from ..depthmap.scenarios import bump_scenario, stroke_scenario
    from ..depthmap.runs import run_modes

    cfg = ctx.cfg
    dx = 6e-3 if ctx.quick else 4e-3
    cfg = cfg.replace("target", segment=max(cfg.target.segment, 0.1))
    s = Section("Beyond the thesis: sanding toward a target depth map", "target",
                "Constant MRR (Eq. 3.19) evens the depth per pass, not the depth map. The map-aware law chooses the "
                "force every tick from the removal so far and the target under the pad; the optimum is the best "
                "force profile for the whole path known in advance (bounded least squares).")
    rows = []
    for name, sc in (("stroke", stroke_scenario(cfg, dx=dx)), ("bump", bump_scenario(cfg, dx=dx))):
        res = run_modes(cfg, sc, ideal=True)
        s.figure(fig_target_maps(sc, res), f"target_{name}_maps", ctx.fig_dir,
                 f"{name}: the target and each mode's error (depth - target) over the swept cells; red is over-sanded, "
                 "blue is material left.", "beyond the thesis (extends Figs. 7.1-7.3, section 7.1)")
        s.figure(fig_target_centerlines(sc, res), f"target_{name}_centerlines", ctx.fig_dir,
                 f"{name}: depth of every mode against the target on the row through the target's peak.",
                 "beyond the thesis (extends Fig. 7.3, section 7.1)")
        # and under the twin's closed force loop (Fig. 6.6), which slews: the law, and the best that loop allows
        twin = run_modes(cfg, sc, ("map-aware", "optimum-loop"), ideal=False)
        ref = res["optimum"].metrics["rms_error_m"]
        for loop, rr in (("ideal", res), ("twin loop", twin)):
            for m, r in rr.items():
                mm = r.metrics
                rel = mm["rms_error_m"] / ref if ref > 0 else float("nan")
                rows.append([name, loop, m, mm["rms_error_m"] * 1e6, mm["residual_max_m"] * 1e6,
                             mm["oversand_max_m"] * 1e6, mm["max_force_n"], rel, r.elapsed_s])
                s.metrics[f"{name}/{m}" if loop == "ideal" else f"{name}/twin/{m}"] = {**mm, "rms_over_optimum": rel}
    s.table(["scenario", "force loop", "mode", "RMS error (um)", "left (um)", "over-sanded (um)", "max force (N)",
             "RMS / optimum", "time (s)"], rows,
            f"{dx * 1e3:g} mm cells; errors over the cells the pad swept. Ideal: the force exactly as commanded; "
            "twin loop: the twin's FF + PI loop on the SEA plant, whose push-depth limits make it slew (35 N takes "
            "about 1 s to unload); optimum-loop: the best force profile that loop could deliver.")
    return s
