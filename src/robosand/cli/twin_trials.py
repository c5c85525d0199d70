"""``robosand twin trials``: the 32 sanding trials of App. A, as a real cell would log them."""

from __future__ import annotations

from pathlib import Path

import click

from .common import Quantity, config_option, emit, json_option, load_cfg, table
from .common import output_dir, overwrite_option  # OUT: --overwrite


@click.command(name="trials")
@click.argument("out", type=click.Path(path_type=Path))
@click.option("--k-p", "k_p", type=Quantity("preston", positive=True), default=None,
              help="Mean removal constant of the trials (default 1.362e-9 m s^2/kg, thesis 4.4).")
@click.option("--sigma", type=Quantity("preston", nonnegative=True), default=None,
              help="Standard deviation of each trial's own k_p (default 2.263e-10, thesis 4.4).")
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True, help="Seed of the twin's random numbers.")
@click.option("--duration", type=Quantity("time", positive=True), default=None,
              help="Length of each trial (default 60s; illustrative, the thesis gives none).")
@config_option
@json_option
@overwrite_option
def trials(out, k_p, sigma, seed, duration, config_path, as_json):
    """Write the trials of thesis App. A into OUT: manifest.csv, T01.csv ... T32.csv, truth.json.

    Each trial is logged at 100 Hz (t_s, x_m, y_m, z_m, rpm, force_n): a pseudo-random
    operator path on the panel at up to the trial's speed, a trigger-like force up to its
    force, rpm with noise, spikes and 6e7 pins, F/T noise; masses before and after to
    0.01 g from each trial's own k_p. truth.json holds the twin's true W/mu and k_p.

    \b
    Examples:
      robosand twin trials trials/ && robosand calibrate trials/
      robosand twin trials trials/ --k-p 2.5e-9 --seed 3 --duration 30s --json
    """
    from ..twin.trials import generate_trials, write_trials

    cfg = load_cfg(config_path)
    if out.exists():
        output_dir(out, "OUT")  # a folder already holding files is refused without --overwrite
    from .common import busy

    with busy(as_json, "twin trials", "generating") as tell:
        tw = generate_trials(cfg, k_p=k_p, sigma=sigma, seed=seed, duration=duration,  # validates before writing
                             names={"k_p": "--k-p", "sigma": "--sigma", "duration": "--duration"})
        tell(f"writing {out}")
        files = write_trials(tw, out)
    n_val = sum(s.role == "validate" for s in tw.specs)
    res = {"out": str(out), "n_trials": len(tw.specs), "n_train": len(tw.specs) - n_val, "n_validate": n_val,
           "validation_trials": [s.name for s in tw.specs if s.role == "validate"],
           "k_p": tw.truth["k_p"], "sigma": tw.truth["sigma"], "seed": seed, "duration_s": tw.truth["duration_s"],
           "samples_per_trial": int(tw.t.size), "files": len(files), "elapsed_s": tw.elapsed_s}

    def human(d):
        table([("folder", d["out"]), ("trials", f"{d['n_train']} training + {d['n_validate']} validation "
                                                f"({', '.join(d['validation_trials'])})"),
               ("k_p (mean, sigma)", f"{d['k_p']:.4g}, {d['sigma']:.4g} m s^2/kg"),
               ("each trial", f"{d['duration_s']:g} s, {d['samples_per_trial']} samples"),
               ("generated in", f"{d['elapsed_s']:.2f} s")])

    emit(res, as_json, human)
