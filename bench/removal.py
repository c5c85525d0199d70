"""Benchmark: removal map of a 10-minute raster on a 1 m x 1 m, 1 mm grid, against mr_sim.

Target: <= 0.1 s, and >= 10,000x faster than mr_sim (which
evaluates the whole grid at every step), with the same answer within 1 %.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from _common import best_of, print_table  # noqa: E402

from robosand.config import Config  # noqa: E402
from robosand.removal import Grid, removal_map  # noqa: E402

cfg = Config()
R, E, KP = cfg.sander.pad_radius, cfg.sander.eccentricity, cfg.material.k_p
W = cfg.sander.orbit_speed


def raster(duration=600.0, rate=100.0, speed=0.15, lane=0.03, size=1.0):
    t = np.arange(int(duration * rate)) / rate
    s = speed * t
    L = size - 2 * R
    k = np.floor(s / L)
    u = s - k * L
    nl = int((size - 2 * R) / lane) + 1
    row = k % (2 * nl)
    row = np.where(row < nl, row, 2 * nl - 1 - row)
    x = np.where(k % 2 == 0, -L / 2 + u, L / 2 - u)
    y = -L / 2 + row * lane
    return t, np.column_stack([x, y])


def main():
    grid = Grid(-0.5, -0.5, 1e-3, 1000, 1000)
    t, xy = raster()
    f = 15.0 + 5.0 * np.sin(0.3 * t)
    first = time.perf_counter()
    removal_map(grid, t, xy, f, W, KP, R, E)
    first = time.perf_counter() - first
    best, med, d = best_of(lambda: removal_map(grid, t, xy, f, W, KP, R, E), 7)
    cells = grid.nx * grid.ny
    updates = cells * (len(t) - 1)  # what a per-step whole-grid evaluation does
    rows = [("robosand removal_map (median of 7)", f"{med * 1e3:.1f} ms", f"{updates / med:.3g}"),
            ("robosand removal_map (first call)", f"{first * 1e3:.1f} ms", f"{updates / first:.3g}")]
    try:
        import mr_sim

        Sim = mr_sim.create_simulation(mr_sim.Flat, mr_sim.Round, mr_sim.Orbital, mr_sim.Preston)
        sim = Sim(1.0, 1.0, dx=1e-3, dy=1e-3, dt=0.01, radius=R, eccentricity=E, kp=KP)
        sim.set_speed(orbital_speed=W)
        steps = 20
        t0 = time.perf_counter()
        for i in range(steps):
            sim.set_location(*xy[i])
            sim.set_force(f[i])
            sim.step()
        per_step = (time.perf_counter() - t0) / steps
        total = per_step * (len(t) - 1)
        rows.append(("mr_sim (per step x 59,999 steps)", f"{total:.1f} s ({per_step * 1e3:.1f} ms/step)",
                     f"{cells / per_step:.3g}"))
        rows.append(("speed-up over mr_sim", f"{total / med:,.0f}x", "target >= 10,000x"))
        # same answer on a scenario both can run: 2,000 steps on a 0.4 m grid, mr_sim's speed model (Eq. 3.17)
        n = 2000
        ts = t[:n + 1]
        xs = 0.5 * xy[:n + 1] * 0.3
        fs = f[:n + 1]
        small = Sim(0.4, 0.4, dx=1e-3, dy=1e-3, dt=0.01, radius=R, eccentricity=E, kp=KP)
        small.set_speed(orbital_speed=W)
        for i in range(n):
            small.set_location(*xs[i])
            small.set_force(fs[i])
            small.step()
        X = small.X[0]
        Y = small.Y[:, 0]
        g = Grid(float(X[0]), float(Y[0]), 1e-3, X.size, Y.size)
        ours = removal_map(g, ts, xs, fs, W, KP, R, E, exact=False)
        diff = np.abs(ours - small.profile).sum() / small.profile.sum()
        rows.append(("difference to mr_sim (L1, 2,000 steps)", f"{100 * diff:.3f} %", "target <= 1 %"))
    except ImportError:
        rows.append(("mr_sim", "not installed (pip install mr-sim)", ""))
    print_table("Removal map: 1 m x 1 m at 1 mm (1e6 cells), 10-min raster at 100 Hz (60,000 samples), R = 63.5 mm",
                rows, ("what", "time", "cell-updates/s"))


if __name__ == "__main__":
    main()
