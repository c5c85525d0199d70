"""Benchmark: the map-aware law under the twin's closed force loop on bumps other than the default.

As a user runs it: ``robosand commission --backend twin --out DIR`` once, then for each bump
``robosand simulate target --scenario bump --profile DIR`` (4 mm cells, 30 mm lanes at 0.15 m/s; the
count whose plan predicts the least residual, from the capacity's at the force bound up to two more): the law
plans with the profile's knowledge and measures the profile's model of its loop, the twin's truth
sands. With the optimum (no force-rate limit) and the loop optimum (under the slew limits of the loop
the run steps) on the same cells: RMS error (um), the law's ratio to each, and the coverages needed
and made. The table of docs/target.md ("Bumps").

    python bench/bumps.py [--profile DIR] [--config CELL.toml] [--no-profile] [--jobs 2] [--passes N] [--outside]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from _common import machine, print_table  # noqa: E402

# (name, height, sigma, centre x, centre y): the default, then sharper, shallower, off centre, two heights
BUMPS = [
    ("default", "50um", "60mm", "0", "0"),
    ("sharper", "50um", "35mm", "0", "0"),
    ("shallower", "20um", "60mm", "0", "0"),
    ("low and narrow", "15um", "45mm", "0", "0"),
    ("off centre, near the corner", "50um", "60mm", "80mm", "-40mm"),
    ("off centre, 30 um / 45 mm", "30um", "45mm", "-40mm", "25mm"),
    ("taller", "70um", "60mm", "0", "0"),
    ("taller, narrow, off centre", "60um", "40mm", "50mm", "30mm"),
]
# bumps outside the table (other widths, heights and positions): --outside
OUTSIDE = [
    ("40 um / 50 mm off centre", "40um", "50mm", "30mm", "-20mm"),
    ("25 um / 70 mm", "25um", "70mm", "0", "0"),
    ("45 um / 30 mm off centre", "45um", "30mm", "-20mm", "-30mm"),
    ("35 um / 40 mm off centre", "35um", "40mm", "20mm", "20mm"),
]


def commission(out: Path, config=None, seed: int = 0) -> Path:
    cmd = [sys.executable, "-m", "robosand.cli", "commission", "--backend", "twin", "--out", str(out), "--seed",
           str(seed), "--json", *(("--config", str(config)) if config else ())]
    subprocess.run(cmd, check=True, capture_output=True, text=True)
    return out


def run_bump(height, sigma, x, y, grid="4mm", profile=None, config=None, extra=()):
    cmd = [sys.executable, "-m", "robosand.cli", "simulate", "target", "--scenario", "bump", "--bump-height", height,
           "--bump-sigma", sigma, f"--bump-at={x},{y}", "--mode", "map-aware", "--mode", "optimum",
           "--mode", "optimum-loop", "--grid", grid, "--json", *(("--profile", str(profile)) if profile else ()),
           *(("--config", str(config)) if config else ()), *extra]
    out = json.loads(subprocess.run(cmd, check=True, capture_output=True, text=True).stdout)
    m = {k: r["metrics"] for k, r in out["modes"].items()}
    m["coverages"] = (out["job_estimate"]["coverages_needed"], out["info"]["coverages"])
    m["profile"] = out["profile"]
    m["coverage_plan"] = out["info"].get("coverage_plan")
    return m


def row(name, h, s, x, y, m):
    law, opt, lopt = (m[k]["rms_error_m"] * 1e6 for k in ("map-aware", "optimum", "optimum-loop"))
    need, made = m["coverages"]
    left = m["map-aware"]["residual_max_m"] * 1e6
    print(json.dumps({"bump": name, "profile": m["profile"], "coverages_needed": need, "coverages": made,
                      "map_aware_um": law, "optimum_um": opt, "optimum_loop_um": lopt, "left_um": left,
                      "coverage_plan": m["coverage_plan"]}),
          file=sys.stderr)
    return (name, h, s, f"{x},{y}", f"{need:.2f} / {made}", f"{law:.3f}", f"{opt:.3f}", f"{lopt:.3f}",
            f"{law / opt:.2f}", f"{law / lopt:.2f}", f"{lopt / opt:.2f}", f"{left:.2f}",
            "met" if law <= 2.0 * opt else "missed")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--profile", help="a commissioned cell profile (default: commission the twin first)")
    ap.add_argument("--config", help="the cell's configuration (its [twin.*] truth)")
    ap.add_argument("--no-profile", action="store_true", help="the thesis's values instead of a profile")
    ap.add_argument("--jobs", type=int, default=2, help="bumps run at once (default 2)")
    ap.add_argument("--only", nargs="*", help="names of the bumps to run (default all)")
    ap.add_argument("--passes", type=int, help="coverages every raster makes (default: the job estimate's)")
    ap.add_argument("--outside", action="store_true", help="the bumps outside the table instead")
    a = ap.parse_args(argv)
    bumps = [b for b in (OUTSIDE if a.outside else BUMPS) if not a.only or b[0] in a.only]
    with tempfile.TemporaryDirectory() as tmp:
        prof = None if a.no_profile else (Path(a.profile) if a.profile else commission(Path(tmp) / "cell", a.config))
        with ThreadPoolExecutor(max(1, a.jobs)) as ex:
            extra = ("--passes", str(a.passes)) if a.passes else ()
            res = list(ex.map(lambda b: run_bump(*b[1:], profile=prof, config=a.config, extra=extra), bumps))
    rows = [row(*b, m) for b, m in zip(bumps, res)]
    print(machine())
    print_table(f"map-aware under the twin's loop, 4 mm cells, {'the thesis values' if prof is None else 'on the commissioned profile'}",
                rows, ("bump", "height", "sigma", "at", "coverages needed / made", "law RMS um", "optimum um",
                       "loop opt um", "law/opt", "law/loop opt", "loop opt/opt", "law left um", "2x opt"))


if __name__ == "__main__":
    main()
