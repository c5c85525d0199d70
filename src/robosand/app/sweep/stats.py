"""A study's results by force law: distributions of RMS error, residual and over-sand.

A study either varies the law (a ``mode`` column, one law per row) or runs several
laws per case (``metrics.<mode>.rms_error_m`` columns); both give one group per law.
A study of one law has one group, named after the spec's fixed ``mode``.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

from ...errors import InputError

METRICS = {"rms_error_m": "RMS error", "residual_max_m": "residual (target left, max)",
           "oversand_max_m": "over-sand (max)"}


def read_results(folder: str | Path) -> list[dict]:
    """The rows of ``folder/results.parquet``."""
    p = Path(folder) / "results.parquet"
    if not p.is_file():
        raise InputError(f"{folder}: no results.parquet (run `robosand sweep SPEC.toml --out {folder}` first)")
    import pyarrow.parquet as pq

    try:
        return pq.read_table(p).to_pylist()
    except Exception as exc:  # pyarrow raises several types for a damaged file
        raise InputError(f"{p}: not a readable Parquet file ({exc})") from None


def _fixed_mode(folder: Path) -> str:
    try:
        spec = tomllib.loads((folder / "spec.toml").read_text(encoding="utf-8"))
    except (OSError, tomllib.TOMLDecodeError):
        return "all"
    m = spec.get("fixed", {}).get("mode", "all")
    return m if isinstance(m, str) else ",".join(map(str, m))


def by_mode(rows: list[dict], folder: str | Path) -> dict[str, dict[str, list[float]]]:
    """``{mode: {metric: [values over the ok cases]}}``."""
    ok = [r for r in rows if r.get("status") == "ok"]
    out: dict[str, dict[str, list[float]]] = {}
    cols = set().union(*(r.keys() for r in ok)) if ok else set()
    per_mode = sorted({c[len("metrics."):-len(".rms_error_m")] for c in cols
                       if c.startswith("metrics.") and c.endswith(".rms_error_m") and c.count(".") >= 2})
    for r in ok:
        if per_mode:
            for m in per_mode:
                for k in METRICS:
                    v = r.get(f"metrics.{m}.{k}")
                    if v is not None:
                        out.setdefault(m, {}).setdefault(k, []).append(float(v))
        elif "metrics.rms_error_m" in r:
            m = str(r.get("mode", _fixed_mode(Path(folder))))
            for k in METRICS:
                v = r.get(f"metrics.{k}")
                if v is not None:
                    out.setdefault(m, {}).setdefault(k, []).append(float(v))
    if not out:
        raise InputError(f"{folder}: results.parquet has no finished case with metrics.rms_error_m "
                         "(a study of `simulate target`)")
    return out


def summarize(groups: dict[str, dict[str, list[float]]], threshold: float) -> dict:
    """Per mode: count, mean, median, 95th percentile of each metric and P(over-sand > threshold)."""
    import numpy as np

    out = {}
    for m, d in groups.items():
        s: dict = {"cases": len(d.get("rms_error_m", []))}
        for k, vals in d.items():
            a = np.asarray(vals)
            s[k] = {"mean": float(a.mean()), "median": float(np.median(a)), "p95": float(np.quantile(a, 0.95)),
                    "max": float(a.max())}
        over = np.asarray(d.get("oversand_max_m", []))
        s["p_oversand_above_threshold"] = float(np.mean(over > threshold)) if over.size else float("nan")
        out[m] = s
    return out
