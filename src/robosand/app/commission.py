"""Commissioning a cell: the thesis's procedures in order, on the data the cell gives.

1. the 32 sanding trials of App. A -> calibrate k_p and sigma (ch. 4);
2. a push-depth frequency sweep -> identify the plant (5.1) -> design FF + PI (6.1);
3. a force/rpm log -> identify the rpm model (5.2);
4. manual normalizations -> fit the angle offsets (6.3).
5. a force-versus-approach sweep of the pad on a flat part -> its Winkler modulus (8.1).

Each step sees only the data it is given, as on a real cell: the trials go through the trial
folder's files and :func:`robosand.calibration.load_trials`, the other logs straight into the
fits the ``identify`` commands use. The profile is written with :func:`robosand.profile.save`,
the function behind every ``--save``. The twin is the only cell backend today; its data
generators are the only code here that reads the twin's truth.
"""

from __future__ import annotations

import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from ..config import Config


@dataclass
class CommissionResult:
    """What a commissioning measured and wrote (the arrays feed the report's figures)."""

    profile: Path
    files: dict[str, Path]
    calibration: Any              # robosand.calibration.KpCalibration
    plant: Any                    # robosand.identification.plant.PlantIdentification
    sweep: Any                    # (t, d, force)
    design: Any                   # robosand.control.design.Design
    rpm: Any                      # robosand.identification.rpm.RpmFit
    normalization: Any            # robosand.identification.normalization.NormalizationFit
    normalization_data: Any       # (force, angle_x, angle_y)
    seed: int
    timings: dict[str, float] = field(default_factory=dict)
    pad: dict | None = None       # robosand.contact.pad.fit_pad_sweep's result
    pad_data: Any = None          # (approach, force)

    def to_json(self) -> dict:
        """The identified values (``robosand commission --json`` without ``truth``)."""
        cal = self.calibration.to_json()
        d = self.design.to_json()
        from ..profile.files import _gains

        kp, ki = _gains(d)
        return {"profile": str(self.profile), "k_p": cal["k_p"], "k_p_sigma": cal["sigma"],
                "plant": {"dc_gain": self.plant.dc_gain, "fit_percent": self.plant.fit_percent,
                          "poles": [[float(p.real), float(p.imag)] for p in np.roots(self.plant.den)]},
                "controller": {"k_ff": d["k_ff"], "k_p_gain": kp, "k_i_gain": ki,
                               "k_p_normalized": kp / d["k_ff"], "k_i_normalized": ki / d["k_ff"],
                               "settling_time_s": d["settling_time_s"]},
                "rpm": {"intercept_rpm": self.rpm.model.intercept_rpm,
                        "slope_rpm_per_n": self.rpm.model.slope_rpm_per_n, "r2": self.rpm.r2},
                "normalization": self.normalization.to_json(),
                **({"pad": dict(self.pad)} if self.pad is not None else {}),
                "seed": self.seed, "timings_s": dict(self.timings)}


def calibrate_step(cfg: Config, seed: int = 0):
    """Ch. 4: the 32 trials of App. A, logged to files and read back, -> k_p and sigma (KpCalibration)."""
    from ..calibration import KpCalibration, load_trials
    from ..twin.trials import generate_trials, write_trials

    tw = generate_trials(cfg, seed=seed)
    with tempfile.TemporaryDirectory(prefix="robosand-trials-") as tmp:
        write_trials(tw, tmp)
        (Path(tmp) / "truth.json").unlink()  # the cell's logs, without the twin's answer key
        trials = load_trials(tmp)
    return KpCalibration(rpm_median_window=cfg.trials.rpm_median_window, pinned_rpm=cfg.trials.rpm_pinned,
                         eccentricity=cfg.sander.eccentricity).fit(trials)


def identify_plant_step(cfg: Config, rng: np.random.Generator):
    """5.1: the push-depth sweep of ``[identification]`` -> ARX + Tustin; returns (identification, (t, d, f))."""
    from ..identification.plant import identify_plant
    from ..twin.plant import sweep_data

    ident = cfg.identification
    sw = sweep_data(cfg, rng, duration=ident.sweep_duration, rate=ident.sweep_rate, f0=ident.sweep_f0,
                    f1=ident.sweep_f1)
    return identify_plant(sw.t, sw.d, sw.force, 1.0 / ident.sweep_rate), (sw.t, sw.d, sw.force)


