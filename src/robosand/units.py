"""Quantities with units, for the edges (CLI options and config values).

Inside robosand everything is SI (m, s, N, Pa, rad/s, kg). A user may write a bare
SI number or a number with a unit: ``5um``, ``0.135m/s``, ``5946rpm``, ``6lbf``,
``1.13g/cm^3``, ``4.7625mm``, ``0.25s``, ``3/16in`` is *not* accepted (write
``0.1875in``).

>>> parse_quantity("5946rpm", "angular_velocity")
622.6636...
"""

from __future__ import annotations

import math
import re

from .errors import UnitError

_LBF = 4.4482216152605  # N per pound-force (exact definition via g0 = 9.80665)
_IN = 0.0254
RPM = 2.0 * math.pi / 60.0  # rad/s per rpm
LBF = _LBF

# unit -> (dimension, factor to SI)
_UNITS: dict[str, tuple[str, float]] = {
    # length
    "m": ("length", 1.0),
    "mm": ("length", 1e-3),
    "cm": ("length", 1e-2),
    "um": ("length", 1e-6),
    "µm": ("length", 1e-6),
    "nm": ("length", 1e-9),
    "in": ("length", _IN),
    "ft": ("length", 0.3048),
    # time
    "s": ("time", 1.0),
    "ms": ("time", 1e-3),
    "us": ("time", 1e-6),
    "min": ("time", 60.0),
    "h": ("time", 3600.0),
    # speed
    "m/s": ("speed", 1.0),
    "mm/s": ("speed", 1e-3),
    "cm/s": ("speed", 1e-2),
    "in/s": ("speed", _IN),
    "m/min": ("speed", 1.0 / 60.0),
    # acceleration
    "m/s^2": ("acceleration", 1.0),
    "m/s2": ("acceleration", 1.0),
    "mm/s^2": ("acceleration", 1e-3),
    # angular velocity
    "rad/s": ("angular_velocity", 1.0),
    "rpm": ("angular_velocity", 2.0 * math.pi / 60.0),
    "hz": ("frequency", 1.0),
    "Hz": ("frequency", 1.0),
    "khz": ("frequency", 1e3),
    "kHz": ("frequency", 1e3),
    # force
    "N": ("force", 1.0),
    "kN": ("force", 1e3),
    "lbf": ("force", _LBF),
    "lb": ("force", _LBF),
    "lbs": ("force", _LBF),
    "kgf": ("force", 9.80665),
    # force rate
    "N/s": ("force_rate", 1.0),
    # pressure
    "Pa": ("pressure", 1.0),
    "kPa": ("pressure", 1e3),
    "psi": ("pressure", _LBF / _IN**2),
    # mass
    "kg": ("mass", 1.0),
    "g": ("mass", 1e-3),
    "mg": ("mass", 1e-6),
    # density
    "kg/m^3": ("density", 1.0),
    "kg/m3": ("density", 1.0),
    "g/cm^3": ("density", 1e3),
    "g/cm3": ("density", 1e3),
    "g/cc": ("density", 1e3),
    # angle
    "rad": ("angle", 1.0),
    "deg": ("angle", math.pi / 180.0),
    # stiffness
    "N/m": ("stiffness", 1.0),
    "N/mm": ("stiffness", 1e3),
    # Preston constant k_p (m s^2 / kg == 1/Pa)
    "1/Pa": ("preston", 1.0),
    "m*s^2/kg": ("preston", 1.0),
    "ms^2/kg": ("preston", 1.0),
}

_NUM = re.compile(r"^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*(.*?)\s*$")


def parse_quantity(value: object, dimension: str | None = None, *, name: str = "value") -> float:
    """Parse ``value`` (a number, or a string with an optional unit) to an SI float.

    Parameters
    ----------
    value : float, int or str
        ``0.135``, ``"0.135"``, ``"0.135m/s"``, ``"5946 rpm"``.
    dimension : str, optional
        The expected dimension (``"length"``, ``"speed"``, ``"force"``, ...). A unit of
        another dimension is an error. ``None`` accepts bare numbers only.
    name : str
        What the value is called (an option or config key), used in error messages.

    Raises
    ------
    UnitError
        Naming ``name`` and the offending text.
    """
    if isinstance(value, bool):
        raise UnitError(f"{name}: expected a number, got {value!r}")
    if isinstance(value, (int, float)):
        x = float(value)
        if not math.isfinite(x):
            raise UnitError(f"{name}: {value!r} is not a finite number")
        return x
    if not isinstance(value, str):
        raise UnitError(f"{name}: expected a number or a string with a unit, got {value!r}")
    m = _NUM.match(value)
    if not m:
        raise UnitError(f"{name}: cannot read {value!r} as a number with a unit")
    x = float(m.group(1))
    unit = m.group(2)
    if not math.isfinite(x):
        raise UnitError(f"{name}: {value!r} is not a finite number")
    if unit == "":
        return x
    key = unit if unit in _UNITS else unit.replace(" ", "")
    if key not in _UNITS:
        raise UnitError(f"{name}: unknown unit {unit!r} in {value!r}")
    dim, factor = _UNITS[key]
    if dimension == "force" and dim == "mass":
        kgf = x * factor
        raise UnitError(f"{name}: {value!r} is a mass, not a force; {kgf:g} kgf = {kgf * 9.80665:.4g} N "
                        f"(write {kgf:g}kgf or {kgf * 9.80665:.4g}N)")
    if dimension is not None and dim != dimension:
        raise UnitError(f"{name}: {value!r} is not a {dimension.replace('_', ' ')} ({unit} measures {dim.replace('_', ' ')})")
    y = x * factor
    if not math.isfinite(y):
        raise UnitError(f"{name}: {value!r} is not a finite number in SI units")
    return y


