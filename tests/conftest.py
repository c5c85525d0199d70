import os

os.environ.setdefault("MPLBACKEND", "Agg")
os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")

import contextlib
import fcntl
import hashlib
import io
import json
import shutil
from pathlib import Path

import pytest


# The test files that take longest (seconds of a 2-core CI run, longest first). `pytest -n 2 --dist loadfile` hands
# whole files to the workers in the collection's order, each worker taking the next when it is free; left to itself
# pytest-xdist orders the files by their number of tests, which put several of these (test_bumps' 7 tests, the fault
# matrix's 6, test_demo's one) last, and one worker ran them while the other had finished (the parallel part 1455 s on
# a loaded machine against 1348 s with the longest first; a simulation of the scheduler on the measured durations).
# Longest first, the rest by their number of tests as before.
SLOW_FILES = ["test_readme_commands.py", "test_contact_target.py", "test_bumps.py", "test_mapaware_tick.py", "test_fault_matrix.py",
              "test_target.py", "test_demo.py", "test_teleop.py", "test_progress.py", "test_sweep.py",
              "test_twin_tilt.py", "test_sweep_study.py", "test_runlog.py", "test_analyze.py", "test_commission.py"]


def pytest_configure(config):
    if hasattr(config.option, "loadscopereorder"):  # pytest-xdist: keep the order below
        config.option.loadscopereorder = False


def pytest_collection_modifyitems(config, items):
    rank = {name: i for i, name in enumerate(SLOW_FILES)}
    per_file: dict[str, int] = {}
    for it in items:
        per_file[it.nodeid.split("::")[0]] = per_file.get(it.nodeid.split("::")[0], 0) + 1

    def key(it):
        f = it.nodeid.split("::")[0]
        return rank.get(Path(f).name, len(SLOW_FILES)), -per_file[f]

    items.sort(key=key)  # stable: each file's tests keep their order


@pytest.fixture
def cfg():
    from robosand.config import Config

    return Config()


@pytest.fixture
def run_cli(capsys):
    """Run the robosand CLI in-process; returns (exit status, stdout, stderr)."""
    from robosand.cli import main

    def run(*args):
        code = main([str(a) for a in args])
        out, err = capsys.readouterr()
        return code, out, err

    return run


def _shared_root(tmp_path_factory) -> Path:
    """The folder every worker of this test session sees: the session's base temp dir (with pytest-xdist, each
    worker's base temp dir is a folder of it)."""
    base = tmp_path_factory.getbasetemp()
    return base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base


@contextlib.contextmanager
def _locked(path: Path):
    with open(path, "w") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


@pytest.fixture(scope="session")
def commissioned_twin(tmp_path_factory):
    """``get(toml, seed)``: a folder holding ``robosand commission --backend twin [--config twin.toml] --out cell/
    --seed SEED --json`` run once for this session, as a user runs it: ``twin.toml`` (the configuration, when
    ``toml`` is given), ``cell/`` (the profile and its report) and ``commission.json`` (its stdout). Commissioning is
    deterministic in its configuration and seed, so every test file and every xdist worker that asks for the same
    pair reads the same folder (computed by the first under a file lock; the others wait for it). Read only: a test
    that changes a profile copies it first."""
    root = _shared_root(tmp_path_factory) / "commissioned"
    root.mkdir(exist_ok=True)

    def get(toml: str | None = None, seed: int = 0) -> Path:
        key = hashlib.sha256(json.dumps([toml, int(seed)]).encode()).hexdigest()[:16]
        d = root / key
        with _locked(root / f"{key}.lock"):
            if (d / "commission.json").exists():
                return d
            if d.exists():  # a run that died half way
                shutil.rmtree(d)
            d.mkdir()
            from robosand.cli import main

            args = ["commission", "--backend", "twin", "--out", str(d / "cell"), "--seed", str(int(seed)), "--json"]
            if toml is not None:
                (d / "twin.toml").write_text(toml)
                args[3:3] = ["--config", str(d / "twin.toml")]
            out, err = io.StringIO(), io.StringIO()
            with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
                code = main(args)
            assert code == 0, err.getvalue()
            (d / "commission.tmp").write_text(out.getvalue())
            (d / "commission.tmp").rename(d / "commission.json")  # last: the folder is complete
            return d

    return get


@pytest.fixture(scope="session")
def quick_demo(tmp_path_factory):
    """``robosand demo --out demo/ --quick --json`` run once for this session (its folder and its JSON), as
    tests/test_demo.py runs it, shared with tests/test_sweep_study.py (the demo's study section): deterministic in
    its options, computed by the first worker that asks under a file lock. Read only."""
    root = _shared_root(tmp_path_factory) / "quick-demo"
    root.mkdir(exist_ok=True)
    with _locked(root.parent / "quick-demo.lock"):
        if (root / "demo.json").exists():
            return root / "demo", json.loads((root / "demo.json").read_text())
        if (root / "demo").exists():  # a run that died half way
            shutil.rmtree(root / "demo")
        from robosand.cli import main

        out, err = io.StringIO(), io.StringIO()
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            code = main(["demo", "--out", str(root / "demo"), "--quick", "--json"])
        assert code == 0, err.getvalue()
        (root / "demo.tmp").write_text(out.getvalue())
        (root / "demo.tmp").rename(root / "demo.json")
        return root / "demo", json.loads(out.getvalue())
