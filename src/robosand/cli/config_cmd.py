"""``robosand config``: the effective configuration and where each default comes from."""

from __future__ import annotations

import click

from . import lazy_group
from .common import config_option, emit, json_option, load_cfg


@lazy_group("config", "Show the configuration and the sources of its defaults.")
def config():
    pass


def file_keys(path) -> list[str]:
    """The dotted keys a configuration file sets (its deprecated keys under their new names; the
    removed keys, which are ignored, left out). Call it on a file :func:`load_config` accepted."""
    import tomllib

    from ..config import _LEGACY, REMOVED_KEYS
    from ..io import read_input_text

    data = tomllib.loads(read_input_text(path, "config file", max_bytes=16 * 1024**2))
    keys: list[str] = []

    def walk(prefix: str, table: dict) -> None:
        for k, v in table.items():
            if isinstance(v, dict):
                walk(f"{prefix}{k}.", v)
            elif f"{prefix}{k}" not in REMOVED_KEYS:
                keys.append(f"{prefix}{k}")

    for sec, values in data.items():
        if sec in _LEGACY:
            keys.extend(f"{_LEGACY[sec][k][0]}.{_LEGACY[sec][k][1]}" for k in values)
        elif isinstance(values, dict):
            walk(f"{sec}.", values)
    return keys


def rows_with_sources(cfg, config_path) -> list[dict]:
    """``cfg.describe()``, the source of every value the file sets being that file (the default's source
    kept as ``default_source``)."""
    rows = cfg.describe()
    if config_path is not None:
        set_here = set(file_keys(config_path))
        for r in rows:
            if r["key"] in set_here:
                r["default_source"] = r["source"]
                r["source"] = str(config_path)
    return rows


def _fmt(v) -> str:
    return ", ".join(f"{e:g}" for e in v) if isinstance(v, list) else (f"{v:g}" if isinstance(v, float) else str(v))


def markdown(rows) -> str:
    """The configuration as a Markdown table (docs/defaults.md is this, for the defaults)."""
    from ..units import format_range

    out = ["| key | default (SI) | unit | plausible range | source |", "| --- | --- | --- | --- | --- |"]
    for x in rows:
        rng = format_range(x.get("dimension"), tuple(x["range"])) if x.get("range") else ""
        out.append(f"| `{x['key']}` | {_fmt(x['value'])} | {x.get('unit', '')} | {rng} | "
                   f"{x['source'].replace('|', '/')} |")
    return "\n".join(out) + "\n"


@config.command(name="show")
@click.option("--markdown", "as_markdown", is_flag=True, help="Print a Markdown table (as in docs/defaults.md).")
@config_option
@json_option
def show(config_path, as_json, as_markdown):
    """Every configuration value (SI) with its unit and its source (thesis section or 'illustrative';
    for a value --config sets, that file).

    \b
    Example:
      robosand config show --config cell.toml --json
    """
    cfg = load_cfg(config_path)
    rows = rows_with_sources(cfg, config_path)
    if as_markdown:
        click.echo(markdown(rows), nl=False)
        return

    def human(r):
        w = max(len(x["key"]) for x in r["values"])
        wu = max(len(x["unit"]) for x in r["values"])
        click.echo(f"{'key':<{w}}  {'value (SI)':<14}  {'unit':<{wu}}  source")
        for x in r["values"]:
            click.echo(f"{x['key']:<{w}}  {_fmt(x['value']):<14}  {x['unit']:<{wu}}  {x['source']}")

    emit({"values": rows}, as_json, human)
