"""Errors that reach the user as one line (CLI exit status 2)."""

from __future__ import annotations


class RobosandError(Exception):
    """A user-facing error: bad input, a bad option, a file that cannot be read.

    The CLI prints ``robosand: error: <message>`` and exits with status 2, with no
    traceback. The message names the file, row, column or option at fault.
    """

    exit_code = 2


class InputError(RobosandError, ValueError):
    """Bad input data (a file, a row, a column, a value)."""


class UnitError(InputError):
    """A quantity with a unit that does not parse or has the wrong dimension."""


def option_name(names, key: str) -> str:
    """What an error calls parameter ``key``: the caller's name for it (``names[key]``, e.g. the CLI
    option that set it) or else ``key`` itself. Library code never names a CLI flag on its own."""
    return names.get(key, key) if names else key


def require_positive(name: str, value) -> float:
    """``value`` as a float if it is > 0, else an :class:`InputError` naming ``name`` (an option or field)."""
    if not value > 0:
        raise InputError(f"{name}: must be positive, got {value!r}")
    return float(value)
