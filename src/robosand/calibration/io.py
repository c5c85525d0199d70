"""Reading and validating a sanding-trials folder (thesis 4.2; the format in docs/calibration.md).

``trials/manifest.csv`` has one row per trial with the columns ``trial, panel, role
(train|validate), mass_before_g, mass_after_g`` and optionally ``density_g_cm3``
(default 1.13, thesis 4.2), ``force_max_lbf`` and ``velocity_max_mps``;
``trials/<trial>.csv`` has ``t_s, x_m, y_m, z_m, rpm, force_n``.

Every problem is an :class:`~robosand.errors.InputError` of one line naming the
file, the row (the header is row 1, as a spreadsheet shows it) and the column.
A trial file that the manifest does not list is not an error: it is reported
with :func:`warnings.warn` (category :class:`UnlistedTrialWarning`).

Trial logs are parsed by numpy's C CSV reader (``numpy.loadtxt``, which since numpy
1.23 is a compiled parser: measured 2.4 ms for a 6000-row trial, faster than
``numpy.fromstring`` with structural checks, 7 ms, and ``numpy.genfromtxt``, 10 ms);
only when it fails, or skips a blank line, does a row-by-row parser run, to name
the exact row and column at fault.
"""

from __future__ import annotations

import csv
import io
import re
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..config import LBF
from ..errors import InputError
from ..io import parse_cell, read_input_text

__all__ = ["Trial", "TrialSet", "load_trials", "read_numeric_csv", "UnlistedTrialWarning",
           "TRIAL_COLUMNS", "MANIFEST_REQUIRED", "MANIFEST_OPTIONAL", "DEFAULT_DENSITY"]

TRIAL_COLUMNS = ("t_s", "x_m", "y_m", "z_m", "rpm", "force_n")
MANIFEST_REQUIRED = ("trial", "panel", "role", "mass_before_g", "mass_after_g")
MANIFEST_OPTIONAL = ("density_g_cm3", "force_max_lbf", "velocity_max_mps")
DEFAULT_DENSITY = 1130.0  # kg/m^3: Bondo, 1.13 g/cm^3 (thesis 4.2)
ROLES = ("train", "validate")
_SAFE_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.\- ]*$")  # a file name in the folder, no path


class UnlistedTrialWarning(UserWarning):
    """A trial file in the folder that the manifest does not list (it is ignored)."""


@dataclass
class Trial:
    """One sanding trial: the manifest's row and the logged samples (SI units)."""

    name: str
    panel: str
    role: str
    mass_before: float            # kg
    mass_after: float             # kg
    density: float                # kg/m^3
    force_max_lbf: float | None   # as given in the manifest (group label)
    velocity_max: float | None    # m/s
    t: np.ndarray                 # (N,) s
    xyz: np.ndarray               # (N, 3) m
    rpm: np.ndarray               # (N,) rpm, as logged
    force: np.ndarray             # (N,) N
    path: Path | None = None
    row: int = 0                  # manifest row (header = 1)

    @property
    def force_max(self) -> float | None:
        """Maximum force (N)."""
        return None if self.force_max_lbf is None else self.force_max_lbf * LBF

    @property
    def mass_removed(self) -> float:
        """``dm`` (kg)."""
        return self.mass_before - self.mass_after


@dataclass
class TrialSet:
    """What :func:`load_trials` returns: the trials in manifest order and any warnings."""

    directory: Path
    trials: list[Trial]
    warnings: list[str] = field(default_factory=list)

    def __iter__(self):
        return iter(self.trials)

    def __len__(self) -> int:
        return len(self.trials)

    def role(self, role: str) -> list[Trial]:
        return [t for t in self.trials if t.role == role]


def _read_text(path: Path) -> str:
    text = read_input_text(path, encoding="utf-8-sig", expected="CSV file")
    if "\x00" in text:
        line = text[: text.index("\x00")].count("\n") + 1
        raise InputError(f"{path}: row {line}: binary data (NUL byte) in a CSV file")
    return text.replace("\r\n", "\n").replace("\r", "\n")


MAX_COLUMNS = 1000  # a manifest or trial file has a dozen; more is not a trials file


def _header(path: Path, line: str, required: tuple[str, ...], optional: tuple[str, ...] = ()) -> list[str]:
    names = [c.strip() for c in next(csv.reader([line]), [])]
    if len(names) > MAX_COLUMNS:
        raise InputError(f"{path}: row 1: {len(names)} columns; a trials file has at most {MAX_COLUMNS}")
    seen: set[str] = set()  # linear: a header of many columns is checked in one pass
    for i, nm in enumerate(names):
        if nm == "":
            raise InputError(f"{path}: row 1, column {i + 1}: empty column name")
        if nm in seen:
            raise InputError(f"{path}: row 1, column '{nm[:40]}': appears twice")
        seen.add(nm)
    missing = [c for c in required if c not in seen]
    if missing:
        extra = [c for c in names if c not in required and c not in optional][:5]
        hint = f" (found unknown column{'s' if len(extra) > 1 else ''} {', '.join(repr(e[:40]) for e in extra)})" if extra else ""
        raise InputError(f"{path}: row 1, column '{missing[0]}': missing required column{hint}")
    return names


