"""A study's spec (TOML): the command, its fixed options, what varies and how; its cases.

::

    [sweep]
    command = "simulate target"   # any robosand command that prints --json
    samples = 200                 # random cases; without it, the full grid of the listed values
    seed = 1
    [fixed]                       # options of the command, as on its command line, or config keys
    scenario = "bump"
    grid = "4mm"
    ideal = true
    [vary]
    mode = { values = ["constant-mrr", "map-aware"] }
    "bump-height" = { uniform = ["30um", "60um"] }
    "material.k_p" = { normal = [1.362e-9, 2.263e-10] }

A key with a dot is a configuration key (``section.key``, or deeper for nested
sections): every case writes its own TOML with those keys and passes it with
``--config``. Any other key is a long option of the command. Values carry units
as on the command line. Distributions: ``values`` (a list), ``uniform = [low,
high]``, ``normal = [mean, sigma]``, ``lognormal = [median, sigma of ln]``.

Everything is checked before a case runs: an unknown key or option, a bad unit,
an empty range or a value the option refuses is an :class:`~robosand.errors.InputError`
naming the spec and the key.
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ...errors import InputError, RobosandError

DISTRIBUTIONS = ("values", "uniform", "normal", "lognormal")
# options the study itself owns: the output of a case is its JSON, its config is the case's TOML
RESERVED = {"json": "every case runs with --json", "out": "a case writes no figures",
            "config": "configuration keys go in [fixed] or [vary] as dotted keys",
            "save-maps": "use the sweep's --save-maps", "help": "not an option of a case"}


@dataclass(frozen=True)
class Param:
    """Where a spec key lands: a command option or a configuration key, and its dimension."""

    key: str
    kind: str  # "option" | "config"
    dimension: str | None  # a robosand.units dimension, or None for a bare number
    numeric: bool  # whether a distribution can draw it
    flag: bool = False
    multiple: bool = False


@dataclass(frozen=True)
class Vary:
    key: str
    dist: str
    args: tuple
    param: Param


@dataclass(frozen=True)
class Case:
    """One case: its number, the value of every varied key as given to the command, and in SI."""

    number: int
    values: dict
    si: dict


@dataclass(frozen=True)
class Spec:
    source: str
    text: str
    command: tuple[str, ...]
    samples: int | None
    seed: int
    fixed: dict
    vary: tuple[Vary, ...]
    params: dict  # key -> Param, for fixed and varied keys
    maps: bool  # the command writes maps (--save-maps FILE.npz)
    root: Any = field(default=None, repr=False, compare=False)  # the click group the command is under

    def cases(self) -> list[Case]:
        """Every case, numbered from 0; the same spec always gives the same cases."""
        import numpy as np

        if self.samples is None:
            combos = itertools.product(*(v.args for v in self.vary))
            rows = [dict(zip((v.key for v in self.vary), c)) for c in combos]
        else:
            rng = np.random.default_rng(self.seed)
            rows = []
            for _ in range(self.samples):
                row = {}
                for v in self.vary:
                    row[v.key] = _draw(rng, v)
                rows.append(row)
        return [Case(i, row, {k: si_value(self.params[k], x, f"{self.source}: [vary] {k}") for k, x in row.items()})
                for i, row in enumerate(rows)]


def _draw(rng, v: Vary):
    a, b = v.args
    if v.dist == "values":
        return v.args[int(rng.integers(len(v.args)))]
    if v.dist == "uniform":
        return float(rng.uniform(a, b))
    if v.dist == "normal":
        return float(rng.normal(a, b))
    return float(a * math.exp(rng.normal(0.0, b)))  # lognormal: median a, sigma of ln b


def si_value(p: Param, x: Any, where: str) -> Any:
    """A value in SI (numbers with units), or as given (choices, flags, whole numbers)."""
    from ...units import parse_quantity

    if isinstance(x, bool) or not p.numeric:
        return x
    if isinstance(x, (int, float, str)):
        try:
            return parse_quantity(x, p.dimension, name=where)
        except RobosandError:
            if isinstance(x, str) and p.dimension is None:
                return x
            raise
    return x


def resolve_command(root, words: tuple[str, ...], where: str):
    """The click command named by ``words`` (e.g. ``("simulate", "target")``) under the group ``root``."""
    import click

    cmd = root
    ctx = click.Context(root, info_name="robosand")
    for i, w in enumerate(words):
        sub = cmd.get_command(ctx, w) if isinstance(cmd, click.Group) else None
        if sub is None:
            raise InputError(f"{where}: no robosand command {' '.join(words[:i + 1])!r}")
        ctx = click.Context(sub, info_name=w, parent=ctx)
        cmd = sub
    if isinstance(cmd, click.Group):
        raise InputError(f"{where}: {' '.join(words)!r} is a group; name one of its commands "
                         f"({', '.join(cmd.list_commands(ctx))})")
    if not any(isinstance(p, click.Option) and "--json" in p.opts for p in cmd.params):
        raise InputError(f"{where}: {' '.join(words)!r} has no --json output")
    return cmd, ctx


def _options(cmd) -> dict:
    import click

    out = {}
    for p in cmd.params:
        if isinstance(p, click.Option):
            for o in p.opts + p.secondary_opts:
                if o.startswith("--"):
                    out[o[2:]] = p
    return out


def _config_field(key: str):
    """The dataclass field of a dotted configuration key (nested sections allowed), or None."""
    from ...config import Config

    cls = Config
    parts = key.split(".")
    for i, part in enumerate(parts):
        fs = {f.name: f for f in dataclasses.fields(cls)} if dataclasses.is_dataclass(cls) else {}
        f = fs.get(part)
        if f is None:
            return None
        if i == len(parts) - 1:
            return f
        cls = f.type if not isinstance(f.type, str) else _type_of(cls, part)
    return None


def _type_of(cls, name: str):
    default = next(f for f in dataclasses.fields(cls) if f.name == name)
    if default.default_factory is not dataclasses.MISSING:
        return type(default.default_factory())
    return type(default.default)


def _param(key: str, cmd, options: dict, where: str) -> Param:
    import click

    if "." in key:
        f = _config_field(key)
        if f is None:
            raise InputError(f"{where}: unknown configuration key {key!r}")
        dim = f.metadata.get("dimension")
        numeric = not isinstance(f.default, (bool, str)) and dim != "count"
        return Param(key, "config", dim, numeric)
    if key in RESERVED:
        raise InputError(f"{where}: option --{key} is not for a case ({RESERVED[key]})")
    p = options.get(key)
    if p is None:
        raise InputError(f"{where}: robosand {cmd.name} has no option --{key}")
    dim = getattr(p.type, "dimension", None)
    numeric = dim is not None or isinstance(p.type, (click.types.FloatParamType,))
    return Param(key, "option", dim, numeric, flag=bool(p.is_flag), multiple=bool(p.multiple))


def option_args(p: Param, value: Any, options: dict, where: str, ctx=None) -> list[str]:
    """The command-line arguments for one option value, checked by the option's own type."""
    import click

    opt = options[p.key]
    if p.flag:
        if not isinstance(value, bool):
            raise InputError(f"{where}: --{p.key} is a flag: expected true or false, got {value!r}")
        if value:
            return [f"--{p.key}"] if f"--{p.key}" in opt.opts else [opt.opts[0]]
        return [opt.secondary_opts[0]] if opt.secondary_opts else []
    items = value if (p.multiple and isinstance(value, list)) else [value]
    args = []
    for x in items:
        if isinstance(x, bool) or isinstance(x, (list, dict)):
            raise InputError(f"{where}: expected a number or a string, got {x!r}")
        s = x if isinstance(x, str) else repr(x)
        try:
            opt.type.convert(s, opt, ctx)
        except click.BadParameter as exc:
            raise InputError(f"{where}: {exc.format_message()}") from None
        args += [f"--{p.key}", s]
    return args


