"""Benchmark: ``robosand commission --backend twin`` end to end, time per procedure.

Target (cell profile): the whole commissioning, report included, in <= 30 s on this machine.
Two measurements, each repeated (medians: the machine may be shared):

* the command's own functions in this process (the commissioning, then the HTML report), per
  procedure: calibrate (the 32 trials of App. A -> k_p), identify plant (the sweep of 5.1 and the
  ARX fit), design (6.1), identify rpm (5.2), identify normalization (6.3), identify pad (8.1),
  writing the profile, the report;
* ``robosand commission --backend twin --out DIR --json`` as a user runs it (a new interpreter:
  imports included), wall time.
"""

from __future__ import annotations

import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from _common import machine, print_table  # noqa: E402

from robosand.app.commission import commission_twin, twin_truth  # noqa: E402
from robosand.config import Config  # noqa: E402
from robosand.report.commission import write_commission_report  # noqa: E402


def run(cfg, seed):
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        res = commission_twin(cfg, Path(tmp) / "cell", seed=seed)
        t1 = time.perf_counter()
        write_commission_report(res, res.to_json(), twin_truth(cfg), Path(tmp) / "cell")
        t2 = time.perf_counter()
        res.timings["report"] = t2 - t1
        res.timings["whole"] = t2 - t0
        return res.timings


def run_cli(seed):
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-m", "robosand.cli", "commission", "--backend", "twin", "--out",
                        str(Path(tmp) / "cell"), "--seed", str(seed), "--json"], check=True, capture_output=True)
        return time.perf_counter() - t0


def main(repeat: int = 5):
    cfg = Config()
    runs = [run(cfg, seed) for seed in range(repeat)]
    rows = []
    for step in runs[0]:
        ts = [r[step] for r in runs]
        rows.append((step, f"{statistics.median(ts):.2f}", f"{min(ts):.2f}", f"{max(ts):.2f}"))
    print(machine())
    print_table(f"robosand commission --backend twin, {repeat} runs in process (seeds 0-{repeat - 1})", rows,
                ("step", "median (s)", "best (s)", "worst (s)"))
    whole = statistics.median(r["whole"] for r in runs)
    cli = [run_cli(seed) for seed in range(max(repeat // 2, 1))]
    print(f"\nin process: median {whole:.1f} s; the command (new interpreter, imports included): median "
          f"{statistics.median(cli):.1f} s over {len(cli)} runs (target <= 30 s): "
          f"{'met' if statistics.median(cli) <= 30 else 'NOT met'}")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 5)
