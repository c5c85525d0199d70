"""One typed configuration for a sanding cell, with the thesis's defaults.

A configuration is a tree of frozen dataclasses. Each field carries its
dimension (for unit parsing) and its source (a thesis section, or a note that
the value is illustrative because the thesis does not give it). A TOML file
overrides any subset::

    [sander]
    pad_radius = "63.5mm"
    orbit_speed = "5946rpm"

    [material]
    k_p = 1.362e-9

Unknown sections or keys, and values with a bad unit, are errors that name the
file and the key (:class:`~robosand.errors.InputError`).

Subsystems add their own section here (one dataclass, one field of
:class:`Config`), so that a single file configures a whole cell.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from .errors import InputError, RobosandError
from .units import LBF, RPM, check_plausible, parse_quantity, plausible_range  # noqa: F401 -- RPM, LBF re-exported

INCH = 0.0254


def q(default: Any, dimension: str | None, source: str, *, positive: bool = True,
      lo: float | None = None, hi: float | None = None, unit: str | None = None) -> Any:
    """A config field: default (SI), dimension for unit parsing, where it comes from, and its plausible
    range (the dimension's, :data:`robosand.units.PLAUSIBLE`, narrowed by ``lo`` / ``hi``). ``unit``
    names the unit of a value with no dimension to parse (``Pa/m``, ``rpm``; shown by ``config show``)."""
    rng = plausible_range(dimension, lo, hi) if dimension not in (None, "count") else None
    if rng is not None and positive and rng[0] < 0:
        rng = (0.0, rng[1])
    kw: dict[str, Any] = {"metadata": {"dimension": dimension, "source": source, "positive": positive,
                                       "range": rng, "unit": unit}}
    if isinstance(default, (list, tuple)):
        kw["default_factory"] = lambda d=tuple(default): tuple(d)
    else:
        kw["default"] = default
    return field(**kw)


@dataclass(frozen=True)
class SanderConfig:
    """The 5 in random-orbit sander (thesis 2.1, 3.2, 3.7)."""

    pad_radius: float = q(0.0635, "length", "2.1: 5 in random orbit sander, R = 2.5 in", hi=0.5)
    eccentricity: float = q(0.1875 * INCH, "length",
                            "inferred, not stated in the thesis: 3/16 in is the E with which Eq. 3.17's error at "
                            "600 rad/s and 0.18 m/s is the 0.099 % of Fig. 3.2 (3.7)", hi=0.05)
    orbit_speed: float = q(5946 * RPM, "angular_velocity", "3.2: omega_m = 5946 rpm")
    pad_stiffness: float = q(1.41e6, None,
                             "Pa/m, Winkler modulus of a 5 in soft interface pad (foam modulus over thickness, "
                             "about 14 kPa / 10 mm); 1.41e6 Pa/m is the value of sanding_sim_v2, the later "
                             "simulator by the thesis's author (8.1)", unit="Pa/m")


@dataclass(frozen=True)
class MaterialConfig:
    """Removal constant and the Bondo being sanded (thesis ch. 4)."""

    k_p: float = q(1.362e-9, "preston", "4.4: k_p = 1.362e-9 m s^2/kg")
    k_p_sigma: float = q(2.263e-10, "preston", "4.4: sigma = 2.263e-10")
    density: float = q(1130.0, "density", "4.2: Bondo, 1.13 g/cm^3")


@dataclass(frozen=True)
class MotionConfig:
    """Path limits of the robot (thesis 3.7, 4.2)."""

    max_speed: float = q(0.18, "speed", "3.7: 0.18 m/s, the maximum velocity of the robot")
    max_acceleration: float = q(1.0, "acceleration", "illustrative: the thesis gives no acceleration limit")
    log_rate: float = q(100.0, "frequency", "4.2: data logged every 0.01 s")


@dataclass(frozen=True)
class StrokeConfig:
    """The sinusoidal stroke of thesis 6.2 / 7.1: x(t) = A sin(2 pi t / T) on y = 0."""

    amplitude: float = q(0.2, "length",
                         "illustrative: the thesis does not give the sinusoid's amplitude (6.2, 7.1)")
    peak_speed: float = q(0.18, "speed", "3.7: the robot's maximum speed")
    physical_amplitude: float = q(0.08, "length",
                                  "illustrative: 7.2 reduced the amplitude for the 3-D printed test article")
    grid: float = q(1e-3, "length", "1 mm removal-map cells")
    rate: float = q(1000.0, "frequency", "simulation rate of the ideal stroke")
    depth: float = q(5e-6, "length", "illustrative depth per pass for constant MRR", hi=1e-3)
    force: float = q(20.0, "force", "illustrative constant force (between the trials' 3 and 6 lbf)")


@dataclass(frozen=True)
class TrialsConfig:
    """The k_p estimation trials (thesis ch. 4, App. A). Their forces and speeds are App. A's list
    (``robosand.twin.trials.APPENDIX_A``; trial 32 is reconstructed: the text lists 31)."""

    duration: float = q(60.0, "time", "illustrative: the thesis does not give a trial's duration")
    rpm_pinned: float = q(6e7, None, "4.3: rpm readings pinned at 6e7", unit="rpm")
    rpm_median_window: int = q(7, "count", "4.3: rolling median, 7 samples")


@dataclass(frozen=True)
class SafetyConfig:
    """The safety supervisor's limits (robosand.runtime.safety). Illustrative: the thesis gives none."""

    max_force: float = q(35.0, "force",
                         "illustrative: force-reference clamp, above the trials' 6 lbf = 26.7 N (App. A)")
    abort_force: float = q(50.0, "force", "illustrative: measured normal force that aborts a run")
    contact_force: float = q(2.0, "force", "illustrative: measured force that ends the approach (contact made)")
    ft_timeout: float = q(0.010, "time", "illustrative: longest gap between fresh F/T samples (10 ms)")
    ft_stuck_time: float = q(0.010, "time",
                             "illustrative: identical F/T readings for longer than this while the command moves")
    ft_stuck_delta: float = q(0.2, "force",
                              "illustrative: commanded-force change that identical readings must contradict")
    orbit_speed_min: float = q(300.0, "angular_velocity",
                               "illustrative: half of 3.7's 'rarely below 600 rad/s'; slower while sanding is a fault")
    orbit_speed_max: float = q(1000.0, "angular_velocity",
                               "illustrative: well above the free 5946 rpm (3.2); faster is an implausible reading")
    rpm_fault_time: float = q(0.010, "time",
                              "illustrative: rpm bad for this long is a fault (single spikes are filtered, 4.3, 5.2)")
    stall_time: float = q(0.015, "time", "illustrative: no tick for this long is a loop stall (the watchdog then "
                          "lifts the pad, so a stall is acted on within 20 ms)")
    max_overruns: int = q(5, "count", "illustrative: more consecutive late ticks than this, together more than "
                          "stall_time behind, is a loop stall (at 100 Hz any 6 late ticks are)")
    retract_time: float = q(0.3, "time", "illustrative: longest time a retract may take to unload the part (measured force below "
                        "contact_force) before the supervisor stops with the fault unload")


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
class DevicesConfig:
    """Run logs and devices: the F/T sensor (ATI Net F/T, RDT), the controller, the log's chunking."""

    netft_port: int = q(49152, "count", "ATI Net F/T manual: RDT listens on UDP port 49152")
    counts_per_force: float = q(1e6, None, "ATI Net F/T default calibration: 1,000,000 counts per N", unit="1/N")
    counts_per_torque: float = q(1e6, None, "ATI Net F/T default calibration: 1,000,000 counts per N m", unit="1/(N m)")
    netft_timeout: float = q(0.5, "time", "illustrative: 0.5 s without a sample is a sensor fault")
    tare_samples: int = q(100, "count", "illustrative: software bias = mean of 100 samples")
    stick_deadband: float = q(0.12, None, "illustrative: Xbox stick drift stays under ~0.1 of full scale")
    trigger_deadband: float = q(0.03, None, "illustrative: a released trigger reads ~0")
    log_chunk_seconds: float = q(0.5, "time", "illustrative: a kill loses at most 0.5 s of the run log")
    force_average_window: float = q(0.5, "time", "illustrative: Fig. 7.8's moving average (window not given)")


@dataclass(frozen=True)
class TargetConfig:
    """Sanding toward a target depth map (beyond the thesis: the map-aware force law)."""

    max_force: float = q(35.0, "force", "illustrative: about 8 lbf, above the trials' 6 lbf (App. A)")
    force_rate: float = q(300.0, "force_rate", "illustrative: the force reference's slew limit")
    tolerance: float = q(1e-6, "length", "measured (docs/target.md): over-sand accepted below the target; 1 um gave the lowest RMS", hi=1e-3)
    share: float = q(1.0, None, "measured (docs/target.md): fraction of the remaining removed per visit")
    horizon: float = q(0.5, "time", "illustrative: longest look-ahead of the per-tick force choice")
    rate: float = q(100.0, "frequency", "4.2: the cell's 100 Hz loop")
    uniform_depth: float = q(25e-6, "length", "illustrative: the stroke scenario's uniform target", hi=5e-3)
    periods: float = q(4.0, None, "illustrative: stroke periods of the stroke scenario")
    bump_height: float = q(50e-6, "length", "illustrative: a Bondo bump's excess over the contour", hi=0.02)
    bump_sigma: float = q(0.06, "length", "illustrative: the bump's Gaussian width")
    lane: float = q(0.03, "length", "illustrative: an operator's raster lane spacing")
    raster_speed: float = q(0.15, "speed", "illustrative: below the robot's 0.18 m/s (3.7)")
    coverages: int = q(2, "count", "illustrative: the raster covers the area twice (x lanes, then y lanes)")
    fit_order: int = q(2, "count", "illustrative: order of the nominal surface's 2-D polynomial")
    segment: float = q(0.05, "time", "illustrative: the optimum's force is constant over 50 ms segments")
    slew_weight: float = q(0.3, None, "measured (docs/target.md): weight of the field's slew penalty for a loop that slews")
    scan_smooth: float = q(4e-3, "length", "reasoned: Gaussian sigma on a scan's excess; the pad cannot shape detail below "
                           "its plan cells (R/4); changes a 50 mm sigma bump's peak by 0.6 %, cuts the scan's noise")


@dataclass(frozen=True)
class IdentificationConfig:
    """The identification experiments the stack runs on a cell (thesis 5.1, 6.3): the push-depth
    sweep's design and the force range of the manual normalizations. Illustrative values."""

    sweep_f0: float = q(0.01, "frequency", "illustrative: start of the sinusoidal sweep of Fig. 5.1")
    sweep_f1: float = q(20.0, "frequency", "illustrative: end of the sinusoidal sweep of Fig. 5.1")
    sweep_duration: float = q(120.0, "time", "illustrative: duration of the sweep of Fig. 5.1")
    sweep_rate: float = q(500.0, "frequency", "illustrative: sample rate of the sweep (the F/T sensor's log rate)")
    sweep_offset: float = q(0.005, "length", "illustrative: mean push depth of the sweep (keeps contact)")
    sweep_amplitude: float = q(0.002, "length", "illustrative: push-depth amplitude of the sweep")
    norm_force_min: float = q(5.0, "force", "illustrative: lowest force of the normalization data")
    norm_force_max: float = q(35.0, "force", "illustrative: highest force of the normalization data")
    norm_points: int = q(15, "count", "illustrative: number of manual normalizations")


# --- the twin's truth: [twin.*], read only by robosand.twin -------------------------------------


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


@dataclass(frozen=True)
class ControllerConfig:
    """The FF + PI force controller and its design targets (thesis 5.2, 6.1, 6.2)."""

    rate: float = q(1000.0, "frequency", "illustrative: control rate of the force loop (the thesis does not give it)")
    settling_target: float = q(0.25, "time", "6.1: K_P chosen for a settling time of about a quarter second")
    settling_band: float = q(0.05, None, "tuned: settling band (fraction of the step); the thesis does not state "
                             "it; 5 % with twin.plant.tau_1 = 1.8 s is what gives K_P close to the thesis's 18 (17.2) "
                             "and 'close to a quarter second in most cases' (6.1)")
    scales: tuple = q((0.5, 0.75, 1.0, 1.5, 2.0), None, "6.1, Fig. 6.5: plants multiplied by constants; range illustrative")
    d_min: float = q(-0.01, "length", "illustrative: push-depth command floor (pull away from the panel)", positive=False)
    d_max: float = q(0.03, "length", "illustrative: push-depth command ceiling")
    f_max: float = q(60.0, "force", "illustrative: ceiling of the MRR force reference")
    ft_noise: float = q(0.05, "force", "illustrative: the F/T sensor noise (1 sigma) the stack's model of its loop assumes")
    rpm_force_tau: float = q(0.15, "time", "5.2: force low-pass time constant 0.15 s")
    rpm_median_window: int = q(31, "count", "5.2: rpm median filter, 31 samples")
    rpm_log_duration: float = q(60.0, "time", "illustrative: duration of the twin's force/rpm log (Fig. 5.3)")
    rpm_log_rate: float = q(100.0, "frequency", "4.2: logs every 0.01 s")


@dataclass(frozen=True)
class ScanConfig:
    """The LIDAR scan of the part and its processing (thesis 2.2.1). The thesis gives no LIDAR
    specification: the scanner values are illustrative."""

    scanner_height: float = q(0.9, "length", "illustrative: spinning head 0.9 m above the table on the gantry")
    half_fov: float = q(0.5235987755982988, "angle", "illustrative: the head scans +-30 deg about straight down")
    scanner_y: float = q(0.0, "length", "illustrative: the head's offset across the gantry travel", positive=False)
    margin: float = q(0.1, "length", "illustrative: gantry travel beyond the panel's ends at each side")
    lines: int = q(1000, "count", "illustrative: gantry positions along the travel (2.2.1: the gantry moves along its travel)")
    beams: int = q(1000, "count", "illustrative: ranges per revolution across the field of view")
    range_noise: float = q(0.5e-3, "length", "illustrative: 1-sigma range noise along the ray")
    dropout_base: float = q(0.002, None, "illustrative: fraction of returns lost at any incidence")
    dropout_onset: float = q(1.0471975511965976, "angle", "illustrative: incidence (60 deg) above which returns "
                             "are lost, with probability rising quadratically to 1 at 90 deg")
    table_threshold: float = q(3e-3, "length", "illustrative: points within 3 mm (6 sigma of the range noise) of the "
                               "RANSAC table plane are the table (2.2.1: RANSAC removes the points near the table)")
    ransac_iterations: int = q(512, "count", "bound on RANSAC hypotheses (a degenerate cloud can never hang it)")
    ransac_time: float = q(0.25, "time", "bound on RANSAC wall time")
    min_table_fraction: float = q(0.1, None, "a plane holding fewer points than this is not a table (no table in view)")
    normal_window: int = q(19, "count", "k x k line/beam window for normals of an organized scan: at 0.5 mm "
                           "noise and ~1 mm spacing 19 gives a median error ~0.35 deg, p95 ~0.7 deg (17 is the "
                           "smallest that meets <= 0.5 deg; bench/scan.py)")
    normal_knn: int = q(50, "count", "neighbours for normals of an unorganized cloud (KD-tree)")
    max_unorganized_points: int = q(2_000_000, "count", "illustrative: most points above the table an "
                                    "unorganized cloud may have for KD-tree normals (about 20 s per million "
                                    "on a 2-core machine); thin a larger cloud first")
    surface_cell: float = q(2e-3, "length", "cell of the surface map's regular xy grid")


@dataclass(frozen=True)
class TeleopConfig:
    """The operator loop (thesis 2.2.2, Fig. 2.1) and the twin cell it drives."""

    rate: float = q(100.0, "frequency", "4.2: the cell logged every 0.01 s; the loop also runs at 500 Hz and 1 kHz")
    max_acceleration: float = q(1.0, "acceleration", "illustrative: path acceleration limit (not in the thesis)")
    trigger_force: float = q(30.0, "force", "illustrative: full trigger in constant-force mode (trials reach 6 lbf)")
    trigger_depth: float = q(10e-6, "length", "illustrative: full trigger in constant-mrr mode, depth per pass", hi=1e-3)
    engage_threshold: float = q(0.05, None, "illustrative: trigger travel that engages sanding")
    hover_gap: float = q(5e-3, "length", "illustrative: the pad hovers this far above the surface when released")
    approach_speed: float = q(0.05, "speed", "illustrative: fastest press-in along the normal")
    rate_feedforward: bool = q(True, None, "beyond the thesis: rate feed-forward through the plant's slow pole "
                               "(ForceController.tau_ff); false gives the thesis's FF + PI")
    depth_log_rate: float = q(2.0, "frequency", "about 2 Hz removal-map messages in the run log")
    busy_wait: bool = q(False, None, "real time: sleep until 0.5 ms before each deadline, then spin; true spins the "
                        "whole period (a dedicated core: no wake-up latency, caches stay warm)")
    part_origin_x: float = q(1.0, "length", "illustrative: the part frame's origin on the gantry's table, x")
    part_origin_y: float = q(0.5, "length", "illustrative: the part frame's origin on the gantry's table, y")
    panel: str = q("flat", None, "App. A: the flat panel (the thesis's MRR test used flat test articles, 7.2)")
    scan_lines: int = q(300, "count", "illustrative: the twin's pre-run LIDAR scan, gantry positions")
    scan_beams: int = q(300, "count", "illustrative: the twin's pre-run LIDAR scan, beams per line")
    surface_cell: float = q(2e-3, "length", "illustrative: SurfaceMap cell")
    removal_cell: float = q(1e-3, "length", "1 mm removal-map cells, as the simulations")


@dataclass(frozen=True)
class Config:
    """A whole cell's configuration. ``Config()`` is the thesis's defaults."""

    sander: SanderConfig = field(default_factory=SanderConfig)
    material: MaterialConfig = field(default_factory=MaterialConfig)
    motion: MotionConfig = field(default_factory=MotionConfig)
    stroke: StrokeConfig = field(default_factory=StrokeConfig)
    trials: TrialsConfig = field(default_factory=TrialsConfig)
    safety: SafetyConfig = field(default_factory=SafetyConfig)
    devices: DevicesConfig = field(default_factory=DevicesConfig)
    target: TargetConfig = field(default_factory=TargetConfig)
    identification: IdentificationConfig = field(default_factory=IdentificationConfig)
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    scan: ScanConfig = field(default_factory=ScanConfig)
    teleop: TeleopConfig = field(default_factory=TeleopConfig)
    twin: TwinConfig = field(default_factory=TwinConfig)

    def replace(self, section: str, **values: Any) -> "Config":
        """A copy with some values of one section replaced (SI floats).

        ``section`` is a section's name or dotted path (``"twin.plant"``); the deprecated names
        ``plant``, ``twin_sander`` and ``twin_trials`` route each key to its new place."""
        if section in _LEGACY:
            cfg = self
            for key, v in values.items():
                if key not in _LEGACY[section]:
                    raise TypeError(f"unknown key {section}.{key}")
                path, new = _LEGACY[section][key]
                cfg = cfg.replace(path, **{new: v})
            return cfg
        head, _, rest = section.partition(".")
        sub = getattr(self, head)
        if rest:
            new_sub = _replace_path(sub, rest, values)
        else:
            new_sub = dataclasses.replace(sub, **values)
        return dataclasses.replace(self, **{head: new_sub})

    # deprecated views, kept one release so that code reading the old sections keeps working
    @property
    def plant(self) -> PlantConfig:
        """Deprecated: the old ``[plant]`` section, assembled from ``twin.plant``, ``twin.normalization``
        and ``identification``."""
        tp, tn, ident = self.twin.plant, self.twin.normalization, self.identification
        vals = {}
        for old, (path, new) in _LEGACY["plant"].items():
            vals[old] = getattr({"twin.plant": tp, "twin.normalization": tn, "identification": ident}[path], new)
        return PlantConfig(**vals)

    @property
    def twin_sander(self) -> TwinSanderConfig:
        """Deprecated: ``twin.sander``."""
        return self.twin.sander

    @property
    def twin_trials(self) -> TwinTrialsConfig:
        """Deprecated: ``twin.trials``."""
        return self.twin.trials

    def to_dict(self) -> dict[str, Any]:
        """Plain nested dict of SI values (for ``--json`` and reports); ``twin`` nests its sections."""
        return _section_dict(self)

    def describe(self) -> list[dict[str, Any]]:
        """Rows ``{key, value, dimension, unit, source}`` for every value (README, ``config show``);
        ``unit`` is the SI unit of the value as stored ("" for a count, a flag, a name or a fraction)."""
        rows: list[dict[str, Any]] = []
        _describe(self, "", rows)
        return rows


def _is_group(obj: Any) -> bool:
    """A dataclass whose fields are all sections (``Config``, ``TwinConfig``)."""
    return dataclasses.is_dataclass(obj) and all(dataclasses.is_dataclass(getattr(obj, g.name)) for g in fields(obj))


def _replace_path(obj: Any, path: str, values: dict[str, Any]) -> Any:
    head, _, rest = path.partition(".")
    sub = getattr(obj, head)
    new = _replace_path(sub, rest, values) if rest else dataclasses.replace(sub, **values)
    return dataclasses.replace(obj, **{head: new})


def _section_dict(obj: Any) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for f in fields(obj):
        v = getattr(obj, f.name)
        out[f.name] = _section_dict(v) if dataclasses.is_dataclass(v) else _plain(v)
    return out


def _describe(obj: Any, prefix: str, rows: list[dict[str, Any]]) -> None:
    for g in fields(obj):
        v = getattr(obj, g.name)
        if dataclasses.is_dataclass(v):
            _describe(v, f"{prefix}{g.name}.", rows)
        else:
            rows.append({"key": f"{prefix}{g.name}", "value": _plain(v),
                         "dimension": g.metadata.get("dimension"), "unit": _unit(g),
                         "source": g.metadata.get("source", ""),
                         "range": list(g.metadata["range"]) if g.metadata.get("range") else None})


def _unit(f: dataclasses.Field) -> str:
    """The SI unit a field's value is stored in: its dimension's, else its ``unit`` metadata."""
    from .units import SI_UNIT

    return f.metadata.get("unit") or SI_UNIT.get(f.metadata.get("dimension") or "", "")


def _plain(v: Any) -> Any:
    return list(v) if isinstance(v, tuple) else v


def _convert(raw: Any, f: dataclasses.Field, where: str) -> Any:
    dim = f.metadata.get("dimension")
    positive = f.metadata.get("positive", True)
    if dim == "count":
        if isinstance(raw, bool) or not isinstance(raw, int):
            raise InputError(f"{where}: expected a whole number, got {raw!r}")
        if positive and raw <= 0:
            raise InputError(f"{where}: must be positive, got {raw!r}")
        return raw
    if isinstance(f.default, bool):
        if not isinstance(raw, bool):
            raise InputError(f"{where}: expected true or false, got {raw!r}")
        return raw
    if isinstance(f.default, str):
        if not isinstance(raw, str):
            raise InputError(f"{where}: expected a string, got {raw!r}")
        return raw
    if isinstance(raw, list):
        vals = tuple(_convert_one(x, dim, f"{where}[{i}]", positive, f.metadata.get("range"))
                     for i, x in enumerate(raw))
        if not vals:
            raise InputError(f"{where}: expected at least one value")
        return vals
    return _convert_one(raw, dim, where, positive, f.metadata.get("range"))


def _convert_one(raw: Any, dim: str | None, where: str, positive: bool, rng=None) -> float:
    x = parse_quantity(raw, dim, name=where)
    if positive and not x > 0:
        raise InputError(f"{where}: must be positive, got {raw!r}")
    if not math.isfinite(x):
        raise InputError(f"{where}: {raw!r} is not a finite number")
    return check_plausible(x, raw, dim, where, rng)


REMOVED_KEYS = {
    "sander.pad_speed": "the pad's own rotation is neglected (Eq. 3.3): nothing read it",
    "sander.min_orbit_speed": "nothing read it (safety.orbit_speed_min is the orbit-speed fault limit)",
    "trials.forces": "the trials' forces are App. A's list (robosand.twin.trials.APPENDIX_A)",
    "trials.speeds": "the trials' speeds are App. A's list (robosand.twin.trials.APPENDIX_A)",
    "material.grit": "the abrasive's grit is in k_p (4: 120 grit), which calibration measures: nothing read it",
}
"""Keys that had no effect and were removed: still accepted for one release, with a warning."""


def config_from_dict(data: dict[str, Any], source: str = "config") -> Config:
    """Build a :class:`Config` from a nested dict (as read from TOML).

    A key of :data:`REMOVED_KEYS` is ignored with a one-line warning on stderr.
    ``[twin.plant]`` and the other twin tables arrive as ``data["twin"]["plant"]``. The old
    ``[plant]``, ``[twin_sander]`` and ``[twin_trials]`` keys still work for one release: each
    one prints a deprecation message on stderr naming its new place."""
    cfg = Config()
    sections = {f.name: f for f in fields(Config)}
    for sec_name, values in data.items():
        if sec_name in _LEGACY:
            if not isinstance(values, dict):
                raise InputError(f"{source}: [{sec_name}] must be a table of key = value")
            for key, raw in values.items():
                if key not in _LEGACY[sec_name]:
                    raise InputError(f"{source}: unknown key '{sec_name}.{key}' (known: {', '.join(_LEGACY[sec_name])})")
                path, new = _LEGACY[sec_name][key]
                _deprecated(f"{source}: [{sec_name}] {key} is deprecated; write [{path}] {new}")
                cfg = _apply(cfg, path, {new: raw}, source)
            continue
        if sec_name not in sections:
            known = list(sections) + list(_LEGACY)
            raise InputError(f"{source}: unknown section [{sec_name}] (known: {', '.join(known)})")
        cfg = _apply(cfg, sec_name, values, source)
    return cfg


def _deprecated(message: str) -> None:
    import sys

    print(f"robosand: warning: {message}", file=sys.stderr)


def _apply(cfg: Config, path: str, values: Any, source: str) -> Config:
    """Set the keys of the section at dotted ``path`` (a group such as ``twin`` recurses into its tables)."""
    if not isinstance(values, dict):
        raise InputError(f"{source}: [{path}] must be a table of key = value")
    sec = cfg
    for part in path.split("."):
        sec = getattr(sec, part)
    if _is_group(sec):
        subs = {g.name for g in fields(sec)}
        for name, sub_values in values.items():
            if name not in subs:
                raise InputError(f"{source}: unknown section [{path}.{name}] (known: "
                                 f"{', '.join(f'{path}.{n}' for n in subs)})")
            cfg = _apply(cfg, f"{path}.{name}", sub_values, source)
        return cfg
    known = {g.name: g for g in fields(sec)}
    updates = {}
    for key, raw in values.items():
        if key not in known and f"{path}.{key}" in REMOVED_KEYS:
            _deprecated(f"{source}: '{path}.{key}' is ignored: {REMOVED_KEYS[f'{path}.{key}']}")
            continue
        if key not in known:
            raise InputError(f"{source}: unknown key '{path}.{key}' (known: {', '.join(known)})")
        updates[key] = _convert(raw, known[key], f"{source}: {path}.{key}")
    return cfg.replace(path, **updates)


def load_config(path: str | Path | None) -> Config:
    """Read a TOML configuration file; ``None`` gives the defaults."""
    if path is None:
        return Config()
    from .io import read_input_text

    p = Path(path)
    text = read_input_text(p, "config file", max_bytes=16 * 1024**2)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{p}: not valid TOML ({exc})") from None
    except RecursionError:
        raise InputError(f"{p}: not a configuration (its tables or arrays nest too deep)") from None
    try:
        return config_from_dict(data, str(p))
    except RobosandError:
        raise