_cell_float = parse_cell  # one CSV cell parser for every reader (robosand.io)


def _slow_numeric(path: Path, names: list[str], lines: list[str], required: tuple[str, ...]) -> np.ndarray:
    """Row-by-row parse of the ``required`` columns that names the first bad cell (other columns may be text)."""
    out = np.empty((len(lines), len(required)))
    idx = [names.index(c) for c in required]
    for i, cells in enumerate(csv.reader(lines)):
        row = i + 2
        if len(cells) != len(names):
            what = "an empty row" if not cells or cells == [""] else f"{len(cells)} cells"
            col = names[min(len(cells), len(names) - 1)] if cells else names[0]
            raise InputError(f"{path}: row {row}, column '{col}': {what}, expected {len(names)} cells")
        for j, k in enumerate(idx):
            out[i, j] = _cell_float(path, row, required[j], cells[k])
    return out


def read_numeric_csv(path: str | Path, required: tuple[str, ...] = TRIAL_COLUMNS, min_rows: int = 1) -> dict[str, np.ndarray]:
    """Read a CSV of numbers with a header into ``{column: array}`` (only the ``required`` columns).

    Fast path: numpy's C reader. Anything it rejects or skips (and extra text columns) goes to
    a row-by-row parser of the required columns that names the exact cell at fault.
    """
    path = Path(path)
    text = _read_text(path)
    body_text = text.rstrip("\n")
    if body_text.strip() == "":
        raise InputError(f"{path}: row 1, column '{required[0]}': empty file (expected a header "
                         f"{', '.join(required)})")
    head, _, body = body_text.partition("\n")
    names = _header(path, head, required)
    if body.strip("\n") == "":
        raise InputError(f"{path}: row 2, column '{required[0]}': no data rows (need at least {min_rows})")
    idx = [names.index(c) for c in required]
    sub = None
    try:
        # numpy's C reader (numpy >= 1.23). It skips blank lines and keeps any constant number of
        # columns, so the shape must be (lines, header's columns); else the slow path names the row.
        arr = np.loadtxt(io.StringIO(body), delimiter=",", dtype=float, ndmin=2, comments=None, encoding=None)
        if arr.shape == (body.count("\n") + 1, len(names)):
            sub = arr[:, idx]
    except (ValueError, IndexError):
        sub = None
    if sub is None:
        sub = _slow_numeric(path, names, body.split("\n"), required)
    if sub.shape[0] < min_rows:
        raise InputError(f"{path}: row {sub.shape[0] + 2}, column '{required[0]}': only {sub.shape[0]} data rows, "
                         f"need at least {min_rows}")
    bad = ~np.isfinite(sub)
    if bad.any():
        i, j = np.argwhere(bad)[0]
        raise InputError(f"{path}: row {i + 2}, column '{required[j]}': {sub[i, j]!r} is not a finite number")
    return {c: np.ascontiguousarray(sub[:, k]) for k, c in enumerate(required)}


