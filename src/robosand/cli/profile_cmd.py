"""``robosand profile``: check a cell profile and print the knowledge in it."""

from __future__ import annotations

from pathlib import Path

import click

from .common import emit, json_option, table


@click.command(name="profile")
@click.argument("directory", type=click.Path(path_type=Path), required=False)
@json_option
def profile(directory, as_json):
    """Check the cell profile in DIRECTORY (profile.json and the files it names) and print its values.

    \b
    Without DIRECTORY: the thesis's published values (k_p 1.362e-9, K_P = 18 K_ff,
    K_I = 15 K_ff/s on the nominal plant, 5946 rpm), which a run uses without --profile.
    A missing or malformed file is an error naming the file and the key (exit 2).
    Examples:
      robosand profile cell/
      robosand profile cell/ --json
      robosand profile --json
    """
    from ..profile import knowledge

    k = knowledge(directory)
    res = k.to_json()
    res["controller"]["k_p_normalized"] = k.k_p_gain / k.k_ff
    res["controller"]["k_i_normalized"] = k.k_i_gain / k.k_ff

    def human(r):
        c, n = r["controller"], r["normalization"]
        table([("profile", r["profile"] or "none: the thesis's published values"),
               ("k_p", f"{r['k_p']:.4g} m s^2/kg (sigma {r['k_p_sigma']:.3g})"),
               ("plant DC gain", f"{r['plant']['dc_gain']:.5g} N/m"),
               ("K_ff, K_P, K_I", f"{c['k_ff']:.4g} m/N, {c['k_p_normalized']:.2f} K_ff, {c['k_i_normalized']:.2f} K_ff/s"),
               ("rpm(f)", f"{r['rpm']['intercept_rpm']:.1f} {r['rpm']['slope_rpm_per_n']:+.3f} f"),
               ("normalization", f"x {n['x']['intercept_rad']:.3g} {n['x']['slope_rad_per_n']:+.3g} f rad, "
                                 f"y {n['y']['intercept_rad']:.3g} {n['y']['slope_rad_per_n']:+.3g} f rad")],
              "cell knowledge")

    emit(res, as_json, human)
