"""Benchmark: ``robosand commission --backend twin`` end to end, time per step.

Target (cell profile): the whole commissioning, report included, in <= 30 s on this machine.
Runs the command's own functions (the commissioning, then the HTML report) several times on
the default twin and prints the median and the best time per step.
"""

from __future__ import annotations

import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from _common import print_table  # noqa: E402

from robosand.app.commission import commission_twin, twin_truth  # noqa: E402
from robosand.config import Config  # noqa: E402
from robosand.report.commission import write_commission_report  # noqa: E402


def run(cfg, seed):
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        res = commission_twin(cfg, Path(tmp) / "cell", seed=seed)
        write_commission_report(res, res.to_json(), twin_truth(cfg), Path(tmp) / "cell")
        res.timings["whole"] = time.perf_counter() - t0
        return res.timings


def main(repeat: int = 5):
    cfg = Config()
    runs = [run(cfg, seed) for seed in range(repeat)]
    rows = []
    for step in runs[0]:
        ts = [r[step] for r in runs]
        rows.append((step, f"{statistics.median(ts):.2f}", f"{min(ts):.2f}"))
    print_table(f"robosand commission --backend twin, {repeat} runs (seeds 0-{repeat - 1})", rows,
                ("step", "median (s)", "best (s)"))
    whole = statistics.median(r["whole"] for r in runs)
    print(f"\nwhole commissioning: median {whole:.1f} s (target <= 30 s): {'met' if whole <= 30 else 'NOT met'}")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 5)
