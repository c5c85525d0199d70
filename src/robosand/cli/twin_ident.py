"""``robosand twin sweep | rpm-log | normalization``: identification data from the twin (5.1, 5.2, 6.3)."""

from __future__ import annotations

from pathlib import Path

import click

from .common import Quantity, config_option, emit, json_option, load_cfg, table
from .common import FiniteRange  # float options: finite only
from .common import overwrite_option  # OUT: --overwrite
from .common import busy  # a spinner on a terminal while it generates


def _csv(header: tuple[str, ...], cols) -> str:
    import numpy as np

    arr = np.column_stack(cols)
    lines = [",".join(header)]
    lines += [",".join(f"{v:.10g}" for v in row) for row in arr]
    return "\n".join(lines) + "\n"


def _write(out: Path, text: str) -> Path:
    from ..io import atomic_write_text, check_output_file

    from .common import output_file

    return atomic_write_text(output_file(out, "OUT"), text)


def _rng(seed):
    import numpy as np

    return np.random.default_rng(seed)


seed_option = click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True, help="Random seed.")


@click.command(name="sweep")
@click.argument("out", type=click.Path(path_type=Path))
@seed_option
@click.option("--duration", type=Quantity("time", positive=True), default=None, help="Sweep duration (default 120s).")
@click.option("--rate", type=Quantity("frequency", positive=True), default=None, help="Sample rate (default 500Hz).")
@click.option("--noise", type=Quantity("force", nonnegative=True), default=None, help="F/T noise, 1 sigma (default 0.05N).")
@click.option("--f0", type=Quantity("frequency", positive=True), default=None, help="Start frequency (default 0.01Hz).")
@click.option("--f1", type=Quantity("frequency", positive=True), default=None, help="End frequency (default 20Hz).")
@click.option("--scale", type=FiniteRange(min=0, max=1e3, min_open=True), default=1.0, show_default=True,
              help="Multiply the twin's plant by this (a softer or stiffer arm).")
@config_option
@json_option
@overwrite_option
def sweep(out, seed, duration, rate, noise, f0, f1, scale, config_path, as_json):
    """A sinusoidal frequency sweep of push depth and the measured force (Fig. 5.1).

    \b
    Writes OUT.csv with columns t_s, d_m, force_n.
    Examples:
      robosand twin sweep sweep.csv
      robosand twin sweep sweep.csv --seed 3 --noise 0.1N --duration 60s --json
    """
    from ..errors import InputError
    from ..twin.plant import SeaPlant, sweep_data

    cfg = load_cfg(config_path)
    fa = cfg.identification.sweep_f0 if f0 is None else f0
    fb = cfg.identification.sweep_f1 if f1 is None else f1
    fs = cfg.identification.sweep_rate if rate is None else rate
    if not fb > fa:
        raise InputError(f"--f1: must be above --f0 ({fb:g} Hz <= {fa:g} Hz)")
    if fb >= fs / 2:
        raise InputError(f"--f1: {fb:g} Hz is not below half the sample rate ({fs / 2:g} Hz)")
    T = cfg.identification.sweep_duration if duration is None else duration
    if T * fs < 50:
        raise InputError(f"--duration: {T:g} s at {fs:g} Hz gives fewer than 50 samples")
    with busy(as_json, "twin sweep", "generating"):
        s = sweep_data(cfg, _rng(seed), duration=duration, rate=rate, noise=noise, f0=f0, f1=f1, scale=scale)
    path = _write(out, _csv(("t_s", "d_m", "force_n"), (s.t, s.d, s.force)))
    res = {"file": str(path), "rows": int(s.t.size), "rate_hz": fs, "duration_s": float(s.t[-1]),
           "f0_hz": fa, "f1_hz": fb, "seed": seed, "true_dc_gain_n_per_m": SeaPlant(cfg, scale).dcgain}
    emit(res, as_json, lambda d: table([(k, v) for k, v in d.items()], "frequency sweep"))


@click.command(name="rpm-log")
@click.argument("out", type=click.Path(path_type=Path))
@seed_option
@click.option("--duration", type=Quantity("time", positive=True), default=None, help="Log duration (default 60s).")
@click.option("--rate", type=Quantity("frequency", positive=True), default=None, help="Log rate (default 100Hz).")
@click.option("--noise", type=Quantity("force", nonnegative=True), default=None,
              help="Force noise while sanding, 1 sigma (default 1.5N).")
