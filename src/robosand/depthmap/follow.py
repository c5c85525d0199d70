"""A planned force field the loop can follow: the field's layers held to the loop's rise and fall along their motion.

Under a loop that slews (:func:`.forceloop.measure_response`: it rises and falls no faster than its measured rates), a
field the loop cannot follow is cut at execution: the field's brake (:meth:`.choice.FieldChoice._field_brake`) starts
the fall early, the rate limit holds the rise, and the impulse the plan counted on is lost without the plan knowing
(docs/target.md, "Curved parts": the moose nose under the default twin's loop delivered 123 Ns of the field's 172 Ns,
the peak 17 um short). :func:`follow_plan` plans the field with its layers projected onto what the loop can follow
along each layer's direction of motion, so the plan puts its impulse where the loop can deliver it and predicts what
is delivered.
"""

from __future__ import annotations

import numpy as np

__all__ = ["followable", "project", "follow_plan"]


def _passes(d):
    """The axes a layer of direction ``d`` is followed along: ``(axis, sign, scale)`` (axis 1 is x, the columns; 0
    is y, the rows; ``sign`` the way the pad moves along it). An axis-aligned layer: its axis, the loop's whole step
    per cell. A layer off both axes (a raster's move between coverages, direction ``u``): both axes, each cell-to-cell
    step within ``1 / (|u_x| + |u_y|)`` of the loop's (the change the pad meets along ``u`` is then within the loop's,
    as :class:`~.plan.ForceField`'s slew penalty takes it). A layer with no direction: none."""
    if d is None:
        return ()
    ux, uy = float(d[0]), float(d[1])
    ax, ay = abs(ux), abs(uy)
    if min(ax, ay) <= 1e-9 * max(ax, ay):
        return ((1, 1.0 if ux > 0 else -1.0, 1.0),) if ax >= ay else ((0, 1.0 if uy > 0 else -1.0, 1.0),)
    sc = 1.0 / (ax + ay)
    return ((1, 1.0 if ux > 0 else -1.0, sc), (0, 1.0 if uy > 0 else -1.0, sc))


def _along(layer: np.ndarray, axis: int, sign: float) -> np.ndarray:
    """A view of ``layer`` with ``axis`` last, running the way the pad moves."""
    lay = np.moveaxis(layer, axis, -1)
    return lay if sign > 0 else lay[..., ::-1]


def followable(g: np.ndarray, directions, rise_step, fall_step) -> np.ndarray:
    """The largest field at or below ``g`` (layers ``(l, ny, nx)``, N) that a loop rising at most ``rise_step(f)``
    and falling at most ``fall_step(f)`` newtons from one cell to the next (each at the level it leaves, the lower
    one, where both the saturated SEA's rates are the slower for a fall and the faster for a rise: ``(K d_max - f) /
    tau_1`` and ``(f - K d_min) / tau_1``) can follow along each layer's direction of motion. The fall pass runs
    against the motion (a force must start falling early enough to meet the field ahead, as the field's brake asks),
    the rise pass with it (the loop's rate limit); each only lowers the field. Layers with no axis direction are kept.
    """
    out = np.array(g, dtype=float, copy=True)
    for i, d in enumerate(directions):
        for ax, sg, sc in _passes(d):
            lay = _along(out[i], ax, sg)
            n = lay.shape[-1]
            for j in range(n - 2, -1, -1):  # a fall: the cell before at most one fall step above the next
                nxt = lay[..., j + 1]
                np.minimum(lay[..., j], nxt + sc * fall_step(nxt), out=lay[..., j])
            for j in range(1, n):  # a rise: one rise step above the cell before at most
                prev = lay[..., j - 1]
                np.minimum(lay[..., j], prev + sc * rise_step(prev), out=lay[..., j])
    return out


