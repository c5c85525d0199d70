"""``teleop``'s live panel (rich.live) on a terminal: the loop's state as it runs.

The loop copies a few floats per tick into a :class:`robosand.runtime.topics.Snapshot`; the panel
reads it from rich's refresh thread a few times a second (never from the loop's thread). The
removal so far is the run's one number (:mod:`robosand.runtime.numbers`, through the caller's
``removal`` function) on the ticks recorded so far, recomputed at most once a second and never
more than a tenth of the time; the last frame, drawn after the run, is the same function on every
tick, so it agrees with the summary.
"""

from __future__ import annotations

import contextlib
import math
import sys
import time
from typing import Callable, Iterator

REFRESH_HZ = 4.0
REMOVAL_EVERY_S = 1.0  # the removal so far, at most this often
REMOVAL_DUTY = 0.1  # ... and at most this share of the time


def removed_text(r: dict | None) -> str:
    """The removal as the panel and the summary print it (max depth to 0.01 um, volume)."""
    if not r:
        return "-"
    if not r.get("available"):
        return r.get("reason", "not available")
    return f"{r['max_depth_m'] * 1e6:.2f} um (max), {r['volume_m3'] * 1e9:.2f} mm^3"


class LivePanel:
    """What the panel shows, from a :class:`~robosand.runtime.topics.Snapshot`.

    ``removal()`` returns the removal summary (``max_depth_m``, ``volume_m3``) of the ticks so far,
    or None; ``realtime`` False draws a bar of loop time instead (simulated time: no removal).
    """

    def __init__(self, snapshot, duration: float | None, *, title: str = "teleop", removal: Callable[[], dict | None] = None,
                 realtime: bool = True, clock=time.monotonic):
        self.snap, self.title = snapshot, title
        self.duration = None if duration is None else float(duration)
        self.removal_fn, self.realtime, self.clock = removal, realtime, clock
        self.removal: dict | None = None
        self.final = False
        self._next_removal = 0.0
        self._last_pos = None  # (t, x, y) of the last refresh
        self.speed = math.nan
        self.faults: tuple[str, ...] = ()  # seen after the run (the summary's), beside the snapshot's

    def warm(self) -> None:
        """Import what drawing and the removal need and draw a first frame, before the loop starts: an
        import on the refresh thread would hold the interpreter while the loop runs."""
        import io

        import scipy.spatial  # noqa: F401  (the removal's track metrics)
        from rich.console import Console

        from ..runtime import numbers  # noqa: F401

        Console(file=io.StringIO(), width=80).print(self)
        self._next_removal = 0.0

    def finish(self, summary: dict | None = None) -> None:
        """The run is over: the last frame shows the removal of every tick (what the summary says) and,
        from the loop's ``summary``, every fault it saw (the watchdog's too)."""
        if self.removal_fn is not None and self.realtime:
            self.removal = self.removal_fn()
        self._update_speed()
        for f in (summary or {}).get("faults", ()):
            if f.get("t_s") is not None and f.get("kind") and f["kind"] not in self.faults:
                self.faults = self.faults + (f["kind"],)
        self.final = True

    def _update_removal(self) -> None:
        if self.removal_fn is None or not self.realtime or self.final:
            return
        now = self.clock()
        if now < self._next_removal:
            return
        t0 = time.perf_counter()
        try:
            r = self.removal_fn()
        except Exception:  # a display never ends the run: the next refresh tries again
            r = None
        cost = time.perf_counter() - t0
        if r is not None:
            self.removal = r
        self._next_removal = now + max(REMOVAL_EVERY_S, cost / REMOVAL_DUTY)

    def _update_speed(self) -> None:
        pos = self.snap.position
        last = self._last_pos
        if last is not None and pos[0] > last[0]:
            self.speed = math.hypot(pos[1] - last[1], pos[2] - last[2]) / (pos[0] - last[0])
        elif last is None or pos[0] < last[0]:
            self.speed = math.nan
        self._last_pos = pos

    def rows(self) -> list[tuple[str, str]]:
        """The panel's rows (label, text): what :meth:`__rich__` draws."""
        s = self.snap
        t, f_ref, f_meas = s.force
        if not self.final:
            self._update_speed()
            self._update_removal()
        seen = s.faults + tuple(k for k in self.faults if k not in s.faults)
        faults = ", ".join(seen) if seen else "none"
        elapsed = 0.0 if not math.isfinite(t) else t
        rows = [("state", s.state),
                ("force", f"reference {_num(f_ref, '.2f')} N, measured {_num(f_meas, '.2f')} N"),
                ("rpm", _num(s.rpm, '.0f')),
                ("speed", f"{_num(self.speed, '.3f')} m/s"),
                ("removed", removed_text(self.removal) + ("" if self.final else " (so far)")),
                ("faults", faults),
                ("elapsed", f"{elapsed:.1f} s" if self.duration is None else f"{elapsed:.1f} / {self.duration:.1f} s")]
        return rows

    def __rich__(self):
        from rich.panel import Panel
        from rich.table import Table

        if not self.realtime and self.duration is not None:
            from rich.progress_bar import ProgressBar

            t = self.snap.force[0]
            done = min(max(t if math.isfinite(t) else 0.0, 0.0), self.duration)
            grid = Table.grid(padding=(0, 1))
            grid.add_row(f"{self.title} (simulated time)", ProgressBar(total=self.duration, completed=done, width=40),
                         f"{done:.1f} / {self.duration:.1f} s", self.snap.state)
            return grid
        from rich.text import Text

        rows = self.rows()
        w = max(len(k) for k, _ in rows)
        text = Text()  # one block of text: a fifth of a grid table's drawing time (0.3 ms against 1.8)
        for i, (k, v) in enumerate(rows):
            text.append(f"{k:<{w}}", style="bold")
            text.append(f"  {v}" + ("\n" if i < len(rows) - 1 else ""))
        return Panel(text, title=f"{self.title}{' (done)' if self.final else ''}", expand=False)


