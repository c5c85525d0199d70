"""One typed configuration for a sanding cell, with the thesis's defaults.

A configuration is a tree of frozen dataclasses. Each field carries its
dimension (for unit parsing) and its source (a thesis section, or a note that
the value is illustrative because the thesis does not give it). A TOML file
overrides any subset::

    [sander]
    pad_radius = "63.5mm"
    orbit_speed = "5946rpm"

    [material]
    k_p = 1.362e-9

Unknown sections or keys, and values with a bad unit, are errors that name the
file and the key (:class:`~robosand.errors.InputError`).

Subsystems add their own section here (one dataclass, one field of
:class:`Config`), so that a single file configures a whole cell.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from ..errors import InputError, RobosandError
from ..units import LBF, RPM, check_plausible, parse_quantity, plausible_range  # noqa: F401 -- RPM, LBF re-exported

from .keys import INCH, q  # noqa: F401 -- re-exported
from .sections import SanderConfig, MaterialConfig, MotionConfig, StrokeConfig, TrialsConfig, SafetyConfig, DevicesConfig, TargetConfig, IdentificationConfig, ControllerConfig, ScanConfig, TeleopConfig  # noqa: F401
from .twin import _LEGACY, TwinTrialsConfig, TwinPlantConfig, TwinSanderConfig, TwinMaterialConfig, TwinNormalizationConfig, TwinConfig, PlantConfig  # noqa: F401


@dataclass(frozen=True)
class Config:
    """A whole cell's configuration. ``Config()`` is the thesis's defaults."""

    sander: SanderConfig = field(default_factory=SanderConfig)
    material: MaterialConfig = field(default_factory=MaterialConfig)
    motion: MotionConfig = field(default_factory=MotionConfig)
    stroke: StrokeConfig = field(default_factory=StrokeConfig)
    trials: TrialsConfig = field(default_factory=TrialsConfig)
    safety: SafetyConfig = field(default_factory=SafetyConfig)
    devices: DevicesConfig = field(default_factory=DevicesConfig)
    target: TargetConfig = field(default_factory=TargetConfig)
    identification: IdentificationConfig = field(default_factory=IdentificationConfig)
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    scan: ScanConfig = field(default_factory=ScanConfig)
    teleop: TeleopConfig = field(default_factory=TeleopConfig)
    twin: TwinConfig = field(default_factory=TwinConfig)

    def replace(self, section: str, **values: Any) -> "Config":
        """A copy with some values of one section replaced (SI floats).

        ``section`` is a section's name or dotted path (``"twin.plant"``); the deprecated names
        ``plant``, ``twin_sander`` and ``twin_trials`` route each key to its new place."""
        if section in _LEGACY:
            cfg = self
            for key, v in values.items():
                if key not in _LEGACY[section]:
                    raise TypeError(f"unknown key {section}.{key}")
                path, new = _LEGACY[section][key]
                cfg = cfg.replace(path, **{new: v})
            return cfg
        head, _, rest = section.partition(".")
        sub = getattr(self, head)
        if rest:
            new_sub = _replace_path(sub, rest, values)
        else:
            new_sub = dataclasses.replace(sub, **values)
        return dataclasses.replace(self, **{head: new_sub})

    # deprecated views, kept one release so that code reading the old sections keeps working
    @property
    def plant(self) -> PlantConfig:
        """Deprecated: the old ``[plant]`` section, assembled from ``twin.plant``, ``twin.normalization``
        and ``identification``."""
        tp, tn, ident = self.twin.plant, self.twin.normalization, self.identification
        vals = {}
        for old, (path, new) in _LEGACY["plant"].items():
            vals[old] = getattr({"twin.plant": tp, "twin.normalization": tn, "identification": ident}[path], new)
        return PlantConfig(**vals)

    @property
    def twin_sander(self) -> TwinSanderConfig:
        """Deprecated: ``twin.sander``."""
        return self.twin.sander

    @property
    def twin_trials(self) -> TwinTrialsConfig:
        """Deprecated: ``twin.trials``."""
        return self.twin.trials

    def to_dict(self) -> dict[str, Any]:
        """Plain nested dict of SI values (for ``--json`` and reports); ``twin`` nests its sections."""
        return _section_dict(self)

    def describe(self) -> list[dict[str, Any]]:
        """Rows ``{key, value, dimension, unit, source}`` for every value (README, ``config show``);
        ``unit`` is the SI unit of the value as stored ("" for a count, a flag, a name or a fraction)."""
        rows: list[dict[str, Any]] = []
        _describe(self, "", rows)
        return rows


def _is_group(obj: Any) -> bool:
    """A dataclass whose fields are all sections (``Config``, ``TwinConfig``)."""
    return dataclasses.is_dataclass(obj) and all(dataclasses.is_dataclass(getattr(obj, g.name)) for g in fields(obj))


def _replace_path(obj: Any, path: str, values: dict[str, Any]) -> Any:
    head, _, rest = path.partition(".")
    sub = getattr(obj, head)
    new = _replace_path(sub, rest, values) if rest else dataclasses.replace(sub, **values)
    return dataclasses.replace(obj, **{head: new})


def _section_dict(obj: Any) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for f in fields(obj):
        v = getattr(obj, f.name)
        out[f.name] = _section_dict(v) if dataclasses.is_dataclass(v) else _plain(v)
    return out


def _describe(obj: Any, prefix: str, rows: list[dict[str, Any]]) -> None:
    for g in fields(obj):
        v = getattr(obj, g.name)
        if dataclasses.is_dataclass(v):
            _describe(v, f"{prefix}{g.name}.", rows)
        else:
            rows.append({"key": f"{prefix}{g.name}", "value": _plain(v),
                         "dimension": g.metadata.get("dimension"), "unit": _unit(g),
                         "source": g.metadata.get("source", ""),
                         "range": list(g.metadata["range"]) if g.metadata.get("range") else None})


def _unit(f: dataclasses.Field) -> str:
    """The SI unit a field's value is stored in: its dimension's, else its ``unit`` metadata."""
    from ..units import SI_UNIT

    return f.metadata.get("unit") or SI_UNIT.get(f.metadata.get("dimension") or "", "")


def _plain(v: Any) -> Any:
    return list(v) if isinstance(v, tuple) else v


def _convert(raw: Any, f: dataclasses.Field, where: str) -> Any:
    dim = f.metadata.get("dimension")
    positive = f.metadata.get("positive", True)
    if dim == "count":
        if isinstance(raw, bool) or not isinstance(raw, int):
            raise InputError(f"{where}: expected a whole number, got {raw!r}")
        if positive and raw <= 0:
            raise InputError(f"{where}: must be positive, got {raw!r}")
        return raw
    if isinstance(f.default, bool):
        if not isinstance(raw, bool):
            raise InputError(f"{where}: expected true or false, got {raw!r}")
        return raw
    if isinstance(f.default, str):
        if not isinstance(raw, str):
            raise InputError(f"{where}: expected a string, got {raw!r}")
        return raw
    if isinstance(raw, list):
        vals = tuple(_convert_one(x, dim, f"{where}[{i}]", positive, f.metadata.get("range"))
                     for i, x in enumerate(raw))
        if not vals:
            raise InputError(f"{where}: expected at least one value")
        return vals
    return _convert_one(raw, dim, where, positive, f.metadata.get("range"))


def _convert_one(raw: Any, dim: str | None, where: str, positive: bool, rng=None) -> float:
    x = parse_quantity(raw, dim, name=where)
    if positive and not x > 0:
        raise InputError(f"{where}: must be positive, got {raw!r}")
    if not math.isfinite(x):
        raise InputError(f"{where}: {raw!r} is not a finite number")
    return check_plausible(x, raw, dim, where, rng)


REMOVED_KEYS = {
    "sander.pad_speed": "the pad's own rotation is neglected (Eq. 3.3): nothing read it",
    "sander.min_orbit_speed": "nothing read it (safety.orbit_speed_min is the orbit-speed fault limit)",
    "trials.forces": "the trials' forces are App. A's list (robosand.twin.trials.APPENDIX_A)",
    "trials.speeds": "the trials' speeds are App. A's list (robosand.twin.trials.APPENDIX_A)",
    "material.grit": "the abrasive's grit is in k_p (4: 120 grit), which calibration measures: nothing read it",
}
"""Keys that had no effect and were removed: still accepted for one release, with a warning."""


def config_from_dict(data: dict[str, Any], source: str = "config") -> Config:
    """Build a :class:`Config` from a nested dict (as read from TOML).

    A key of :data:`REMOVED_KEYS` is ignored with a one-line warning on stderr.
    ``[twin.plant]`` and the other twin tables arrive as ``data["twin"]["plant"]``. The old
    ``[plant]``, ``[twin_sander]`` and ``[twin_trials]`` keys still work for one release: each
    one prints a deprecation message on stderr naming its new place."""
    cfg = Config()
    sections = {f.name: f for f in fields(Config)}
    for sec_name, values in data.items():
        if sec_name in _LEGACY:
            if not isinstance(values, dict):
                raise InputError(f"{source}: [{sec_name}] must be a table of key = value")
            for key, raw in values.items():
                if key not in _LEGACY[sec_name]:
                    raise InputError(f"{source}: unknown key '{sec_name}.{key}' (known: {', '.join(_LEGACY[sec_name])})")
                path, new = _LEGACY[sec_name][key]
                _deprecated(f"{source}: [{sec_name}] {key} is deprecated; write [{path}] {new}")
                cfg = _apply(cfg, path, {new: raw}, source)
            continue
        if sec_name not in sections:
            known = list(sections) + list(_LEGACY)
            raise InputError(f"{source}: unknown section [{sec_name}] (known: {', '.join(known)})")
        cfg = _apply(cfg, sec_name, values, source)
    return cfg


def _deprecated(message: str) -> None:
    import sys

    print(f"robosand: warning: {message}", file=sys.stderr)


def _apply(cfg: Config, path: str, values: Any, source: str) -> Config:
    """Set the keys of the section at dotted ``path`` (a group such as ``twin`` recurses into its tables)."""
    if not isinstance(values, dict):
        raise InputError(f"{source}: [{path}] must be a table of key = value")
    sec = cfg
    for part in path.split("."):
        sec = getattr(sec, part)
    if _is_group(sec):
        subs = {g.name for g in fields(sec)}
        for name, sub_values in values.items():
            if name not in subs:
                raise InputError(f"{source}: unknown section [{path}.{name}] (known: "
                                 f"{', '.join(f'{path}.{n}' for n in subs)})")
            cfg = _apply(cfg, f"{path}.{name}", sub_values, source)
        return cfg
    known = {g.name: g for g in fields(sec)}
    updates = {}
    for key, raw in values.items():
        if key not in known and f"{path}.{key}" in REMOVED_KEYS:
            _deprecated(f"{source}: '{path}.{key}' is ignored: {REMOVED_KEYS[f'{path}.{key}']}")
            continue
        if key not in known:
            raise InputError(f"{source}: unknown key '{path}.{key}' (known: {', '.join(known)})")
        updates[key] = _convert(raw, known[key], f"{source}: {path}.{key}")
    return cfg.replace(path, **updates)


def load_config(path: str | Path | None) -> Config:
    """Read a TOML configuration file; ``None`` gives the defaults."""
    if path is None:
        return Config()
    from ..io import read_input_text

    p = Path(path)
    text = read_input_text(p, "config file", max_bytes=16 * 1024**2)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{p}: not valid TOML ({exc})") from None
    except RecursionError:
        raise InputError(f"{p}: not a configuration (its tables or arrays nest too deep)") from None
    try:
        return config_from_dict(data, str(p))
    except RobosandError:
        raise