def _pairs(lay: np.ndarray, lo: np.ndarray, hi: np.ndarray, start: int) -> None:
    """Project each pair ``(j, j + 1)``, ``j = start, start + 2, ...``, of ``lay`` (the motion's axis last) onto
    ``-lo_j <= x_{j+1} - x_j <= hi_j`` in place (the least-squares move: half the excess on each cell)."""
    a, b = lay[..., start:-1:2], lay[..., start + 1::2]
    m = min(a.shape[-1], b.shape[-1])
    a, b = a[..., :m], b[..., :m]
    d = b - a
    ex = np.maximum(d - hi[..., start::2][..., :m], 0.0) - np.maximum(-lo[..., start::2][..., :m] - d, 0.0)
    a += 0.5 * ex
    b -= 0.5 * ex


def project(g: np.ndarray, directions, rise_step, fall_step, max_force: float, iterations: int = 60,
            tol: float = 0.05) -> np.ndarray:
    """A field near ``g`` the loop can follow: Dykstra's alternating projections of each layer onto the rise and fall
    limits between neighbouring cells along its motion (the pairs of even and of odd cells in turn, each pair's
    least-squares move half the excess on each cell; the limits taken at ``g``'s levels, a fall at the lower level
    and a rise at the higher, the slower of each) and onto ``[0, max_force]``, until no step exceeds its limit by more
    than ``tol`` newtons (or ``iterations``); then :func:`followable` (it only lowers) makes it exact. Unlike
    :func:`followable` it may also raise a cell: a force that cannot fall in time over-sands the field's tail a little,
    as the loop's optimum does, rather than give up its peak."""
    out = np.array(g, dtype=float, copy=True)
    for i, d in enumerate(directions):
        passes = _passes(d)
        if not passes:
            continue
        lims = []
        for ax, sg, sc in passes:
            lay = _along(out[i], ax, sg)
            lo_lv = np.minimum(lay[..., :-1], lay[..., 1:])
            hi_lv = np.maximum(lay[..., :-1], lay[..., 1:])
            lims.append((ax, sg, np.broadcast_to(sc * fall_step(lo_lv), lo_lv.shape),
                         np.broadcast_to(sc * rise_step(hi_lv), hi_lv.shape)))
        x = out[i].copy()
        incs = [np.zeros_like(x) for _ in range(2 * len(lims) + 1)]
        for _ in range(int(iterations)):
            k = 0
            for ax, sg, fall, rise in lims:
                for start in (0, 1):
                    y = x + incs[k]
                    z = y.copy()
                    _pairs(_along(z, ax, sg), fall, rise, start)
                    incs[k] = y - z
                    x = z
                    k += 1
            y = x + incs[k]
            x = np.clip(y, 0.0, max_force)
            incs[k] = y - x
            worst = 0.0
            for ax, sg, fall, rise in lims:
                dd = np.diff(_along(x, ax, sg), axis=-1)
                worst = max(worst, float(np.max(dd - rise)), float(np.max(-dd - fall)))
            if worst <= tol:
                break
        out[i] = x
    return followable(out, directions, rise_step, fall_step)


def follow_plan(field, r: np.ndarray, rho: float, iterations: int, every: int = 1) -> np.ndarray:
    """Plan ``field`` (a :class:`~.plan.ForceField` with ``slew_step`` and ``rise_step``) against the remaining ``r``
    (m) in ``iterations`` accelerated projected-gradient steps, the field projected onto what the loop can follow
    (:func:`project`) every ``every`` steps (the steps' momentum moved with it) and at the end: the field returned is
    followable."""
    every = max(1, int(every))
    done = 0
    while done < int(iterations):
        n = min(every, int(iterations) - done)
        g_old, t_old = field.g, field._t
        field.iterate(r, rho, n, momentum=True)
        done += n
        p = project(field.g, field.directions, field.rise_step, field.slew_step, field.max_force)
        # the accelerated step from the projected point (FISTA: y = p + (t_old - 1) / t_new (p - g_old))
        field._y = p + ((t_old - 1.0) / field._t) * (p - g_old) if n == 1 else p
        field.g = p
    return field.g