def _num(x, fmt: str) -> str:
    try:
        x = float(x)
    except (TypeError, ValueError):
        return "-"
    return format(x, fmt) if math.isfinite(x) else "-"


@contextlib.contextmanager
def live_panel(enabled: bool, panel: LivePanel | None) -> Iterator[Callable[[], None]]:
    """Draw ``panel`` on stderr while the block runs (refreshed at :data:`REFRESH_HZ` by rich's
    thread); yields ``finish(summary=None)``, which draws its last frame (kept on screen). Off: nothing."""
    if not enabled or panel is None:
        yield lambda summary=None: None
        return
    from rich.console import Console
    from rich.live import Live

    panel.warm()  # imports and a first frame now: an import in the refresh thread would hold up the loop
    live = Live(panel, console=Console(file=sys.stderr), refresh_per_second=REFRESH_HZ, transient=not panel.realtime)

    def finish(summary: dict | None = None) -> None:
        panel.finish(summary)
        live.refresh()

    with live:
        yield finish


def record_removal(loop, cfg, k_p: float) -> dict | None:
    """The removal summary (:func:`robosand.runtime.numbers.removed_depth`, faulted spans excluded) of
    the ticks ``loop`` has recorded so far; safe to call while the loop runs (the columns are cut to
    the rows every one of them holds)."""
    from ..runtime.numbers import RunSamples, fault_spans, removed_depth

    rec = loop.record
    cols = rec.arrays()
    n = min(v.shape[0] for v in cols.values())
    if n < 2:
        return None
    cols = {k: v[:n] for k, v in cols.items()}
    s = RunSamples.from_record(cols, [(i, k) for i, k in list(rec.faults) if i < n])
    unreliable, _ = fault_spans(s, loop.supervisor.config, loop.supervisor.rpm_pinned)
    return removed_depth(s, unreliable, cfg, k_p=k_p).summary
