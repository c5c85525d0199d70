"""Hardware drivers behind the loop's device protocols (:mod:`robosand.ports`).

* :mod:`.netft` -- ATI Net F/T force/torque sensor over RDT (UDP), a ``ForceSensor``;
* :mod:`.gamepad` -- an Xbox-layout controller through SDL's game-controller API, an ``InputDevice``;
* :mod:`.keyboard` -- the keyboard fallback for a laptop, an ``InputDevice``.

Drivers import their heavy libraries (pygame) lazily. A device that stops
answering raises :class:`SensorTimeout` (CLI exit status 1) instead of hanging.
"""

from __future__ import annotations

import os

from ..errors import RobosandError

# pygame prints a banner on stdout when imported; that would corrupt `--json` output
os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")


class DeviceError(RobosandError):
    """A device cannot be reached or misbehaves (CLI: one line, exit status 1)."""

    exit_code = 1


class SensorTimeout(DeviceError):
    """A sensor sent no data within its timeout."""


__all__ = ["DeviceError", "SensorTimeout"]
