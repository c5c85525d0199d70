r"""What a process holding a map-aware law does around its workers' forks (:mod:`.replan`).

A fork shares the loop's pages with the worker copy-on-write: the loop's first write to each page after it (a
Python object's reference count, a cell of a map, the twin's arrays) faults and copies that page, some 6,000 faults
of about 3 us in a run's first 3.5 s (430 in the first tick, 165 on the first press: 1-2 ms ticks). Once its workers
are forked the law's process copies every shared page at once (:func:`own_pages`, ``madvise(MADV_POPULATE_WRITE)``:
41,000 pages, 160 MB, in 95 ms on the sidewall raster, before the loop's clock starts); the run's ticks then fault
some 80 times in 3.5 s.

numpy's OpenBLAS would run the law's small matrix and vector products on a pool of threads: on this
machine under load a 13,000-cell dot product of the footprint choice then took 15 ms (median; 0.6 ms on one
thread). While a real-time run holds the law, BLAS runs on one thread (``threadpoolctl``), in the loop's
process and the worker's.
"""

from __future__ import annotations

import os
import time

import numpy as np

__all__ = ["blas_controller", "blas_single_thread", "shared_private_runs", "own_pages", "SharedCells", "end_worker",
           "below_the_loop"]

_CONTROLLER = None


def blas_controller():
    """The ``threadpoolctl`` controller of the BLAS libraries loaded now (found once: 40-150 ms, so before a
    run starts, :func:`robosand.app.session.build_twin_run`; a limit through it then costs 10 us)."""
    global _CONTROLLER
    if _CONTROLLER is None:
        from threadpoolctl import ThreadpoolController

        _CONTROLLER = ThreadpoolController()
    return _CONTROLLER


class blas_single_thread:
    """While held, the BLAS libraries numpy and scipy loaded run on one thread (``threadpoolctl``)."""

    def __enter__(self):
        self._limits = blas_controller().limit(limits=1, user_api="blas")
        return self

    def __exit__(self, *exc):
        self._limits.restore_original_limits()
        return False


_MADV_POPULATE_WRITE = 23  # Linux 5.14+: fault pages in writable, as a write would, without writing
_PM_PRESENT, _PM_EXCLUSIVE = 1 << 63, 1 << 56  # /proc/PID/pagemap: the page is in memory / mapped only here


def shared_private_runs(pid: str = "self"):
    """``(start, length)`` in bytes of the runs of this process's pages that a fork left shared with another
    process: in a private writable mapping, present, and not mapped exclusively (``/proc/PID/pagemap``). The
    first write to each such page faults and copies it (copy-on-write)."""
    page = os.sysconf("SC_PAGE_SIZE")
    runs = []
    with open(f"/proc/{pid}/maps") as maps, open(f"/proc/{pid}/pagemap", "rb", buffering=0) as pm:
        for line in maps:
            parts = line.split()
            if len(parts) < 2 or parts[1] != "rw-p":
                continue
            lo, hi = (int(v, 16) for v in parts[0].split("-"))
            n = (hi - lo) // page
            raw = os.pread(pm.fileno(), 8 * n, 8 * (lo // page))
            if len(raw) < 8 * n:
                continue
            e = np.frombuffer(raw, dtype=np.uint64)
            shared = ((e & np.uint64(_PM_PRESENT)) != 0) & ((e & np.uint64(_PM_EXCLUSIVE)) == 0)
            if not shared.any():
                continue
            d = np.diff(np.concatenate(([0], shared.view(np.int8), [0])))
            for a, b in zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1)):
                runs.append((lo + int(a) * page, int(b - a) * page))
    return runs


def own_pages() -> dict:
    """Take this process's own copy of every page a fork left shared (:func:`shared_private_runs`), now, with
    ``madvise(MADV_POPULATE_WRITE)``: the data is not written, the kernel makes the copies. Called once the
    workers are forked and before the loop's clock starts: without it the loop's first write to each shared page
    (a counter of a Python object, a cell of a map) faults and copies it on the tick, some 3,000 faults of ~3 us
    in a run's first 0.5 s (the first press 1.7 ms later). What it costs: the shared pages' memory once more (the
    worker keeps the originals), and the copy (a few ms per 100 MB) before the run starts. Returns ``{"pages":
    copied, "failed": runs the kernel refused, "s": the time taken}``; where madvise is missing (not Linux, a kernel before 5.14)
    nothing is done."""
    import ctypes

    t0 = time.perf_counter()
    out = {"pages": 0, "failed": 0, "s": 0.0}
    try:
        runs = shared_private_runs()
        libc = ctypes.CDLL(None, use_errno=True)
    except (OSError, AttributeError):
        return out
    madvise = libc.madvise
    madvise.argtypes = (ctypes.c_void_p, ctypes.c_size_t, ctypes.c_int)
    page = os.sysconf("SC_PAGE_SIZE")
    for start, length in runs:
        if madvise(start, length, _MADV_POPULATE_WRITE) == 0:
            out["pages"] += length // page
        else:
            out["failed"] += 1
    out["s"] = time.perf_counter() - t0
    return out


class SharedCells:
    """A map's cells (its ``_buf``) in anonymous shared memory while a forked worker stamps into them: the map reads
    and writes the shared block from now on, and :meth:`restore` copies it back into the map's own array."""

    def __init__(self, m):
        import mmap

        self.map = m
        self._mm = mmap.mmap(-1, m._buf.nbytes)
        shared = np.frombuffer(self._mm, dtype=np.float64).reshape(m._buf.shape)
        np.copyto(shared, m._buf)
        self._own, m._buf = m._buf, shared

    def restore(self) -> None:
        np.copyto(self._own, self.map._buf)
        self.map._buf = self._own


def end_worker(proc, wfd: int, timeout: float) -> None:
    """Close the pipe's write end (the worker reads its end and exits), wait ``timeout``, then terminate it."""
    try:
        os.close(wfd)
    except OSError:
        pass
    proc.join(timeout)
    if proc.is_alive():
        proc.terminate()
        proc.join(timeout)


def below_the_loop(nice: int, fifo: bool = True) -> None:
    """A worker never runs at the loop's real-time priority (a fork inherits it): beside a loop under SCHED_FIFO,
    SCHED_FIFO 1 (``fifo``: the loop preempts it, processes at normal priority do not) or SCHED_OTHER; ``nice`` on
    SCHED_OTHER."""
    realtime_worker = False
    try:
        if os.sched_getscheduler(0) != os.SCHED_OTHER:
            realtime_worker = fifo
            if fifo:
                os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))
            else:
                os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    except (OSError, AttributeError):
        pass
    if nice and not realtime_worker:
        try:
            os.nice(nice)
        except OSError:
            pass
