"""The operator loop's in-memory record: one row of numbers per tick, for the summary and the report."""

from __future__ import annotations

import numpy as np

from .safety import State

__all__ = ["LoopRecord"]


class LoopRecord:
    """What the loop remembers of each tick (for the summary and the report), column by column.

    One float64 row per tick (and the safety state as a small code) in an array that doubles when
    full: about 100 bytes a tick (an hour at 1 kHz: 0.35 GB), where Python lists of floats took about
    four times that. The run log (MCAP) is the complete record; this one feeds the summary, and holds
    the same numbers as the log's (``pad_x``, ``pad_y``: the pad centre from the joints, as
    ``/sander/pose``; :attr:`faults`: the ticks the supervisor reported faults on, as ``/safety``), so
    the summary and ``robosand analyze`` compute one number from one set of samples
    (:mod:`robosand.runtime.numbers`).
    """

    COLUMNS = ("t", "x", "y", "f_ref", "f_meas", "f_true", "rpm", "d", "compute_s", "period_s", "pad_x", "pad_y")
    STATES = tuple(st.value for st in State)

    def __init__(self, capacity: int = 4096):
        self._buf = np.empty((max(int(capacity), 16), len(self.COLUMNS)))
        self._state = np.empty(self._buf.shape[0], dtype=np.uint8)
        self._code = {v: i for i, v in enumerate(self.STATES)}
        self.n = 0
        self.faults: list[tuple[int, tuple[str, ...]]] = []  # (tick, kinds) where faults were reported

    def append(self, t, x, y, f_ref, f_meas, f_true, rpm, d, state: str, compute_s, period_s,
               pad_x=float("nan"), pad_y=float("nan"), faults=()) -> None:
        """One tick's row (the columns in :attr:`COLUMNS` order, the state by its name, the kinds of the
        faults reported on this tick)."""
        i = self.n
        if i == self._buf.shape[0]:
            self._buf = np.concatenate([self._buf, np.empty_like(self._buf)])
            self._state = np.concatenate([self._state, np.empty_like(self._state)])
        self._buf[i] = (t, x, y, f_ref, f_meas, f_true, rpm, d, compute_s, period_s, pad_x, pad_y)
        self._state[i] = self._code[state]
        if faults:
            self.faults.append((i, tuple(faults)))
        self.n = i + 1

    def __len__(self) -> int:
        return self.n

    def arrays(self) -> dict:
        """Every column as an array of the ticks so far (copies); ``state`` as the states' names."""
        out = {c: self._buf[:self.n, k].copy() for k, c in enumerate(self.COLUMNS)}
        out["state"] = np.asarray(self.STATES, dtype=object)[self._state[:self.n]].astype(str)
        return out
