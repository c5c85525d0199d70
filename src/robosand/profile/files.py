"""A cell profile's files: the documents each ``--save`` writes, their checks, saving and loading.

Every file is checked when it is written (nothing invalid reaches the disk) and again whenever it is read; a
missing or malformed file is an :class:`~robosand.errors.InputError` naming the file and the key.
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import json
import math
from pathlib import Path
from typing import Any

from ..errors import InputError
from ..rpm import RpmModel
from .cell import CellKnowledge, thesis_defaults

KINDS = ("calibration", "plant", "controller", "rpm", "normalization")
OPTIONAL_KINDS = ("pad",)  # a profile without it takes sander.pad_stiffness
SCHEMAS = {kind: f"robosand.{kind}/1" for kind in KINDS + OPTIONAL_KINDS + ("profile",)}
UNITS = {
    "calibration": {"k_p": "m s^2/kg", "k_p_sigma": "m s^2/kg"},
    "plant": {"input": "m", "output": "N", "time": "s"},
    "controller": {"k_ff": "m/N", "k_p_gain": "m/N", "k_i_gain": "m/(N s)", "settling_time_s": "s"},
    "rpm": {"intercept_rpm": "rpm", "slope_rpm_per_n": "rpm/N"},
    "normalization": {"intercept": "rad", "slope": "rad/N"},
    "pad": {"pad_stiffness": "Pa/m", "rms_residual_n": "N", "pad_radius_m": "m"},
}
MANIFEST = "profile.json"


def plant_hash(num, den) -> str:
    """A short hash of a continuous plant's coefficients: ties a controller to the plant it was designed on."""
    text = json.dumps({"num": [float(x) for x in num], "den": [float(x) for x in den]})
    return hashlib.sha256(text.encode("ascii")).hexdigest()[:16]


# --- documents: what each --save writes ---------------------------------------------------------


def _doc(kind: str, body: dict) -> dict:
    return {"schema": SCHEMAS[kind], "units": dict(UNITS[kind]), **body}


def calibration_document(cal_json: dict) -> dict:
    """calibration.json from ``calibrate``'s result (its ``--json``)."""
    return _doc("calibration", {"k_p": cal_json["k_p"], "k_p_sigma": cal_json.get("sigma"),
                                "n_train": cal_json.get("n_train"), "n_validate": cal_json.get("n_validate"),
                                "groups": cal_json.get("groups", {})})


def plant_document(plant_json: dict) -> dict:
    """plant.json from ``identify plant``'s result; ``design --plant`` reads it as it is."""
    return _doc("plant", dict(plant_json))


def controller_document(design_json: dict, num, den) -> dict:
    """controller.json from ``design``'s result and the plant (num, den) it was designed on."""
    g = _gains(design_json)
    return _doc("controller", {"k_ff": design_json["k_ff"], "k_p_gain": g[0], "k_i_gain": g[1],
                               "settling_time_s": design_json.get("settling_time_s"),
                               "overshoot_percent": design_json.get("overshoot_percent"),
                               "plant_hash": plant_hash(num, den),
                               "plant": {"num": [float(x) for x in num], "den": [float(x) for x in den]},
                               "design": design_json})


def _gains(design_json: dict) -> tuple[float, float]:
    # the design's P and I gains in SI (m/N, m/(N s)), whichever name the design result gives them
    kp = design_json.get("k_p_gain", design_json.get("k_p"))
    ki = design_json.get("k_i_gain", design_json.get("k_i"))
    return kp, ki


def rpm_document(rpm_json: dict) -> dict:
    """rpm.json from ``identify rpm``'s result."""
    return _doc("rpm", dict(rpm_json))


def pad_document(pad_json: dict) -> dict:
    """pad.json from ``identify pad``'s result."""
    return _doc("pad", dict(pad_json))


def normalization_document(norm_json: dict) -> dict:
    """normalization.json from ``identify normalization``'s result."""
    return _doc("normalization", dict(norm_json))


# --- validation ---------------------------------------------------------------------------------


def _get(doc: dict, key: str, where: str) -> Any:
    cur: Any = doc
    for part in key.split("."):
        if not isinstance(cur, dict) or part not in cur:
            raise InputError(f"{where}: key '{key}': missing")
        cur = cur[part]
    return cur


def _number(doc: dict, key: str, where: str, *, positive: bool = False, nonnegative: bool = False,
            allow_null: bool = False) -> float | None:
    v = _get(doc, key, where)
    if v is None and allow_null:
        return None
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise InputError(f"{where}: key '{key}': expected a finite number, got {v!r}"[:200])
    if positive and not v > 0:
        raise InputError(f"{where}: key '{key}': must be positive, got {v!r}")
    if nonnegative and v < 0:
        raise InputError(f"{where}: key '{key}': must not be negative, got {v!r}")
    return float(v)


