"""The thesis stroke on a contoured part with the contact-aware constant-MRR law (thesis 6.2, 8.1).

Used by ``robosand simulate stroke --surface`` and the report's "Contoured panels" section.
"""

from __future__ import annotations

__all__ = ["realize_surface", "contact_stroke", "twin_k_p", "twin_pad_stiffness", "target_surfaces", "contoured_target", "scan_height_field",
           "operator_contact", "operator_mrr", "estimate_contact"]


def twin_k_p(cfg) -> float:
    """The k_p with which the twin's cell removes material (its truth: the stack never plans with it)."""
    from ..twin.cell import twin_cell

    return twin_cell(cfg).k_p


def twin_pad_stiffness(cfg) -> float:
    """The Winkler modulus of the twin's own pad (its truth, ``[twin.sander] pad_stiffness``: the stack plans with
    the profile's ``pad.json`` or ``sander.pad_stiffness``)."""
    from ..twin.pad import pad_modulus

    return pad_modulus(cfg)


def realize_surface(surface, grid):
    """A panel (a twin article) becomes its top surface sampled on ``grid`` as a height field."""
    if surface is None or hasattr(surface, "gap"):
        return surface
    import numpy as np

    from ..contact import HeightField

    X, Y = np.meshgrid(grid.x, grid.y)
    return HeightField(grid.x0, grid.y0, grid.dx, surface.height(X, Y), name=f"panel:{surface.name}")


def contact_stroke(cfg, surface, k: float, ideal: bool, *, depth=None, station: float = 4e-3, know=None,
                   memoryless: bool = False, loop_passes: int = 3, **kw):
    """The stroke at constant MRR with the contact-aware law.

    Default: the force planned along the known stroke (:class:`robosand.contact.stroke.StrokeForcePlan`: a force
    profile over the stroke's phase whose removal along the centreline is the flat part's centreline depth per
    pass over the interior, within the controller's force bound and the reference's slew, ``target.force_rate``).
    ``memoryless``: the law that holds C.1 at each instant (:class:`robosand.contact.mrr.PathContactMrrLaw`,
    stations every ``station`` metres along the stroke; ideal: the flat model's force at the nominal rpm mapped
    to the force with the same centreline integral on ``surface``).

    Ideal: the force as planned at the nominal orbit speed. Closed loop: the plan at the rpm model (the fixed
    point of the MRR law), corrected ``loop_passes`` times by what the stack's model of its loop (its controller
    on its model of the plant, :func:`robosand.closedloop.simulate_loop`) leaves of it (the stroke is known
    ahead, so the reference leads the loop's lag), is the loop's reference. The law plans with the stack's knowledge ``know`` (default
    the thesis's values); the twin's cell (plant, sander, k_p) sands.
    """
    import numpy as np

    from .. import scenarios
    from ..contact.mrr import PathContactMrrLaw
    from ..contact.stroke import StrokeForcePlan
    from ..profile import knowledge
    from ..twin.cell import twin_cell

    sd = cfg.sander
    A = cfg.stroke.amplitude if kw.get("amplitude") is None else kw["amplitude"]
    vmax = cfg.stroke.peak_speed if kw.get("peak_speed") is None else kw["peak_speed"]
    h = cfg.stroke.depth if depth is None else depth
    know = knowledge(None, cfg) if know is None else know
    cell = twin_cell(cfg)
    exact = kw.get("exact", True)

    def plan(omega=None):
        return StrokeForcePlan(know.rpm, know.k_p, sd.pad_radius, sd.eccentricity, k, surface, A, vmax, h,
                               cfg.controller.f_max, rate_max=cfg.target.force_rate, omega=omega, exact=exact)

    if memoryless:
        xs = np.arange(-A, A + 0.5 * station, station)
        law = PathContactMrrLaw(know.rpm, know.k_p, sd.pad_radius, sd.eccentricity, k,
                                surface, np.column_stack([xs, np.zeros_like(xs)]), cfg.controller.f_max)
    if ideal:
        r = scenarios.simulate_stroke(cfg, "constant-mrr", depth=depth, ideal=True, k_p_plan=know.k_p,
                                      k_p_removal=cell.k_p, **kw)
        r.force = law.equivalent(r.force, r.path.xy) if memoryless else plan(sd.orbit_speed).force(r.path.xy[:, 0])
        r.f_ref = r.force  # the map is redone on the surface by the caller
        return r

    from ..closedloop import simulate_loop

    def loop(cfg_, path, mode, f_ref_ideal, depth_):
        if memoryless:
            f_ref = law.force(h, path.v_l, path.xy)
        else:  # the plan, the reference corrected so that the stack's model of its loop delivers it
            f_ref = planned = plan().force(path.xy[:, 0])
            for _ in range(loop_passes):
                mr = simulate_loop(cfg_, path.t, path.v_l, f_ref, know=know)  # the stack's own model of the cell
                got = mr.force if mr.t.size == path.t.size else np.interp(path.t, mr.t, mr.force)
                f_ref = np.clip(f_ref + planned - got, 0.0, cfg.controller.f_max)
        lr = simulate_loop(cfg_, path.t, path.v_l, f_ref, know=know, cell=cell)
        if lr.t.size == path.t.size:
            return lr.force, lr.omega_m, lr.f_ref
        return (np.interp(path.t, lr.t, lr.force), np.interp(path.t, lr.t, lr.omega_m), f_ref)

    return scenarios.simulate_stroke(cfg, "constant-mrr", depth=depth, ideal=False, closed_loop=loop,
                                     k_p_plan=know.k_p, k_p_removal=cell.k_p, **kw)


