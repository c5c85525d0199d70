"""Removal-map simulator: the depth removed at every cell of a grid (thesis ch. 7).

The pad is a flat disk of radius ``R`` with uniform pressure ``f / (pi R^2)``;
a point under it loses material at Preston's rate (Eq. 3.1) with the mean
abrasive speed of Eq. 3.8 at the path's speed (Eq. 3.9). Sample ``i`` of a path
holds from ``t[i]`` to ``t[i+1]``, so it removes

    w_i = k_p * (f_i / (pi R^2)) * v(omega_i, v_l,i) * (t[i+1] - t[i])      (m)

under the whole pad centred at ``xy[i]``. The map is therefore a linear
superposition of pad footprints, ``depth = disk (*) sum_i w_i delta(x - xy_i)``:
the samples are deposited onto the grid (bilinear, so volume is conserved
exactly) and convolved once with the pad's disk by FFT. The cost is
O(samples) + O(cells log cells), nearly independent of the path's length,
instead of O(samples x cells) for evaluating the whole grid at every step.

:class:`RemovalMap` is the incremental form for a running loop: it stamps one
footprint per tick into the cells under the pad.

On a curved part (``surface=``, see :mod:`robosand.contact`) the pad's pressure is no longer
uniform: each sample deposits its contact pressure's footprint, the relative pressure
``p / (f / pi R^2)`` (which still integrates to ``pi R^2``, so volume is conserved). The footprint
depends only on the force and the shape under the pad, so samples are grouped by shape
(``surface.key``) and by force (geometric nodes ``f_max (1 + force_step)^-j``; a sample between two
nodes splits its weight linearly in force, exact wherever the pressure is affine in the force, as
in full contact) and each group is convolved once with its footprint.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from .flat import _as_samples, _deposit, _fft_convolve_valid, pad_kernel, path_speed, sample_weights
from .footprints import DEFAULT_PAD_STIFFNESS, _contact_map, contact_footprint, contact_footprints
from .grid import Grid, bin_points
from .incremental import RemovalMap, tick_depth

__all__ = ["Grid", "removal_map", "sample_weights", "pad_kernel", "RemovalMap", "path_speed", "bin_points",
           "contact_footprint", "contact_footprints", "DEFAULT_PAD_STIFFNESS"]


def removal_map(grid: Grid, t: ArrayLike, xy: ArrayLike, force: ArrayLike, omega_m: ArrayLike,
                k_p: float, R: float, E: float, *, exact: bool = True, surface=None,
                pad_stiffness: float = DEFAULT_PAD_STIFFNESS, force_step: float = 0.1) -> np.ndarray:
    """Depth removed (m) in every cell of ``grid`` by a sanded path.

    Parameters
    ----------
    grid : Grid
    t : (N,) array
        Sample times (s), non-decreasing. Sample ``i`` holds from ``t[i]`` to ``t[i+1]``.
    xy : (N, 2) array
        Pad centre (m).
    force : (N,) array or scalar
        Normal force (N); negative values count as zero.
    omega_m : (N,) array or scalar
        Orbit speed (rad/s).
    k_p, R, E : float
        Preston's constant (m s^2/kg), pad radius and orbit eccentricity (m).
    exact : bool
        Mean speed from Eq. 3.8 (default) or the simplified Eq. 3.17.
    surface : None, Curvature or HeightField
        The part's shape under the pad (:mod:`robosand.contact`); None is the flat part with
        uniform pressure (the thesis's model, unchanged).
    pad_stiffness : float
        Winkler modulus of the pad's compliant layer (Pa/m), used with ``surface``.
    force_step : float
        Relative spacing of the force nodes at which footprints are solved, with ``surface``.

    Returns
    -------
    (ny, nx) array of depth (m). ``depth.sum() * dx**2`` equals
    ``sum(k_p f v dt)`` whenever the pad stays on the grid.

    Examples
    --------
    >>> import numpy as np
    >>> g = Grid.covering(-0.1, 0.1, -0.1, 0.1, 1e-3)
    >>> t = np.linspace(0, 1, 101); xy = np.zeros((101, 2))
    >>> d = removal_map(g, t, xy, 20.0, 600.0, 1.4e-9, 0.0635, 0.0047625)
    >>> bool(abs(d.sum() * 1e-6 / (1.4e-9 * 20 * 600 * 0.0047625) - 1) < 1e-9)
    True
    """
    w = sample_weights(t, xy, force, omega_m, k_p, R, E, exact=exact)
    xy = np.asarray(xy, dtype=float)[:-1]
    if surface is not None:
        f = np.maximum(_as_samples("force", force, xy.shape[0] + 1)[:-1], 0.0)
        return _contact_map(grid, xy, w, f, float(R), surface, float(pad_stiffness), float(force_step))
    K = pad_kernel(float(R), float(grid.dx))
    h = K.shape[0] // 2
    D = _deposit(grid, h, xy, w)
    if not np.any(D):
        return np.zeros(grid.shape)
    out = _fft_convolve_valid(D, K, float(R), float(grid.dx))
    # FFT round-off leaves ~1e-16-relative noise where nothing was sanded; keep the map non-negative.
    np.maximum(out, 0.0, out=out)
    return out
