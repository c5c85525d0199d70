"""Benchmark: a removal map with the contact pressure on the twin's sidewall panel, against mr_sim.

A 60,000-sample raster (100 Hz, 0.15 m/s, lanes 30 mm apart along the cylinder's axis, the pad
on the part) over a 1e6-cell grid (0.75 mm cells) covering the sidewall and its margin; the part's
top surface as a height field. mr_sim's ``ConstantCurvature`` on the same grid at the sidewall's
curvature (kx = 0, ky = 1/1.5 m, its numeric branch: there is no closed form for a singly curved
part) is timed per step in the same run. Target: <= 1 s, and >= 1,000x faster per step.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from _common import best_of, print_table  # noqa: E402

from robosand.config import Config  # noqa: E402
from robosand.contact import HeightField  # noqa: E402
from robosand.removal import Grid, removal_map  # noqa: E402
from robosand.twin.panels import get_panel  # noqa: E402

cfg = Config()
R, E, KP = cfg.sander.pad_radius, cfg.sander.eccentricity, cfg.material.k_p
W, K = cfg.sander.orbit_speed, cfg.sander.pad_stiffness


def raster(xmax, ymax, n=60000, rate=100.0, speed=0.15, lane=0.03):
    t = np.arange(n) / rate
    s = speed * t
    L = 2 * xmax
    k = np.floor(s / L)
    u = s - k * L
    nl = int(2 * ymax / lane) + 1
    row = k % (2 * nl)
    row = np.where(row < nl, row, 2 * nl - 1 - row)
    x = np.where(k % 2 == 0, -xmax + u, xmax - u)
    return t, np.column_stack([x, -ymax + row * lane])


def main():
    panel = get_panel("sidewall")
    x0, x1, y0, y1 = panel.bounds
    grid = Grid.covering(x0 - R, x1 + R, y0 - R, y1 + R, 0.75e-3)
    X, Y = np.meshgrid(grid.x, grid.y)
    surface = HeightField(grid.x0, grid.y0, grid.dx, panel.height(X, Y), name="panel:sidewall")
    t, xy = raster(x1 - R, y1 - R - 1e-3)
    f = 15.0 + 5.0 * np.sin(0.3 * t)

    def run():
        return removal_map(grid, t, xy, f, W, KP, R, E, surface=surface, pad_stiffness=K)

    first = time.perf_counter()
    d = run()
    first = time.perf_counter() - first
    best, med, d = best_of(run, 5)
    flat_best, flat_med, d0 = best_of(lambda: removal_map(grid, t, xy, f, W, KP, R, E), 5)
    steps = len(t) - 1
    rows = [(f"contact, sidewall height field ({grid.nx * grid.ny:,} cells, {steps + 1:,} samples)",
             f"median {med * 1e3:.0f} ms, best {best * 1e3:.0f} ms, first {first * 1e3:.0f} ms", "<= 1 s"),
            ("flat model, same raster", f"median {flat_med * 1e3:.0f} ms", ""),
            ("volume, contact / flat", f"{d.sum() / d0.sum():.12f}", "1")]
    try:
        import mr_sim

        Sim = mr_sim.create_simulation(mr_sim.ConstantCurvature, mr_sim.Round, mr_sim.Orbital, mr_sim.Preston)
        sim = Sim(grid.nx * grid.dx, grid.ny * grid.dx, dx=grid.dx, dy=grid.dx, dt=0.01, radius=R,
                  eccentricity=E, kp=KP, kx=0.0, ky=1 / panel.param, stiffness=K)
        sim.set_speed(orbital_speed=W)
        n = 5
        t0 = time.perf_counter()
        for i in range(n):
            sim.set_location(*xy[i])
            sim.set_force(f[i])
            sim.step()
        per = (time.perf_counter() - t0) / n
        ours = med / steps
        rows.append(("mr_sim ConstantCurvature, per step (5 steps)", f"{per * 1e3:.0f} ms", ""))
        rows.append(("robosand, per step (median / samples)", f"{ours * 1e6:.1f} us", ""))
        rows.append(("speed-up per step", f"{per / ours:,.0f}x", ">= 1,000x"))
    except ImportError:
        rows.append(("mr_sim", "not installed (make bench installs it)", ""))
    print_table("Removal map with contact pressure on the sidewall (bench/contact.py)", rows,
                ("case", "result", "target"))


if __name__ == "__main__":
    main()
