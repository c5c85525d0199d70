"""Report section for thesis 2.2.1: the LIDAR scan of the part, table removal and normals."""

from __future__ import annotations

import numpy as np

from . import Section, mpl


def _scan_figure(scan, res, err_pts, err_deg):
    plt = mpl()
    fig, axes = plt.subplots(1, 2, figsize=(10.5, 4.0))
    ax = axes[0]
    z = scan.points[..., 2] * 1e3
    x0, x1 = scan.origins[0, 0], scan.origins[-1, 0]
    im = ax.imshow(z.T, origin="lower", aspect="auto", cmap="viridis",
                   extent=(x0, x1, np.degrees(scan.angles[0]), np.degrees(scan.angles[-1])))
    fig.colorbar(im, ax=ax, label="height z (mm)")
    ax.set_xlabel("gantry position x (m)  [line]")
    ax.set_ylabel("beam angle (deg)  [beam]")
    ax.set_title("Raw organized scan (white: dropouts)")
    ax.grid(False)
    ax = axes[1]
    sub = np.random.default_rng(0).permutation(len(err_pts))[:20000]  # a light figure: at most 20k dots
    sc = ax.scatter(err_pts[sub, 0], err_pts[sub, 1], c=err_deg[sub], s=2, cmap="magma", vmin=0,
                    vmax=max(float(np.percentile(err_deg, 99)), 0.5), rasterized=True)
    fig.colorbar(sc, ax=ax, label="normal error (deg)")
    P, N, li, be = res.cloud.points, res.cloud.normals, res.cloud.line, res.cloud.beam
    m = max(scan.shape[0] // 14, 1), max(scan.shape[1] // 16, 1)
    q = (li % m[0] == 0) & (be % m[1] == 0)                 # a coarse grid of arrows
    ax.quiver(P[q, 0], P[q, 1], N[q, 0], N[q, 1], color="tab:cyan", scale=4.0, width=0.004)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title("Part: normal error; arrows (nx, ny)")
    fig.tight_layout()
    return fig


def section_scan(ctx) -> Section:
    """Thesis 2.2.1: scan the sidewall panel with the twin's LIDAR, drop the table, estimate normals."""
    import time

    from ..perception import ProcessParams, SurfaceMap, process_cloud
    from ..twin.lidar import TABLE, TOP, LidarSpec, simulate_scan
    from ..twin.panels import get_panel

    cfg = ctx.cfg
    n = 300 if ctx.quick else 700
    panel = get_panel("sidewall")
    s = Section("Section 2.2.1: LIDAR scan, table removal and normals", "scan",
                "The gantry carries a spinning line scanner along its travel; RANSAC removes the points near the "
                "table plane, and the normals come from a least-squares plane fit over each point's neighbourhood "
                "(here a window of the scan's line/beam grid). The surface map built from them is what the "
                "operator loop queries at the commanded location (2.2.2).")
    scan = simulate_scan(panel, lines=n, beams=n, spec=LidarSpec.from_config(cfg), seed=ctx.seed)
    cloud = scan.to_cloud()
    params = ProcessParams.from_config(cfg)
    res = process_cloud(cloud, params)
    label = scan.label[cloud.line, cloud.beam]
    o = res.cloud
    truth = scan.truth[o.line, o.beam]
    on_top = scan.label[o.line, o.beam] == TOP
    nt = panel.normal(truth[:, 0], truth[:, 1])
    err = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", o.normals, nt), -1, 1)))
    spacing = max(np.diff(scan.origins[:, 0]).mean(), cfg.scan.scanner_height * np.diff(scan.angles).mean())
    margin = params.window * spacing
    x0, x1, y0, y1 = panel.bounds
    inner = on_top & (truth[:, 0] > x0 + margin) & (truth[:, 0] < x1 - margin) & (truth[:, 1] > y0 + margin) \
        & (truth[:, 1] < y1 - margin)
    s.figure(_scan_figure(scan, res, o.points[on_top], err[on_top]), "fig_scan", ctx.fig_dir,
             f"Left: the twin's {n} x {n} ray scan of the sidewall panel, coloured by height. Right: the part after "
             f"RANSAC table removal, coloured by the error of the {params.window} x {params.window}-window normals "
             "against the panel's analytic normals (largest at the edges, where windows are one-sided).",
             "illustrates thesis section 2.2.1 (the thesis has no figure of the scan)")
    t0 = time.perf_counter()
    sm = SurfaceMap.from_cloud(o.points, o.normals, cfg.scan.surface_cell)
    t_map = time.perf_counter() - t0
    ctx.cache["surface"] = sm
    tp = res.plane.coef
    removed = 100 * (1 - res.kept[label == TABLE].mean())
    kept = 100 * res.kept[label == TOP].mean()
    rows = [["rays (lines x beams)", f"{n} x {n}"], ["points in", res.points_in], ["points out (part)", len(o)],
            ["table plane a, b, c, d", "none found" if tp is None else ", ".join(f"{v:+.2e}" for v in tp)],
            ["table points removed (%)", f"{removed:.3f}"], ["panel points kept (%)", f"{kept:.3f}"],
            ["normals", res.method],
            ["normal error, interior median / p95 (deg)",
             f"{np.median(err[inner]):.3f} / {np.percentile(err[inner], 95):.3f}"],
            ["normal error, whole part p95 (deg)", f"{np.percentile(err[on_top], 95):.3f}"],
            ["twin scan (s)", f"{scan.elapsed_s:.3f}"]]
    rows += [[f"processing: {k.replace('_s', '')} (s)", f"{v:.3f}"] for k, v in res.timings.items()]
    rows.append(["surface map (s)", f"{t_map:.3f} ({sm.nx} x {sm.ny} cells of {sm.cell * 1e3:g} mm)"])
    s.table(["quantity", "value"], rows,
            f"Range noise {cfg.scan.range_noise * 1e3:g} mm (1 sigma); table threshold "
            f"{cfg.scan.table_threshold * 1e3:g} mm; interior: more than {margin * 1e3:.0f} mm from the panel edge.")
    s.metrics.update({"points_in": res.points_in, "points_out": len(o), "table_removed_percent": removed,
                      "panel_kept_percent": kept, "normal_error_median_deg": float(np.median(err[inner])),
                      "normal_error_p95_deg": float(np.percentile(err[inner], 95)),
                      "table_plane": None if tp is None else [float(v) for v in tp]})
    return s
