"""``python -m robosand.cli``: the same as the ``robosand`` command."""

import sys

from . import main

sys.exit(main())
