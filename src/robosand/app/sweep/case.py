"""One case of a study: the command run in-process with ``--json``, its result as one row.

A task is plain data (picklable, so Dask ships it to any worker) and the command
line's entry point (``runner``, e.g. ``robosand.cli.main``, which the caller hands
down: this layer does not import the command line); :func:`run_case` needs nothing
on the worker but robosand itself: the case's configuration is a
TOML file in a temporary folder of the worker, and the maps come back in the
result, so the workers need no file system shared with the client.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from .spec import Case, Spec, case_value_text, option_args, toml_text, _options, resolve_command

# cases share the process's stdout while they run: one at a time per process
_LOCK = threading.Lock()


@dataclass(frozen=True)
class Task:
    number: int
    argv: tuple[str, ...]  # the command, its options (without --config, --json, --save-maps)
    config_toml: str  # the case's configuration ("" for none)
    inputs: dict  # varied key -> SI value (the row's inputs)
    maps: bool  # pass --save-maps and return the arrays
    runner: Callable[[list[str]], int]  # argv -> exit status, printing the --json result on stdout


def make_tasks(spec: Spec, cases: list[Case], runner, save_maps: bool = False) -> list[Task]:
    """The tasks of ``cases``: arguments and configuration text, all checked by the command's types."""
    cmd, ctx = resolve_command(spec.root, spec.command, spec.source)
    options = _options(cmd)
    base_args: list[str] = []
    base_cfg: dict = {}
    for k, x in spec.fixed.items():
        p = spec.params[k]
        if p.kind == "option":
            base_args += option_args(p, x, options, f"{spec.source}: [fixed] {k}", ctx)
        else:
            base_cfg[k] = x
    tasks = []
    for c in cases:
        args = list(base_args)
        cfg = dict(base_cfg)
        for k, x in c.values.items():
            p = spec.params[k]
            if p.kind == "option":
                args += option_args(p, case_value_text(p, x), options, f"{spec.source}: [vary] {k}", ctx)
            else:
                cfg[k] = x
        tasks.append(Task(c.number, tuple(spec.command) + tuple(args), toml_text(cfg) if cfg else "", dict(c.si),
                          bool(save_maps and spec.maps), runner))
    return tasks


def flatten(d, prefix: str = "") -> dict:
    """Scalar leaves of a JSON object with dotted names (lists are left out)."""
    out = {}
    for k, v in d.items():
        name = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(flatten(v, name + "."))
        elif isinstance(v, (bool, int, float, str)) or v is None:
            out[name] = v
    return out


def metrics_of(result: dict) -> dict:
    """The metrics of a command's JSON: its ``metrics`` object if it has one, else every scalar."""
    if isinstance(result.get("metrics"), dict):
        return flatten(result["metrics"], "metrics.")
    return flatten(result)


def _last_line(text: str) -> str:
    lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
    return lines[-1] if lines else ""


def run_case(task: Task) -> dict:
    """Run one case; a failure is a row with ``status`` "error" and the command's one-line message."""
    t0 = time.perf_counter()
    row: dict = {"case": task.number, **task.inputs}
    maps = None
    with tempfile.TemporaryDirectory(prefix="robosand-case-") as tmp:
        argv = list(task.argv) + ["--json"]
        if task.config_toml:
            cfg = Path(tmp) / "case.toml"
            cfg.write_text(task.config_toml, encoding="utf-8")
            argv += ["--config", str(cfg)]
        npz = Path(tmp) / "maps.npz"
        if task.maps:
            argv += ["--save-maps", str(npz)]
        out, err = io.StringIO(), io.StringIO()
        with _LOCK, contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                rc = task.runner(argv)
            except Exception as exc:  # a bug in a command must not end the study
                rc, err = 3, io.StringIO(f"{type(exc).__name__}: {exc}")
        if rc == 0:
            try:
                result = json.loads(out.getvalue())
            except json.JSONDecodeError:
                rc, err = 3, io.StringIO("the command printed no JSON")
        if rc == 0:
            row.update(metrics_of(result))
            if task.maps and npz.exists():
                import numpy as np

                with np.load(npz) as z:
                    maps = {k: z[k] for k in z.files}
    row["status"] = "ok" if rc == 0 else "error"
    row["error"] = "" if rc == 0 else (_last_line(err.getvalue()) or f"exit status {rc}")
    row["elapsed_s"] = time.perf_counter() - t0
    if maps is not None:
        row["_maps"] = maps
    return row


def clean(row: dict) -> dict:
    """A row for JSON (NaN and infinities as None)."""
    return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in row.items() if k != "_maps"}
