"""The operator loop in real time is not stopped by the garbage collector walking the heap."""

import gc
import time

from robosand.app.session import build_twin_run
from robosand.config import Config


def test_a_full_collection_in_the_run_walks_only_what_the_run_made():
    # a heap of 2 million tracked objects made before the run (a big scan, maps, modules). A full
    # collection during the run (here forced from the world's step every 50 ticks) over the whole
    # heap would stop the loop for tens of milliseconds; over what the run made it takes < 5 ms
    heap = [[i] for i in range(2_000_000)]
    t0 = time.perf_counter()
    gc.collect()
    whole = time.perf_counter() - t0  # what one full collection over this heap costs here
    run = build_twin_run(Config(), rate=200.0)
    world, pauses, n = run.loop.world, [], [0]
    step = world.step

    def step_and_collect(dt=None):
        step(dt)
        n[0] += 1
        if n[0] % 50 == 0:
            t = time.perf_counter()
            gc.collect()
            pauses.append(time.perf_counter() - t)

    world.step = step_and_collect
    run.loop.run(1.0, realtime=True)
    assert gc.get_freeze_count() == 0  # the heap is the collector's again after the run
    assert len(pauses) >= 3, pauses
    assert whole > 0.02, whole  # the heap is big enough to matter
    assert max(pauses) < min(5e-3, 0.2 * whole), ([round(p * 1e3, 2) for p in pauses], whole)
    del heap
