"""``robosand twin``: data from the digital twin (trials, sweeps, logs).

The subcommands come from :data:`robosand.cli.SUBCOMMANDS` ["twin"]; each lives in
its own module and is imported only when used.
"""

from __future__ import annotations

from . import lazy_group


@lazy_group("twin", "Generate data from the digital twin (trials, sweeps, logs).")
def twin():
    pass
