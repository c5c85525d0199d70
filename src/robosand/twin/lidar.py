"""The twin's LIDAR: a spinning 2-D line scanner carried along the gantry's travel (thesis 2.2.1).

The head spins in the plane x = x_line (across the travel) and measures the
range to the first surface along each beam; moving the gantry along x gives
one line per position, so the scan is organized as (line, beam). The thesis
gives no specification of the sensor; the geometry, noise and dropouts are
illustrative (config section ``scan``).

Ray casting is exact against the height field (table at z = 0 plus the
panel), vectorized over all rays at once: for each line the height profile is
sampled outward from below the head; the angle under which the head sees each
sample, accumulated as a running maximum, tells which sample is the first one
a beam can reach (occlusions and shadows included); a few bisection steps on
the exact height field narrow that bracket, and the hit is the intersection of
the beam with the chord across the bracket.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError
from .panels import Panel

TABLE, TOP, WALL = 0, 1, 2  # labels of the true hit surface
MISSING = -1


@dataclass
class LidarSpec:
    """Geometry and error model of the scanner (SI). Defaults: config section ``scan``."""

    height: float = 0.9
    half_fov: float = np.pi / 6
    scanner_y: float = 0.0
    margin: float = 0.1
    range_noise: float = 0.5e-3
    dropout_base: float = 0.002
    dropout_onset: float = np.pi / 3
    profile_step: float = 0.5e-3  # sample spacing of the height profile (m): below any feature of the panels
    bisections: int = 4

    @classmethod
    def from_config(cls, cfg) -> "LidarSpec":
        s = cfg.scan
        return cls(height=s.scanner_height, half_fov=s.half_fov, scanner_y=s.scanner_y, margin=s.margin,
                   range_noise=s.range_noise, dropout_base=s.dropout_base, dropout_onset=s.dropout_onset)


@dataclass
class Scan:
    """An organized scan: ``points`` is (lines, beams, 3) with NaN for dropouts.

    ``truth`` holds the noise-free hit points, ``label`` the surface hit (0 table,
    1 panel top, 2 panel side, -1 none), ``incidence`` the angle between the beam
    and the surface normal (rad), ``origins`` the head's position per line.
    """

    points: np.ndarray
    truth: np.ndarray
    label: np.ndarray
    incidence: np.ndarray
    dropped: np.ndarray
    origins: np.ndarray
    angles: np.ndarray
    panel: Panel
    elapsed_s: float = 0.0
    extra: dict = field(default_factory=dict)

    @property
    def shape(self) -> tuple[int, int]:
        return self.points.shape[:2]

    def to_cloud(self):
        """The valid returns as a :class:`robosand.perception.Cloud` with ``line`` and ``beam``."""
        from ..perception.io import Cloud

        ok = ~self.dropped
        li, be = np.nonzero(ok)
        return Cloud(points=self.points[ok], line=li.astype(np.int32), beam=be.astype(np.int32),
                     shape=self.shape)


def _field(panel: Panel, x, y):
    """Height of table-plus-panel at (x, y): the panel's top on its footprint, the table (0) elsewhere."""
    h, _, _ = panel.surface(x, y)
    return np.where(panel.contains(x, y), h, 0.0)


def _cast_half(panel: Panel, xs, y0, z0, theta, step, bisections):
    """Hits of beams at angles ``theta >= 0`` (from straight down, toward +y) for heads at (xs, y0, z0).

    Returns the hit's y and z, shape (lines, beams), and a bool "on a near-vertical chord" (a panel side).
    """
    L = xs.size
    B = theta.size
    reach = z0 * np.tan(theta.max()) + 2 * step if B else 0.0
    m = int(np.ceil(reach / step)) + 2
    ys = y0 + step * np.arange(m)
    H = _field(panel, xs[:, None], ys[None, :])                         # (L, m)
    # Angle from straight down under which the head sees each profile sample; the running maximum is the
    # horizon: a beam first meets the surface at the first sample whose horizon reaches the beam's angle.
    phi = np.arctan2(ys[None, :] - y0, z0 - H)
    horizon = np.maximum.accumulate(phi, axis=1)
    off = 4.0 * np.arange(L)[:, None]                                     # rows made globally sorted (phi < pi/2)
    j = np.searchsorted((horizon + off).ravel(), (theta[None, :] + off).ravel(), side="left")
    j = j.reshape(L, B) - (np.arange(L) * m)[:, None]
    miss = j >= m
    j = np.clip(j, 1, m - 1)
    lo = ys[j - 1]
    hi = ys[j]
    X = np.broadcast_to(xs[:, None], (L, B))
    s = np.sin(theta)[None, :]
    c = np.cos(theta)[None, :]

    def above(y):  # the surface at y is on or above the beam
        return (y - y0) * c - (z0 - _field(panel, X, y)) * s >= 0.0

    for _ in range(bisections):
        mid = 0.5 * (lo + hi)
        up = above(mid)
        hi = np.where(up, mid, hi)
        lo = np.where(up, lo, mid)
    hlo = _field(panel, X, lo)
    hhi = _field(panel, X, hi)
    # Intersect the beam (y0 + r s, z0 - r c) with the chord (lo, hlo)-(hi, hhi).
    dy = hi - lo
    dz = hhi - hlo
    det = -s * dz - c * dy
    det = np.where(np.abs(det) < 1e-300, 1e-300, det)
    t = np.clip((s * (hlo - z0) + c * (lo - y0)) / det, 0.0, 1.0)
    yh = lo + t * dy
    zh = hlo + t * dz
    wall = np.abs(dz) > 10.0 * np.abs(dy)
    yh = np.where(miss, np.nan, yh)
    zh = np.where(miss, np.nan, zh)
    return yh, zh, wall


