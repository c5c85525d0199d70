"""Every numeric option of every command, driven with hostile values: a one-line error naming the
option, exit status 2, no traceback, no hang (a per-case alarm)."""

import math
import signal

import click
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from robosand.cli import cli, main
from robosand.cli.common import FiniteRange, Quantity

NUMERIC = (Quantity, FiniteRange, click.types.FloatParamType, click.types.IntParamType)


def _commands(group, path=()):
    ctx = click.Context(group)
    for name in group.list_commands(ctx):
        cmd = group.get_command(ctx, name)
        if cmd is None:
            continue
        if isinstance(cmd, click.Group):
            yield from _commands(cmd, path + (name,))
        else:
            yield path + (name,), cmd


def _cases():
    out = []
    for path, cmd in _commands(cli):
        for p in cmd.params:
            if isinstance(p, click.Option) and not p.is_flag and isinstance(p.type, NUMERIC) and not p.hidden:
                out.append((path, p.opts[-1] if p.opts[-1].startswith("--") else p.opts[0], p.nargs, p.type))
    return out


CASES = _cases()
HOSTILE = ["nan", "inf", "-inf", "1e400", "NaN", "1e308h", "1e308 kHz", "--", "0x10", "1e-400e"]


class _Hang(Exception):
    pass


def _alarm(signum, frame):
    raise _Hang()


def _run(run_cli, path, opt, nargs, value):
    old = signal.signal(signal.SIGALRM, _alarm)
    signal.setitimer(signal.ITIMER_REAL, 10.0)
    try:
        return run_cli(*path, opt, *([value] * max(nargs, 1)))
    except _Hang:
        pytest.fail(f"{' '.join(path)} {opt} {value!r}: no answer in 10 s")
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0.0)
        signal.signal(signal.SIGALRM, old)


def test_the_cli_has_numeric_options_everywhere():
    # the enumeration really reaches the commands (a broken enumeration would test nothing)
    cmds = {c[0] for c in CASES}
    assert len(CASES) >= 60 and len(cmds) >= 15
    assert (("teleop",), "--rate") in {(c[0], c[1]) for c in CASES}


@pytest.mark.parametrize("path, opt, nargs, typ", CASES, ids=[f"{' '.join(c[0])} {c[1]}" for c in CASES])
def test_hostile_values_are_one_line_errors(run_cli, path, opt, nargs, typ):
    for value in HOSTILE:
        code, out, err = _run(run_cli, path, opt, nargs, value)
        assert code == 2, (path, opt, value, code, err)
        lines = err.strip().splitlines()
        assert len(lines) == 1 and "Traceback" not in err, (path, opt, value, err)
        assert opt in err or "--" in value, (path, opt, value, err)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(case=st.sampled_from(CASES),
       x=st.one_of(st.sampled_from([math.nan, math.inf, -math.inf]), st.floats(min_value=1e300, max_value=1e308),
                   st.floats(min_value=-1e308, max_value=-1e300)),
       unit=st.sampled_from(["", "h", "kN", "km" , "kHz", "g/cm^3", "rpm", "m/s"]))
def test_hostile_numbers_with_units(run_cli, case, x, unit):
    # non-finite or beyond any plausible range in every unit: refused, one line, never a traceback
    path, opt, nargs, typ = case
    code, out, err = _run(run_cli, path, opt, nargs, f"{x!r}{unit}")
    assert code == 2 and len(err.strip().splitlines()) == 1 and "Traceback" not in err, (path, opt, x, unit, err)


@pytest.mark.parametrize("case", CASES, ids=lambda c: " ".join((*c[0], c[1])))
def test_every_numeric_option_refuses_1e300(run_cli, case):
    # every option, not a random sample of them: 1e300 (no unit) is beyond any plausible range
    path, opt, nargs, typ = case
    code, out, err = _run(run_cli, path, opt, nargs, "1e300")
    assert code == 2 and len(err.strip().splitlines()) == 1 and "Traceback" not in err, (path, opt, err)


