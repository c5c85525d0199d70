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
    if dimension is not None and dim != dimension:
        raise UnitError(f"{name}: {value!r} is not a {dimension.replace('_', ' ')} ({unit} measures {dim.replace('_', ' ')})")
    return x * factor


def units_for(dimension: str) -> list[str]:
    """The unit spellings accepted for ``dimension`` (for help texts)."""
    return [u for u, (d, _) in _UNITS.items() if d == dimension]
