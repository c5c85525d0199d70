"""``robosand twin``: data from the digital twin."""

from __future__ import annotations

from . import lazy_group


@lazy_group("twin", "Generate data from the digital twin (trials, sweeps, logs).")
def twin():
    pass
