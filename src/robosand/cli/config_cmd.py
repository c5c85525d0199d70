"""``robosand config``: the effective configuration and where each default comes from."""

from __future__ import annotations

import click

from . import lazy_group
from .common import config_option, emit, json_option, load_cfg


@lazy_group("config", "Show the configuration and the sources of its defaults.")
def config():
    pass


@config.command(name="show")
@config_option
@json_option
def show(config_path, as_json):
    """Every configuration value (SI) with its source (thesis section or 'illustrative').

    \b
    Example:
      robosand config show --config cell.toml --json
    """
    cfg = load_cfg(config_path)
    rows = cfg.describe()

    def human(r):
        w = max(len(x["key"]) for x in r["values"])
        for x in r["values"]:
            click.echo(f"{x['key']:<{w}}  {x['value']!s:<24}  {x['source']}")

    emit({"values": rows}, as_json, human)
