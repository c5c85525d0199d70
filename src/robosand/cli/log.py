"""``robosand log``: run logs (MCAP) after the run."""

from __future__ import annotations

from pathlib import Path

import click

from . import lazy_group
from .common import emit, json_option, table


@lazy_group("log", "Run logs (MCAP): recover a killed log.")
def log():
    pass


@click.command(name="recover")
@click.argument("run", type=click.Path(path_type=Path))
@click.option("--out", "out", type=click.Path(path_type=Path), default=None,
              help="Write the recovered log here (default: RUN itself, or RUN for RUN's partial log).")
@json_option
def recover(run, out, as_json):
    """Rewrite a killed or truncated run log as a complete, indexed MCAP.

    Reads RUN record by record (with CRC checks) up to its first missing or bad
    byte and writes everything before it as a new MCAP with its summary and
    indexes, which any MCAP reader opens. A run whose log never reached RUN
    (killed, or failed) left it as RUN.partial.mcap beside it: `log recover
    RUN.mcap` finds it and writes RUN.mcap (refused if RUN.mcap exists: give
    --out). The output is written to a temporary name and renamed at the end.

    \b
    Examples:
      robosand log recover run.mcap
      robosand log recover run.partial.mcap --out fixed.mcap --json
    """
    from ..runtime.runlog.recover import recover as do_recover

    res = do_recover(run, out)

    def human(d):
        t = "-" if d["last_log_time_s"] is None else f"{d['last_log_time_s']:.3f} s"
        table([("read", d["source"]), ("wrote", d["out"]), ("messages", d["messages"]),
               ("channels", d["channels"]), ("last message", t),
               ("source", "complete" if d["complete"] else d["problem"])])

    emit(res, as_json, human)


log.add_command(recover)
