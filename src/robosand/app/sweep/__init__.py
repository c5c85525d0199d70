"""Studies over many runs: a spec's cases as Dask tasks, one row per case (``robosand sweep``).

* :mod:`.spec` -- the spec (TOML): command, fixed options, varied keys and their distributions;
* :mod:`.case` -- one case: the command in-process with ``--json``, its metrics as a row;
* :mod:`.run` -- the study: serial or on a ``dask.distributed`` cluster, resumable, ``results.parquet``;
* :mod:`.stats` -- per-mode distributions of a study's results (for ``robosand sweep report``).
"""

from .run import run_study
from .spec import Spec, load_spec, parse_spec

__all__ = ["Spec", "load_spec", "parse_spec", "run_study"]
