"""The twin's truth as one table: what a commissioning report sets beside the identified values.

The only door through which anything outside :mod:`robosand.twin` sees the twin's numbers, and
only to compare (the commissioning steps never read it).
"""

from __future__ import annotations

from ..config import Config


def truth_table(cfg: Config) -> dict:
    """The values a commissioning identifies, as the twin of ``cfg`` has them (SI; rpm for the sander).

    ``plant_dc_gain`` is the force per metre of push depth the twin gives at steady state in
    contact (arm and pad together): the DC gain of its plant.
    """
    from .plant import SeaPlant

    p, s, m, n = cfg.twin.plant, cfg.twin.sander, cfg.twin.material, cfg.twin.normalization
    return {
        "k_p": m.k_p, "k_p_sigma": m.k_p_sigma,
        "plant_dc_gain": SeaPlant(cfg).dcgain,
        "plant_poles": [-1.0 / t for t in (p.tau_1, p.tau_2, p.tau_3)],
        "plant_delay_s": p.delay,
        "rpm_intercept": s.free_rpm, "rpm_slope": -s.rpm_drop_per_n,
        "normalization": {"x": {"slope_rad_per_n": n.slope_x, "intercept_rad": n.intercept_x},
                          "y": {"slope_rad_per_n": n.slope_y, "intercept_rad": n.intercept_y}},
    }
