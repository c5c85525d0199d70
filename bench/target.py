"""Benchmark: every force law on the stroke and the bump (1 mm cells, 100 Hz ticks), with times.

Targets: bump, map-aware RMS <= 2x the optimum and <= 1/10 of constant force;
stroke, map-aware no worse than constant MRR and within 10 % of the optimum. Under the
twin's loop, also the optimum that loop could deliver (its slew limits as constraints).
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from _common import print_table  # noqa: E402

from robosand.config import Config  # noqa: E402
from robosand.depthmap.scenarios import bump_scenario, stroke_scenario
from robosand.depthmap.runs import run_modes  # noqa: E402


def main(dx: float = 1e-3):
    cfg = Config()
    rows = []
    for name, sc in (("stroke", stroke_scenario(cfg, dx=dx)), ("bump", bump_scenario(cfg, dx=dx))):
        for ideal in (True, False):
            res = run_modes(cfg, sc, ideal=ideal)
            for m, r in res.items():
                mm = r.metrics
                tick = r.info.get("tick_mean_s")
                lo = mm.get("rms_over_loop_optimum")
                rows.append((name, "ideal" if ideal or m == "optimum" else "twin loop", m,
                             f"{mm['rms_error_m'] * 1e6:.3f}", f"{mm['residual_max_m'] * 1e6:.2f}",
                             f"{mm['oversand_max_m'] * 1e6:.2f}", f"{mm['max_force_n']:.1f}",
                             f"{mm['rms_over_optimum']:.2f}", f"{lo:.2f}" if lo is not None else "-",
                             f"{r.elapsed_s:.2f}", f"{tick * 1e3:.3f}" if tick is not None else "-"))
    print_table(f"Target depth maps, {dx * 1e3:g} mm cells (errors in um over the swept cells; loop opt = the "
                "optimum under the twin loop's slew limits)", rows,
                ("scenario", "loop", "mode", "RMS", "left", "over", "max N", "RMS/opt", "RMS/loop opt", "time s",
                 "ms/tick"))


if __name__ == "__main__":
    main(float(sys.argv[1]) if len(sys.argv) > 1 else 1e-3)
