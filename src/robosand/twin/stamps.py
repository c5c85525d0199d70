"""The twin's removal stamps of a :class:`~.tilt.TiltedRemovalMap` in a forked worker process (a real-time run:
the tick books each stamp, the worker makes it, in the same order: the map bit for bit the per-tick one)."""

from __future__ import annotations

import mmap
import multiprocessing as mp
import os
import time

import numpy as np

from ..depthmap.process import SharedCells, below_the_loop, end_worker, own_pages

_RING = 1 << 16  # a real-time run's stamps that may wait for the worker (65 s at 1 kHz)


class StampWorker:
    """The stamps of a :class:`TiltedRemovalMap` in a forked worker process: the map's cells and a ring of
    ``(x, y, w, force, gx, gy)`` in anonymous shared memory, a pipe to wake the worker (and, closed, to end it:
    also when the loop's process dies)."""

    def __init__(self, m, nice: int = 0):
        self.map = m
        self._cells = SharedCells(m)
        self._ring_mm = mmap.mmap(-1, 8 * (4 + 6 * _RING))
        flat = np.frombuffer(self._ring_mm, dtype=np.float64)
        self._meta, self._ring = flat[:4], flat[4:].reshape(_RING, 6)  # [posted, made, worker's busy s, -]
        self.posted = 0
        self.waited = 0
        self.max_behind = 0  # the most stamps the worker was behind at a tick
        self.sync_max_s = 0.0  # the longest wait for the worker to catch up (a read of the whole map)
        rfd, wfd = os.pipe()
        os.set_blocking(wfd, False)
        self._proc = mp.get_context("fork").Process(target=_stamp_serve, args=(m, self._meta, self._ring, rfd, wfd,
                                                                               nice),
                                                    name="robosand-twin-stamp", daemon=True)
        self._proc.start()
        os.close(rfd)
        self._wfd = wfd
        # the loop's own copy of every page the fork left shared, now: else its first write to each faults and
        # copies it on a tick (thousands in a run's first second: the 1 kHz loop stalled at 0.02 s)
        self.pages = own_pages()

    def post(self, x, y, w, force, gx, gy) -> None:
        k = self.posted
        behind = k - int(self._meta[1])
        if behind > self.max_behind:
            self.max_behind = behind
        if behind >= _RING:  # a worker this far behind: wait for room (never in a stroke)
            self.waited += 1
            self.sync(_RING // 2)
        self._ring[k % _RING] = (x, y, w, force, gx, gy)
        self.posted = k + 1
        self._meta[0] = float(k + 1)  # after the entry (x86 keeps stores in order)
        try:
            os.write(self._wfd, b".")
        except OSError:  # the pipe is full (the worker is awake and behind) or gone (sync names it)
            pass

    def sync(self, stale: int = 0, timeout: float = 30.0) -> None:
        t0 = time.perf_counter()
        t_end = t0 + timeout
        while self.posted - int(self._meta[1]) > stale:
            if self._proc.exitcode is not None or time.perf_counter() > t_end:
                raise RuntimeError(f"the twin's removal stamps: the worker made {int(self._meta[1])} of "
                                   f"{self.posted} (exit code {self._proc.exitcode})")
            time.sleep(2e-4)
        self.sync_max_s = max(self.sync_max_s, time.perf_counter() - t0)

    def stop(self) -> dict:
        try:
            self.sync()
        finally:
            end_worker(self._proc, self._wfd, 5.0)
            self._cells.restore()
        return {"stamps": self.posted, "worker_busy_s": float(self._meta[2]), "waited": self.waited,
                "max_behind": self.max_behind, "sync_max_s": self.sync_max_s}


def _stamp_serve(m, meta, ring, rfd: int, wfd: int, nice: int) -> None:
    """The worker: every posted stamp, in order, into the shared map, until the pipe closes."""
    os.close(wfd)
    m._worker = None
    below_the_loop(nice, fifo=False)  # at normal priority (under SCHED_FIFO 1 the arm's strokes ended in reflexes)
    cap = ring.shape[0]
    made = int(meta[1])
    busy = 0.0
    while True:
        t0 = time.perf_counter()
        while made < int(meta[0]):
            x, y, w, force, gx, gy = (float(v) for v in ring[made % cap])
            m._stamp_tilted(x, y, w, force, gx, gy)
            made += 1
            meta[1] = float(made)
        busy += time.perf_counter() - t0
        meta[2] = busy
        if not os.read(rfd, 4096) and made >= int(meta[0]):
            os._exit(0)
