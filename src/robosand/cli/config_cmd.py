"""``robosand config``: the effective configuration and where each default comes from."""

from __future__ import annotations

import click

from . import lazy_group
from .common import config_option, emit, json_option, load_cfg


@lazy_group("config", "Show the configuration and the sources of its defaults.")
def config():
    pass


def markdown(rows) -> str:
    """The configuration as a Markdown table (docs/defaults.md is this, for the defaults)."""
    from ..units import format_range

    out = ["| key | default (SI) | plausible range | source |", "| --- | --- | --- | --- |"]
    for x in rows:
        v = x["value"]
        v = ", ".join(f"{e:g}" for e in v) if isinstance(v, list) else (f"{v:g}" if isinstance(v, float) else str(v))
        rng = format_range(x.get("dimension"), tuple(x["range"])) if x.get("range") else ""
        out.append(f"| `{x['key']}` | {v} | {rng} | {x['source'].replace('|', '/')} |")
    return "\n".join(out) + "\n"


@config.command(name="show")
@click.option("--markdown", "as_markdown", is_flag=True, help="Print a Markdown table (as in docs/defaults.md).")
@config_option
@json_option
def show(config_path, as_json, as_markdown):
    """Every configuration value (SI) with its source (thesis section or 'illustrative').

    \b
    Example:
      robosand config show --config cell.toml --json
    """
    cfg = load_cfg(config_path)
    rows = cfg.describe()
    if as_markdown:
        click.echo(markdown(rows), nl=False)
        return

    def human(r):
        w = max(len(x["key"]) for x in r["values"])
        for x in r["values"]:
            click.echo(f"{x['key']:<{w}}  {x['value']!s:<24}  {x['source']}")

    emit({"values": rows}, as_json, human)
