"""The stack's knowledge of a cell (:class:`CellKnowledge`) and the thesis's published values (:func:`thesis_defaults`).

A profile folder's files give it (:func:`robosand.profile.files.load_profile`); without one, the thesis does.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..rpm import RpmModel

__all__ = ["CellKnowledge", "nominal_plant", "thesis_defaults"]


# The nominal plant the thesis's published gains are quoted on (README, Configuration): the
# default series-elastic arm, 4000 N/m / ((1.8 s + 1)(0.01 s + 1)(0.004 s + 1)). Illustrative:
# the thesis shows G only through plots (5.1); on it the 6.1 procedure gives K_P ~ 18 K_ff.
NOMINAL_STIFFNESS = 4000.0
NOMINAL_TAUS = (1.8, 0.01, 0.004)
THESIS_K_P = 1.362e-9          # 4.4, m s^2/kg
THESIS_K_P_SIGMA = 2.263e-10   # 4.4
THESIS_K_P_GAIN = 18.0         # 6.1, in units of K_ff
THESIS_K_I_GAIN = 15.0         # 6.1, in units of K_ff per second
THESIS_RPM = 5946.0            # 3.2: omega_m = 5946 rpm


@dataclass(frozen=True)
class CellKnowledge:
    """The stack's knowledge of a cell: from a profile folder (``source``) or the thesis (``None``)."""

    k_p: float
    k_p_sigma: float
    plant_num: tuple
    plant_den: tuple
    plant_dt: float | None      # sample time of the identified discrete model (None: thesis default)
    k_ff: float
    k_p_gain: float
    k_i_gain: float
    rpm: RpmModel
    normalization: dict         # {"x": {"slope_rad_per_n", "intercept_rad"}, "y": {...}}
    source: str | None
    pad_stiffness: float | None = None  # Pa/m from pad.json (None: not identified)

    @property
    def plant_dc_gain(self) -> float:
        return float(self.plant_num[-1] / self.plant_den[-1])

    def normalization_offsets(self, force):
        """(angle_x, angle_y) offsets (rad) at ``force`` (N), the linear fit of 6.3."""
        import numpy as np

        f = np.asarray(force, dtype=float)
        n = self.normalization
        return (n["x"]["intercept_rad"] + n["x"]["slope_rad_per_n"] * f,
                n["y"]["intercept_rad"] + n["y"]["slope_rad_per_n"] * f)

    def to_json(self) -> dict:
        return {"profile": self.source, "k_p": self.k_p, "k_p_sigma": self.k_p_sigma,
                "plant": {"num": list(self.plant_num), "den": list(self.plant_den), "dt": self.plant_dt,
                          "dc_gain": self.plant_dc_gain},
                "controller": {"k_ff": self.k_ff, "k_p_gain": self.k_p_gain, "k_i_gain": self.k_i_gain},
                "rpm": {"intercept_rpm": self.rpm.intercept_rpm, "slope_rpm_per_n": self.rpm.slope_rpm_per_n},
                "normalization": self.normalization, "pad_stiffness": self.pad_stiffness}


def nominal_plant() -> tuple[list[float], list[float]]:
    """(num, den) of the nominal plant the thesis's gains are quoted on (highest power first)."""
    import numpy as np

    den = np.poly([-1.0 / t for t in NOMINAL_TAUS])
    num = [NOMINAL_STIFFNESS * float(np.prod([1.0 / t for t in NOMINAL_TAUS]))]
    return num, [float(x) for x in den]


def thesis_defaults(cfg=None) -> CellKnowledge:
    """The thesis's published values: k_p 1.362e-9 (sigma 2.263e-10, 4.4); K_P = 18 K_ff and
    K_I = 15 K_ff/s (6.1) on the nominal plant; the orbit speed 5946 rpm (3.2) whatever the force;
    no normalization offsets (the thesis gives none).

    With a configuration, k_p and sigma come from its ``[material]`` and the orbit speed from its
    ``[sander]`` (the stack's own sections, whose defaults are these same thesis values)."""
    from ..config import RPM

    k_p, sigma, rpm = THESIS_K_P, THESIS_K_P_SIGMA, THESIS_RPM
    if cfg is not None:
        k_p, sigma, rpm = cfg.material.k_p, cfg.material.k_p_sigma, cfg.sander.orbit_speed / RPM
    num, den = nominal_plant()
    k_ff = den[-1] / num[-1]  # Eq. 6.1: 1/dcgain(G)
    zero = {"slope_rad_per_n": 0.0, "intercept_rad": 0.0}
    return CellKnowledge(k_p, sigma, tuple(num), tuple(den), None, k_ff,
                         THESIS_K_P_GAIN * k_ff, THESIS_K_I_GAIN * k_ff, RpmModel(rpm, 0.0),
                         {"x": dict(zero), "y": dict(zero)}, None)
