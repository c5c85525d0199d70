"""Run a study: its cases as ``dask.distributed`` tasks (or serially), resumable, one row per case.

The study's folder holds ``spec.toml`` (the spec it runs), ``cases/NNNNNN.json``
(one finished case each, written as it comes back, so a stopped study loses
nothing and a re-run skips what is done), ``results.parquet`` (every finished case,
sorted by number) and with ``save_maps`` ``maps.zarr`` (one group per case).
"""

from __future__ import annotations

import json
import logging
import math
import os
import time
import uuid
from pathlib import Path
from typing import Callable

from ...errors import InputError
from .case import Task, clean, make_tasks, run_case
from .spec import Spec

CONNECT_TIMEOUT_S = 5  # a scheduler that does not answer within this is a device that does not answer (exit 1)
RETRIES = 2  # a case whose worker dies is run again elsewhere; this many more times on an error inside Dask


def _case_file(out: Path, n: int) -> Path:
    return out / "cases" / f"{n:06d}.json"


def prepare(spec: Spec, out: Path) -> None:
    """Check that ``out`` is this study's folder (or new); nothing is written when it is not."""
    if out.exists() and not out.is_dir():
        raise InputError(f"--out: {out} exists and is not a folder")
    old = out / "spec.toml"
    if old.exists() and old.read_text(encoding="utf-8") != spec.text:
        raise InputError(f"--out: {out} holds another study (its spec.toml differs from {spec.source}); "
                         "use another folder")
    if out.exists() and not old.exists() and any(out.iterdir()):
        raise InputError(f"--out: {out} is not empty and holds no study")


def finished(out: Path) -> dict[int, dict]:
    """The rows already recorded in ``out`` (by case number)."""
    rows = {}
    d = out / "cases"
    if d.is_dir():
        for f in sorted(d.glob("*.json")):
            try:
                row = json.loads(f.read_text(encoding="utf-8"))
            except (OSError, json.JSONDecodeError):
                continue  # a torn file from a crash: the case runs again
            rows[int(row["case"])] = row
    return rows


def _record(out: Path, row: dict, maps_store) -> None:
    from ...io import atomic_write_text

    maps = row.pop("_maps", None)
    if maps is not None and maps_store is not None:
        write_maps(maps_store, row["case"], maps)
    atomic_write_text(_case_file(out, row["case"]), json.dumps(clean(row), allow_nan=False) + "\n")


def open_maps(out: Path):
    import zarr

    return zarr.open_group(str(out / "maps.zarr"), mode="a")


def write_maps(store, number: int, maps: dict) -> None:
    g = store.require_group(f"case_{number:06d}")
    for name, arr in maps.items():
        g.create_array(name, data=arr, overwrite=True)


def write_results(out: Path, rows: list[dict]) -> Path:
    """``results.parquet``: the rows sorted by case number (columns: the union of the rows' keys)."""
    import io

    import pyarrow as pa
    import pyarrow.parquet as pq

    from ...io import atomic_write_bytes

    rows = sorted(rows, key=lambda r: r["case"])
    names: list[str] = []
    for r in rows:
        names += [k for k in r if k not in names]
    head = ["case"] + [k for k in names if k not in ("case", "status", "error", "elapsed_s")]
    order = head + ["status", "error", "elapsed_s"]
    table = pa.Table.from_pylist([{k: r.get(k) for k in order} for r in rows]) if rows else pa.table({})
    buf = io.BytesIO()
    pq.write_table(table, buf)
    return atomic_write_bytes(out / "results.parquet", buf.getvalue())


def _client(scheduler: str, workers: int | None):
    from ...devices import DeviceError

    from dask.distributed import Client, LocalCluster

    if scheduler == "local":
        n = workers or os.cpu_count() or 1
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None,
                               silence_logs=logging.ERROR)
        return Client(cluster), cluster
    try:
        client = Client(scheduler, timeout=f"{CONNECT_TIMEOUT_S}s")
    except (OSError, TimeoutError) as exc:
        raise DeviceError(f"--scheduler: no Dask scheduler answers at {scheduler} ({exc})") from None
    if workers:
        try:
            client.wait_for_workers(workers, timeout=60)
        except TimeoutError:
            client.close()
            raise DeviceError(f"--workers: fewer than {workers} workers joined {scheduler} within 60 s") from None
    return client, None


def run_study(spec: Spec, out: str | Path, *, runner: Callable[[list[str]], int], scheduler: str = "local",
              workers: int | None = None, save_maps: bool = False,
              progress: Callable[[int, int], None] | None = None) -> dict:
    """Run every case of ``spec`` not yet finished in ``out``; return the summary.

    ``runner`` runs one command line in-process and returns its exit status (``robosand.cli.main``).

    ``scheduler``: "local" (an embedded LocalCluster of ``workers`` processes, one per
    core by default), "serial" (in this process, no Dask) or a scheduler address
    (``tcp://HOST:PORT``).
    """
    from ...io import atomic_write_text

    out = Path(out)
    prepare(spec, out)
    if workers is not None and workers < 1:
        raise InputError(f"--workers: expected at least 1, got {workers}")
    cases = spec.cases()
    tasks = make_tasks(spec, cases, runner, save_maps)
    t0 = time.perf_counter()
    (out / "cases").mkdir(parents=True, exist_ok=True)
    if not (out / "spec.toml").exists():
        atomic_write_text(out / "spec.toml", spec.text)
    done = finished(out)
    todo: list[Task] = [t for t in tasks if t.number not in done]
    maps_store = open_maps(out) if save_maps and spec.maps else None
    total, count = len(tasks), len(tasks) - len(todo)
    if progress:
        progress(count, total)
    n_workers = 1
    if scheduler == "serial":
        for t in todo:
            row = run_case(t)
            _record(out, row, maps_store)
            count += 1
            if progress:
                progress(count, total)
    elif todo:
        from dask.distributed import as_completed

        client, cluster = _client(scheduler, workers)
        try:
            n_workers = len(client.scheduler_info()["workers"])
            tag = uuid.uuid4().hex[:8]
            futures = client.map(run_case, todo, key=[f"robosand-case-{t.number}-{tag}" for t in todo],
                                 pure=False, retries=RETRIES)
            by_key = {f.key: t for f, t in zip(futures, todo)}
            for fut in as_completed(futures):
                try:
                    row = fut.result()
                except Exception as exc:  # Dask gave up on it (e.g. it killed every worker it ran on)
                    t = by_key[fut.key]
                    row = {"case": t.number, **t.inputs, "status": "error",
                           "error": f"{type(exc).__name__}: {exc}".splitlines()[0], "elapsed_s": math.nan}
                _record(out, row, maps_store)
                count += 1
                if progress:
                    progress(count, total)
                fut.release()
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
    else:
        n_workers = workers or (os.cpu_count() if scheduler == "local" else 0) or 0
    rows = list(finished(out).values())
    write_results(out, rows)
    failed = sum(1 for r in rows if r.get("status") != "ok")
    return {"cases": len(rows), "failed": failed, "elapsed_s": time.perf_counter() - t0,
            "scheduler": scheduler, "workers": n_workers, "out": str(out)}