def simulate_scan(panel: Panel, *, lines: int = 1000, beams: int = 1000, spec: LidarSpec | None = None,
                  seed: int | None = 0, names: dict[str, str] | None = None) -> Scan:
    """Scan ``panel`` on the table with the gantry LIDAR.

    Parameters
    ----------
    panel : Panel
        The part on the table.
    lines, beams : int
        Gantry positions along the travel (x) and beams across the field of view.
    spec : LidarSpec
        Scanner geometry and error model (range noise along the beam, dropouts rising as the
        incidence approaches 90 deg).
    seed : int
        Seed of the noise and dropouts.
    names : dict, optional
        What an error calls ``lines``, ``beams``, ``range_noise``, ``height`` and ``half_fov`` (a
        command passes its option names, e.g. ``{"lines": "--lines"}``); default the parameter's
        name, or the configuration key for the scanner's geometry.

    Returns
    -------
    Scan
    """
    spec = spec or LidarSpec()
    label = {"lines": "lines", "beams": "beams", "range_noise": "range_noise", "height": "scan.scanner_height",
             "half_fov": "scan.half_fov", **(names or {})}
    if lines < 1 or beams < 1:
        raise InputError(f"{label['lines']}/{label['beams']}: need at least 1 (got {lines}, {beams})")
    if lines * beams > 2e7:
        raise InputError(f"{label['lines']} x {label['beams']}: {lines * beams:.3g} rays is more than the twin's "
                         "2e7 limit")
    if not spec.height > panel.max_height:
        raise InputError(f"{label['height']}: the head ({spec.height} m) must be above the part "
                         f"({panel.max_height:.3g} m)")
    if not 0 < spec.half_fov < np.radians(80):
        raise InputError(f"{label['half_fov']}: half field of view must be in (0, 80) deg, "
                         f"got {np.degrees(spec.half_fov):g}")
    if spec.range_noise < 0:
        raise InputError(f"{label['range_noise']}: must not be negative")
    t0 = time.perf_counter()
    rng = np.random.default_rng(seed)
    xmin, xmax, _, _ = panel.bounds
    xs = np.linspace(xmin - spec.margin, xmax + spec.margin, lines) if lines > 1 else np.array([0.5 * (xmin + xmax)])
    ang = np.linspace(-spec.half_fov, spec.half_fov, beams) if beams > 1 else np.zeros(1)
    z0 = spec.height
    y0 = spec.scanner_y
    Y = np.empty((lines, beams))
    Z = np.empty((lines, beams))
    W = np.zeros((lines, beams), bool)
    pos = ang >= 0
    if pos.any():
        y, z, w = _cast_half(panel, xs, y0, z0, ang[pos], spec.profile_step, spec.bisections)
        Y[:, pos], Z[:, pos], W[:, pos] = y, z, w
    if (~pos).any():
        # Beams toward -y: mirror the panel about the head's y so the same code casts them.
        mir = _Mirror(panel, y0)
        y, z, w = _cast_half(mir, xs, y0, z0, -ang[~pos], spec.profile_step, spec.bisections)
        Y[:, ~pos], Z[:, ~pos], W[:, ~pos] = 2 * y0 - y, z, w
    X = np.broadcast_to(xs[:, None], (lines, beams))
    truth = np.stack([X, Y, Z], axis=-1)
    hit = np.isfinite(Y)
    on = panel.contains(X, Y) & hit
    label = np.full((lines, beams), MISSING, np.int8)
    label[hit] = TABLE
    label[on & ~W] = TOP
    label[hit & W] = WALL
    # Surface normal at the hit, for the incidence angle (side walls face the head, horizontally).
    n = np.zeros((lines, beams, 3))
    n[..., 2] = 1.0
    nt = panel.normal(X, Y)
    top = label == TOP
    n[top] = nt[top]
    wall = label == WALL
    n[wall] = 0.0
    n[wall, 1] = -np.sign(np.broadcast_to(ang, (lines, beams))[wall])
    d = np.stack([np.zeros((lines, beams)), np.broadcast_to(np.sin(ang), (lines, beams)),
                  np.broadcast_to(-np.cos(ang), (lines, beams))], axis=-1)
    cosi = np.abs(np.einsum("lbk,lbk->lb", d, n))
    inc = np.arccos(np.clip(cosi, 0.0, 1.0))
    # Range noise along the beam.
    origin = np.stack([xs, np.full(lines, y0), np.full(lines, z0)], axis=-1)
    r = np.linalg.norm(truth - origin[:, None, :], axis=-1)
    r_meas = r + spec.range_noise * rng.standard_normal((lines, beams))
    pts = origin[:, None, :] + r_meas[..., None] * d
    # Dropouts: a small base rate, and a probability rising to 1 as the incidence nears 90 deg.
    ramp = np.clip((inc - spec.dropout_onset) / (np.pi / 2 - spec.dropout_onset), 0.0, 1.0)
    p = spec.dropout_base + (1.0 - spec.dropout_base) * ramp ** 2
    dropped = (rng.random((lines, beams)) < p) | ~hit
    pts[dropped] = np.nan
    return Scan(points=pts, truth=truth, label=label, incidence=inc, dropped=dropped, origins=origin,
                angles=ang, panel=panel, elapsed_s=time.perf_counter() - t0)


class _Mirror:
    """A panel mirrored about y = y0 (duck-types :class:`Panel` for :func:`_field`)."""

    def __init__(self, panel: Panel, y0: float):
        self.p = panel
        self.y0 = y0

    def surface(self, x, y):
        return self.p.surface(x, 2 * self.y0 - np.asarray(y))

    def contains(self, x, y):
        return self.p.contains(x, 2 * self.y0 - np.asarray(y))
