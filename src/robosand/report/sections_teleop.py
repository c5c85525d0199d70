"""Report section: the operator loop on the twin (2.2.2, Fig. 2.1) and the twin's Figs. 7.6-7.8."""

from __future__ import annotations

from . import Section
from .figures_teleop import fig_force_tracking, fig_run_heatmap


def section_teleop(ctx) -> Section:
    """Both modes of the scripted stroke through the whole loop: scan, MRR law, FF + PI, IK, twin."""
    from ..app.session import build_twin_run
    from ..runtime.numbers import fault_spans, removed_depth

    cfg = ctx.cfg
    s = Section("Chapter 7.2 on the twin: the operator loop sanding the stroke", "teleop",
                "The thesis's physical test (7.2) on the digital twin: the part is scanned with the LIDAR twin, "
                "the table removed and normals estimated (2.2.1); a scripted operator drives the sinusoidal stroke; "
                "every tick the loop of Fig. 2.1 computes the force reference, the FF + PI controller's push depth, "
                "the goal pose along the normal, inverse kinematics and the joint command, and the twin answers with "
                "force, rpm and removal.")
    rows = []
    for mode, fig in (("constant-force", "7.6"), ("constant-mrr", "7.7")):
        # on the demo's profile (its normalization offsets square the twin's tilting pad), else the thesis's values
        run = build_twin_run(cfg, mode=mode, rate=cfg.teleop.rate, seed=ctx.seed, know=ctx.cache.get("knowledge"))
        summ = run.loop.run(run.script.t_end + 0.5, realtime=False)
        s.figure(fig_run_heatmap(run, f"{mode.replace('-', ' ')}: depth removed by the twin"),
                 f"fig_7_{fig[-1]}_twin", ctx.fig_dir,
                 ("Depth the twin removed during one period of the stroke with a constant force: the stroke ends, "
                  "where the pad slows, are sanded deepest." if mode == "constant-force" else
                  "The same stroke with the constant-MRR force of Eq. 3.19: the sanding is even over the "
                  "interior of the stroke."),
                 f"the twin's analogue of thesis Fig. {fig}, section 7.2")
        if mode == "constant-mrr":
            s.figure(fig_force_tracking(run.loop.record.arrays(), cfg.devices.force_average_window), "fig_7_8_twin",
                     ctx.fig_dir,
                     "Desired force f_ref from the constant-MRR law and the measured force, raw and with a "
                     f"{cfg.devices.force_average_window:g} s moving average, through the closed loop of Fig. 6.6.",
                     "the twin's analogue of thesis Fig. 7.8, section 7.2")
        # the removed depth as teleop and analyze give it (predicted from the run's samples), and the twin's own
        loop = run.loop
        samples = loop.samples()
        unreliable, _ = fault_spans(samples, loop.supervisor.config, loop.supervisor.rpm_pinned)
        rem = removed_depth(samples, unreliable, cfg, k_p=run.knowledge.k_p).summary
        summ = {**summ, "removal": rem}
        d = run.backend.removal.depth
        rows.append([mode, summ["ticks"], summ["force_tracking_rmse_n"], summ["max_force_n"],
                     summ["tick_compute_p99_ms"], rem["max_depth_m"] * 1e6, d.max() * 1e6])
        s.metrics[mode] = summ
    s.table(["mode", "ticks", "force tracking RMSE (N)", "max force (N)", "tick compute p99 (ms)",
             "max depth (um)", "twin's max depth (um)"], rows,
            f"{cfg.teleop.rate:g} Hz loop on simulated time (--fast); RMSE of measured against desired force while "
            "sanding; max depth predicted from the measured force, path and rpm (the numbers teleop and analyze "
            "report for the run), beside the depth the twin removed. The loop uses the rate feed-forward (beyond the thesis; --thesis-controller turns it off).")
    return s