def target_surfaces(cfg, surface, sc):
    """What ``simulate target --surface`` plans and sands with: ``(stack's surface, twin's surface, twin's
    pad modulus)``.

    A curvature is the same shape for both. A panel (a twin article): the stack plans on its nominal top
    surface (its CAD shape) sampled on the scenario's grid; the twin sands its own article, the panel
    with the scenario's bump on it, with its own pad (``[twin.sander] pad_stiffness``).
    """
    from ..twin.pad import pad_modulus

    k_twin = pad_modulus(cfg)
    if surface is None or hasattr(surface, "gap"):
        return surface, surface, k_twin
    truth = surface
    if "bump_height_m" in sc.info:
        cx, cy = sc.info["bump_at_m"]
        truth = surface.with_bump(sc.info["bump_height_m"], sc.info["bump_sigma_m"], cx, cy)
    return realize_surface(surface, sc.grid), realize_surface(truth, sc.grid), k_twin


def estimate_contact(cfg, surface, know, pad_stiffness: float, *, ideal: bool = False, max_force=None,
                     dx: float = 2e-3) -> dict:
    """What the job estimate of a curved part plans its coverages with (``bump_scenario(contact=...)``,
    :func:`robosand.depthmap.estimate.job_estimate`): the ``surface`` the stack knows (a panel: its nominal top
    surface sampled over the panel every ``dx``; a curvature as it is), the stack's ``pad_stiffness`` and, on the
    closed loop, the ``response`` measured on the stack's model of its loop (the profile's plant and controller,
    as the map-aware law measures it; None on the ideal loop)."""
    from ..removal import Grid

    if surface is not None and not hasattr(surface, "gap"):
        hl, hw = surface.half_length, surface.half_width
        surface = realize_surface(surface, Grid.covering(surface.cx - hl, surface.cx + hl, surface.cy - hw,
                                                         surface.cy + hw, dx))
    response = None
    if not ideal:
        from ..depthmap.forceloop import ClosedForceLoop, measure_response

        dt = 1.0 / cfg.target.rate
        response = measure_response(ClosedForceLoop.from_knowledge(cfg, know, dt),
                                    cfg.target.max_force if max_force is None else max_force, dt)
    return {"surface": surface, "pad_stiffness": float(pad_stiffness), "response": response}


def contoured_target(cfg, sc, modes, know, surface, pad_stiffness: float, *, ideal: bool = False, **kw):
    """``simulate target`` on a curved part: the laws and the optimums with contact footprints (the stack's
    ``surface`` and ``pad_stiffness``; the optimums, which know the truth, the twin's), the twin's removal
    with its own surface and pad (:func:`target_surfaces`)."""
    from .offline import simulate_twin_target

    known, true_surface, k_twin = target_surfaces(cfg, surface, sc)
    res = simulate_twin_target(cfg, sc, modes, know, ideal=ideal, surface=known, pad_stiffness=pad_stiffness,
                               removal_surface=true_surface, removal_pad_stiffness=k_twin, **kw)
    return res, k_twin


def scan_height_field(surface_map, smooth: float = 0.016):
    """The scan's surface map (:class:`robosand.perception.SurfaceMap`) as the height field the contact model
    reads: its heights on the part (NaN off it), smoothed by a normalized Gaussian of ``smooth`` (m; the
    LIDAR's noise is 0.5 mm, the pad's gaps on the panels a millimetre or two: a Gaussian keeps a quadratic
    surface's curvature and averages the noise over some hundred points)."""
    import numpy as np
    from scipy.ndimage import gaussian_filter

    from ..contact import HeightField

    on = np.asarray(surface_map.on, dtype=bool)
    z = np.where(on, surface_map.z, 0.0)
    s = smooth / surface_map.cell
    w = gaussian_filter(on.astype(float), s, mode="constant")
    zs = gaussian_filter(z, s, mode="constant") / np.where(w > 0, w, 1.0)
    return HeightField(surface_map.x0, surface_map.y0, surface_map.cell, np.where(on, zs, np.nan), name="scan")


def operator_contact(cfg, know, surface_map):
    """What the operator's loop knows of the contact on a curved part: ``(the scan's height field
    (:func:`scan_height_field`), the stack's pad modulus)``, the modulus the profile's ``pad.json``, else
    ``sander.pad_stiffness``."""
    k = know.pad_stiffness if getattr(know, "pad_stiffness", None) else cfg.sander.pad_stiffness
    return scan_height_field(surface_map), float(k)


def operator_mrr(cfg, know, surface_map):
    """The constant-MRR law's contact-aware depth per pass for the operator's loop on a curved part: C.1
    tabulated over the scan's surface (:class:`robosand.contact.mrr.SurfaceMrrLaw`) with the stack's pad
    modulus and rpm model (:func:`operator_contact`)."""
    from ..contact.mrr import SurfaceMrrLaw

    sd = cfg.sander
    hf, k = operator_contact(cfg, know, surface_map)
    return SurfaceMrrLaw(know.rpm, know.k_p, sd.pad_radius, sd.eccentricity, k, hf, surface_map.bounds,
                         cfg.safety.max_force)
