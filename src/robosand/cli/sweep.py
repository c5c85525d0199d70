"""``robosand sweep``: a study of many runs of a command on Dask; ``robosand sweep report``."""

from __future__ import annotations

from pathlib import Path

import click

from .common import Quantity, emit, json_option, progress, show_progress, table


class _SweepGroup(click.Group):
    """``sweep SPEC.toml ...`` runs a study; ``sweep report DIR`` reports one."""

    def parse_args(self, ctx, args):
        if args and args[0] not in self.commands and args[0] not in ("-h", "--help"):
            args = ["run", *args]
        return super().parse_args(ctx, args)


@click.group(name="sweep", cls=_SweepGroup)
def sweep():
    """A study: many runs of a command as Dask tasks, one row per case (results.parquet).

    \b
    robosand sweep SPEC.toml --out DIR [--scheduler local|serial|tcp://HOST:PORT] [--workers N]
    robosand sweep report DIR --out DIR
    """


@sweep.command(name="run")
@click.argument("spec_path", metavar="SPEC.toml", type=click.Path(path_type=Path))
@click.option("--out", type=click.Path(path_type=Path), required=True,
              help="The study's folder: results.parquet, cases/, spec.toml (a re-run resumes it).")
@click.option("--scheduler", default="local", show_default=True,
              help="local: an embedded cluster of worker processes; serial: in this process; "
                   "or a running scheduler's address, tcp://HOST:PORT.")
@click.option("--workers", type=click.IntRange(min=1), default=None,
              help="local: worker processes (default one per core); an address: wait for this many.")
@click.option("--save-maps", is_flag=True, help="Keep every case's maps in DIR/maps.zarr (commands with --save-maps).")
@json_option
def run(spec_path, out, scheduler, workers, save_maps, as_json):
    """Run the cases of SPEC.toml ([sweep] command, samples, seed; [fixed]; [vary]).

    \b
    Examples:
      robosand sweep study.toml --out runs/study
      robosand sweep study.toml --out runs/study --scheduler tcp://10.0.0.5:8786 --json
    """
    from ..app.sweep import load_spec, run_study
    from ..errors import InputError
    from . import cli as root, main

    if scheduler not in ("local", "serial") and "://" not in scheduler:
        raise InputError(f"--scheduler: expected local, serial or an address tcp://HOST:PORT, got {scheduler!r}")
    spec = load_spec(spec_path, root=root)
    bar = show_progress(as_json)
    with progress(bar, "sweep", len(spec.cases()) if bar else 0, count=True) as advance:
        seen = [0]

        def on_progress(done, total):
            advance(done - seen[0])
            seen[0] = done

        res = run_study(spec, out, runner=main, scheduler=scheduler, workers=workers, save_maps=save_maps,
                        progress=on_progress if bar else None)

    def human(d):
        table([("cases", d["cases"]), ("failed", d["failed"]), ("elapsed", f"{d['elapsed_s']:.1f} s"),
               ("scheduler", d["scheduler"]), ("workers", d["workers"]), ("results", f"{d['out']}/results.parquet")])

    emit(res, as_json, human)
    return 0


def _edges(values: list[float], bins: int = 30):
    """Common bin edges for every law's histogram (a range of one value gets a bin around it)."""
    import numpy as np

    lo, hi = (min(values), max(values)) if values else (0.0, 1.0)
    if not hi - lo > 1e-9 * max(abs(lo), abs(hi), 1e-30):
        half = 0.05 * max(abs(lo), 1e-30)
        lo, hi = lo - half, hi + half
    return np.linspace(lo, hi, bins + 1)


@sweep.command(name="report")
@click.argument("folder", metavar="DIR", type=click.Path(path_type=Path))
@click.option("--out", type=click.Path(path_type=Path), required=True, help="Folder for the HTML page and figures.")
@click.option("--threshold", type=Quantity("length", nonnegative=True, hi=1e-3, what="a removal threshold"), default="5um", show_default=True,
              help="Over-sand above this counts in P(over-sand > threshold).")
@json_option
def report(folder, out, threshold, as_json):
    """Per force law: histograms of RMS error, residual and over-sand, and P(over-sand > threshold)."""
    from ..app.sweep.stats import METRICS, by_mode, read_results, summarize
    from ..io import atomic_write_text, ensure_out_dir
    from ..report import Section, mpl
    from ..report.html import render

    from .common import busy

    with busy(as_json, "sweep report", f"reading {folder}") as tell:
        rows = read_results(folder)
        tell("figures")
        groups = by_mode(rows, folder)
        summary = summarize(groups, threshold)
        out = ensure_out_dir(out)
        plt = mpl()
        sec = Section("Distributions by force law", "sweep",
                      f"{len(rows)} cases from {folder}; {sum(1 for r in rows if r.get('status') != 'ok')} failed.")
        for k, label in METRICS.items():
            fig, ax = plt.subplots(figsize=(7, 3.6))
            edges = _edges([v * 1e6 for d in groups.values() for v in d.get(k, [])])
            for m, d in groups.items():
                if d.get(k):
                    ax.hist([v * 1e6 for v in d[k]], bins=edges, alpha=0.55, label=f"{m} ({len(d[k])})")
            if k == "oversand_max_m":
                ax.axvline(threshold * 1e6, color="k", ls="--", lw=1, label=f"threshold {threshold * 1e6:.3g} um")
            ax.set_xlabel(f"{label} (um)")
            ax.set_ylabel("cases")
            ax.legend(fontsize=8)
            sec.figure(fig, f"sweep_{k}", out, f"{label} over the study's cases, by force law.")
        sec.table(["mode", "cases", "RMS median (um)", "RMS p95 (um)", "residual p95 (um)", "over-sand p95 (um)",
                   f"P(over-sand > {threshold * 1e6:.3g} um)"],
                  [[m, s["cases"], s["rms_error_m"]["median"] * 1e6, s["rms_error_m"]["p95"] * 1e6,
                    s["residual_max_m"]["p95"] * 1e6, s["oversand_max_m"]["p95"] * 1e6, s["p_oversand_above_threshold"]]
                   for m, s in summary.items()])
        page = atomic_write_text(out / "sweep_report.html", render([sec], "robosand sweep report", str(folder)))
    res = {"folder": str(folder), "cases": len(rows), "threshold_m": threshold, "modes": summary, "html": str(page)}

    def human(d):
        table([(m, f"{s['cases']} cases, RMS median {s['rms_error_m']['median'] * 1e6:.3g} um, "
                   f"P(over-sand > {threshold * 1e6:.3g} um) = {s['p_oversand_above_threshold']:.2f}")
               for m, s in d["modes"].items()] + [("page", d["html"])])

    emit(res, as_json, human)
    return 0