# ---- inputs checked before they are read; outputs never replaced by surprise ------------------------


def test_fifos_devices_and_deep_toml_are_refused_before_reading(run_cli, tmp_path):
    import os

    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    deep = tmp_path / "deep.toml"
    deep.write_text("a = " + "[" * 5000 + "]" * 5000 + "\n")
    for args, needle in [(("analyze", fifo), "is a FIFO"), (("scan", "process", fifo, "--out", tmp_path / "o.ply"),
                                                             "is a FIFO"),
                         (("scan", "process", "/dev/zero", "--out", tmp_path / "o.ply"), "is a device"),
                         (("config", "show", "--config", fifo), "is a FIFO"),
                         (("config", "show", "--config", deep), "nest too deep")]:
        code, out, err = run_cli(*args)
        assert code == 2 and needle in err and len(err.strip().splitlines()) == 1, (args, err)


def test_os_errors_are_one_line(run_cli, tmp_path):
    f = tmp_path / "afile"
    f.write_text("x")
    for args in [("twin", "sweep", tmp_path / ("a" * 300 + ".csv"), "--duration", "1s"),
                 ("twin", "sweep", f / "s.csv", "--duration", "1s"),
                 ("simulate", "stroke", "--out", f / "figs")]:
        code, out, err = run_cli(*args)
        assert code == 2 and len(err.strip().splitlines()) == 1 and "Traceback" not in err, (args, err)


def test_existing_outputs_need_overwrite(run_cli, tmp_path):
    out = tmp_path / "s.csv"
    assert run_cli("twin", "sweep", out, "--duration", "2s")[0] == 0
    first = out.read_bytes()
    code, _, err = run_cli("twin", "sweep", out, "--duration", "3s", "--seed", "1")
    assert code == 2 and "--overwrite" in err and out.read_bytes() == first
    assert run_cli("twin", "sweep", out, "--duration", "3s", "--seed", "1", "--overwrite")[0] == 0
    assert len(out.read_bytes().splitlines()) > len(first.splitlines())  # 3 s of samples replaced 2 s
    trials = tmp_path / "trials"
    trials.mkdir()
    (trials / "notes.txt").write_text("mine")
    code, _, err = run_cli("twin", "trials", trials, "--duration", "1s")
    assert code == 2 and "already holds files" in err and sorted(p.name for p in trials.iterdir()) == ["notes.txt"]


def test_json_never_holds_nan():
    import json

    from robosand.io import dumps

    text = dumps({"a": float("nan"), "b": [1.0, float("inf")], "c": {"d": -float("inf")}})
    assert json.loads(text) == {"a": None, "b": [1.0, None], "c": {"d": None}}
    assert "NaN" not in text and "Infinity" not in text


def test_stroke_figures_of_another_amplitude_get_their_own_names(run_cli, tmp_path):
    figs = tmp_path / "figs"
    assert run_cli("simulate", "stroke", "--ideal", "--grid", "4mm", "--out", figs)[0] == 0
    first = (figs / "fig_7_3.png").read_bytes()
    code, _, err = run_cli("simulate", "stroke", "--ideal", "--grid", "4mm", "--amplitude", "80mm", "--out", figs)
    assert code == 2 and "--overwrite" in err  # the folder holds the first run's figures
    code, _, err = run_cli("simulate", "stroke", "--ideal", "--grid", "4mm", "--amplitude", "80mm", "--out", figs,
                           "--overwrite")
    assert code == 0, err
    assert (figs / "fig_7_3.png").read_bytes() == first  # the thesis stroke's figure is kept
    assert (figs / "fig_7_3_amplitude_80mm.png").stat().st_size > 1000
    assert (figs / "fig_7_4.png").exists() and (figs / "fig_7_1.png").exists()  # 7.4: the small stroke
