"""The commissioning report: what ``robosand commission`` identified, its figures, and the twin's truth beside it."""

from __future__ import annotations

import math
import time
from pathlib import Path

from . import Section


def _err(value: float, truth: float) -> str:
    if truth == 0 or not (math.isfinite(value) and math.isfinite(truth)):
        return ""
    return f"{100.0 * (value - truth) / abs(truth):+.2f} %"


def comparison_rows(identified: dict, truth: dict | None) -> list[list]:
    """Rows (quantity, identified, truth, error) of every identified value that has a true one."""
    t = truth or {}
    nan = float("nan")
    norm, tn = identified["normalization"], t.get("normalization", {})
    rows = [["k_p (m s^2/kg)", identified["k_p"], t.get("k_p", nan)],
            ["k_p sigma (m s^2/kg)", identified["k_p_sigma"] if identified["k_p_sigma"] is not None else nan,
             t.get("k_p_sigma", nan)],
            ["plant DC gain (N/m)", identified["plant"]["dc_gain"], t.get("plant_dc_gain", nan)],
            ["rpm at zero force (rpm)", identified["rpm"]["intercept_rpm"], t.get("rpm_intercept", nan)],
            ["rpm slope (rpm/N)", identified["rpm"]["slope_rpm_per_n"], t.get("rpm_slope", nan)]]
    for ax in ("x", "y"):
        for key, label in (("slope_rad_per_n", "slope (rad/N)"), ("intercept_rad", "intercept (rad)")):
            rows.append([f"normalization {ax} {label}", norm[ax][key], tn.get(ax, {}).get(key, nan)])
    if "pad" in identified:
        rows.append(["pad modulus (Pa/m)", identified["pad"]["pad_stiffness"], t.get("pad_stiffness", nan)])
    poles = sorted(p[0] for p in identified["plant"]["poles"])
    tp = sorted(t.get("plant_poles", []))
    for i, p in enumerate(poles):
        rows.append([f"plant pole {i + 1} (1/s)", p, tp[i] if i < len(tp) else nan])
    return [[q, v, tr, _err(v, tr)] for q, v, tr in rows]


def commission_sections(res, identified: dict, truth: dict | None, out: Path | None) -> list[Section]:
    """Sections of the commissioning report; the figures are saved under ``out`` (PNG and SVG) if given."""
    from .figures_calibration import fig_4_1, fig_4_6
    from .figures_control import fig_5_1, fig_5_2, fig_5_4, fig_6_3, fig_6_5, fig_6_9

    summary = Section("Identified values", "values",
                      "Every value the commissioning identified, beside the twin's truth (which no step read).")
    summary.table(["quantity", "identified", "twin's truth", "error"], comparison_rows(identified, truth))
    c = identified["controller"]
    summary.table(["gain", "SI", "in K_ff"],
                  [["K_ff (m/N)", c["k_ff"], 1.0], ["K_P (m/N)", c["k_p_gain"], c["k_p_normalized"]],
                   ["K_I (m/(N s))", c["k_i_gain"], c["k_i_normalized"]]],
                  f"FF + PI designed on the identified plant (6.1): settling {c['settling_time_s']:.3f} s.")
    summary.table(["step", "time (s)"], [[k, v] for k, v in res.timings.items()], "Time per step on this machine.")

    cal = Section("Chapter 4: k_p from the 32 trials of App. A", "calibration",
                  "The fit through the origin and the validation trials; calibrate --out draws all six figures.")
    cal.figure(fig_4_1(res.calibration), "fig_4_1", out, "Volume removed against W/mu, the fit through the origin "
               "(Eq. 4.7).", "Fig. 4.1")
    cal.figure(fig_4_6(res.calibration), "fig_4_6", out, "Validation trials: measured against predicted volume.",
               "Fig. 4.6")

    ident = Section("Chapter 5: the plant and the rpm model", "identification")
    t, d, f = res.sweep
    p = res.plant
    ident.figure(fig_5_1(t, d, f), "fig_5_1", out, "The push-depth sweep and the measured force.", "Fig. 5.1")
    ident.figure(fig_5_2(t, p.y, p.y_sim, p.fit_percent), "fig_5_2", out,
                 "The identified plant simulated on the sweep.", "Fig. 5.2")
    ident.figure(fig_5_4(res.rpm), "fig_5_4", out, "The rpm model: orbit speed against force.", "Fig. 5.4")

    ctl = Section("Chapter 6: the force controller and the normalization", "control")
    ctl.figure(fig_6_3(res.design), "fig_6_3", out, "Settling time against K_P.", "Fig. 6.3")
    ctl.figure(fig_6_5(res.design), "fig_6_5", out, "FF + PI on the scaled plants.", "Fig. 6.5")
    fn, ax, ay = res.normalization_data
    ctl.figure(fig_6_9(fn, ax, ay, res.normalization), "fig_6_9", out, "Normalization offsets against force.", "Fig. 6.9")
    return [summary, cal, ident, ctl]


def write_commission_report(res, identified: dict, truth: dict | None, out: Path) -> Path:
    """Write ``out/report.html`` (figures embedded, and as PNG under ``out/figures``); returns its path."""
    from ..io import atomic_write_bytes, atomic_write_text, ensure_out_dir
    from .html import render

    from . import FigureBlock

    t0 = time.perf_counter()
    figs = ensure_out_dir(Path(out) / "figures")
    sections = commission_sections(res, identified, truth, None)  # PNG only: embedded, and written below
    for s in sections:
        for b in s.blocks:
            if isinstance(b, FigureBlock):
                b.files.append(atomic_write_bytes(figs / f"{b.name}.png", b.png))
    path = atomic_write_text(Path(out) / "report.html",
                             render(sections, "robosand commissioning report",
                                    f"Cell profile {res.profile}, seed {res.seed}."))
    res.timings["report"] = time.perf_counter() - t0
    return path
