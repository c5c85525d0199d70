"""The twin's truth: the ``[twin.*]`` sections, read only by :mod:`robosand.twin`, and the
deprecated views of the old ``[plant]``, ``[twin_sander]`` and ``[twin_trials]`` sections."""

from __future__ import annotations

from dataclasses import dataclass, field

from .keys import q


@dataclass(frozen=True)
class TwinTrialsConfig:
    """The twin's k_p trials (thesis ch. 4, App. A): panels, operator, sensors, scale. Illustrative values."""

    lead_in: float = q(0.1, "time", "illustrative: logging starts this long before the pad touches down (so start-up rpm pins, 4.3, overlap contact)")
    trigger_time_constant: float = q(0.3, "time", "illustrative: force follows the operator's trigger with this lag")
    trigger_min_fraction: float = q(0.5, None, "illustrative: the trigger is held between this fraction and full")
    trigger_hold_min: float = q(1.0, "time", "illustrative: shortest time the trigger is held at one level")
    trigger_hold_max: float = q(6.0, "time", "illustrative: longest time the trigger is held at one level")
    speed_min_fraction: float = q(0.5, None, "illustrative: the stick is pushed to between this fraction and full speed")
    ft_noise: float = q(0.1, "force", "illustrative: F/T sensor noise on the normal force (1 sigma, ATI-class)")
    position_noise: float = q(2e-5, "length", "illustrative: logged position noise (1 sigma), robot forward kinematics")
    scale_resolution: float = q(1e-5, "mass", "illustrative: scale reads to 0.01 g")
    panel_mass: float = q(1.2, "mass", "illustrative: mass of a test article with its Bondo, before sanding")


@dataclass(frozen=True)
class TwinPlantConfig:
    """The twin's series-elastic arm and F/T sensor (thesis 5.1). Illustrative values.

    The plant G from push depth d (m) to normal force f (N) is
    ``stiffness / ((tau_1 s + 1)(tau_2 s + 1)(tau_3 s + 1))`` after a transport ``delay``: a
    spring preloaded through position-controlled series elastic actuators, one slow real pole
    (the SEA preload) and two fast ones (the joint servos). With it the thesis's procedure (6.1)
    gives K_P ~ 18 K_ff for ~0.25 s and a closed loop with PI that is fourth order with real
    poles, as the thesis reports.
    """

    stiffness: float = q(4000.0, "stiffness", "illustrative: DC gain of G (the thesis shows G only as plots, 5.1)")
    tau_1: float = q(1.8, "time", "tuned: slow SEA pole; feed-forward alone settles in ~5 s (Fig. 6.1); with the "
                     "5 % band it gives K_P = 17.2 K_ff for 0.25 s (thesis: 18)")
    tau_2: float = q(0.01, "time", "illustrative: fast servo pole")
    tau_3: float = q(0.004, "time", "illustrative: fast servo pole")
    delay: float = q(0.0, "time", "illustrative: transport delay from the push-depth command to the force",
                     positive=False)
    gantry_tau: float = q(0.004, "time", "illustrative: time constant of the gantry's z position servo (a rigid "
                          "ball-screw axis: fast beside the arm's SEA pole)")
    z_friction: float = q(20.0, "force", "illustrative: Coulomb friction of the gantry's z bearing", positive=False)
    z_servo_stiffness: float = q(2.0e6, "stiffness", "illustrative: stiffness of the gantry's z position servo; "
                                 "friction / stiffness is the axis's stick band (10 um)")
    sea_travel: float = q(0.02, "length", "illustrative: stroke of the arm's series springs: the pad's face trails "
                          "the commanded face by at most this much (beyond the controller's 10 mm pull-away)")
    wander_compliance: float = q(0.0, None, "m/N, how far the sanding friction's torque twists the pad about the "
                                 "z bearing per newton of normal force (8.1: low torsional stiffness); 3e-4 gives "
                                 "8.1's wander (9 mm at 30 N), off by default: the stack does not model it and the "
                                 "map-aware law's bump raster then reaches 2.28x the optimum (1.86x without)",
                                 positive=False, unit="m/N")
    wander_max: float = q(0.0127, "length", "8.1: the pad wanders off the commanded path by up to about half an "
                          "inch under load", positive=False)
    ft_noise: float = q(0.05, "force", "illustrative: F/T sensor noise on the normal force (1 sigma)")
    sanding_force_noise: float = q(1.5, "force", "illustrative: force noise while sanding (vibration), as in Fig. 5.3")


@dataclass(frozen=True)
class TwinSanderConfig:
    """The twin's sander: rpm falling linearly with force (thesis 5.2, Fig. 5.4). Illustrative values."""

    free_rpm: float = q(6100.0, None, "illustrative: orbit speed at zero force (Fig. 5.4 gives the fit only as a plot)", unit="rpm")
    rpm_drop_per_n: float = q(12.0, None, "illustrative: rpm lost per newton; keeps omega_m >= ~600 rad/s to 6 lbf (3.7)", unit="rpm/N")
    rpm_curvature: float = q(0.05, None, "illustrative: rpm lost per newton squared beyond the line (the motor's "
                             "torque-speed curve is not quite linear, 5.2)", positive=False, unit="rpm/N^2")
    pad_stiffness: float = q(1.2e6, None, "illustrative: Pa/m, Winkler modulus of the twin's own interface pad "
                             "(near sanding_sim_v2's 1.41e6, 8.1, but not equal: the stack must not know it)", unit="Pa/m")
    rpm_noise: float = q(15.0, None, "illustrative: tachometer noise, rpm (1 sigma)", unit="rpm")
    spike_probability: float = q(0.004, None, "illustrative: fraction of rpm samples that spike (4.3, 5.2)")
    max_pinned_start: int = q(20, "count", "illustrative: up to this many initial readings pinned at 6e7 (4.3)")