@config_option
@json_option
@overwrite_option
def rpm_log(out, seed, duration, rate, noise, config_path, as_json):
    """A force and rpm log while sanding (Fig. 5.3): columns t_s, force_n, rpm.

    \b
    Examples:
      robosand twin rpm-log log.csv
      robosand twin rpm-log log.csv --duration 120s --seed 2 --json
    """
    from ..errors import InputError
    from ..twin.plant import rpm_log_data

    cfg = load_cfg(config_path)
    T = cfg.controller.rpm_log_duration if duration is None else duration
    fs = cfg.controller.rpm_log_rate if rate is None else rate
    if T * fs < 10:
        raise InputError(f"--duration: {T:g} s at {fs:g} Hz gives fewer than 10 samples")
    with busy(as_json, "twin rpm-log", "generating"):
        d = rpm_log_data(cfg, _rng(seed), duration=duration, rate=rate, noise=noise)
    path = _write(out, _csv(("t_s", "force_n", "rpm"), (d.t, d.force, d.rpm)))
    from ..twin.truth import truth_table

    tt = truth_table(cfg)  # the twin's truth, shown beside the data it generated
    res = {"file": str(path), "rows": int(d.t.size), "seed": seed,
           "true_intercept_rpm": tt["rpm_intercept"], "true_slope_rpm_per_n": tt["rpm_slope"]}
    emit(res, as_json, lambda r: table([(k, v) for k, v in r.items()], "force/rpm log"))


@click.command(name="normalization")
@click.argument("out", type=click.Path(path_type=Path))
@seed_option
@click.option("--points", type=click.IntRange(min=3), default=None, help="Number of forces (default 15).")
@click.option("--noise", type=Quantity("angle", nonnegative=True), default=None,
              help="Scatter of the manual normalization, 1 sigma (default 1e-3 rad).")
@config_option
@json_option
@overwrite_option
def normalization(out, seed, points, noise, config_path, as_json):
    """Manual normalization angle offsets against force (Fig. 6.9): columns force_n, angle_x_rad, angle_y_rad.

    \b
    Examples:
      robosand twin normalization norm.csv
      robosand twin normalization norm.csv --points 30 --noise 0.05deg --json
    """
    from ..twin.plant import normalization_data

    cfg = load_cfg(config_path)
    d = normalization_data(cfg, _rng(seed), points=points, noise=noise)
    path = _write(out, _csv(("force_n", "angle_x_rad", "angle_y_rad"), (d.force, d.angle_x, d.angle_y)))
    from ..twin.truth import truth_table

    n = truth_table(cfg)["normalization"]  # the twin's truth, shown beside the data it generated
    res = {"file": str(path), "rows": int(d.force.size), "seed": seed,
           "true": {"slope_x": n["x"]["slope_rad_per_n"], "intercept_x": n["x"]["intercept_rad"],
                    "slope_y": n["y"]["slope_rad_per_n"], "intercept_y": n["y"]["intercept_rad"]}}
    emit(res, as_json, lambda r: table([(k, v) for k, v in r.items()], "normalization data"))


def _sweep_surface(spec: str, option: str = "--surface"):
    """``flat`` -> None, ``curvature:KX,KY`` -> Curvature (the pad sweep's test part)."""
    from ..contact import parse_curvature
    from ..errors import InputError

    if spec == "flat":
        return None
    kind, sep, arg = spec.partition(":")
    if kind == "curvature" and sep:
        return parse_curvature(arg, option)
    raise InputError(f"{option}: expected flat or curvature:KX,KY, got {spec!r}")


@click.command(name="pad-sweep")
@click.argument("out", type=click.Path(path_type=Path))
@seed_option
@click.option("--surface", "surface_spec", default="flat", show_default=True, metavar="SURFACE",
              help="The test part: flat or curvature:KX,KY (1/m, convex: KX, KY > 0).")
@click.option("--points", type=click.IntRange(min=3), default=20, show_default=True, help="Approach steps.")
@click.option("--force-max", type=Quantity("force", positive=True), default=40.0, show_default=True,
              help="Force at the deepest step.")
@click.option("--noise", type=Quantity("force", nonnegative=True), default=None,
              help="F/T noise, 1 sigma (default [twin.plant] ft_noise).")
@config_option
@json_option
def pad_sweep(out, seed, surface_spec, points, force_max, noise, config_path, as_json):
    """Press the pad onto a test part in steps of approach: columns approach_m, force_n (thesis 8.1).

    \b
    The approach counts from first touch. Fit it with `robosand identify pad`.
    Examples:
      robosand twin pad-sweep pad.csv
      robosand twin pad-sweep pad_curved.csv --surface curvature:8,8 --seed 2 --json
    """
    from ..twin.pad import pad_modulus, pad_sweep_data

    cfg = load_cfg(config_path)
    surface = _sweep_surface(surface_spec)
    s = pad_sweep_data(cfg, _rng(seed), surface=surface, points=points, force_max=force_max, noise=noise)
    path = _write(out, _csv(("approach_m", "force_n"), (s.approach, s.force)))
    res = {"file": str(path), "rows": int(s.approach.size), "surface": surface_spec, "seed": seed,
           "max_approach_m": float(s.approach.max()), "true_pad_stiffness_pa_per_m": pad_modulus(cfg)}
    emit(res, as_json, lambda d: table([(k, v) for k, v in d.items()], "pad sweep"))
