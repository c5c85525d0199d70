"""Benchmark: the map-aware law under the twin's closed force loop on bumps other than the default.

``robosand simulate target --scenario bump`` (4 mm cells, 30 mm lanes at 0.15 m/s; the raster's 2
coverages, or as many as the job estimate says the bump needs at the force bound) for each bump, with
the optimum (no force-rate limit) and the loop optimum (under the twin loop's slew limits) on the same
cells: RMS error (um) and the law's ratio to each, and the coverages needed and made. The table of
docs/target.md ("Bumps").
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from _common import print_table  # noqa: E402

# (name, height, sigma, centre x, centre y): sharper, shallower, off centre, two heights
BUMPS = [
    ("sharper", "50um", "35mm", "0", "0"),
    ("shallower", "20um", "60mm", "0", "0"),
    ("low and narrow", "15um", "45mm", "0", "0"),
    ("off centre", "50um", "60mm", "80mm", "-40mm"),
    ("off centre, 30 um / 45 mm", "30um", "45mm", "-40mm", "25mm"),
    ("taller", "70um", "60mm", "0", "0"),
    ("taller, narrow, off centre", "60um", "40mm", "50mm", "30mm"),
]


def run_bump(height, sigma, x, y, grid="4mm", extra=()):
    cmd = [sys.executable, "-m", "robosand.cli", "simulate", "target", "--scenario", "bump", "--bump-height", height,
           "--bump-sigma", sigma, f"--bump-at={x},{y}", "--mode", "map-aware", "--mode", "optimum",
           "--mode", "optimum-loop", "--grid", grid, "--json", *extra]
    out = json.loads(subprocess.run(cmd, check=True, capture_output=True, text=True).stdout)
    m = {k: r["metrics"] for k, r in out["modes"].items()}
    m["coverages"] = (out["job_estimate"]["coverages_needed"], out["info"]["coverages"])
    return m


def main():
    rows = []
    for name, h, s, x, y in BUMPS:
        m = run_bump(h, s, x, y)
        law, opt, lopt = (m[k]["rms_error_m"] * 1e6 for k in ("map-aware", "optimum", "optimum-loop"))
        need, made = m["coverages"]
        left = m["map-aware"]["residual_max_m"] * 1e6
        rows.append((name, h, s, f"{x},{y}", f"{need:.2f} / {made}", f"{law:.3f}", f"{opt:.3f}", f"{lopt:.3f}",
                     f"{law / opt:.2f}", f"{law / lopt:.2f}", f"{lopt / opt:.2f}", f"{left:.2f}"))
        print(json.dumps({"bump": name, "coverages_needed": need, "coverages": made, "map_aware_um": law,
                          "optimum_um": opt, "optimum_loop_um": lopt, "left_um": left}), file=sys.stderr)
    print_table("map-aware under the twin's loop, 4 mm cells", rows,
                ("bump", "height", "sigma", "at", "coverages needed / made", "law RMS um", "optimum um",
                 "loop opt um", "law/opt", "law/loop opt", "loop opt/opt", "law left um"))


if __name__ == "__main__":
    main()
