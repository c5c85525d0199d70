"""Shared CLI pieces: quantity options, --json/--out/--config, progress, output."""

from __future__ import annotations

import contextlib
import math
import sys
from pathlib import Path
from typing import Any, Callable, Iterator

import click

from ..errors import UnitError
from ..units import check_plausible, parse_quantity, plausible_range


class Quantity(click.ParamType):
    """A click type for a number with an optional unit, converted to SI.

    The value must be finite after the conversion and inside its plausible range (the dimension's,
    :data:`robosand.units.PLAUSIBLE`, narrowed by ``lo`` / ``hi``); a bare number outside it is an
    error naming the unit it was probably meant in (``--density 1.13`` -> did you mean 1.13g/cm^3?).
    """

    name = "quantity"

    def __init__(self, dimension: str, *, positive: bool = False, nonnegative: bool = False,
                 lo: float | None = None, hi: float | None = None, what: str | None = None):
        self.dimension = dimension
        self.positive = positive
        self.nonnegative = nonnegative
        self.range = plausible_range(dimension, lo, hi)
        if self.range is not None and (positive or nonnegative) and self.range[0] < 0:
            self.range = (0.0, self.range[1])
        self.what = what

    def get_metavar(self, param, ctx=None):  # click >= 8.2 passes ctx
        return self.dimension.upper().replace("_", "-")

    def convert(self, value, param, ctx):
        try:
            x = parse_quantity(value, self.dimension, name=str(value))
        except UnitError as exc:
            self.fail(str(exc).split(": ", 1)[-1] if ": " in str(exc) else str(exc), param, ctx)
        if self.positive and not x > 0:
            self.fail(f"{value!r} must be positive", param, ctx)
        if self.nonnegative and not x >= 0:
            self.fail(f"{value!r} must not be negative", param, ctx)
        try:
            check_plausible(x, value, self.dimension, str(value), self.range, self.what)
        except UnitError as exc:
            self.fail(str(exc), param, ctx)
        return x


class FiniteRange(click.FloatRange):
    """``click.FloatRange`` that also refuses NaN and infinities (which compare false with every bound)."""

    def convert(self, value, param, ctx):
        x = super().convert(value, param, ctx)
        if not math.isfinite(x):
            self.fail(f"{value!r} is not a finite number", param, ctx)
        return x


class Rpm(Quantity):
    """An orbit speed: a bare number is rpm (as on the sander's tachometer); units convert."""

    name = "rpm"

    def __init__(self):
        super().__init__("angular_velocity", positive=True)

    def get_metavar(self, param, ctx=None):
        return "RPM"

    def convert(self, value, param, ctx):
        if isinstance(value, str):
            try:
                value = f"{float(value)}rpm"
            except ValueError:
                pass
        elif isinstance(value, (int, float)) and not isinstance(value, bool):
            value = f"{float(value)}rpm"
        return super().convert(value, param, ctx)


def json_option(f: Callable) -> Callable:
    return click.option("--json", "as_json", is_flag=True, help="Print the result as JSON on stdout.")(f)


_OVERWRITE = "robosand.overwrite"


def _set_overwrite(ctx, param, value):
    if value:
        ctx.meta[_OVERWRITE] = True
    return value


def overwrite_option(f: Callable) -> Callable:
    """``--overwrite``: an output folder or file that already holds data is replaced (else exit 2)."""
    return click.option("--overwrite", is_flag=True, expose_value=False, callback=_set_overwrite,
                        help="Replace what an existing output folder or file holds (without it: an error).")(f)


def overwriting() -> bool:
    ctx = click.get_current_context(silent=True)
    return bool(ctx is not None and ctx.meta.get(_OVERWRITE))


def output_dir(path, option: str = "--out") -> Path:
    """An output folder for this run: created if needed; one already holding files needs ``--overwrite``."""
    from ..io import ensure_out_dir

    return ensure_out_dir(path, option, overwrite=overwriting())


def output_file(path, option: str) -> Path:
    """An output file for this run: its folder must exist; an existing file needs ``--overwrite``."""
    from ..io import check_output_file

    return check_output_file(path, option, overwrite=overwriting())


def out_option(f: Callable) -> Callable:
    """``--out DIR`` (and ``--overwrite``: a folder already holding files is refused without it)."""
    return click.option("--out", "out", type=click.Path(path_type=Path), default=None,
                        help="Folder for figures (PNG and SVG) and outputs (an existing, non-empty folder "
                             "needs --overwrite).")(overwrite_option(f))


def config_option(f: Callable) -> Callable:
    return click.option("--config", "config_path", type=click.Path(path_type=Path), default=None,
                        help="Cell configuration (TOML); values may carry units.")(f)