# --------------------------------------------------------------------------------------------
# Plausible ranges: a bare number outside its range was most likely written in another unit
# --------------------------------------------------------------------------------------------

SI_UNIT = {"length": "m", "time": "s", "speed": "m/s", "acceleration": "m/s^2", "angular_velocity": "rad/s",
           "frequency": "Hz", "force": "N", "force_rate": "N/s", "pressure": "Pa", "mass": "kg",
           "density": "kg/m^3", "angle": "rad", "stiffness": "N/m", "preston": "1/Pa"}

# dimension -> (lowest, highest plausible SI value anywhere in a sanding cell, what a value of it is)
PLAUSIBLE: dict[str, tuple[float, float, str]] = {
    "length": (-20.0, 20.0, "a length in a sanding cell"),
    "time": (0.0, 30 * 86400.0, "a duration of sanding work"),
    "speed": (0.0, 10.0, "a sanding or robot speed"),
    "acceleration": (0.0, 1e3, "a robot acceleration"),
    "angular_velocity": (0.0, 1e5, "an orbit speed"),
    "frequency": (0.0, 1e6, "a loop or sample rate"),
    "force": (-5e3, 5e3, "a force on a sanding pad"),
    "force_rate": (0.0, 1e6, "a force rate"),
    "pressure": (0.0, 1e9, "a contact pressure"),
    "mass": (0.0, 1e4, "a mass in a sanding cell"),
    "density": (50.0, 25e3, "a solid's density"),
    "angle": (-2 * math.pi, 2 * math.pi, "an angle"),
    "stiffness": (0.0, 1e12, "a stiffness"),
    "preston": (1e-16, 1e-5, "a Preston constant"),
}

# the units a bare number was most likely meant in, by dimension (tried in this order)
_LIKELY = {"length": ("mm", "um"), "time": ("ms", "min"), "speed": ("mm/s",), "density": ("g/cm^3",),
           "force": ("N",), "frequency": ("kHz",), "angular_velocity": ("rpm",), "pressure": ("kPa",),
           "mass": ("g",), "angle": ("deg",), "stiffness": ("N/mm",), "acceleration": ("mm/s^2",)}


def plausible_range(dimension: str | None, lo: float | None = None, hi: float | None = None) -> tuple[float, float] | None:
    """The plausible SI range of a value of ``dimension``, narrowed by ``lo`` / ``hi`` (None: no range)."""
    base = PLAUSIBLE.get(dimension or "")
    if base is None and lo is None and hi is None:
        return None
    b_lo, b_hi = (base[0], base[1]) if base else (-math.inf, math.inf)
    return (b_lo if lo is None else lo, b_hi if hi is None else hi)


def format_range(dimension: str | None, rng: tuple[float, float] | None) -> str:
    """``0 .. 20 m`` (for docs and help)."""
    if rng is None:
        return ""
    unit = SI_UNIT.get(dimension or "", "")
    return f"{rng[0]:g} .. {rng[1]:g}{' ' + unit if unit else ''}"


def check_plausible(x: float, raw: object, dimension: str | None, name: str,
                    rng: tuple[float, float] | None = None, what: str | None = None) -> float:
    """Raise :class:`UnitError` when ``x`` (SI, parsed from ``raw``) is outside its plausible range.

    A bare number outside the range names the unit it was probably meant in:
    ``--density 1.13: 1.13 kg/m^3 is not a solid's density; did you mean 1.13g/cm^3?``
    """
    rng = rng if rng is not None else plausible_range(dimension)
    if rng is None or rng[0] <= x <= rng[1]:
        return x
    what = what or PLAUSIBLE.get(dimension or "", (0, 0, f"a plausible {dimension or 'value'}"))[2]
    unit = SI_UNIT.get(dimension or "", "")
    bare = isinstance(raw, (int, float)) or (isinstance(raw, str) and _NUM.match(raw) is not None
                                             and _NUM.match(raw).group(2) == "")
    msg = f"{name}: {x:g} {unit} is not {what} (plausible: {format_range(dimension, rng)})".replace("  ", " ")
    if bare:
        for u in _LIKELY.get(dimension or "", ()):
            y = x * _UNITS[u][1]
            if rng[0] <= y <= rng[1] and y != x:
                raw_txt = raw if isinstance(raw, str) else f"{raw:g}"
                msg = (f"{name}: {x:g} {unit} is not {what}; did you mean {str(raw_txt).strip()}{u}? "
                       f"(a bare number is SI, {unit}; plausible: {format_range(dimension, rng)})")
                break
    raise UnitError(msg)


def units_for(dimension: str) -> list[str]:
    """The unit spellings accepted for ``dimension`` (for help texts)."""
    return [u for u, (d, _) in _UNITS.items() if d == dimension]