def _read_manifest(path: Path) -> list[dict]:
    text = _read_text(path)
    lines = text.rstrip("\n").split("\n")
    if text.strip() == "":
        raise InputError(f"{path}: row 1, column 'trial': empty file (expected a header "
                         f"{', '.join(MANIFEST_REQUIRED)})")
    names = _header(path, lines[0], MANIFEST_REQUIRED, MANIFEST_OPTIONAL)
    rows = []
    seen: dict[str, int] = {}
    for i, cells in enumerate(csv.reader(lines[1:])):
        row = i + 2
        if not cells or all(c.strip() == "" for c in cells):
            raise InputError(f"{path}: row {row}, column 'trial': empty row")
        if len(cells) != len(names):
            col = names[min(len(cells), len(names) - 1)]
            raise InputError(f"{path}: row {row}, column '{col}': {len(cells)} cells, expected {len(names)}")
        r = {n: c.strip() for n, c in zip(names, cells)}
        name = r["trial"]
        if not _SAFE_NAME.match(name):
            raise InputError(f"{path}: row {row}, column 'trial': {name[:40]!r} is not a trial name "
                             "(letters, digits, '_', '-', '.', spaces)")
        if name.lower() == "manifest":
            raise InputError(f"{path}: row {row}, column 'trial': 'manifest' is reserved")
        if name in seen:
            raise InputError(f"{path}: row {row}, column 'trial': {name!r} already listed in row {seen[name]}")
        seen[name] = row
        if r["panel"] == "":
            raise InputError(f"{path}: row {row}, column 'panel': empty cell")
        role = r["role"].lower()
        if role not in ROLES:
            raise InputError(f"{path}: row {row}, column 'role': {r['role'][:40]!r} is not train or validate")
        mb = _cell_float(path, row, "mass_before_g", r["mass_before_g"])
        ma = _cell_float(path, row, "mass_after_g", r["mass_after_g"])
        if mb <= 0:
            raise InputError(f"{path}: row {row}, column 'mass_before_g': {mb:g} g must be positive")
        if ma < 0:
            raise InputError(f"{path}: row {row}, column 'mass_after_g': {ma:g} g is negative")
        if ma > mb:
            raise InputError(f"{path}: row {row}, column 'mass_after_g': {ma:g} g is more than "
                             f"mass_before_g {mb:g} g (sanding removes material)")
        dens = DEFAULT_DENSITY
        if r.get("density_g_cm3", "") != "":
            d = _cell_float(path, row, "density_g_cm3", r["density_g_cm3"])
            if d <= 0:
                raise InputError(f"{path}: row {row}, column 'density_g_cm3': {d:g} must be positive")
            dens = d * 1e3
        opt = {}
        for col in ("force_max_lbf", "velocity_max_mps"):
            opt[col] = None
            if r.get(col, "") != "":
                x = _cell_float(path, row, col, r[col])
                if x <= 0:
                    raise InputError(f"{path}: row {row}, column '{col}': {x:g} must be positive")
                opt[col] = x
        rows.append(dict(name=name, panel=r["panel"], role=role, mass_before=mb * 1e-3, mass_after=ma * 1e-3,
                         density=dens, force_max_lbf=opt["force_max_lbf"], velocity_max=opt["velocity_max_mps"],
                         row=row))
    if not rows:
        raise InputError(f"{path}: row 2, column 'trial': no trials listed")
    return rows


def load_trials(directory: str | Path) -> TrialSet:
    """Read and validate a trials folder: ``manifest.csv`` and one ``<trial>.csv`` per listed trial.

    Parameters
    ----------
    directory : str or Path

    Returns
    -------
    TrialSet
        The trials in manifest order (roles, masses in kg, density in kg/m^3, logs as arrays).

    Raises
    ------
    InputError
        One line naming the file, row and column of the first problem: a missing or
        misspelt column, a non-numeric, empty or non-finite cell, an empty file, a
        listed trial without a file, time not increasing, ``mass_after > mass_before``,
        a density that is not positive, fewer than 2 training trials.
    """
    d = Path(directory)
    if not d.exists():
        raise InputError(f"{d}: no such trials folder")
    if not d.is_dir():
        raise InputError(f"{d}: not a folder (expected a trials folder with manifest.csv)")
    manifest = d / "manifest.csv"
    if not manifest.exists():
        raise InputError(f"{manifest}: no such file (a trials folder needs a manifest)")
    rows = _read_manifest(manifest)
    n_train = sum(r["role"] == "train" for r in rows)
    if n_train < 2:
        raise InputError(f"{manifest}: row {len(rows) + 1}, column 'role': {n_train} training trial"
                         f"{'' if n_train == 1 else 's'}, need at least 2 to fit k_p and its sigma")
    trials = []
    for r in rows:
        p = d / f"{r['name']}.csv"
        if not p.is_file():
            raise InputError(f"{p}: no such file (listed in {manifest.name} row {r['row']}, column 'trial')")
        cols = read_numeric_csv(p, TRIAL_COLUMNS, min_rows=3)
        t = cols["t_s"]
        dt = np.diff(t)
        if np.any(dt <= 0):
            i = int(np.flatnonzero(dt <= 0)[0])
            raise InputError(f"{p}: row {i + 3}, column 't_s': time {t[i + 1]:g} s does not increase "
                             f"(previous row {t[i]:g} s)")
        xyz = np.column_stack([cols["x_m"], cols["y_m"], cols["z_m"]])
        trials.append(Trial(r["name"], r["panel"], r["role"], r["mass_before"], r["mass_after"], r["density"],
                            r["force_max_lbf"], r["velocity_max"], t, xyz, cols["rpm"], cols["force_n"], p, r["row"]))
    listed = {r["name"] for r in rows}
    notes = []
    for f in sorted(d.glob("*.csv")):
        if f.name != "manifest.csv" and f.stem not in listed:
            msg = f"{f}: trial file not listed in {manifest.name}; ignored"
            notes.append(msg)
            warnings.warn(msg, UnlistedTrialWarning, stacklevel=2)
    return TrialSet(d, trials, notes)
