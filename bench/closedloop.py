"""Benchmark: the closed force loop of Fig. 6.6 -- 60 s of the stroke at a 1 kHz control rate.

Target: <= 1 s. The loop is per step (the controller is in it): ForceController.step on Python
floats driving robosand.lti's one-sided series-elastic contact (the plant in modal form, unrolled:
a few multiply-adds per step).
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from _common import best_of, print_table  # noqa: E402

from robosand.closedloop import simulate_mrr  # noqa: E402
from robosand.twin.cell import twin_design  # noqa: E402
from robosand.config import Config  # noqa: E402
from robosand.control import ForceController, MrrLaw  # noqa: E402
from robosand.scenarios import stroke_path  # noqa: E402
from robosand.rpm import RpmModel  # noqa: E402


def main():
    cfg = Config()
    T = 2 * math.pi * cfg.stroke.amplitude / cfg.stroke.peak_speed
    p = stroke_path(cfg.stroke.amplitude, cfg.stroke.peak_speed, 60.0 / T, cfg.controller.rate)
    t0 = time.perf_counter()
    d = twin_design(cfg)
    t_design = time.perf_counter() - t0
    best, med, r = best_of(lambda: simulate_mrr(cfg, p.t, p.v_l), 5)
    c = ForceController(d.k_ff, d.k_p_gain, d.k_i_gain, 1e-3, d_min=-0.01, d_max=0.03)
    n = 200_000
    t0 = time.perf_counter()
    for _ in range(n):
        c.step(20.0, 19.0)
    per_step = (time.perf_counter() - t0) / n
    sd = cfg.sander
    law = MrrLaw(RpmModel(cfg.twin.sander.free_rpm, -cfg.twin.sander.rpm_drop_per_n), cfg.material.k_p, sd.pad_radius, sd.eccentricity, 60.0)
    t0 = time.perf_counter()
    for _ in range(n):
        law(5e-6, 0.1)
    per_law = (time.perf_counter() - t0) / n
    rows = [("60 s stroke, 1 kHz, MRR law + FF/PI + plant + noise (median of 5)", f"{med * 1e3:.1f} ms",
             f"{p.t.size} steps, {med / p.t.size * 1e6:.2f} us/step"),
            ("ForceController.step", f"{per_step * 1e6:.3f} us", "plain floats"),
            ("MrrLaw scalar call", f"{per_law * 1e6:.3f} us", "closed-form fixed point"),
            ("design on the twin plant (once, cached)", f"{t_design * 1e3:.0f} ms",
             f"K_P = {d.k_p_gain_normalized:.1f} K_ff, K_I = {d.k_i_gain_normalized:.1f} K_ff")]
    print_table("Closed force loop (target: 60 s of stroke in <= 1 s)", rows, ("what", "time", "note"))
    ok = med <= 1.0
    print(f"\ntarget met: {ok}; force error rms {np.sqrt(np.mean((r.force - r.f_ref) ** 2)):.3f} N")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
