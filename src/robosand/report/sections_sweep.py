"""A small study: the force laws when the calibration is one sigma off (``robosand sweep``).

The study is a spec like any user's: ``simulate target`` on the bump, constant MRR and
the map-aware law, the twin's true ``k_p`` (``twin.material.k_p``) at -1, 0 and +1
sigma (thesis 4.4) around the ``k_p`` the stack plans with (``material.k_p``). It runs
through ``robosand sweep`` itself, in a child process on a 2-worker local cluster, and
its rows (``results.parquet``) make the table and the figure.
"""

from __future__ import annotations

import hashlib
import json
import subprocess
import sys

from ..errors import RobosandError
from . import Section, mpl

MODES = ("constant-mrr", "map-aware")
OFFSETS = (-1, 0, 1)  # sigma


def study_spec(cfg, quick: bool = False) -> str:
    """The spec: both laws x the twin's k_p at k_p + n sigma, n in OFFSETS; the configured bump on 4 mm
    cells (quick: a 30 mm bump on 6 mm cells, a quarter of the path)."""
    k, s = cfg.material.k_p, cfg.material.k_p_sigma
    truths = ", ".join(repr(k + n * s) for n in OFFSETS)
    size = 'grid = "6mm"\n"bump-sigma" = "30mm"' if quick else 'grid = "4mm"'
    return f"""[sweep]
command = "simulate target"
[fixed]
scenario = "bump"
{size}
ideal = true
"material.k_p" = {k!r}
[vary]
mode = {{ values = {json.dumps(list(MODES))} }}
"twin.material.k_p" = {{ values = [{truths}] }}
"""


def run_study_cli(spec_text: str, folder, scheduler: tuple[str, ...] = ("--workers", "2")) -> list[dict]:
    """Run the spec with ``robosand sweep`` in a child process; the rows of its ``results.parquet``."""
    import pyarrow.parquet as pq

    folder.mkdir(parents=True, exist_ok=True)
    spec = folder / "spec_in.toml"
    spec.write_text(spec_text, encoding="utf-8")
    out = folder / "study"
    argv = [sys.executable, "-c", "import sys; from robosand.cli import main; sys.exit(main(sys.argv[1:]))",
            "sweep", str(spec), "--out", str(out), *scheduler, "--json"]
    p = subprocess.run(argv, capture_output=True, text=True)
    if p.returncode != 0:
        lines = [ln for ln in p.stderr.splitlines() if ln.strip()]
        raise RobosandError(f"robosand sweep {spec}: {lines[-1] if lines else f'exit status {p.returncode}'}")
    return pq.read_table(out / "results.parquet").to_pylist()


def fig_one_sigma(rows: list[dict], k: float, s: float):
    """Over-sand and residual (max over the swept cells) per law and true k_p."""
    import numpy as np

    plt = mpl()
    fig, axes = plt.subplots(1, 2, figsize=(8.0, 3.0))
    w = 0.38
    x = np.arange(len(OFFSETS))
    for ax, key, label in zip(axes, ("oversand_max_m", "residual_max_m"), ("over-sand max (um)", "left max (um)")):
        for j, m in enumerate(MODES):
            v = [next(r[f"metrics.{key}"] for r in rows if r["mode"] == m
                      and abs(r["twin.material.k_p"] - (k + n * s)) <= 1e-6 * k) * 1e6 for n in OFFSETS]
            ax.bar(x + (j - 0.5) * w, v, w, label=m)
        ax.set_xticks(x, [f"{n:+d} sigma" if n else "as believed" for n in OFFSETS])
        ax.set_ylabel(label)
        ax.set_yscale("log")
        ax.legend(fontsize=7)
    axes[0].set_title("true k_p against the stack's", fontsize=9)
    return fig


def section_sweep(ctx) -> Section:
    cfg = ctx.cfg
    k, s = cfg.material.k_p, cfg.material.k_p_sigma
    text = study_spec(cfg, ctx.quick)
    folder = ctx.data_dir / f"sweep_one_sigma_{hashlib.sha256(text.encode()).hexdigest()[:8]}"
    rows = run_study_cli(text, folder, ("--scheduler", "serial") if ctx.quick else ("--workers", "2"))
    sec = Section("A study: the laws when the calibration is one sigma off", "sweep_one_sigma",
                  f"The thesis's calibration has sigma = {s:.4g} on k_p = {k:.4g} (4.4): one trial's removal constant "
                  f"is {s / k:.0%} off at one sigma. {len(rows)} cases of `robosand sweep` (spec below, "
                  f"{'serial' if ctx.quick else 'a 2-worker local cluster'}): the bump, constant MRR (Eq. 3.19) and the map-aware law planning with the stack's "
                  "k_p (material.k_p) while the twin's Bondo removes with its own (twin.material.k_p).")
    bad = [r for r in rows if r.get("status") != "ok"]
    if bad:
        raise RobosandError(f"{folder}: case {bad[0]['case']} failed: {bad[0]['error']}")
    sec.figure(fig_one_sigma(rows, k, s), "sweep_one_sigma", ctx.fig_dir,
               "Over-sand and material left (max over the swept cells, log scale) per law, with the twin's k_p one "
               "sigma below, equal to and one sigma above the k_p the laws plan with.",
               "beyond the thesis (its k_p spread, section 4.4, applied to the laws of 3.4 and 7.1)")
    table = []
    for m in MODES:
        for n in OFFSETS:
            r = next(r for r in rows if r["mode"] == m and abs(r["twin.material.k_p"] - (k + n * s)) <= 1e-6 * k)
            table.append([m, f"{n:+d} sigma" if n else "0", r["twin.material.k_p"], r["metrics.rms_error_m"] * 1e6,
                          r["metrics.residual_max_m"] * 1e6, r["metrics.oversand_max_m"] * 1e6,
                          r["metrics.max_force_n"]])
            sec.metrics[f"{m}/{n:+d}sigma"] = {k_: r[f"metrics.{k_}"] for k_ in
                                              ("rms_error_m", "residual_max_m", "oversand_max_m", "max_force_n")}
    sec.table(["law", "true k_p", "twin.material.k_p", "RMS error (um)", "left (um)", "over-sanded (um)",
               "max force (N)"], table,
              f"{'6 mm cells, a 30 mm bump' if ctx.quick else '4 mm cells'}, ideal force loop; errors over the cells the pad swept. The "
              "full distribution over many drawn k_p: `robosand sweep` with `\"twin.material.k_p\" = { normal = "
              f"[{k:.4g}, {s:.4g}] }}` and `robosand sweep report`.")
    import tomllib

    spec = tomllib.loads(text)
    sec.table(["table", "key", "value"], [[t, k_, json.dumps(v)] for t, d in spec.items() for k_, v in d.items()],
              "The study's spec (`robosand sweep SPEC.toml --out DIR --workers 2`).")
    return sec
