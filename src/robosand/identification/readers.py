"""Readers for the identification files (the formats of docs/control.md), checked row by row.

Every problem is an :class:`~robosand.errors.InputError` of one line naming the file, the
row (the header is row 1) and the column, so the CLI can exit with status 2.

* sweep (5.1): ``t_s, d_m, force_n``
* force/rpm log (5.2): ``t_s, force_n, rpm``
* normalization data (6.3): ``force_n, angle_x_rad, angle_y_rad``
* plant JSON: ``{"continuous": {"num": [...], "den": [...]}, "discrete": {...}}``
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..io import parse_cell, read_input_text

SWEEP_COLUMNS = ("t_s", "d_m", "force_n")
RPM_LOG_COLUMNS = ("t_s", "force_n", "rpm")
NORMALIZATION_COLUMNS = ("force_n", "angle_x_rad", "angle_y_rad")


def read_columns(path: str | Path, columns: tuple[str, ...], *, min_rows: int = 1,
                 increasing: str | None = None) -> dict[str, np.ndarray]:
    """Read the named numeric columns of a CSV file (other columns are ignored).

    Parameters
    ----------
    path : path
        The CSV file, with a header row.
    columns : tuple of str
        Required columns.
    min_rows : int
        Fewest data rows accepted.
    increasing : str, optional
        A column (time) that must increase strictly from row to row.
    """
    p = Path(path)
    text = read_input_text(p, encoding="utf-8-sig", expected="CSV file")
    lines = text.splitlines()
    try:
        rows = list(csv.reader(lines))
    except csv.Error as exc:
        raise InputError(f"{p}: not a CSV file ({exc})") from None
    if not rows or not any(c.strip() for c in rows[0]):
        raise InputError(f"{p}: row 1: empty file, expected a header with columns {', '.join(columns)}")
    header = [c.strip() for c in rows[0]]
    idx = {}
    for c in columns:
        if c not in header:
            raise InputError(f"{p}: row 1, column '{c}': missing (header has {', '.join(h for h in header if h) or 'nothing'})")
        idx[c] = header.index(c)
    data = {c: [] for c in columns}
    prev = None
    n = 0
    for r, row in enumerate(rows[1:], start=2):
        if not row or all(not f.strip() for f in row):
            continue  # blank line
        for c in columns:
            j = idx[c]
            if j >= len(row) or not row[j].strip():
                raise InputError(f"{p}: row {r}, column '{c}': missing value")
            data[c].append(parse_cell(p, r, c, row[j]))
        if increasing is not None:
            t = data[increasing][-1]
            if prev is not None and not t > prev:
                raise InputError(f"{p}: row {r}, column '{increasing}': does not increase ({t!r} after {prev!r})")
            prev = t
        n += 1
    if n < min_rows:
        raise InputError(f"{p}: row {len(rows) + 1}: {n} data rows, need at least {min_rows}")
    return {c: np.asarray(v, dtype=float) for c, v in data.items()}


def _check_not_constant(p, cols: dict, name: str) -> None:
    x = cols[name]
    if np.ptp(x) == 0.0:
        raise InputError(f"{p}: row 2, column '{name}': constant over the whole file, nothing to identify")


def _check_uniform(p, t: np.ndarray) -> float:
    dt = np.diff(t)
    med = float(np.median(dt))
    bad = np.flatnonzero(np.abs(dt - med) > 0.05 * med)
    if bad.size:
        r = int(bad[0]) + 3
        raise InputError(f"{p}: row {r}, column 't_s': uneven sampling (step {dt[bad[0]]:.6g} s, "
                         f"typical {med:.6g} s); identification needs a fixed rate")
    return med


def read_sweep(path) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """(t, d, force, dt) of a frequency sweep (thesis 5.1)."""
    cols = read_columns(path, SWEEP_COLUMNS, min_rows=50, increasing="t_s")
    _check_not_constant(path, cols, "d_m")
    _check_not_constant(path, cols, "force_n")
    dt = _check_uniform(path, cols["t_s"])
    return cols["t_s"], cols["d_m"], cols["force_n"], dt


def read_rpm_log(path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(t, force, rpm) of a force/rpm log (thesis 5.2)."""
    cols = read_columns(path, RPM_LOG_COLUMNS, min_rows=10, increasing="t_s")
    _check_not_constant(path, cols, "force_n")
    neg = np.flatnonzero(cols["rpm"] < 0)
    if neg.size:
        raise InputError(f"{path}: row {int(neg[0]) + 2}, column 'rpm': negative orbit speed {cols['rpm'][neg[0]]!r}")
    return cols["t_s"], cols["force_n"], cols["rpm"]


def read_normalization(path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(force, angle_x, angle_y) of manual normalization data (thesis 6.3)."""
    cols = read_columns(path, NORMALIZATION_COLUMNS, min_rows=3)
    _check_not_constant(path, cols, "force_n")
    return cols["force_n"], cols["angle_x_rad"], cols["angle_y_rad"]


def _poly(p, obj, key: str) -> list[float]:
    if not isinstance(obj, list) or not obj:
        raise InputError(f"{p}: key '{key}': expected a non-empty list of numbers")
    out = []
    for i, v in enumerate(obj):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise InputError(f"{p}: key '{key}[{i}]': expected a finite number, got {v!r}"[:200])
        out.append(float(v))
    return out


def read_plant_json(path) -> dict:
    """A plant file: ``{"continuous": {"num", "den"}, ...}``; returns it with the polynomials checked."""
    p = Path(path)
    text = read_input_text(p, expected="plant JSON file")
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(f"{p}: row {exc.lineno}, column {exc.colno}: not valid JSON ({exc.msg})") from None
    if not isinstance(data, dict) or not isinstance(data.get("continuous"), dict):
        raise InputError(f"{p}: key 'continuous': missing; expected {{\"continuous\": {{\"num\": [...], \"den\": [...]}}}}")
    c = data["continuous"]
    num = _poly(p, c.get("num"), "continuous.num")
    den = _poly(p, c.get("den"), "continuous.den")
    if den[0] == 0.0:
        raise InputError(f"{p}: key 'continuous.den[0]': the leading coefficient must not be zero")
    if len(np.trim_zeros(np.array(num), "f")) > len(den):
        raise InputError(f"{p}: key 'continuous.num': improper plant (numerator of higher degree than denominator)")
    if not any(num):
        raise InputError(f"{p}: key 'continuous.num': all zero, the plant has no gain")
    if den[-1] == 0.0 or num[-1] == 0.0:
        raise InputError(f"{p}: key 'continuous': the plant has no finite, non-zero DC gain (K_ff = 1/dcgain, Eq. 6.1)")
    out = dict(data)
    out["continuous"] = {"num": num, "den": den}
    return out
