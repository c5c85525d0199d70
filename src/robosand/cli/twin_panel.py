"""``robosand twin panel``: a test article of App. A as its maker drew it (the nominal CAD surface)."""

from __future__ import annotations

from pathlib import Path

import click

from .common import Quantity, emit, json_option, table
from .common import output_file, overwrite_option  # --nominal OUT: --overwrite


@click.command(name="panel")
@click.option("--panel", type=click.Choice(["flat", "moose-nose", "sidewall"]), default="flat", show_default=True,
              help="Test article of App. A.")
@click.option("--nominal", "nominal", type=click.Path(path_type=Path, dir_okay=False), default=None,
              help="Write the panel's nominal top surface (no repairs, no scanner noise) as points with normals: "
                   ".ply, .pcd or .npy (by suffix, or --format), the file simulate target --nominal reads.")
@click.option("--spacing", type=Quantity("length", positive=True, hi=0.05, what="a point spacing"), default=None,
              help="Spacing of the surface's points (default 0.5mm: at most half of simulate target's 1 mm "
                   "cells, so every cell holds points).")
@click.option("--format", "fmt", type=click.Choice(["ply", "pcd", "npy"]), default=None,
              help="File format of --nominal (default: from its suffix).")
@json_option
@overwrite_option
def panel(panel, nominal, spacing, fmt, as_json):
    """Describe a test article of App. A and write its nominal (CAD) top surface.

    The points lie on a regular x-y grid over the panel's footprint, in the frame of the
    twin's scans (the table is z = 0, the panel centred on the origin), each at the
    panel's design height with its analytic normal.

    \b
    Examples:
      robosand twin panel --panel sidewall
      robosand twin panel --panel flat --nominal cad.ply
      robosand twin panel --panel moose-nose --nominal cad.pcd --spacing 1mm --json
    """
    import numpy as np

    from ..errors import InputError
    from ..perception.io import Cloud, cloud_format, write_cloud
    from ..twin.panels import get_panel

    p = get_panel(panel)
    spacing = 0.5e-3 if spacing is None else spacing
    if fmt is not None and nominal is None:
        raise InputError("--format: applies to --nominal FILE")
    x0, x1, y0, y1 = p.bounds
    nx = int(np.floor((x1 - x0) / spacing + 1e-9)) + 1
    ny = int(np.floor((y1 - y0) / spacing + 1e-9)) + 1
    if nominal is not None:
        fmt = cloud_format(nominal, fmt, "--nominal")
        if nx * ny > 50_000_000:
            raise InputError(f"--spacing: {spacing:g} m gives {nx * ny:,} points over the panel; at most 50,000,000")
        nominal = output_file(nominal, "--nominal")
    res = {"panel": p.name, "description": p.description, "bounds_m": list(p.bounds), "thickness_m": p.thickness,
           "max_height_m": p.max_height, "nominal": None, "points": 0, "spacing_m": spacing}
    if nominal is not None:
        # centred grid: the margins left over from whole steps split evenly on both sides
        xs = x0 + 0.5 * ((x1 - x0) - (nx - 1) * spacing) + spacing * np.arange(nx)
        ys = y0 + 0.5 * ((y1 - y0) - (ny - 1) * spacing) + spacing * np.arange(ny)
        X, Y = np.meshgrid(xs, ys)
        Z = p.height(X, Y)
        N = p.normal(X, Y)
        pts = np.column_stack([X.ravel(), Y.ravel(), Z.ravel()])
        write_cloud(nominal, Cloud(pts, N.reshape(-1, 3)), fmt=fmt)
        res.update(nominal=str(nominal), format=fmt, points=int(pts.shape[0]), grid=[ny, nx])

    def human(d):
        b = d["bounds_m"]
        rows = [("panel", f"{d['panel']}: {d['description']}"),
                ("footprint", f"x {b[0] * 1e3:.1f} .. {b[1] * 1e3:.1f} mm, y {b[2] * 1e3:.1f} .. {b[3] * 1e3:.1f} mm"),
                ("top surface", f"{d['thickness_m'] * 1e3:.1f} .. {d['max_height_m'] * 1e3:.1f} mm above the table")]
        if d["nominal"]:
            rows.append(("nominal", f"{d['points']:,} points at {d['spacing_m'] * 1e3:g} mm -> {d['nominal']}"))
        table(rows)

    emit(res, as_json, human)
