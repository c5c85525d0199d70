"""``robosand model``: the MRR model at one operating point."""

from __future__ import annotations

import click

from .common import Quantity, Rpm, config_option, emit, json_option, load_cfg, table


@click.command(name="model")
@click.option("--rpm", "omega_m", type=Rpm(), default=None,
              help="Orbit speed omega_m (a bare number is rpm here; 622rad/s also works). Default 5946rpm.")
@click.option("--speed", "v_l", type=Quantity("speed", nonnegative=True), default=None,
              help="Linear (path) speed v_l. Default 0.135m/s.")
@click.option("--force", type=Quantity("force", nonnegative=True, hi=500.0, what="a sanding force"), default=None,
              help="Normal force: report the depth per pass (Eq. 3.16 / 3.18).")
@click.option("--depth", type=Quantity("length", nonnegative=True, hi=1e-3, what="a depth per pass"), default=None,
              help="Depth per pass: report the force that keeps it (Eq. 3.19 x pad area).")
@click.option("--k-p", "k_p", type=Quantity("preston", positive=True), default=None, help="Preston constant k_p (m s^2/kg).")
@click.option("--radius", type=Quantity("length", positive=True, hi=0.5, what="a pad radius"), default=None, help="Pad radius R.")
@click.option("--eccentricity", type=Quantity("length", positive=True, hi=0.05, what="an orbit eccentricity"), default=None, help="Orbit eccentricity E.")
@config_option
@json_option
def model(omega_m, v_l, force, depth, k_p, radius, eccentricity, config_path, as_json):
    """Mean abrasive speed (exact Eq. 3.8 and simple Eq. 3.17), depth per pass, force for a depth.

    \b
    Examples:
      robosand model --rpm 5946 --speed 0.135m/s --force 6lbf
      robosand model --speed 0.18 --depth 5um --json
    """
    from .. import model as m
    from ..config import RPM

    cfg = load_cfg(config_path)
    w = cfg.sander.orbit_speed if omega_m is None else omega_m
    v = 0.135 if v_l is None else v_l
    kp = cfg.material.k_p if k_p is None else k_p
    R = cfg.sander.pad_radius if radius is None else radius
    E = cfg.sander.eccentricity if eccentricity is None else eccentricity
    exact = float(m.mean_velocity(w, v, E))
    simple = float(m.mean_velocity_simple(w, E))
    res = {
        "omega_m_rad_s": w, "omega_m_rpm": w / RPM, "v_l_m_s": v, "k_p": kp, "pad_radius_m": R, "eccentricity_m": E,
        "mean_velocity_exact_m_s": exact, "mean_velocity_simple_m_s": simple,
        "simple_error_percent": 100.0 * float(m.simple_velocity_error(w, v, E)),
        "mean_dwell_time_s": float(m.mean_dwell_time(R, v)),
    }
    if force is not None:
        res["force_n"] = force
        res["pressure_pa"] = force / float(m.pad_area(R))
        res["removal_rate_m_s"] = float(m.removal_rate(kp, res["pressure_pa"], exact))
        res["depth_per_pass_exact_m"] = float(m.depth_per_pass(force, v, w, kp, R, E, exact=True))
        res["depth_per_pass_simple_m"] = float(m.depth_per_pass(force, v, w, kp, R, E, exact=False))
    if depth is not None:
        res["depth_m"] = depth
        res["force_for_depth_exact_n"] = float(m.force_for_depth(depth, v, w, kp, R, E, exact=True))
        res["force_for_depth_simple_n"] = float(m.force_for_depth(depth, v, w, kp, R, E, exact=False))

    def human(r):
        rows = [("orbit speed", f"{r['omega_m_rpm']:.1f} rpm ({r['omega_m_rad_s']:.2f} rad/s)"),
                ("path speed", f"{r['v_l_m_s']:.4g} m/s"),
                ("mean speed, Eq. 3.8", f"{r['mean_velocity_exact_m_s']:.6g} m/s"),
                ("mean speed, Eq. 3.17", f"{r['mean_velocity_simple_m_s']:.6g} m/s"),
                ("error of Eq. 3.17", f"{r['simple_error_percent']:.4f} %")]
        if "force_n" in r:
            rows += [("force", f"{r['force_n']:.4g} N ({r['pressure_pa']:.1f} Pa)"),
                     ("depth per pass, Eq. 3.16", f"{r['depth_per_pass_exact_m'] * 1e6:.4g} um"),
                     ("depth per pass, Eq. 3.18", f"{r['depth_per_pass_simple_m'] * 1e6:.4g} um")]
        if "depth_m" in r:
            rows += [("depth per pass", f"{r['depth_m'] * 1e6:.4g} um"),
                     ("force, exact inverse of 3.16", f"{r['force_for_depth_exact_n']:.4g} N"),
                     ("force, Eq. 3.19 x area", f"{r['force_for_depth_simple_n']:.4g} N")]
        table(rows)

    emit(res, as_json, human)
