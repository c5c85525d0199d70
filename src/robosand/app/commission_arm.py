"""``commission --backend franka``: the plant identification (5.1) and the controller design (6.1)
on the arm, so the force loop is designed on the plant it runs on.

The twin's plant is the series-elastic gantry of the thesis; an FR3 under joint impedance is
another plant: the push depth ``d`` becomes a pose, the pose joint targets (IK), the targets a
1 kHz command stream inside the robot's limits, and the measured pose a force through the part
and the pad (``--ft twin``: the twin's contact at the arm's measured pose; ``--ft netft:HOST``: the
real sensor). The stream alone lags a step in ``d`` by about 0.1 s, which a controller designed
for the gantry does not know. :func:`sweep_on_arm` runs the thesis's sweep of Fig. 5.1 through
that whole chain; :func:`commission_arm` fits it (``identify_plant``) and designs on the fit
(``design_controller``), then writes a cell profile: plant.json and controller.json from the arm,
and the sander's knowledge (calibration, rpm, normalization, pad: the sander and the consumables
do not change with the arm) from a base profile, or the thesis's values without one.

**The sweep's amplitude tapers with frequency** so the pad's acceleration stays within what the
arm's stream delivers: ``A(f) = min(A, a_sweep / (2 pi f)^2)``. A constant 2 mm to 20 Hz asks
31 m/s^2 of the pad, which the stream's acceleration limit would clip into a non-linear response
no linear fit can describe. The identification sees the same chirp phase; only the amplitude
schedule differs (it is logged with the data).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .franka import DEFAULT_PANEL_AT, LOOP_PRIORITY, loop_priority, parse_ft

#: The pad's peak acceleration the sweep asks of the arm (m/s^2): about a tenth of what the FR3's
#: stream (0.3 of its joint acceleration limit) gives at the pad in the default pose. At 1 m/s^2
#: the sustained high-frequency part of the sweep ended in a discontinuity reflex when the
#: simulator stalled (see devices.franka.motion); at 0.3 the fit is the same (85 %).
SWEEP_ACCELERATION = 0.3
#: Seconds to press in from hover to the sweep's mean depth, to settle there, and to lift off.
RAMP_IN_S, SETTLE_S, RAMP_OUT_S = 2.0, 5.0, 1.0


@dataclass
class ArmSweep:
    """The sweep as logged on the arm: time (s), commanded push depth (m), measured force (N)."""

    t: np.ndarray
    d: np.ndarray
    force: np.ndarray
    rate: float
    amplitude: np.ndarray  # the tapered amplitude A(f(t)) (m)
    overruns: int = 0      # ticks that started later than one period after their time
    arm: dict = field(default_factory=dict)


def chirp(t, f0: float, f1: float, duration: float):
    """Phase (rad) and instantaneous frequency (Hz) of the logarithmic sweep of Fig. 5.1."""
    k = math.log(f1 / f0) / duration
    return 2.0 * math.pi * f0 * (np.exp(k * t) - 1.0) / k, f0 * np.exp(k * t)


def sweep_on_arm(cfg, host: str, *, ft: str = "twin", panel_at=DEFAULT_PANEL_AT, duration: float | None = None,
                 rate: float | None = None, f0: float | None = None, f1: float | None = None,
                 offset: float | None = None, amplitude: float | None = None, realtime: bool = True,
                 connect_timeout: float = 3.0, move_timeout: float = 30.0, seed: int = 0,
                 progress=None) -> ArmSweep:
    """Run the push-depth sweep of ``[identification]`` on the arm at the part's start point.

    The arm hovers over the start point, presses in to the sweep's mean depth (``RAMP_IN_S``),
    settles (``SETTLE_S``), sweeps for ``duration`` (logged), lifts off and stops. Every tick the
    twin's contact is evaluated at the measured pose (``--ft twin``) or the sensor read, then the
    next depth's joint target commanded. A reflex or a lost connection is a DeviceError.
    """
    from ..devices.franka.arm import probe
    from ..devices.franka.process import FrankaArmProcess
    from .franka import FlangeNetFT, build_franka_run

    idn = cfg.identification
    T = float(idn.sweep_duration if duration is None else duration)
    fs = float(idn.sweep_rate if rate is None else rate)
    fa, fb = float(idn.sweep_f0 if f0 is None else f0), float(idn.sweep_f1 if f1 is None else f1)
    d0 = float(idn.sweep_offset if offset is None else offset)
    amp = float(idn.sweep_amplitude if amplitude is None else amplitude)
    say = progress or (lambda _m: None)
    kind, addr = parse_ft(ft)
    if kind == "franka":
        from ..errors import InputError

        raise InputError("--ft franka: the arm's wrench estimate is not a sensor to identify a plant on; "
                         "use --ft twin or --ft netft:HOST")
    probe(host, connect_timeout)
    arm = FrankaArmProcess(host, connect_timeout=connect_timeout)
    sensor_ext = None
    try:
        run, q_hover = build_franka_run(cfg, arm, panel_at=panel_at, mode="constant-force", rate=fs, seed=seed)
        loop = run.loop
        robot, world = loop.robot, loop.world
        sensor = run.backend
        if kind == "netft":
            from ..devices.netft import NetFT

            sensor = sensor_ext = FlangeNetFT(NetFT(addr))
        x0, y0 = loop.start_xy
        px, py, pz, nx, ny, nz, _ = run.surface.query1(x0, y0)
        point, normal = (px, py, pz), (nx, ny, nz)
        hover = -float(loop.s.hover_gap)
        dt = 1.0 / fs
        n_in, n_set, n_sw, n_out = (int(round(s * fs)) for s in (RAMP_IN_S, SETTLE_S, T, RAMP_OUT_S))
        ts = np.arange(n_sw) * dt
        phase, freq = chirp(ts, fa, fb, T)
        a_t = np.minimum(amp, SWEEP_ACCELERATION / (2.0 * math.pi * freq) ** 2)
        ramp_in = hover + (d0 - hover) * 0.5 * (1.0 - np.cos(np.pi * np.arange(1, n_in + 1) / n_in))
        ramp_out = d0 + (hover - d0) * 0.5 * (1.0 - np.cos(np.pi * np.arange(1, n_out + 1) / n_out))
        d_plan = np.concatenate([ramp_in, np.full(n_set, d0), d0 + a_t * np.sin(phase), ramp_out])
        logged = slice(n_in + n_set, n_in + n_set + n_sw)
        say("move to hover")
        arm.start()
        q = arm.move_to(q_hover, timeout=move_timeout, tol=2e-3).q
        if sensor_ext is not None:
            sensor_ext.tare()
        say(f"sweep {fa:g}-{fb:g} Hz over {T:g} s at {fs:g} Hz")
        forces = np.empty(d_plan.size)
        overruns = 0
        with loop_priority(LOOP_PRIORITY if realtime else None):
            t_start = time.perf_counter()
            for k, d in enumerate(d_plan):
                world.step(dt)  # the twin's contact at the measured pose (and its sander, its removal)
                forces[k] = float(sensor.read().force[2])
                pos, axis = robot.pose_for_contact(point, normal, float(d))
                q = np.asarray(robot.ik(pos, axis, q).q, dtype=float)
                arm.command(q)
                t_next = t_start + (k + 1) * dt
                now = time.perf_counter()
                if now > t_next + dt:
                    overruns += 1
                elif now < t_next:
                    time.sleep(t_next - now)
        summary = {"host": host, "ft": ft, "cycles": arm.cycles, "missed_cycles": arm.missed_cycles,
                   "panel_at_m": [float(v) for v in panel_at]}
    finally:
        arm.close()
        if sensor_ext is not None:
            sensor_ext.close()
    if arm.fault is not None:
        from ..devices import DeviceError

        raise DeviceError(f"franka: {arm.fault}")
    return ArmSweep(ts, d_plan[logged], forces[logged], fs, a_t, overruns, summary)


@dataclass
class ArmCommissioning:
    out: Path
    files: dict
    sweep: ArmSweep
    plant: object
    design: object
    base: str | None
    timings: dict

    def to_json(self) -> dict:
        c = self.design.to_json()
        return {"profile": str(self.out), "backend": "franka", "base_profile": self.base,
                "plant": self.plant.to_json(),
                "controller": c, "sweep": {"duration_s": float(self.sweep.t[-1] + 1.0 / self.sweep.rate),
                                           "rate_hz": self.sweep.rate, "overruns": self.sweep.overruns,
                                           "force_mean_n": float(np.mean(self.sweep.force)),
                                           "force_std_n": float(np.std(self.sweep.force))},
                "arm": self.sweep.arm, "files": {k: str(v) for k, v in self.files.items()},
                "timings_s": dict(self.timings)}


def _base_documents(cfg, base) -> dict:
    """The sander's documents of the profile: from ``base`` (a profile folder) or the thesis's values."""
    import json

    from ..profile import (calibration_document, load_profile, normalization_document, pad_document,
                           rpm_document, thesis_defaults)

    if base is not None:
        load_profile(base)  # every file checked (an InputError names it)
        manifest = json.loads((Path(base) / "profile.json").read_text())
        docs = {}
        for kind in ("calibration", "rpm", "normalization", "pad"):
            name = manifest["files"].get(kind)
            if name:
                docs[kind] = json.loads((Path(base) / name).read_text())
        return docs
    know = thesis_defaults(cfg)
    return {"calibration": calibration_document({"k_p": know.k_p, "sigma": know.k_p_sigma}),
            "rpm": rpm_document({"intercept_rpm": know.rpm.intercept_rpm, "slope_rpm_per_n": know.rpm.slope_rpm_per_n,
                                 "source": "thesis 3.2 (5946 rpm at any force)"}),
            "normalization": normalization_document(know.normalization)} | (
        {"pad": pad_document({"pad_stiffness": know.pad_stiffness})} if know.pad_stiffness else {})


def commission_arm(cfg, host: str, out, *, base=None, progress=None, **sweep_options) -> ArmCommissioning:
    """Sweep on the arm (:func:`sweep_on_arm`), identify the plant (5.1), design on it (6.1), and
    write the profile ``out`` (the sander's documents from ``base``, or the thesis's values).

    ``out`` and ``base`` are checked before the arm moves; the files are written only after every
    step succeeded."""
    from ..io import ensure_out_dir
    from ..profile import CHECKS, controller_document, plant_document, save
    from ..profile.files import _manifest_for_update
    from .commission import design_step
    from ..identification.plant import identify_plant

    out = Path(out)
    if out.exists() and not out.is_dir():
        ensure_out_dir(out, "--out")  # raises: --out is a file
    _manifest_for_update(out)
    base_docs = _base_documents(cfg, base)
    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    sweep = sweep_on_arm(cfg, host, progress=progress, **sweep_options)
    timings["sweep on the arm"] = time.perf_counter() - t0
    say = progress or (lambda _m: None)
    say("identify plant")
    t0 = time.perf_counter()
    plant = identify_plant(sweep.t, sweep.d, sweep.force, 1.0 / sweep.rate)
    timings["identify plant"] = time.perf_counter() - t0
    say("design")
    t0 = time.perf_counter()
    design = design_step(cfg, plant.num, plant.den)
    timings["design"] = time.perf_counter() - t0
    docs = {**base_docs, "plant": plant_document(plant.to_json()),
            "controller": controller_document(design.to_json(), plant.num, plant.den)}
    for kind, doc in docs.items():
        CHECKS[kind](doc, f"{kind}.json")
    files = {kind: save(out, kind, doc, "--out") for kind, doc in docs.items()}
    return ArmCommissioning(out, files, sweep, plant, design, None if base is None else str(base), timings)
