"""``robosand scan``: the LIDAR scan of the part (thesis 2.2.1): simulate it on the twin, process it."""

from __future__ import annotations

from pathlib import Path

import click

from . import lazy_group
from .common import Quantity, config_option, emit, json_option, load_cfg, table
from .common import output_file, overwrite_option  # output files: --overwrite
from .common import busy, show_progress  # progress on a terminal


@lazy_group("scan", "LIDAR scans: simulate and process point clouds (2.2.1).")
def scan():
    pass


@click.command(name="simulate")
@click.option("--panel", type=click.Choice(["flat", "moose-nose", "sidewall"]), default="sidewall", show_default=True,
              help="Test article of App. A on the table.")
@click.option("--out", "out", type=click.Path(path_type=Path), required=True,
              help="Point-cloud file to write (.ply binary little endian; .pcd or .npy by suffix).")
@click.option("--lines", type=click.IntRange(min=1, max=20000), default=None, help="Gantry positions (default 1000).")
@click.option("--beams", type=click.IntRange(min=1, max=20000), default=None, help="Beams per line (default 1000).")
@click.option("--noise", type=Quantity("length", nonnegative=True), default=None,
              help="1-sigma range noise along the beam (default 0.5mm).")
@click.option("--bump", nargs=4, type=Quantity("length"), default=None, metavar="HEIGHT SIGMA X Y",
              help="Add a Gaussian bump (e.g. a Bondo repair): --bump 2mm 30mm 0 0.")
@click.option("--format", "fmt", type=click.Choice(["ply", "pcd", "npy"]), default=None,
              help="File format (default: from the --out suffix). pcd: WIDTH beams x HEIGHT lines, NaN dropouts.")
@click.option("--ascii", "ascii_", is_flag=True, help="Write ASCII instead of binary (PLY, PCD).")
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True, help="Seed of the noise and dropouts.")
@config_option
@json_option
@overwrite_option
def simulate(panel, out, lines, beams, noise, bump, fmt, ascii_, seed, config_path, as_json):
    """Scan a panel with the twin's gantry LIDAR (one line per gantry position).

    The cloud keeps its organization as the PLY properties ``line`` and ``beam``;
    dropouts (grazing incidence) are missing points.

    \b
    Examples:
      robosand scan simulate --panel sidewall --out scan.ply
      robosand scan simulate --panel flat --lines 300 --beams 300 --noise 1mm --json --out small.ply
      robosand scan simulate --panel flat --format pcd --out cloud.pcd
    """
    from ..perception.io import cloud_format, write_cloud
    from ..twin.lidar import LidarSpec, simulate_scan
    from ..twin.panels import get_panel

    cfg = load_cfg(config_path)
    fmt = cloud_format(out, fmt)
    if ascii_ and fmt == "npy":
        from ..errors import InputError

        raise InputError("--ascii: applies to PLY and PCD; an NPY file is binary")
    out = output_file(out, "--out")
    p = get_panel(panel)
    if bump is not None:
        if not bump[1] > 0:
            from ..errors import InputError

            raise InputError("--bump: SIGMA must be positive")
        p = p.with_bump(*bump)
    spec = LidarSpec.from_config(cfg)
    if noise is not None:
        spec.range_noise = noise
    with busy(as_json, "scan simulate", f"scanning {panel}"):
        s = simulate_scan(p, lines=lines or cfg.scan.lines, beams=beams or cfg.scan.beams, spec=spec, seed=seed,
                          names={"lines": "--lines", "beams": "--beams", "range_noise": "--noise"})
    cloud = s.to_cloud()
    write_cloud(out, cloud, binary=not ascii_, fmt=fmt)
    res = {"panel": panel, "out": str(out), "format": fmt, "lines": s.shape[0], "beams": s.shape[1], "rays": int(s.label.size),
           "points": len(cloud), "dropouts": int(s.dropped.sum()), "noise_m": spec.range_noise,
           "panel_bounds": list(p.bounds), "elapsed_s": s.elapsed_s}

    def human(d):
        table([("panel", d["panel"]), ("rays", f"{d['lines']} lines x {d['beams']} beams"),
               ("points", f"{d['points']} ({d['dropouts']} dropouts)"), ("file", d["out"]),
               ("elapsed", f"{d['elapsed_s']:.3f} s")])

    emit(res, as_json, human)


@click.command(name="process")
@click.argument("src", type=click.Path(path_type=Path))
@click.option("--out", "out", type=click.Path(path_type=Path), required=True,
              help="Output cloud: .ply (x y z nx ny nz [line beam]), .pcd or .npy (N x 6; lines x beams x 6 "
                   "with NaN for an organized scan).")
@click.option("--threshold", type=Quantity("length", positive=True, hi=0.05, what="a height threshold"), default=None,
              help="Distance to the table plane below which points are the table (default 3mm).")
@click.option("--window", type=click.IntRange(min=3, max=201), default=None,
              help="k x k line/beam window for normals of an organized scan (default 19).")
@click.option("--knn", type=click.IntRange(min=3, max=1000), default=None,
              help="Neighbours for normals of an unorganized cloud (default 50).")
@config_option
@json_option
@overwrite_option
def process(src, out, threshold, window, knn, config_path, as_json):
    """Drop the table (RANSAC + least squares) and estimate normals (thesis 2.2.1).

    Reads PLY (ASCII, binary either endian), PCD (ascii, binary) or NPY (N x 3 or N x 6).

    \b
    Examples:
      robosand scan process scan.ply --out part.ply
      robosand scan process scan.ply --out part.npy --threshold 5mm --json
    """
    from ..io import check_output_file
    from ..perception.pipeline import ProcessParams, process_file

    cfg = load_cfg(config_path)
    out = output_file(out, "--out")
    if out.suffix.lower() not in (".ply", ".pcd", ".npy"):
        from ..errors import InputError

        raise InputError(f"--out: {out}: use a .ply, .pcd or .npy file name")
    params = ProcessParams.from_config(cfg, threshold=threshold, window=window, knn=knn)
    from .common import stages

    with stages(show_progress(as_json), "scan process") as tell:
        res = process_file(src, out, params, progress=tell)
    d = res.to_json()
    d["out"] = str(out)

    def human(d):
        tp = d["table_plane"]
        table([("points in", d["points_in"]), ("points out", d["points_out"]),
               ("table plane", "not found (nothing removed)" if tp is None else
                f"{tp[0]:+.5f} x {tp[1]:+.5f} y {tp[2]:+.5f} z {tp[3]:+.5f} = 0"),
               ("normals", d["normals"]), ("file", d["out"]), ("elapsed", f"{d['elapsed_s']:.3f} s")])

    emit(d, as_json, human)


scan.add_command(simulate)
scan.add_command(process)