def _poly(doc: dict, key: str, where: str) -> list[float]:
    v = _get(doc, key, where)
    if not isinstance(v, list) or not v:
        raise InputError(f"{where}: key '{key}': expected a non-empty list of numbers")
    out = []
    for i, x in enumerate(v):
        if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
            raise InputError(f"{where}: key '{key}[{i}]': expected a finite number, got {x!r}"[:200])
        out.append(float(x))
    return out


def _header(doc: Any, kind: str, where: str) -> None:
    if not isinstance(doc, dict):
        raise InputError(f"{where}: expected a JSON object")
    if doc.get("schema") != SCHEMAS[kind]:
        raise InputError(f"{where}: key 'schema': expected {SCHEMAS[kind]!r}, got {doc.get('schema')!r}"[:200])
    if kind == "profile":
        return
    units = doc.get("units")
    if not isinstance(units, dict):
        raise InputError(f"{where}: key 'units': missing; expected {UNITS[kind]}")
    for key, unit in UNITS[kind].items():
        if units.get(key) != unit:
            raise InputError(f"{where}: key 'units.{key}': expected {unit!r}, got {units.get(key)!r}"[:200])


def check_calibration(doc: dict, where: str) -> dict:
    _header(doc, "calibration", where)
    return {"k_p": _number(doc, "k_p", where, positive=True),
            "k_p_sigma": _number(doc, "k_p_sigma", where, nonnegative=True, allow_null=True)}


def check_plant(doc: dict, where: str) -> dict:
    import numpy as np

    _header(doc, "plant", where)
    num, den = _poly(doc, "continuous.num", where), _poly(doc, "continuous.den", where)
    if den[0] == 0.0:
        raise InputError(f"{where}: key 'continuous.den[0]': the leading coefficient must not be zero")
    if len(np.trim_zeros(np.array(num), "f")) > len(den):
        raise InputError(f"{where}: key 'continuous.num': improper plant (numerator of higher degree)")
    poles = np.roots(den)
    if np.any(poles.real >= 0):
        worst = poles[int(np.argmax(poles.real))]
        raise InputError(f"{where}: key 'continuous.den': unstable plant (pole at {worst.real:.4g}"
                         f"{worst.imag:+.3g}j 1/s)")
    if num[-1] == 0.0:
        raise InputError(f"{where}: key 'continuous.num': the plant has no DC gain (K_ff = 1/dcgain, Eq. 6.1)")
    dt = _number(doc, "discrete.dt", where, positive=True)
    _poly(doc, "discrete.num", where)
    _poly(doc, "discrete.den", where)
    return {"num": num, "den": den, "dt": dt}


def check_controller(doc: dict, where: str) -> dict:
    _header(doc, "controller", where)
    out = {"k_ff": _number(doc, "k_ff", where, positive=True),
           "k_p_gain": _number(doc, "k_p_gain", where, nonnegative=True),
           "k_i_gain": _number(doc, "k_i_gain", where, nonnegative=True)}
    h = _get(doc, "plant_hash", where)
    if not isinstance(h, str) or not h:
        raise InputError(f"{where}: key 'plant_hash': expected the hash of the plant the controller was designed on")
    out["plant_hash"] = h
    return out


def check_rpm(doc: dict, where: str) -> dict:
    _header(doc, "rpm", where)
    return {"intercept_rpm": _number(doc, "intercept_rpm", where, positive=True),
            "slope_rpm_per_n": _number(doc, "slope_rpm_per_n", where)}


def check_normalization(doc: dict, where: str) -> dict:
    _header(doc, "normalization", where)
    return {ax: {"slope_rad_per_n": _number(doc, f"{ax}.slope_rad_per_n", where),
                 "intercept_rad": _number(doc, f"{ax}.intercept_rad", where)} for ax in ("x", "y")}


def check_pad(doc: dict, where: str) -> dict:
    _header(doc, "pad", where)
    return {"pad_stiffness": _number(doc, "pad_stiffness", where, positive=True)}


CHECKS = {"calibration": check_calibration, "plant": check_plant, "controller": check_controller,
          "rpm": check_rpm, "normalization": check_normalization, "pad": check_pad}


def _read(path: Path) -> Any:
    from ..io import read_input_text

    text = read_input_text(path, expected="profile JSON file")
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(f"{path}: row {exc.lineno}, column {exc.colno}: not valid JSON ({exc.msg})") from None


# --- saving -------------------------------------------------------------------------------------


