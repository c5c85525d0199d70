"""The plan's slew penalty: a field the force loop can follow along the pad's motion.

A force loop that slews can follow a field only as steeply as its rise and fall rates allow, and the
direction matters: each layer of the field (:class:`~.field.ForceField`) is penalised along its own
direction of motion, ``slew_weight * ||Phi||^2 * sum(excess^2) / 2`` over the cell-to-cell steps beyond
the loop's; a layer for any direction along both axes either way; a layer off both axes (a raster's move
between coverages) along both, its steps scaled to the motion's.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["slew_sets", "slew_grad"]


def _oblique(d) -> bool:
    """A direction off both axes (a raster's move between coverages), not a lane's."""
    return abs(d[0]) > 1e-6 and abs(d[1]) > 1e-6


def slew_sets(directions) -> list:
    """Layers penalised together: ``(layers, axis, signs, scale)``; ``signs`` None for either way (any
    direction). A layer off both axes (direction ``u``) is penalised along both, each cell-to-cell step against
    ``scale = 1 / (|u_x| + |u_y|)`` of the loop's: the change the pad meets along ``u`` is then within the
    loop's. ``directions``: the field's, one per layer (None: any direction)."""
    sets = []
    anyl = [i for i, d in enumerate(directions) if d is None]
    for ax in (0, 1):
        if anyl:
            sets.append((_index(anyl), ax, None, 1.0))
        lay = [i for i, d in enumerate(directions)
               if d is not None and not _oblique(d) and (abs(d[0]) >= abs(d[1])) == (ax == 1)]
        if lay:  # axis 1 is x (columns), axis 0 is y (rows)
            sg = [math.copysign(1.0, directions[i][0 if ax == 1 else 1]) for i in lay]
            sets.append((_index(lay), ax, np.array(sg)[:, None, None], 1.0))
        for i, d in enumerate(directions):
            if d is not None and _oblique(d):
                sets.append((slice(i, i + 1), ax, np.array([math.copysign(1.0, d[0 if ax == 1 else 1])])[:, None, None],
                             1.0 / (abs(d[0]) + abs(d[1]))))
    return sets


def _index(lay: list):
    """Layers as a slice when they are consecutive (views, no copies), else an index array."""
    return slice(lay[0], lay[-1] + 1) if lay == list(range(lay[0], lay[-1] + 1)) else np.array(lay)


def slew_grad(g: np.ndarray, sets: list, slew_step, rise_step) -> np.ndarray:
    """Gradient of the slew penalty (per unit weight) at ``g``: the excess steps, pushed apart.

    ``sets`` from :func:`slew_sets`; ``slew_step(level)`` / ``rise_step(level)`` the largest fall / rise (N) from one
    cell to the next at force ``level`` (the field's parameters)."""
    out = np.zeros_like(g)
    fs = slew_step(g)  # each cell's step at its own level; a pair allows the lesser of its two
    rs = rise_step(g) if any(sg is not None for _, _, sg, _ in sets) else None
    for lay, ax, sgn, sc in sets:
        def along(a):  # the layers' cells with the penalised axis last (a view)
            return np.moveaxis(a[lay], ax + 1, -1)

        gl = along(g)
        fl = along(fs)
        fc = sc * np.minimum(fl[..., :-1], fl[..., 1:])
        dd = gl[..., 1:] - gl[..., :-1]  # change from a cell to the next one up the axis
        if sgn is None:
            ex = np.sign(dd) * np.maximum(np.abs(dd) - fc, 0.0)
        else:
            rl = along(rs)
            m = sgn * dd  # the change the moving pad meets
            ex = sgn * (np.maximum(m - sc * np.minimum(rl[..., :-1], rl[..., 1:]), 0.0) - np.maximum(-m - fc, 0.0))
        o = along(out)  # a view of out for consecutive layers (written in place), else a copy
        o[..., 1:] += ex
        o[..., :-1] -= ex
        if not isinstance(lay, slice):
            out[lay] = np.moveaxis(o, -1, ax + 1)
    return out