def si_text(p: Param, x: float) -> str:
    """A drawn SI value as a command-line string (with the SI unit, so no option reads it otherwise)."""
    from ...units import _UNITS

    if p.dimension is None:
        return repr(x)
    unit = next((u for u, (d, f) in _UNITS.items() if d == p.dimension and f == 1.0), "")
    return f"{x!r}{unit}"


def _check_config(pairs: dict, where: str) -> None:
    from ...config import config_from_dict

    config_from_dict(nest(pairs), where)


def nest(pairs: dict) -> dict:
    """``{"a.b.c": 1}`` -> ``{"a": {"b": {"c": 1}}}``."""
    out: dict = {}
    for key, value in pairs.items():
        d = out
        *path, last = key.split(".")
        for part in path:
            d = d.setdefault(part, {})
        d[last] = value
    return out


def toml_text(pairs: dict) -> str:
    """A TOML file of dotted keys (one table per section)."""
    tables: dict[str, list[str]] = {}
    for key, value in pairs.items():
        sec, _, name = key.rpartition(".")
        tables.setdefault(sec, []).append(f"{name} = {_toml_value(value)}")
    return "".join(f"[{sec}]\n" + "\n".join(lines) + "\n\n" for sec, lines in tables.items())


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        if not math.isfinite(v):
            raise InputError(f"{v!r} is not a finite number")
        return repr(v)
    if isinstance(v, int):
        return str(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise InputError(f"cannot write {v!r} to TOML")


def case_value_text(p: Param, x: Any) -> Any:
    """A case's value as the command or the config file takes it (drawn floats in SI)."""
    if isinstance(x, float) and p.kind == "option":
        return si_text(p, x)
    return x


def load_spec(path: str | Path, *, root) -> Spec:
    """Read and check a spec against the commands of the click group ``root`` (``robosand.cli.cli``);
    every error names the spec file and the key."""
    from ...io import read_input_text

    p = Path(path)
    text = read_input_text(p, "sweep spec")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{p}: not valid TOML ({exc})") from None
    return parse_spec(data, str(p), text, root=root)


def parse_spec(data: dict, source: str = "spec", text: str = "", *, root) -> Spec:
    for sec in data:
        if sec not in ("sweep", "fixed", "vary"):
            raise InputError(f"{source}: unknown section [{sec}] (known: sweep, fixed, vary)")
    head = data.get("sweep")
    if not isinstance(head, dict):
        raise InputError(f"{source}: missing [sweep] table (command, samples, seed)")
    for k in head:
        if k not in ("command", "samples", "seed"):
            raise InputError(f"{source}: unknown key 'sweep.{k}' (known: command, samples, seed)")
    command = head.get("command")
    if not isinstance(command, str) or not command.split():
        raise InputError(f"{source}: sweep.command: expected a robosand command, e.g. \"simulate target\"")
    words = tuple(command.split())
    if words[0] == "robosand":
        words = words[1:]
    samples = head.get("samples")
    if samples is not None and (isinstance(samples, bool) or not isinstance(samples, int) or samples < 1):
        raise InputError(f"{source}: sweep.samples: expected a whole number >= 1, got {samples!r}")
    seed = head.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise InputError(f"{source}: sweep.seed: expected a whole number >= 0, got {seed!r}")
    fixed = data.get("fixed", {})
    vary_t = data.get("vary", {})
    for name, t in (("fixed", fixed), ("vary", vary_t)):
        if not isinstance(t, dict):
            raise InputError(f"{source}: [{name}] must be a table of key = value")
    cmd, ctx = resolve_command(root, words, f"{source}: sweep.command")
    options = _options(cmd)
    params: dict = {}
    for k in list(fixed) + list(vary_t):
        if k in fixed and k in vary_t:
            raise InputError(f"{source}: {k!r} is both in [fixed] and in [vary]")
        where = f"{source}: [{'fixed' if k in fixed else 'vary'}] {k}"
        params[k] = _param(k, cmd, options, where)
    config_fixed = {}
    for k, x in fixed.items():
        where = f"{source}: [fixed] {k}"
        if params[k].kind == "option":
            option_args(params[k], x, options, where, ctx)
        else:
            config_fixed[k] = x
            _check_config({k: x}, f"{source}: [fixed]")
    vary = []
    for k, spec in vary_t.items():
        where = f"{source}: [vary] {k}"
        par = params[k]
        if not isinstance(spec, dict) or len(spec) != 1 or next(iter(spec)) not in DISTRIBUTIONS:
            raise InputError(f"{where}: expected one of {{ {' | '.join(d + ' = [...]' for d in DISTRIBUTIONS)} }}")
        dist, args = next(iter(spec.items()))
        if not isinstance(args, list) or not args:
            raise InputError(f"{where}: {dist}: expected a non-empty list")
        if dist == "values":
            for x in args:
                if par.kind == "option":
                    option_args(par, x, options, where, ctx)
                else:
                    _check_config({k: x}, f"{source}: [vary]")
            vary.append(Vary(k, dist, tuple(args), par))
            continue
        if samples is None:
            raise InputError(f"{where}: {dist}: a distribution needs sweep.samples (the number of random cases)")
        if not par.numeric or par.flag:
            raise InputError(f"{where}: {dist}: not a real-valued quantity; use values = [...]")
        if len(args) != 2:
            raise InputError(f"{where}: {dist}: expected two numbers, got {len(args)}")
        from ...units import parse_quantity

        dims = (par.dimension, None if dist == "lognormal" else par.dimension)
        a, b = (parse_quantity(x, d, name=f"{where}: {dist}[{i}]") for i, (x, d) in enumerate(zip(args, dims)))
        if dist == "uniform" and not b > a:
            raise InputError(f"{where}: uniform: empty range [{args[0]}, {args[1]}] (the high end must exceed the low)")
        if dist in ("normal", "lognormal") and not b > 0:
            raise InputError(f"{where}: {dist}: sigma must be positive, got {args[1]!r}")
        if dist == "lognormal" and not a > 0:
            raise InputError(f"{where}: lognormal: the median must be positive, got {args[0]!r}")
        centre = a if dist != "uniform" else 0.5 * (a + b)
        if par.kind == "option":
            option_args(par, si_text(par, centre), options, where, ctx)
        else:
            _check_config({k: centre}, f"{source}: [vary]")
        vary.append(Vary(k, dist, (a, b), par))
    if not vary:
        raise InputError(f"{source}: [vary] is empty: a study varies at least one key")
    maps = "save-maps" in options
    return Spec(source, text, words, samples, seed, dict(fixed), tuple(vary), params, maps, root)
