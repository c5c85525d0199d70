"""Benchmark: a study of map-aware bump jobs (4 mm cells, ideal loop), serial against a 2-worker LocalCluster.

Target: speed-up >= 1.8x on 2 cores. Also the per-task overhead, from wall time (the cluster's
wall time x its workers, less the time the cases themselves took, per case) and from CPU time (the
CPU the cluster run spent in this process and its worker processes, less the serial run's, per
case: pickling, scheduling, the workers' own start-up and imports), and that both give identical
rows. The load average before and after each run is printed: wall times on a shared machine are
noisy, CPU times much less so.

Second table: the over-sand when the true k_p is one sigma (2.263e-10, thesis 4.4) above the
k_p the stack plans with, map-aware against constant MRR, on the ideal loop and the twin's loop.
The law and the removal read the same key (material.k_p) in ``run_mode``, so the truth is
applied here: the forces and orbit speeds a job commanded are sanded again with the true k_p
(``removal_map``). No depth is measured during a job, so the forces do not depend on the truth
and this is exact.

    python bench/sweep.py [--cases 200] [--workers 2] [--skip-study] [--skip-kp]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from _common import print_table  # noqa: E402

SPEC = """
[sweep]
command = "simulate target"
samples = {cases}
seed = 17
[fixed]
scenario = "bump"
grid = "4mm"
mode = "map-aware"
ideal = true
[vary]
"bump-height" = {{ uniform = ["30um", "60um"] }}
"material.k_p" = {{ normal = [1.362e-9, 2.263e-10] }}
"""


def _cpu() -> float:
    """CPU seconds of this process and of its finished (waited-for) child processes."""
    import resource

    me, ch = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + ch.ru_utime + ch.ru_stime


def _load() -> str:
    import os

    return "/".join(f"{x:.1f}" for x in os.getloadavg())


def study(cases: int, workers: int) -> None:
    import pyarrow.parquet as pq

    import tomllib

    from robosand.app.sweep import parse_spec, run_study
    from robosand.cli import cli, main

    text = SPEC.format(cases=cases)
    spec = parse_spec(tomllib.loads(text), "bench", text, root=cli)
    with tempfile.TemporaryDirectory() as tmp:
        load = [_load()]
        c0, t0 = _cpu(), time.perf_counter()
        s = run_study(spec, Path(tmp) / "serial", scheduler="serial", runner=main)
        t_serial, cpu_serial = time.perf_counter() - t0, _cpu() - c0
        load.append(_load())
        c0, t0 = _cpu(), time.perf_counter()
        d = run_study(spec, Path(tmp) / "local", scheduler="local", workers=workers, runner=main)
        t_dist, cpu_dist = time.perf_counter() - t0, _cpu() - c0  # the workers have exited: their CPU is counted
        load.append(_load())
        rs = pq.read_table(Path(tmp) / "serial" / "results.parquet").to_pylist()
        rd = pq.read_table(Path(tmp) / "local" / "results.parquet").to_pylist()
    strip = lambda rows: [{k: v for k, v in r.items() if k != "elapsed_s"} for r in rows]  # noqa: E731
    busy = sum(r["elapsed_s"] for r in rd)
    overhead = (t_dist * workers - busy) / cases
    overhead_cpu = (cpu_dist - cpu_serial) / cases
    ser_case = sum(r["elapsed_s"] for r in rs) / cases
    rows = [("serial", cases, f"{t_serial:.1f}", f"{cpu_serial:.1f}", f"{ser_case:.2f}", "1.00", "-", "-",
             s["failed"]),
            (f"LocalCluster, {workers} workers", cases, f"{t_dist:.1f}", f"{cpu_dist:.1f}", f"{busy / cases:.2f}",
             f"{t_serial / t_dist:.2f}", f"{overhead * 1e3:.0f}", f"{overhead_cpu * 1e3:.0f}", d["failed"])]
    print_table(f"robosand sweep: {cases} map-aware bump cases, 4 mm cells, ideal loop (bump height and k_p drawn); "
                f"identical rows: {strip(rs) == strip(rd)}; load average (1/5/15 min) before, between, after: "
                f"{' | '.join(load)}", rows,
                ("run", "cases", "wall s", "CPU s", "s per case", "speed-up", "overhead ms/task (wall)",
                 "overhead ms/task (CPU)", "failed"))


def one_sigma() -> None:
    import numpy as np

    from robosand.config import Config
    from robosand.depthmap.scenarios import bump_scenario
    from robosand.depthmap.runs import run_mode, target_metrics
    from robosand.removal import removal_map

    cfg = Config()
    k, sigma = cfg.material.k_p, cfg.material.k_p_sigma
    sd = cfg.sander
    rows = []
    for height in (30e-6, 50e-6):
        sc = bump_scenario(cfg, height=height, dx=4e-3)
        p = sc.path
        for ideal in (True, False):
            for mode in ("constant-mrr", "map-aware"):
                r = run_mode(cfg, sc, mode, ideal=ideal)
                for label, k_true in (("-1 sigma", k - sigma), ("as believed", k), ("+1 sigma", k + sigma)):
                    d = removal_map(sc.grid, p.t, p.xy, r.force, r.omega, k_true, sd.pad_radius, sd.eccentricity)
                    m = target_metrics(d, sc.target.depth, sc.swept, r.force)
                    peak = sc.target.depth >= 0.98 * sc.target.depth.max()
                    over_peak = float(np.max((d - sc.target.depth)[peak]))
                    rows.append((f"{height * 1e6:.0f}", "ideal" if ideal else "twin loop", mode, label,
                                 f"{m['rms_error_m'] * 1e6:.2f}", f"{m['residual_max_m'] * 1e6:.2f}",
                                 f"{m['oversand_max_m'] * 1e6:.2f}", f"{over_peak * 1e6:.2f}"))
    print_table(f"True k_p against the stack's k_p = {k:.4g} (sigma {sigma:.4g}, 4.4); bump, 4 mm cells "
                "(um over the swept cells; 'over at peak' = depth - target on the bump's top)", rows,
                ("bump um", "loop", "mode", "true k_p", "RMS", "left", "over", "over at peak"))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=200)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--skip-study", action="store_true")
    ap.add_argument("--skip-kp", action="store_true")
    a = ap.parse_args()
    if not a.skip_study:
        study(a.cases, a.workers)
    if not a.skip_kp:
        one_sigma()


if __name__ == "__main__":
    main()
