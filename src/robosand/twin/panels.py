"""The three test articles of thesis Appendix A as height fields on the table.

The thesis names the panels (a flat panel, a "moose nose" and a sidewall, the
latter two curved aircraft interior panels, App. A and ch. 4) but gives no
dimensions. The values below are illustrative: sizes of the order of small
interior panels that a 5 in sander can work (0.4-0.8 m), honeycomb-sandwich
thickness (1/2 in), curvature radii of a narrow-body fuselage (1.5 m) and a
doubly curved trim piece (about 0.7-1.1 m). The table is the plane z = 0; every
panel lies on it, so its top surface is its height field ``z = h(x, y) >= thickness``.

The API is small and vectorized, because the LIDAR twin, the operator loop and
the removal maps all evaluate it on large arrays::

    >>> p = get_panel("sidewall")
    >>> p.height([0.0, 1.0], [0.0, 0.0])   # NaN off the part
    array([0.0343..., nan])
    >>> p.normal(0.0, 0.1).shape
    (3,)
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ..errors import InputError

INCH = 0.0254

# name -> (shape, half length along x, half width along y, thickness, shape parameter, description)
# All illustrative: the thesis (App. A) names the panels but gives no dimensions.
PANEL_SPECS: dict[str, tuple] = {
    "flat": ("flat", 12 * INCH, 9 * INCH, 0.5 * INCH, 0.0,
             "flat panel, 24 x 18 in, 1/2 in thick (illustrative)"),
    "moose-nose": ("dome", 10 * INCH, 8 * INCH, 0.5 * INCH, 0.060,
                   "doubly curved 'moose nose', 20 x 16 in footprint, elliptic-paraboloid crown 60 mm above "
                   "its edges (illustrative)"),
    "sidewall": ("cylinder", 15 * INCH, 10 * INCH, 0.5 * INCH, 1.5,
                 "singly curved sidewall, 30 x 20 in (chord), cylinder of radius 1.5 m about x, convex side up "
                 "(illustrative: a narrow-body fuselage radius)"),
}


@dataclass(frozen=True)
class Bump:
    """A Gaussian bump added to the top surface (e.g. a Bondo repair): h += height exp(-r^2 / (2 sigma^2))."""

    height: float
    sigma: float
    x: float
    y: float


@dataclass(frozen=True)
class Panel:
    """A panel lying on the table (z = 0): a height field over a rectangle.

    Parameters
    ----------
    name : str
        ``flat``, ``moose-nose`` or ``sidewall`` (or a custom name).
    shape : str
        ``flat``, ``dome`` (elliptic paraboloid, doubly curved) or ``cylinder`` (axis along x).
    half_length, half_width : float
        Half extents along x and y (m); the panel is centred on ``(cx, cy)``.
    thickness : float
        Height of the top surface above the table at its lowest edge (m).
    param : float
        ``dome``: crown height above the edges' level (m); ``cylinder``: radius (m).
    """

    name: str
    shape: str
    half_length: float
    half_width: float
    thickness: float
    param: float = 0.0
    cx: float = 0.0
    cy: float = 0.0
    bumps: tuple = ()
    description: str = ""

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """(xmin, xmax, ymin, ymax) of the panel's footprint (m)."""
        return (self.cx - self.half_length, self.cx + self.half_length,
                self.cy - self.half_width, self.cy + self.half_width)

    def with_bump(self, height: float, sigma: float, x: float, y: float) -> "Panel":
        """A copy with one more Gaussian bump (height and sigma in m, centre (x, y) in m)."""
        if not (np.isfinite(height) and np.isfinite(sigma) and sigma > 0 and np.isfinite(x) and np.isfinite(y)):
            raise InputError(f"bump: height, sigma > 0, x and y must be finite (got {height}, {sigma}, {x}, {y})")
        return dataclasses.replace(self, bumps=self.bumps + (Bump(float(height), float(sigma), float(x), float(y)),))

    def contains(self, x, y) -> np.ndarray:
        """True where (x, y) lies on the panel's footprint (closed rectangle)."""
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        return (np.abs(x - self.cx) <= self.half_length) & (np.abs(y - self.cy) <= self.half_width)

    def surface(self, x, y) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Height and its gradient ``(h, dh/dx, dh/dy)`` of the top surface, extended past the footprint."""
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        u = x - self.cx
        v = y - self.cy
        if self.shape == "flat":
            h = np.full(np.broadcast(u, v).shape, self.thickness)
            hx = np.zeros_like(h)
            hy = np.zeros_like(h)
        elif self.shape == "dome":
            # Elliptic paraboloid: h = t + H (1 - (u/a)^2 / 2 - (v/b)^2 / 2); its corners sit at t.
            a2 = self.half_length ** 2
            b2 = self.half_width ** 2
            H = self.param
            h = self.thickness + H * (1.0 - 0.5 * (u * u / a2 + v * v / b2))
            hx = -H * u / a2 + 0.0 * v
            hy = -H * v / b2 + 0.0 * u
        elif self.shape == "cylinder":
            # Circular arc of radius R about the x axis, its two long edges at height t.
            R = self.param
            vv = np.minimum(v * v, 0.999 * R * R) + 0.0 * u
            root = np.sqrt(R * R - vv)
            h = self.thickness + root - np.sqrt(R * R - self.half_width ** 2)
            hx = np.zeros_like(h)
            hy = -(v + 0.0 * u) / root
        else:  # pragma: no cover - guarded by get_panel
            raise InputError(f"panel {self.name}: unknown shape {self.shape!r}")
        for b in self.bumps:
            dx = x - b.x
            dy = y - b.y
            g = b.height * np.exp(-(dx * dx + dy * dy) / (2.0 * b.sigma ** 2))
            h = h + g
            hx = hx - g * dx / b.sigma ** 2
            hy = hy - g * dy / b.sigma ** 2
        return h, hx, hy

    def height(self, x, y) -> np.ndarray:
        """Height of the top surface above the table (m); NaN off the part."""
        h, _, _ = self.surface(x, y)
        return np.where(self.contains(x, y), h, np.nan)

    def normal(self, x, y) -> np.ndarray:
        """Analytic unit normals of the top surface, shape ``(..., 3)``, pointing up; NaN off the part."""
        _, hx, hy = self.surface(x, y)
        n = np.stack([-hx, -hy, np.ones_like(hx)], axis=-1)
        n /= np.linalg.norm(n, axis=-1, keepdims=True)
        return np.where(self.contains(x, y)[..., None], n, np.nan)

    @property
    def max_height(self) -> float:
        """Highest point of the top surface (m), bumps included (an upper bound)."""
        base = self.thickness + (self.param if self.shape == "dome" else 0.0)
        if self.shape == "cylinder":
            R = self.param
            base = self.thickness + R - np.sqrt(R * R - self.half_width ** 2)
        return float(base + sum(max(b.height, 0.0) for b in self.bumps))


PANEL_NAMES = tuple(PANEL_SPECS)


def get_panel(name: str) -> Panel:
    """One of the three test articles of App. A: ``flat``, ``moose-nose`` or ``sidewall``."""
    try:
        shape, a, b, t, p, desc = PANEL_SPECS[name]
    except KeyError:
        raise InputError(f"--panel: unknown panel {name!r} (known: {', '.join(PANEL_SPECS)})") from None
    return Panel(name=name, shape=shape, half_length=a, half_width=b, thickness=t, param=p, description=desc)
