"""Benchmark: calibrate the 32 trials of App. A (60 s at 100 Hz each), loading included.

Target: <= 1 s for load + fit. Also times the twin's generation of
the trials (``robosand twin trials``) and compares the vectorized CSV reader with numpy's
``loadtxt`` / ``genfromtxt`` on the same files.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from _common import best_of, print_table  # noqa: E402

from robosand.calibration import KpCalibration, load_trials, read_numeric_csv  # noqa: E402
from robosand.config import Config  # noqa: E402
from robosand.twin.trials import generate_trials, write_trials  # noqa: E402


def main():
    cfg = Config()
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp) / "trials"
        gen_best, gen_med, tw = best_of(lambda: generate_trials(cfg, seed=0), 3)
        wr_best, wr_med, _ = best_of(lambda: write_trials(tw, d), 3)
        t0 = time.perf_counter()
        cal = KpCalibration().fit(load_trials(d))
        first = time.perf_counter() - t0
        cal_best, cal_med, cal = best_of(lambda: KpCalibration().fit(load_trials(d)), 7)
        load_best, load_med, _ = best_of(lambda: load_trials(d), 7)
        files = sorted(d.glob("T*.csv"))
        one = files[0]
        ours, _, _ = best_of(lambda: read_numeric_csv(one), 7)
        lt, _, _ = best_of(lambda: np.loadtxt(one, delimiter=",", skiprows=1), 3)
        gf, _, _ = best_of(lambda: np.genfromtxt(one, delimiter=",", skip_header=1), 3)
        n = tw.t.size
        rows = [
            ("twin trials: generate 32 x 60 s (median of 3)", f"{gen_med:.3f} s", ""),
            ("twin trials: write 32 CSVs + manifest (median of 3)", f"{wr_med:.3f} s", f"{32 * n} rows"),
            ("calibrate: load + fit, first run in process", f"{first:.3f} s", "target <= 1 s"),
            ("calibrate: load + fit (median of 7)", f"{cal_med:.3f} s", "target <= 1 s"),
            ("  of which load_trials (median of 7)", f"{load_med:.3f} s", ""),
            ("read one trial CSV: robosand (best of 7)", f"{ours * 1e3:.1f} ms", f"{n} rows"),
            ("read one trial CSV: np.loadtxt (best of 3)", f"{lt * 1e3:.1f} ms", f"x{lt / ours:.1f}"),
            ("read one trial CSV: np.genfromtxt (best of 3)", f"{gf * 1e3:.1f} ms", f"x{gf / ours:.1f}"),
        ]
        print_table(f"Calibration of 32 trials (k_p = {cal.k_p_:.4g}, sigma = {cal.sigma_:.3g})", rows,
                    ("step", "time", "note"))


if __name__ == "__main__":
    main()
