"""Report section for thesis 8.1: a compliant pad on contoured panels (contact pressure, removal, force laws)."""

from __future__ import annotations

import numpy as np

from . import Section, mpl

FORCE = 20.0  # N, the thesis stroke's constant force


def _pressure_cases(cfg, k: float):
    """(label, surface, centre) of the pressure maps: flat, the twin's sidewall and moose nose at their
    centres, a saddle, and a flat plate whose edge runs 30 mm from the pad's centre."""
    from ..contact import Curvature, HeightField
    from ..twin.panels import get_panel

    out = [("flat", None, (0.0, 0.0))]
    for name in ("sidewall", "moose-nose"):
        p = get_panel(name)
        x0, x1, y0, y1 = p.bounds
        hf = HeightField.from_function(p.height, x0, x1, y0, y1, 2e-3, name=f"panel:{name}")
        out.append((f"panel:{name}", hf, (0.5 * (x0 + x1), 0.5 * (y0 + y1))))
    out.append(("saddle 2, -2 /m", Curvature(2.0, -2.0), (0.0, 0.0)))
    edge = HeightField.from_function(lambda X, Y: np.where(X <= 0.03, 0.0, np.nan), -0.1, 0.1, -0.1, 0.1, 1e-3,
                                     name="edge")
    out.append(("pad over the edge", edge, (0.0, 0.0)))
    return out


def _pressure_figure(cases, cfg, k: float):
    from ..contact.mrr import disk_points
    from ..contact.pad import pressure, solve_approach

    R = cfg.sander.pad_radius
    n = 64
    offs, A = disk_points(R, n)
    h = 2 * R / n
    idx = np.round((offs + R) / h - 0.5).astype(int)
    plt = mpl()
    fig, axes = plt.subplots(1, len(cases), figsize=(3.0 * len(cases), 3.0))
    rows = []
    vmax = 0.0
    maps = []
    for label, surf, c in cases:
        if surf is None:
            gap = np.zeros(A.size)
        elif hasattr(surf, "kx"):  # a Curvature: the same shape everywhere
            gap = surf.gap(np.zeros((1, 2)), offs)[0]
        else:
            gap = surf.gap(np.asarray(c, dtype=float).reshape(1, 2), offs, A)[0]
        d = float(solve_approach(gap, A, FORCE, k))
        p = pressure(gap, d, k)
        img = np.full((n, n), np.nan)
        img[idx[:, 1], idx[:, 0]] = np.where(np.isfinite(gap), p, np.nan)
        maps.append(img)
        vmax = max(vmax, float(p.max()))
        area = float(A[p > 0].sum())
        rows.append([label, area * 1e4, 100 * area / (np.pi * R * R), float(p.max()) / 1e3,
                     float(p.max() * np.pi * R * R / FORCE)])
    for ax, (label, _, _), img in zip(axes, cases, maps):
        im = ax.imshow(img / 1e3, origin="lower", extent=(-R * 1e3, R * 1e3, -R * 1e3, R * 1e3), vmin=0,
                       vmax=vmax / 1e3, cmap="inferno", interpolation="nearest")
        ax.set_title(label, fontsize=9)
        ax.set_xlabel("x (mm)")
        ax.grid(False)
    axes[0].set_ylabel("y (mm)")
    fig.colorbar(im, ax=list(axes), label="pressure (kPa)", shrink=0.8)
    return fig, rows


def section_contact(ctx) -> Section:
    """Thesis 8.1: the Winkler pad's pressure on curved parts, and the stroke under three force laws."""
    import time

    from ..app.contoured import contact_stroke, realize_surface as _realize
    from ..removal import removal_map
    from ..scenarios import simulate_stroke, stroke_grid, stroke_metrics
    from ..contact import Curvature
    from ..twin.panels import get_panel

    t0 = time.perf_counter()
    cfg = ctx.cfg
    k = cfg.sander.pad_stiffness
    s = Section("Section 8.1: contoured panels", "contact",
                "A rigid-backed pad with a compliant layer of Winkler modulus k (Pa/m) presses "
                "p = k max(0, d - gap) on the part, the approach d balancing the force. On a flat part this is the "
                f"uniform f / (pi R^2) of Eq. 3.9; on a curved one the pad touches only part of its disk. Here "
                f"k = {k:.3g} Pa/m (sanding_sim_v2's value) and {FORCE:g} N.")
    cases = _pressure_cases(cfg, k)
    fig, rows = _pressure_figure(cases, cfg, k)
    s.figure(fig, "fig_contact_pressure", ctx.fig_dir,
             f"Contact pressure at {FORCE:g} N: flat, the twin's sidewall and moose nose at their centres, a saddle, "
             "and the pad hanging 33.5 mm over a plate's edge (no support there, more pressure on the rest).")
    s.table(["part", "contact area (cm^2)", "of the pad (%)", "peak pressure (kPa)", "peak / f/(pi R^2)"], rows)

    dx, rate = (4e-3, 100.0) if ctx.quick else (3e-3, 150.0)
    kw = dict(dx=dx, rate=rate, exact=True)
    grid = stroke_grid(cfg.stroke.amplitude, cfg.sander.pad_radius, dx)
    surfaces = [("flat", None), ("panel:sidewall", get_panel("sidewall")), ("panel:moose-nose", get_panel("moose-nose")),
                ("saddle 2, -2 /m", Curvature(2.0, -2.0)), ("curvature 8, 8 /m", Curvature(8.0, 8.0))]
    base = {m: simulate_stroke(cfg, m, **kw) for m in ("constant-force", "constant-mrr")}
    ref = {m: r.metrics["mean_depth_m"] for m, r in base.items()}
    sd, kp = cfg.sander, cfg.material.k_p

    def depth_on(surf, r):  # the run's forces and orbit speeds, the removal with the contact pressure
        p = r.path
        d = removal_map(grid, p.t, p.xy, r.force, r.omega_m, kp, sd.pad_radius, sd.eccentricity, exact=True,
                        surface=surf, pad_stiffness=k)
        return stroke_metrics(grid, d, p.amplitude, sd.pad_radius, r.force)

    table = []
    for label, surf in surfaces:
        surf = _realize(surf, grid)
        row = [label]
        for m in ("constant-force", "constant-mrr"):
            mt = depth_on(surf, base[m]) if surf is not None else base[m].metrics
            row += [mt["mean_depth_m"] * 1e6, 100 * (ref[m] / mt["mean_depth_m"] - 1)]
        if surf is None:
            mt = base["constant-mrr"].metrics
        else:
            mt = depth_on(surf, contact_stroke(cfg, surf, k, True, **kw))
        row += [mt["mean_depth_m"] * 1e6, mt["interior_cov"] * 100]
        table.append(row)
    s.table(["part", "constant force: depth (um)", "flat model's error (%)", "flat-model MRR: depth (um)",
             "flat model's error (%)", "contact-aware MRR: depth (um)", "its CoV (%)"], table,
            f"The thesis stroke (ideal, {dx * 1e3:g} mm grid) at {cfg.stroke.force:g} N and at "
            f"{cfg.stroke.depth * 1e6:g} um per pass: the interior mean centreline depth, and how far the flat "
            "model's prediction (the flat part's depth) is off on each part ((flat - actual) / actual). The "
            "contact-aware law keeps the flat part's depth per pass on every part.")
    s.text(f"Section time: {time.perf_counter() - t0:.2f} s.")
    return s