def save(target: str | Path, kind: str, doc: dict, option: str = "--save") -> Path:
    """Write one profile file; the document is checked first, so nothing invalid reaches the disk.

    ``target`` is a folder (existing, or a path without a ``.json`` suffix): the file is
    ``target/<kind>.json`` and ``target/profile.json`` names it. Otherwise ``target`` is the file.
    """
    from ..io import check_output_file, ensure_out_dir, write_json

    CHECKS[kind](doc, f"{option} ({kind})")
    t = Path(target)
    if t.exists() and not t.is_dir() and t.suffix.lower() != ".json":
        raise InputError(f"{option}: {t} exists and is not a folder")
    if t.is_dir() or t.suffix.lower() != ".json":
        folder = t
        manifest = _manifest_for_update(folder)  # a broken manifest is an error before anything is written
        folder = ensure_out_dir(folder, option)
        path = write_json(folder / f"{kind}.json", doc)
        manifest["files"][kind] = f"{kind}.json"
        write_json(folder / MANIFEST, manifest)
        return path
    check_output_file(t, option)
    return write_json(t, doc)


def check_save_target(target: str | Path, option: str = "--save") -> Path:
    """Check a ``--save`` target before any work: a folder (with a readable profile.json, if any)
    or a ``.json`` file in an existing folder."""
    from ..io import check_output_file

    t = Path(target)
    if t.is_dir() or t.suffix.lower() != ".json":
        if t.exists() and not t.is_dir():
            raise InputError(f"{option}: {t} exists and is not a folder")
        _manifest_for_update(t)
        return t
    return check_output_file(t, option)


def _manifest_for_update(folder: Path) -> dict:
    from .. import __version__

    m = {"schema": SCHEMAS["profile"], "files": {}}
    p = folder / MANIFEST
    if p.exists():
        old = _read(p)
        _header(old, "profile", str(p))
        files = old.get("files")
        if not isinstance(files, dict):
            raise InputError(f"{p}: key 'files': expected an object naming the profile's files")
        m["files"] = {k: v for k, v in files.items() if k in KINDS + OPTIONAL_KINDS}
    m["date"] = _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")
    m["robosand_version"] = __version__
    return m


# --- loading ------------------------------------------------------------------------------------


def load_profile(folder: str | Path) -> CellKnowledge:
    """The knowledge in a profile folder, every file checked (an InputError names the file and key)."""
    d = Path(folder)
    if not d.is_dir():
        raise InputError(f"--profile: {d} is not a folder (a cell profile: profile.json and its files)")
    mpath = d / MANIFEST
    if not mpath.exists():
        raise InputError(f"{mpath}: missing (a cell profile names its files in {MANIFEST})")
    manifest = _read(mpath)
    _header(manifest, "profile", str(mpath))
    files = manifest.get("files")
    if not isinstance(files, dict):
        raise InputError(f"{mpath}: key 'files': expected an object naming the profile's files")
    vals: dict[str, dict] = {}
    docs: dict[str, dict] = {}
    for kind in KINDS:
        name = files.get(kind)
        if not isinstance(name, str) or not name or Path(name).name != name:
            raise InputError(f"{mpath}: key 'files.{kind}': missing (expected a file name such as {kind}.json)")
        p = d / name
        if not p.exists():
            raise InputError(f"{p}: missing (named by {mpath} key 'files.{kind}')")
        docs[kind] = _read(p)
        vals[kind] = CHECKS[kind](docs[kind], str(p))
    pl, ct = vals["plant"], vals["controller"]
    if ct["plant_hash"] != plant_hash(pl["num"], pl["den"]):
        raise InputError(f"{d / files['controller']}: key 'plant_hash': the controller was designed for another "
                         f"plant than {files['plant']} (run design --plant {files['plant']} --save again)")
    cal, rpm = vals["calibration"], vals["rpm"]
    pad = None
    if "pad" in files:  # optional
        name = files["pad"]
        if not isinstance(name, str) or not name or Path(name).name != name:
            raise InputError(f"{mpath}: key 'files.pad': expected a file name such as pad.json")
        if not (d / name).exists():
            raise InputError(f"{d / name}: missing (named by {mpath} key 'files.pad')")
        pad = check_pad(_read(d / name), str(d / name))["pad_stiffness"]
    return CellKnowledge(cal["k_p"], cal["k_p_sigma"] if cal["k_p_sigma"] is not None else float("nan"),
                         tuple(pl["num"]), tuple(pl["den"]), pl["dt"], ct["k_ff"], ct["k_p_gain"], ct["k_i_gain"],
                         RpmModel(rpm["intercept_rpm"], rpm["slope_rpm_per_n"]), vals["normalization"], str(d), pad)


def knowledge(profile: str | Path | None, cfg=None) -> CellKnowledge:
    """The profile's knowledge, or without one the thesis's published values (:func:`thesis_defaults`)."""
    return thesis_defaults(cfg) if profile is None else load_profile(profile)
