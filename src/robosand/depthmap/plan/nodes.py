"""The plan's footprints at force nodes: a curved part's contact footprint, which narrows as the force falls.

:func:`cell_footprint` is a footprint on the plan's cells; the field's forward map (:class:`~.field.ForceField`)
holds one per force node ``f_max 2^-j`` and splits each cell's force between the two nodes around it
(:func:`hat_weights`, as :func:`~robosand.removal.removal_map` splits a sample): :func:`forward_nodes`.
"""

from __future__ import annotations

import math

import numpy as np

from ...removal import pad_kernel

__all__ = ["cell_footprint", "hat_weights", "forward_nodes"]


def cell_footprint(surface, centre, force, R: float, dx: float, k: float, fine: float = 2e-3) -> np.ndarray:
    """The contact footprint (:func:`~robosand.removal.contact_footprint`) on cells of ``dx``, each cell the
    mean of the pressure over it: solved on a lattice ``m`` times finer (``m`` odd, ``dx / m <= fine``) and
    summed ``m x m`` into the cells, so that a contact patch no wider than a cell or two (a curved part at a
    low force) keeps its force balance and its spread into the neighbouring cells. Same shape and
    normalization as :func:`~robosand.removal.pad_kernel` on ``dx``; ``force`` may be an array."""
    from ...removal import contact_footprint

    m = int(math.ceil(dx / fine))
    m += 1 - m % 2
    if m <= 1:
        return contact_footprint(surface, centre, force, R, dx, k)
    Kf = contact_footprint(surface, centre, np.atleast_1d(np.asarray(force, dtype=float)), R, dx / m, k)
    n = pad_kernel(R, dx).shape[0]
    hf, big = Kf.shape[-1] // 2, n * m
    if Kf.shape[-1] > big:
        raise ValueError(f"cell_footprint: fine kernel {Kf.shape[-1]} wider than {n} cells of {m}")
    pad = np.zeros(Kf.shape[:1] + (big, big))
    o = big // 2 - hf
    pad[:, o:o + Kf.shape[-1], o:o + Kf.shape[-1]] = Kf
    out = pad.reshape(-1, n, m, n, m).sum(axis=(2, 4)) / (m * m)  # mean relative pressure per cell
    return out[0] if np.ndim(force) == 0 else out


def hat_weights(nodes: np.ndarray, g: np.ndarray) -> np.ndarray:
    """Hat weights (nodes, layers, ny, nx) of each cell's force ``g`` between the force ``nodes`` (ascending; summing
    to 1; below the lowest node all on it, above the highest on that one)."""
    j = np.clip(np.searchsorted(nodes, g) - 1, 0, nodes.size - 2) if nodes.size > 1 else np.zeros(g.shape, int)
    w = np.zeros((nodes.size,) + g.shape)
    if nodes.size == 1:
        w[0] = 1.0
        return w
    lo, hi = nodes[j], nodes[j + 1]
    a = np.clip((g - lo) / (hi - lo), 0.0, 1.0)
    np.put_along_axis(w, j[None], (1.0 - a)[None], axis=0)
    np.put_along_axis(w, (j + 1)[None], a[None], axis=0)
    return w


def forward_nodes(tau: np.ndarray, g: np.ndarray, rho: float, nodes: np.ndarray, convs, mass, shape) -> np.ndarray:
    """Depth (m per cell) the layers ``g`` deposit over the times ``tau`` with the footprint at each cell's own force.

    ``convs[b]`` convolves with the footprint at ``nodes[b]``, ``mass(tau, g)`` is the field's time-weighted mass
    ``sum_l M(tau_l) g_l``, ``shape`` the grid's (the depth where no node carries force: zeros)."""
    # the footprint at each cell's own force: g split between the force nodes around it, each part
    # deposited with its node's footprint (the weights taken at the current field: a Gauss-Newton step)
    w = hat_weights(nodes, g)
    out = 0.0
    for b, conv in enumerate(convs):
        gb = g * w[b]
        if not gb.any():
            continue
        out = out + conv(mass(tau, gb))
    return rho * out if not np.isscalar(out) else np.zeros(shape)