def design_step(cfg: Config, num, den):
    """6.1: K_ff, K_P for the settling target, K_I over the scaled plants, on the identified plant."""
    from ..control.design import design_controller

    c = cfg.controller
    return design_controller(num, den, settling=c.settling_target, band=c.settling_band, scales=tuple(c.scales))


def identify_rpm_step(cfg: Config, rng: np.random.Generator):
    """5.2: a force/rpm log -> the linear rpm model."""
    from ..identification.rpm import fit_rpm
    from ..twin.plant import rpm_log_data

    c = cfg.controller
    log = rpm_log_data(cfg, rng, duration=c.rpm_log_duration, rate=c.rpm_log_rate)
    return fit_rpm(log.t, log.force, log.rpm, tau=c.rpm_force_tau, window=c.rpm_median_window,
                   pinned=cfg.trials.rpm_pinned)


def identify_normalization_step(cfg: Config, rng: np.random.Generator):
    """6.3: manual normalizations over ``[identification]``'s force range -> linear offsets."""
    from ..identification.normalization import fit_normalization
    from ..twin.plant import normalization_data

    nd = normalization_data(cfg, rng, points=cfg.identification.norm_points)
    return fit_normalization(nd.force, nd.angle_x, nd.angle_y), (nd.force, nd.angle_x, nd.angle_y)


def identify_pad_step(cfg: Config, rng: np.random.Generator):
    """8.1: the pad pressed onto a flat part in steps of approach -> ``F = k pi R^2 delta``."""
    from ..contact.pad import fit_pad_sweep
    from ..twin.pad import pad_sweep_data

    s = pad_sweep_data(cfg, rng)
    return fit_pad_sweep(s.approach, s.force, cfg.sander.pad_radius), (s.approach, s.force)


def commission_twin(cfg: Config, out: str | Path, *, seed: int = 0,
                    progress: Callable[[str], None] | None = None) -> CommissionResult:
    """Commission the digital twin of ``cfg`` and write its cell profile into the folder ``out``.

    A bad ``out`` (a file, or a folder holding a broken profile.json) is an InputError before any
    work is done; the profile's files are written only after every step succeeded.
    """
    from ..io import ensure_out_dir
    from ..profile import (CHECKS, calibration_document, controller_document, normalization_document, pad_document,
                           plant_document, rpm_document, save)
    from ..profile.files import _manifest_for_update

    out = Path(out)
    if out.exists() and not out.is_dir():
        ensure_out_dir(out)  # raises: --out is a file
    _manifest_for_update(out)  # raises on a broken profile.json there, before any work
    say = progress or (lambda _msg: None)
    timings: dict[str, float] = {}
    rng = np.random.default_rng(seed)

    def step(name: str, fn, *args):
        say(name)
        t0 = time.perf_counter()
        r = fn(*args)
        timings[name] = time.perf_counter() - t0
        return r

    cal = step("calibrate", calibrate_step, cfg, seed)
    plant, sweep = step("identify plant", identify_plant_step, cfg, rng)
    design = step("design", design_step, cfg, plant.num, plant.den)
    rpm = step("identify rpm", identify_rpm_step, cfg, rng)
    norm, nd = step("identify normalization", identify_normalization_step, cfg, rng)
    pad, pd = step("identify pad", identify_pad_step, cfg, rng)

    t0 = time.perf_counter()
    docs = {"calibration": calibration_document(cal.to_json()),
            "plant": plant_document(plant.to_json()),
            "controller": controller_document(design.to_json(), plant.num, plant.den),
            "rpm": rpm_document(rpm.to_json()),
            "normalization": normalization_document(norm.to_json()),
            "pad": pad_document(pad)}
    for kind, doc in docs.items():  # every document checked before the first file is written
        CHECKS[kind](doc, f"{kind}.json")
    files = {kind: save(out, kind, doc, "--out") for kind, doc in docs.items()}
    timings["write profile"] = time.perf_counter() - t0
    return CommissionResult(out, files, cal, plant, sweep, design, rpm, norm, nd, seed, timings, pad, pd)


def twin_truth(cfg: Config) -> dict:
    """The twin's truth table, for the report only (through :func:`robosand.twin.truth.truth_table`)."""
    from ..twin.pad import pad_modulus
    from ..twin.truth import truth_table

    t = truth_table(cfg)
    t.setdefault("pad_stiffness", pad_modulus(cfg))
    return t
