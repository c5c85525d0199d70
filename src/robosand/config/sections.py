"""The stack's sections of the configuration: the sander, the material, motion, safety, devices,
the target, identification, the controller, the scan and the operator loop, with the thesis's
defaults and their sources."""

from __future__ import annotations

from dataclasses import dataclass

from ..units import RPM
from .keys import INCH, q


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
    busy_wait: bool = q(False, None, "real time: sleep until spin_us before each deadline, then spin; true spins the "
                        "whole period (a dedicated core: no wake-up latency, caches stay warm)")
    spin_us: float = q(250.0, None, "measured (docs/franka.md): real time, the loop sleeps until this long before each "
                       "deadline, then spins to it (a wake-up under SCHED_FIFO came 57-76 us late, p99 135-162 us)",
                       positive=False, unit="us")
    part_origin_x: float = q(1.0, "length", "illustrative: the part frame's origin on the gantry's table, x")
    part_origin_y: float = q(0.5, "length", "illustrative: the part frame's origin on the gantry's table, y")
    panel: str = q("flat", None, "App. A: the flat panel (the thesis's MRR test used flat test articles, 7.2)")
    scan_lines: int = q(300, "count", "illustrative: the twin's pre-run LIDAR scan, gantry positions")
    scan_beams: int = q(300, "count", "illustrative: the twin's pre-run LIDAR scan, beams per line")
    surface_cell: float = q(2e-3, "length", "illustrative: SurfaceMap cell")
    removal_cell: float = q(1e-3, "length", "1 mm removal-map cells, as the simulations")
