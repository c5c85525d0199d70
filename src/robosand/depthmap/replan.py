r"""The map-aware law's re-plan off the tick: the force field iterated in a worker process, swapped in whole.

The field choice (:class:`~.choice.FieldChoice`) re-solves its force field against the measured removal,
``tick_iterations`` projected-gradient steps (one), on a fixed schedule: every ``replan_period`` of loop
time (10 ms: every tick at 100 Hz, every tenth at 1 kHz; :class:`~.law.MapAwareLaw`). A step costs about
1 ms on the bump raster's four-layer field (4 x 37 x 47 plan cells), as much as a whole tick may take.
Where the step runs:

* **on the tick** (simulated time: ``simulate target``, ``teleop --fast``, the fault matrix): inside
  ``command()`` on the schedule's ticks, so a run is a function of its inputs (deterministic);
* **in a worker process** (:class:`ProcessReplan`, while a loop runs in real time): forked from the loop's
  process when the run starts, so it holds the planned field as the loop does. On the schedule's ticks the
  tick only copies what a step reads into shared memory, the remaining on the plan's grid and the time
  spent so far (some 10,000 numbers, tens of microseconds), and wakes the worker; the worker iterates its
  field (from the one it published last) and publishes the result into a second shared block. The tick
  takes a published field into a new array of its own and rebinds ``field.g`` to it: a lookup reads
  ``field.g`` once, so it sees the old field or the new one, never a mix.

Each shared block has a lock (a POSIX semaphore) that the tick only ever *tries*: when the worker holds it
(writing a field, or reading the last snapshot) the tick keeps its field, or its snapshot, for this tick and
tries again on the next one, so the tick never waits for the worker. A copy under the lock cannot be torn.
The worker never runs at the loop's real-time priority, which a fork would inherit. Beside a loop at normal
priority it runs at ``nice`` +5, so on a loaded machine the loop's process gets the core first; beside a loop
under SCHED_FIFO it runs under SCHED_FIFO 1, the lowest real-time priority: the loop preempts it, processes at
normal priority do not (at SCHED_OTHER on this 2-core machine at load 8-9 its 1 ms step took 10-19 ms, the field
16-23 ms old when swapped in; at SCHED_FIFO 1 1.4-5.2 ms and 8-9 ms old; about 1 ms of a core every 10 ms).
A thread was tried first: on this 2-core machine shared with other work, a worker thread preempted while
holding the interpreter's lock stalled the loop (tick compute p99 31 ms, 171 overruns in 15 s at 100 Hz,
load average 6-8, against 6.8 ms and 3 overruns with the re-plan on the tick in the same conditions).

On a curved part the removal estimate's stamp moves off the tick the same way (:class:`ProcessStamp`): a contact
footprint for the shape under the pad, 3-5 ms of a core on a scanned part, where the footprint cache never hits. The
tick books the stamp in a ring in shared memory; the worker makes it into the map's cells, also shared, and the guard
reads them once every earlier stamp is made (or with the last one bounded: :meth:`~.removed.RemovalEstimate.hold`).

Around the forks (BLAS on one thread, the fork's shared pages copied before the clock starts):
:mod:`.process`.
"""

from __future__ import annotations

import mmap
import os
import time

import numpy as np

from .process import SharedCells, below_the_loop, blas_single_thread, end_worker

__all__ = ["ProcessReplan", "ProcessStamp", "SharedField"]