@dataclass(frozen=True)
class TwinMaterialConfig:
    """The removal constant of the twin's Bondo: each trial draws its own from N(k_p, k_p_sigma) (ch. 4)."""

    k_p: float = q(1.362e-9, "preston", "4.4: the thesis's k_p = 1.362e-9 m s^2/kg as the twin's mean")
    k_p_sigma: float = q(2.263e-10, "preston", "4.4: the thesis's trial-to-trial sigma = 2.263e-10",
                         positive=False)


@dataclass(frozen=True)
class TwinNormalizationConfig:
    """The angle offsets that re-normalize the twin's pad, linear in force plus scatter (6.3). Illustrative.

    They are the twin's deflection truth: under normal force f the arm tilts the pad by the inverse of
    the rotation ``R_y(slope_y f + intercept_y) R_x(slope_x f + intercept_x)`` (robosand.twin.tilt)."""

    slope_x: float = q(1.2e-3, None, "illustrative: angle offset about x per newton, rad/N (6.3)", positive=False, unit="rad/N")
    slope_y: float = q(-0.7e-3, None, "illustrative: angle offset about y per newton, rad/N (6.3)", positive=False, unit="rad/N")
    intercept_x: float = q(2.0e-3, "angle", "illustrative: angle offset about x at zero force", positive=False)
    intercept_y: float = q(-1.0e-3, "angle", "illustrative: angle offset about y at zero force", positive=False)
    scatter: float = q(1.0e-3, "angle", "illustrative: scatter of the manual normalization (1 sigma)")
    tilts: bool = q(True, None, "6.3, 8.1: the arm's deflection tilts the pad by the inverse of these offsets "
                    "under load (the commanded offsets cancel it; false: a rigid arm). The thesis's values (no "
                    "profile) carry no offsets, so a run without a profile sands with the pad up to 2.3 degrees "
                    "off square at 35 N: commission the cell and run with --profile")


@dataclass(frozen=True)
class TwinConfig:
    """The digital twin's truth (``[twin.plant]``, ``[twin.sander]``, ...): what the stack must discover."""

    plant: TwinPlantConfig = field(default_factory=TwinPlantConfig)
    sander: TwinSanderConfig = field(default_factory=TwinSanderConfig)
    material: TwinMaterialConfig = field(default_factory=TwinMaterialConfig)
    normalization: TwinNormalizationConfig = field(default_factory=TwinNormalizationConfig)
    trials: TwinTrialsConfig = field(default_factory=TwinTrialsConfig)


@dataclass(frozen=True)
class PlantConfig:
    """Deprecated view ``cfg.plant`` (the old ``[plant]`` section): the twin's plant, its normalization
    truth and the identification experiments, under their old names. Read ``cfg.twin.plant``,
    ``cfg.twin.normalization`` (inside robosand.twin) or ``cfg.identification`` instead."""

    stiffness: float
    tau_1: float
    tau_2: float
    tau_3: float
    ft_noise: float
    sanding_force_noise: float
    sweep_f0: float
    sweep_f1: float
    sweep_duration: float
    sweep_rate: float
    sweep_offset: float
    sweep_amplitude: float
    norm_slope_x: float
    norm_slope_y: float
    norm_intercept_x: float
    norm_intercept_y: float
    norm_scatter: float
    norm_force_min: float
    norm_force_max: float
    norm_points: int


# old section -> {old key: (new section path, new key)}; one release of deprecation
_LEGACY: dict[str, dict[str, tuple[str, str]]] = {
    "plant": {
        **{k: ("twin.plant", k) for k in ("stiffness", "tau_1", "tau_2", "tau_3", "ft_noise", "sanding_force_noise")},
        **{k: ("identification", k) for k in ("sweep_f0", "sweep_f1", "sweep_duration", "sweep_rate", "sweep_offset",
                                               "sweep_amplitude", "norm_force_min", "norm_force_max", "norm_points")},
        **{f"norm_{k}": ("twin.normalization", k) for k in ("slope_x", "slope_y", "intercept_x", "intercept_y",
                                                             "scatter")},
    },
    "twin_sander": {k: ("twin.sander", k) for k in ("free_rpm", "rpm_drop_per_n", "rpm_noise", "spike_probability",
                                                    "max_pinned_start")},
    "twin_trials": {k: ("twin.trials", k) for k in ("lead_in", "trigger_time_constant", "trigger_min_fraction",
                                                    "trigger_hold_min", "trigger_hold_max", "speed_min_fraction",
                                                    "ft_noise", "position_noise", "scale_resolution", "panel_mass")},
}
