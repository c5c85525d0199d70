"""Run-log and device costs: per-message logging, chunk flushes, reading back, RDT parsing.

Prints small tables: microseconds per ``RunLogger.log_*`` call on the loop's
side (the enqueue, with the pipe hand-over every 20 ms amortized; the encoding
and writing happen in the writer process), the writer process's own rate,
read-back speed, Net F/T record parse rate and the driver's receive rate on
loopback at the sensor's 7 kHz.
"""

from __future__ import annotations

import os
import socket
import struct
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
from _common import best_of, print_table  # noqa: E402

from robosand.removal import Grid  # noqa: E402
from robosand.ports import TeleopInput  # noqa: E402
from robosand.runtime.runlog import RunLogger, read_run  # noqa: E402


def per_call(fn, n: int) -> float:
    """Microseconds of this thread's CPU per call (thread_time: robust to other jobs on the machine)."""
    t0 = time.thread_time()
    for i in range(n):
        fn(i)
    return (time.thread_time() - t0) / n * 1e6


def logging_costs() -> list[tuple]:
    d = tempfile.mkdtemp()
    rows = []
    g = Grid.covering(-0.28, 0.28, -0.08, 0.08, 1e-3)
    depth = np.random.default_rng(0).random(g.shape) * 1e-5
    inp = TeleopInput(0.0, 0.3, -0.2, 0.5, frozenset({"x"}))
    cases = [
        ("log_force", 50_000, lambda log: lambda i: log.log_force(i * 1e-3, 20.0, 19.9, 1e-3)),
        ("log_rpm", 50_000, lambda log: lambda i: log.log_rpm(i * 1e-3, 5900.0)),
        ("log_pose", 20_000, lambda log: lambda i: log.log_pose(i * 1e-3, (0.1, 0.2, 0.0), (0.0, 0.0, 0.0, 1.0))),
        ("log_joints (7)", 20_000, lambda log: lambda i: log.log_joints(i * 1e-3, list("xyzabcd"), np.zeros(7))),
        ("log_input", 20_000, lambda log: lambda i: log.log_input(i * 1e-3, inp)),
        ("log_safety", 20_000, lambda log: lambda i: log.log_safety(i * 1e-3, "running", [])),
        (f"log_depth ({g.nx}x{g.ny} grid)", 40, lambda log: lambda i: log.log_depth(i * 0.5, g, depth)),
    ]
    for name, n, make in cases:
        best = []
        for rep in range(3):
            with RunLogger(os.path.join(d, f"b{rep}.mcap"), chunk_seconds=0.5) as log:
                best.append(per_call(make(log), n))
        rows.append((name, f"{min(best):.2f}", f"{sorted(best)[1]:.2f}"))
    # a whole tick as the loop logs it: force + rpm + pose + joints + input + safety, numpy arrays as the loop has them
    pos, quat, q = np.array([0.1, 0.2, 0.0]), np.array([0.0, 0.0, 0.0, 1.0]), np.zeros(7)
    names = list("xyzabcd")
    import resource

    ticks, writer_cpu = [], []
    for rep in range(5):
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        with RunLogger(os.path.join(d, f"tick{rep}.mcap")) as log:
            def tick(i):
                t = i * 1e-3
                log.log_force(t, 20.0, 19.9, 1e-3)
                log.log_rpm(t, 5900.0)
                log.log_pose(t, pos, quat)
                log.log_joints(t, names, q)
                log.log_input(t, inp)
                log.log_safety(t, "running", [])
            ticks.append(per_call(tick, 20_000))
            t0 = time.perf_counter()
        drain = time.perf_counter() - t0  # close: the writer encodes what is still queued, then the summary
        after = resource.getrusage(resource.RUSAGE_CHILDREN)  # the writer process, once it has exited
        writer_cpu.append((after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime) / (6 * 20_000) * 1e6)
    rows.append(("one tick (force, rpm, pose, joints, input, safety)", f"{min(ticks):.2f}",
                 f"{sorted(ticks)[2]:.2f}"))
    rows.append(("close after 120k messages (writer drains, summary)", f"{drain * 1e3:.0f} ms", ""))
    rows.append(("writer process CPU per message (start, encode, write, close)", f"{min(writer_cpu):.1f}",
                 f"{sorted(writer_cpu)[2]:.1f}"))
    return rows


def read_speed() -> tuple:
    p = os.path.join(tempfile.mkdtemp(), "r.mcap")
    n = 60_000  # 10 minutes of force + rpm at 100 Hz... as 60k messages
    with RunLogger(p) as log:
        for i in range(n // 2):
            log.log_force(i * 0.01, 20.0, 19.9, 1e-3)
            log.log_rpm(i * 0.01, 5900.0)
    best, med, _ = best_of(lambda: read_run(p), 3)
    return ("read_run", f"{n / best / 1e3:.0f} k msg/s", f"{os.path.getsize(p) / n:.1f} B/msg on disk (zstd)")


def netft_rates() -> list[tuple]:
    from robosand.devices.netft import NetFT, parse_record, parse_records

    rec = struct.pack("!IIIiiiiii", 1, 2, 0, 1, 2, 3, 4, 5, 6)
    n = 200_000
    t0 = time.perf_counter()
    for _ in range(n):
        parse_record(rec)
    one = n / (time.perf_counter() - t0)
    buf = rec * n
    best, _, _ = best_of(lambda: parse_records(buf)["ft"] * 1e-6, 5)  # decode and scale to N, N m
    rows = [("parse_record (struct, one datagram)", f"{one / 1e6:.2f} M rec/s"),
            ("parse_records + scale (numpy, bulk)", f"{n / best / 1e6:.1f} M rec/s")]
    # the driver on loopback: a sender at 7 kHz for 1 s
    srv = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    srv.bind(("127.0.0.1", 0))
    srv.settimeout(2.0)
    with NetFT("127.0.0.1", srv.getsockname()[1], timeout=2.0) as ft:
        _, peer = srv.recvfrom(64)  # the start command
        rate, dur = 7000.0, 1.0
        t0 = time.monotonic()
        k = 0
        while (now := time.monotonic() - t0) < dur:
            due = int(now * rate)
            while k < due:
                k += 1
                srv.sendto(struct.pack("!IIIiiiiii", k, k, 0, 1, 2, 3, 4, 5, 6), peer)
            time.sleep(0.0002)
        time.sleep(0.05)
        st = ft.stats
        rows.append((f"NetFT receive on loopback ({rate:.0f} Hz sent)",
                     f"{st.rate_hz:.0f} Hz received, {st.dropped} dropped of {k}"))
    srv.close()
    return rows


def main():
    print_table("RunLogger: loop-side cost per call (us; encoding and writing are in the writer process)",
                logging_costs(), ("call", "best", "median"))
    print_table("Reading a run log back", [read_speed()], ("what", "speed", "size"))
    print_table("ATI Net F/T (RDT) parsing and receive", netft_rates(), ("what", "rate"))


if __name__ == "__main__":
    main()