class SharedField:
    """Arrays of fixed shapes in one block of shared memory (an anonymous mapping a fork inherits), a lock
    and a sequence number: :meth:`write` under the lock (blocking: the worker's side), :meth:`read` only if
    the lock is free (the tick's side: never waits)."""

    def __init__(self, shapes, ctx):
        self.shapes = [tuple(s) for s in shapes]
        sizes = [int(np.prod(s)) for s in self.shapes]
        self._mm = mmap.mmap(-1, 8 * (sum(sizes) + 2))
        flat = np.frombuffer(self._mm, dtype=np.float64)
        self._meta = flat[:2]  # [sequence number, a scalar]
        self.arrays, at = [], 2
        for s, n in zip(self.shapes, sizes):
            self.arrays.append(flat[at:at + n].reshape(s))
            at += n
        self.lock = ctx.Lock()

    @property
    def seq(self) -> int:
        """The sequence number of the last write (a hint read without the lock)."""
        return int(self._meta[0])

    def write(self, arrays, scalar: float = 0.0, block: bool = True) -> bool:
        """Copy ``arrays`` (and ``scalar``) in and advance the sequence number; False if ``block`` is False and
        the lock was taken."""
        if not self.lock.acquire(block):
            return False
        try:
            for dst, src in zip(self.arrays, arrays):
                np.copyto(dst, src)
            self._meta[1] = scalar
            self._meta[0] += 1.0
        finally:
            self.lock.release()
        return True

    def read(self, after: int, block: bool = False):
        """``(seq, copies, scalar)`` of a write newer than ``after``; None if there is none or (``block`` False)
        the lock was taken."""
        if int(self._meta[0]) <= after or not self.lock.acquire(block):
            return None
        try:
            seq = int(self._meta[0])
            if seq <= after:
                return None
            return seq, [a.copy() for a in self.arrays], float(self._meta[1])
        finally:
            self.lock.release()

    def close(self) -> None:
        self.arrays, self._meta = [], None
        try:
            self._mm.close()
        except BufferError:  # a caller still holds a view; the mapping goes with the last one
            pass


class ProcessReplan:
    """The field choice's re-plan in a worker process (module docstring).

    ``choice``: a planned :class:`~.choice.FieldChoice`. :meth:`start` forks the worker, :meth:`stop` ends it;
    the tick calls :meth:`post` (on the schedule's ticks) and :meth:`take` (every tick: swaps in a published
    field, if there is a new one). ``stats()``: snapshots posted, taken by the worker and skipped, fields
    swapped in, the worker's time per step and the age of a field when swapped in.
    """

    def __init__(self, choice, *, nice: int = 5):
        if not choice.planned:
            raise ValueError("the field must be planned before its re-plan moves off the tick")
        import multiprocessing as mp

        self.choice, self.nice = choice, int(nice)
        self._ctx = mp.get_context("fork")
        f = choice.field
        bufs, totals = f.spent()
        self._in = SharedField([choice.remaining().shape, (len(totals),)] + [b.shape for b in bufs], self._ctx)
        self._out = SharedField([f.g.shape, (3,)], self._ctx)  # the field; [snapshot's seq, step s, posted at]
        self._proc = None
        self._wfd = None
        self._seen = 0
        self.posted = self.skipped = self.swapped = 0
        self.step_s: list[float] = []
        self.lag_s: list[float] = []

    def start(self) -> None:
        """Fork the worker (it holds the choice's field as it is now)."""
        if self._proc is not None:
            return
        rfd, wfd = os.pipe()
        os.set_blocking(wfd, False)
        self._proc = self._ctx.Process(target=_serve, args=(self.choice.field, self._in, self._out, rfd, wfd,
                                                            self.choice.tick_iterations, self.nice),
                                       name="robosand-replan", daemon=True)
        self._proc.start()
        os.close(rfd)
        self._wfd = wfd

    def stop(self, timeout: float = 5.0) -> None:
        """End the worker (it finishes the step it is on) and release the shared memory."""
        if self._proc is None:
            return
        end_worker(self._proc, self._wfd, timeout)
        self._proc = None

    def check(self) -> None:
        """Raise if the worker has died (a re-plan that stopped must not leave a stale field unseen)."""
        if self._proc is not None and self._proc.exitcode is not None:
            code = self._proc.exitcode
            self._proc = None
            raise RuntimeError(f"map-aware re-plan: the worker process ended (exit code {code})")

    def post(self, rho: float) -> bool:
        """The tick's part of a re-plan: the snapshot into shared memory (unless the worker is reading the last
        one: then on the next schedule tick) and the worker woken. Returns whether it was posted."""
        ch = self.choice
        bufs, totals = ch.field.spent()
        ok = self._in.write([ch.remaining(), totals, *bufs], float(rho), block=False)
        if not ok:
            self.skipped += 1
            return False
        self.posted += 1
        try:
            os.write(self._wfd, b".")
        except BlockingIOError:  # the pipe is full of wake-ups the worker has not read: it is awake
            pass
        except OSError:  # the worker is gone: check() says so on the next schedule tick
            pass
        return True

    def take(self) -> bool:
        """Swap in the field the worker published last, if it is newer than the one in use (never waits)."""
        got = self._out.read(self._seen)
        if got is None:
            return False
        self._seen, (g, info), _ = got
        self.choice.field.g = g  # the swap: one reference assignment (g is the tick's own copy)
        self.swapped += 1
        self.step_s.append(float(info[1]))
        self.lag_s.append(time.perf_counter() - float(info[2]))
        return True

    def stats(self) -> dict:
        """What the worker did (module docstring); times in ms."""
        def q(a, p):
            a = np.asarray(a, dtype=float) * 1e3
            return float(np.percentile(a, p)) if a.size else None

        return {"posted": int(self.posted), "skipped": int(self.skipped), "swapped": int(self.swapped),
                "step_p50_ms": q(self.step_s, 50), "step_p99_ms": q(self.step_s, 99),
                "age_p50_ms": q(self.lag_s, 50), "age_p99_ms": q(self.lag_s, 99)}

    def close(self) -> None:
        self.stop()
        self._in.close()
        self._out.close()


