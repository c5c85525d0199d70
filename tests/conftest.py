import os

os.environ.setdefault("MPLBACKEND", "Agg")
os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")

import pytest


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