def load_cfg(path: Path | None):
    from ..config import load_config

    return load_config(path)


def emit(result: dict, as_json: bool, human: Callable[[dict], None] | None = None) -> None:
    """Print ``result`` as JSON (``--json``) or through ``human`` for a person."""
    from ..io import dumps

    if as_json or human is None:
        click.echo(dumps(result))
    else:
        human(result)


def show_progress(as_json: bool) -> bool:
    """Progress bars only for a person at a terminal: never with ``--json``, never when stdout or
    stderr is not a terminal (a pipe, a file, a test's capture)."""
    return (not as_json) and _isatty(sys.stdout) and _isatty(sys.stderr)


def _isatty(stream) -> bool:
    try:
        return bool(stream is not None and stream.isatty())
    except (AttributeError, ValueError):  # no isatty, or closed
        return False


def _quiet(*_args, **_kwargs) -> None:
    return None


def _bar(columns):
    """A transient rich Progress bound to this terminal's stderr now (a later capture of sys.stderr, as a
    serial sweep case does, does not take the bar with it)."""
    from rich.console import Console
    from rich.progress import Progress

    return Progress(*columns, console=Console(file=sys.stderr), transient=True, refresh_per_second=8)


@contextlib.contextmanager
def progress(enabled: bool, description: str, total: float | None = None, *,
             count: bool = False) -> Iterator[Callable[[float], None]]:
    """A rich progress bar on stderr (or nothing); yields ``advance(n)``. ``total`` None: a spinner
    with the elapsed time; ``count``: done / total and the time remaining."""
    if not enabled:
        yield _quiet
        return
    from rich.progress import (BarColumn, MofNCompleteColumn, SpinnerColumn, TaskProgressColumn, TextColumn,
                               TimeElapsedColumn, TimeRemainingColumn)

    cols = [SpinnerColumn(), TextColumn("{task.description}"), BarColumn(),
            MofNCompleteColumn() if count else TaskProgressColumn(), TimeElapsedColumn()]
    if count:
        cols.append(TimeRemainingColumn())
    with _bar(cols) as bar:
        task = bar.add_task(description, total=total)
        yield lambda n=1: bar.advance(task, n)


@contextlib.contextmanager
def stages(enabled: bool, title: str) -> Iterator[Callable[..., None]]:
    """One rich bar on stderr for work in named stages (or nothing); yields ``tell(stage, done=None,
    total=None)``: a new stage renames the bar ("TITLE: STAGE") and restarts it; ``total`` None is a
    spinner with the stage's elapsed time (a solver that gives no fraction), else a bar of
    ``done / total``."""
    if not enabled:
        yield _quiet
        return
    from rich.progress import BarColumn, SpinnerColumn, TaskProgressColumn, TextColumn, TimeElapsedColumn

    with _bar([SpinnerColumn(), TextColumn("{task.description}"), BarColumn(), TaskProgressColumn(),
               TimeElapsedColumn()]) as bar:
        now = [None, bar.add_task(title, total=None)]  # the stage, its task

        def tell(stage: str, done: float | None = None, total: float | None = None) -> None:
            if stage != now[0]:  # a new task: rich keeps a task's total once it has one
                bar.remove_task(now[1])
                now[0], now[1] = stage, bar.add_task(f"{title}: {stage}", total=total, completed=done or 0)
            else:
                bar.update(now[1], total=total, completed=done or 0)

        yield tell


@contextlib.contextmanager
def busy(as_json: bool, title: str, stage: str) -> Iterator[Callable[..., None]]:
    """:func:`stages` for a person at a terminal (:func:`show_progress`), begun at ``stage``."""
    with stages(show_progress(as_json), title) as tell:
        tell(stage)
        yield tell


def table(rows: list[tuple[str, Any]], title: str | None = None) -> None:
    """A two-column table for people."""
    if title:
        click.echo(title)
    w = max((len(k) for k, _ in rows), default=0)
    for k, v in rows:
        click.echo(f"  {k:<{w}}  {v}")


def franka_cell_options(f):
    """``--robot-ip`` and ``--panel-at``: where the FR3 is and where the part lies before it."""
    f = click.option("--panel-at", "panel_at", default=None, metavar="X,Y,Z[,YAW]",
                     help="franka: the part frame in the arm's base frame: its origin (m) and its turn about "
                          "the base's z (deg; default 0.57,0,0.05,90: the stroke runs across the arm).")(f)
    f = click.option("--robot-ip", "robot_ip", default=None, metavar="HOST", help="franka: the robot's FCI address.")(f)
    return f