def _serve(field, inbox: SharedField, outbox: SharedField, rfd: int, wfd: int, n: int, nice: int) -> None:
    """The worker: wait for a snapshot, iterate the field on it, publish; until the pipe closes."""
    os.close(wfd)
    below_the_loop(nice)
    with blas_single_thread():
        seen = 0
        while True:
            if not os.read(rfd, 4096):
                return  # the loop closed the pipe: the run is over
            got = inbox.read(seen, block=True)
            if got is None:
                continue
            seen, (r, totals, *past), rho = got
            t0 = time.perf_counter()
            field.load_spent(past, totals)
            field.iterate(r, rho, n, momentum=False)
            t1 = time.perf_counter()
            outbox.write([field.g, np.array([seen, t1 - t0, t0])])


_TIMES = 16384  # the stamp worker's times kept (stats): the first this many stamps of a run (164 s at 100 Hz)


class ProcessStamp:
    """A curved part's removal estimate stamped in a worker process (:class:`~.removed.RemovalEstimate`, real time).

    On a scanned part the contact footprint under the pad is a new shape at every tick (the footprint cache never
    hits): its solve, some 3-5 ms of a core, is most of the tick. While a real-time run holds the law the tick only
    books ``(x, y, depth, force)`` in a ring in shared memory and wakes the worker, which stamps it into the map's
    buffer, also shared (forked from the loop's process with the map as it is: the same footprints, in the same
    order, as the stamp on the tick; the worker keeps the footprint cache). Before the guard reads the map (the next
    tick, 10 ms on at 100 Hz) :meth:`sync` waits until at most ``stale`` stamps are outstanding; the estimate then
    counts each outstanding stamp by a bound on its depth (:meth:`~.removed.RemovalEstimate.hold`).

    ``stats()``: stamps posted, the ticks that found the last stamp not yet made and waited (and how long), the ticks
    that read the map with one outstanding stamp, the worker's time per stamp.
    """

    def __init__(self, removal_map, *, nice: int = 5, capacity: int = 1024):
        import multiprocessing as mp

        m = removal_map
        m.flush()
        self.map, self.capacity, self.nice = m, int(capacity), int(nice)
        self._ctx = mp.get_context("fork")
        self._cells = SharedCells(m)  # the map's cells are the shared block's from now on
        self._ring_mm = mmap.mmap(-1, 8 * (8 + 4 * self.capacity + _TIMES))
        flat = np.frombuffer(self._ring_mm, dtype=np.float64)
        # [stamps posted, stamps made, the map's peak_force, ...]; the ring of (x, y, w, force); the worker's s per stamp
        self._meta, self._ring = flat[:8], flat[8:8 + 4 * self.capacity].reshape(self.capacity, 4)
        self._times = flat[8 + 4 * self.capacity:]
        self._meta[2] = m.peak_force
        self._proc = None
        self._wfd = None
        self.posted = 0
        self.waited: list[float] = []
        self.held = 0

    @property
    def made(self) -> int:
        return int(self._meta[1])

    @property
    def peak_force(self) -> float:
        """The largest force node x relative peak of the footprints solved so far (the worker's and before it), N."""
        return float(self._meta[2])

    def start(self) -> None:
        if self._proc is not None:
            return
        rfd, wfd = os.pipe()
        os.set_blocking(wfd, False)
        self._proc = self._ctx.Process(target=_stamp_serve, args=(self.map, self._meta, self._ring, self._times, rfd,
                                                                   wfd, self.nice),
                                       name="robosand-stamp", daemon=True)
        self._proc.start()
        os.close(rfd)
        self._wfd = wfd

    def post(self, x: float, y: float, w: float, force: float) -> None:
        """The tick's part of a stamp: the entry into the ring, the count after it, the worker woken."""
        k = self.posted
        if k - self.made >= self.capacity:  # (never at sync's staleness: a worker this far behind has stopped)
            self.sync(0)
        self._ring[k % self.capacity] = (x, y, w, force)
        self.posted = k + 1
        self._meta[0] = float(k + 1)  # after the entry (x86 keeps stores in order)
        try:
            os.write(self._wfd, b".")
        except BlockingIOError:
            pass
        except OSError:
            pass

    def pending(self) -> int:
        return self.posted - self.made

    def sync(self, stale: int = 1, wait: float = 2e-3, timeout: float = 2.0) -> int:
        """Wait (up to ``wait`` s) until every stamp posted is made, then (up to ``timeout``, past which the worker is
        taken as dead) until at most ``stale`` are outstanding; returns how many are."""
        n = self.pending()
        if n <= 0:
            return 0
        t0 = time.perf_counter()
        t_soft, t_hard = t0 + wait, t0 + timeout
        while True:
            n = self.pending()
            now = time.perf_counter()
            if n <= 0 or (n <= stale and now >= t_soft):
                break
            if now >= t_hard or (self._proc is not None and self._proc.exitcode is not None):
                raise RuntimeError(f"map-aware stamp: the worker process made no stamp in {timeout:g} s "
                                   f"(exit code {None if self._proc is None else self._proc.exitcode})")
            time.sleep(5e-5)
        self.waited.append(time.perf_counter() - t0)
        self.held += int(n > 0)
        return n

    def position(self, k: int) -> tuple[float, float]:
        """The pad's position of stamp ``k`` (one of the last ``capacity`` posted)."""
        e = self._ring[k % self.capacity]
        return float(e[0]), float(e[1])

    def entries(self, first: int):
        """The entries ``(x, y, w, force)`` posted from stamp ``first`` on (oldest first)."""
        return [tuple(self._ring[k % self.capacity]) for k in range(max(first, self.posted - self.capacity),
                                                                       self.posted)]

    def stop(self, timeout: float = 5.0) -> None:
        """All stamps made, the worker ended; the map's cells back in its own array."""
        if self._proc is None:
            return
        try:
            self.sync(0, wait=timeout, timeout=timeout)
        finally:
            end_worker(self._proc, self._wfd, timeout)
            self._proc = None
            self._cells.restore()
            self.map.peak_force = max(self.map.peak_force, self.peak_force)

    def stats(self) -> dict:
        made = min(self.made, self._times.size)
        t = np.asarray(self._times[:made], dtype=float) * 1e3
        w = np.asarray(self.waited, dtype=float) * 1e3
        return {"stamps": int(self.posted), "waited": int(w.size), "wait_max_ms": float(w.max()) if w.size else 0.0,
                "held": int(self.held), "stamp_p50_ms": float(np.median(t)) if t.size else None,
                "stamp_p99_ms": float(np.percentile(t, 99)) if t.size else None}

    def close(self) -> None:
        self.stop()


def _stamp_serve(m, meta, ring, times, rfd: int, wfd: int, nice: int) -> None:
    """The stamp worker: make every posted stamp, in order, into the shared map; until the pipe closes."""
    os.close(wfd)
    below_the_loop(nice)
    cap = ring.shape[0]
    with blas_single_thread():
        made = int(meta[1])
        while True:
            while made < int(meta[0]):
                x, y, w, force = ring[made % cap]
                t0 = time.perf_counter()
                m._stamp_contact(float(x), float(y), float(w), float(force))
                if made < times.size:
                    times[made] = time.perf_counter() - t0
                made += 1
                meta[2] = max(float(meta[2]), m.peak_force)
                meta[1] = float(made)
            if not os.read(rfd, 4096) and made >= int(meta[0]):
                return
