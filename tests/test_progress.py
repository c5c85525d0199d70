"""Progress bars and teleop's live panel, on a real terminal: the CLI runs as a subprocess on a
pseudo-terminal (``os.openpty``), as a person at a terminal would run it."""

import json
import math
import os
import re
import select
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from robosand.config import Config, load_config

ANSI = re.compile(r"\x1b\[[0-9;?]*[A-Za-z]|\x1b[()][0-9A-Za-z]")


def run_cli(args, tmp_path, *, stdout="pty", stderr="pty", timeout=120):
    """Run ``robosand ARGS`` with stdout and stderr on a pseudo-terminal or a pipe; returns
    ``(status, what the terminal showed, stdout if piped, stderr if piped)``, escapes stripped."""
    master, slave = os.openpty()
    env = dict(os.environ, COLUMNS="110", LINES="50", TERM="xterm-256color")
    env.pop("NO_COLOR", None)
    p = subprocess.Popen([sys.executable, "-c", "import sys; from robosand.cli import main; sys.exit(main())", *args],
                         stdin=slave, stdout=slave if stdout == "pty" else subprocess.PIPE,
                         stderr=slave if stderr == "pty" else subprocess.PIPE, cwd=tmp_path, env=env)
    os.close(slave)
    seen = bytearray()
    end = time.monotonic() + timeout
    try:
        while time.monotonic() < end:
            ready, _, _ = select.select([master], [], [], 0.2)
            if ready:
                try:
                    chunk = os.read(master, 65536)
                except OSError:  # the child closed its end
                    chunk = b""
                if not chunk:
                    break
                seen += chunk
            elif p.poll() is not None:
                break
        else:
            p.kill()
            raise AssertionError(f"robosand {' '.join(args)}: still running after {timeout} s")
        out = p.stdout.read().decode() if p.stdout else ""
        err = p.stderr.read().decode() if p.stderr else ""
        p.wait(timeout=30)
    finally:
        os.close(master)
    return p.returncode, ANSI.sub("", seen.decode(errors="replace")), out, err


def _number(pattern, text):
    m = re.search(pattern, text)
    assert m, f"{pattern!r} not in:\n{text[-3000:]}"
    return m.group(1)


BAR = "\u2501"  # the bar's heavy horizontal line


def test_the_bar_shows_on_a_terminal_and_never_with_json_or_a_pipe(tmp_path):
    args = ["simulate", "stroke", "--periods", "0.5"]  # the closed force loop at 1 kHz: a few seconds
    rc, tty, _, _ = run_cli(args, tmp_path)
    assert rc == 0
    assert "simulate stroke: constant-mrr" in tty and BAR in tty  # the bar, its stage named
    depth = float(_number(r"interior mean depth\s+([\d.]+) um", tty))
    # --json on a terminal: the JSON alone, no bar; the same run gives the same number
    rc, tty_json, _, _ = run_cli([*args, "--json"], tmp_path)
    assert rc == 0 and "simulate stroke:" not in tty_json and BAR not in tty_json
    d = json.loads(tty_json)
    assert d["metrics"]["mean_depth_m"] * 1e6 == pytest.approx(depth, rel=5e-4)  # printed to 4 digits
    # stdout piped (the result goes to a file or a program): nothing of the bar on the terminal
    rc, tty_pipe, out, _ = run_cli(args, tmp_path, stdout="pipe")
    assert rc == 0 and "simulate stroke:" not in tty_pipe and BAR not in tty_pipe
    assert float(_number(r"interior mean depth\s+([\d.]+) um", out)) == depth
    # stderr piped (a log file): nothing of the bar in it, and none on the terminal
    rc, tty_out, _, err = run_cli(args, tmp_path, stderr="pipe")
    assert rc == 0 and "simulate stroke:" not in err + tty_out and BAR not in err + tty_out
    assert float(_number(r"interior mean depth\s+([\d.]+) um", tty_out)) == depth


def test_simulate_target_names_each_mode_a_fraction_for_the_laws_a_spinner_for_the_optimum(tmp_path):
    rc, tty, _, _ = run_cli(["simulate", "target", "--scenario", "stroke", "--periods", "1", "--grid", "4mm",
                             "--mode", "map-aware", "--mode", "optimum"], tmp_path)
    assert rc == 0
    frames = tty.replace("\r\n", "\n").replace("\r", "\n").split("\n")
    law = [int(m.group(1)) for f in frames for m in [re.search(r"simulate target: map-aware\W+(\d+)%", f)] if m]
    assert len(set(law)) >= 2, law  # the tick loop's fraction moves ...
    assert law == sorted(law) and 0 <= law[0] and law[-1] <= 100  # ... forward, within 0-100 %
    opt = [f for f in frames if "simulate target: optimum" in f]
    assert opt and not any(re.search(r"\d+%", f) for f in opt)  # a solve tells no fraction: a spinner
    # the bar left the result alone: both modes' rows, the optimum's ratio to itself 1.00
    assert re.search(r"optimum\s+rms [\d.]+ um.*x1\.00 optimum", tty)
    assert re.search(r"map-aware\s+rms [\d.]+ um.*x\d\.\d\d optimum", tty)


def test_teleop_in_real_time_shows_the_live_panel_and_its_last_removal_is_the_summarys(tmp_path):
    rc, tty, _, _ = run_cli(["teleop", "--duration", "5", "--fault", "ft-spike@4.4:0.05"], tmp_path)
    assert rc == 0
    panels = tty.split("teleop (done)")
    assert len(panels) >= 2, tty[-3000:]
    running, final = panels[0], panels[-1]
    for row in ("state", "force", "rpm", "speed", "removed", "faults", "elapsed"):
        assert re.search(rf"\b{row}\b", running), row
    assert re.search(r"elapsed\s+\d+\.\d / 5\.0 s", running)
    assert re.search(r"reference [\d.]+ N, measured -?[\d.]+ N", running)
    assert "(so far)" in running and "(so far)" not in final
    # the final panel: the run's one removal number, as the summary prints it
    panel_um = _number(r"removed\s+([\d.]+) um \(max\)", final)
    summary_um = _number(r"removed \(max\)\s+([\d.]+) um predicted", final)
    assert panel_um == summary_um
    sanding = float(_number(r"sanding\s+([\d.]+) s", final))
    # it sanded (Eq. 3.16 at 20 N-ish: about 2-4 um in under a second), unless a loaded machine's stalls
    # kept it retracted: then both say nothing was removed
    assert float(panel_um) > 0.1 if sanding > 0.2 else float(panel_um) < 1.0
    # the faults seen: the panel lists the kinds the summary says were detected (the injected spike, if
    # it found the pad sanding, and any stall a loaded machine made), no more, no fewer
    panel_faults = set(_number(r"faults\s+([^\n]*?)\s*\u2502", final).split(", "))
    detected = {m.group(1) for m in re.finditer(r"fault ([a-z-]+)\S*\s+detected", final)}
    assert panel_faults == (detected or {"none"}), (detected, panel_faults)
    assert re.search(r"fault ft-spike@4\.4:0\.05\s+\S", final)  # the injected one, with its outcome
    # the elapsed time only grows, frame to frame, up to the last (the run's end, or its stop)
    times = [float(x) for x in re.findall(r"elapsed\s+(\d+\.\d) / 5\.0 s", tty)]
    assert len(times) >= 4 and times == sorted(times) and times[-1] <= 5.0 + 1.0  # the retract past the end: 0.3 s and a margin


def test_teleop_fast_shows_a_bar_of_loop_time(tmp_path):
    rc, tty, _, _ = run_cli(["teleop", "--fast", "--duration", "2"], tmp_path)
    assert rc == 0 and "teleop (simulated time)" in tty and re.search(r"\d\.\d / 2\.0 s", tty)
    assert "(done)" not in tty  # no live panel on simulated time
    assert int(_number(r"ticks\s+(\d+) at 100 Hz", tty)) >= 200  # 2 s at 100 Hz, and the retract after


def test_a_failing_command_exits_2_with_its_one_line_through_the_bar(tmp_path):
    bad = tmp_path / "bad.ply"
    bad.write_text("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
                   "property float z\nend_header\n0 0 0\n1 1\n")
    good = tmp_path / "part.ply"
    good.write_bytes(b"not overwritten")
    rc, tty, _, _ = run_cli(["scan", "process", "bad.ply", "--out", "part.ply", "--overwrite"], tmp_path)
    assert rc == 2
    assert "scan process: reading" in tty  # the bar was up when the reader refused the file
    assert "Traceback" not in tty
    lines = [ln.strip() for ln in tty.replace("\r", "\n").split("\n") if ln.strip() and BAR not in ln]
    errors = [ln for ln in lines if ln.startswith("robosand")]
    assert len(errors) == 1 and errors[0].startswith("robosand: error: bad.ply:"), lines
    assert good.read_bytes() == b"not overwritten"


# ------------------------------------------------------------------- the snapshot and the removal so far


def _odd_cfg(tmp_path):
    from odd_twin import odd_toml

    p = tmp_path / "odd.toml"
    p.write_text(odd_toml())
    return load_config(p)


@pytest.mark.parametrize("seed, odd", [(0, False), (3, True)])
def test_the_snapshot_passes_everything_on_and_the_removal_so_far_ends_at_the_summarys(tmp_path, seed, odd):
    """The loop's snapshot keeps the last tick and hands every message to the run log unchanged; the
    panel's removal, computed from another thread while the loop runs, grows and ends at the run's
    one number, whose volume is Preston's sum over the samples (computed here from Eqs. 3.1, 3.8)."""
    from robosand.app.session import build_twin_run
    from robosand.cli.live import record_removal
    from robosand.model import mean_velocity
    from robosand.profile import knowledge
    from robosand.runtime.numbers import fault_spans, removed_depth
    from robosand.runtime.runlog import RunLogger, read_run
    from robosand.runtime.topics import Snapshot

    cfg = _odd_cfg(tmp_path) if odd else Config()
    know = knowledge(None, cfg)
    log = RunLogger(tmp_path / "run.mcap")
    snap = Snapshot(log)
    run = build_twin_run(cfg, mode="constant-mrr", logger=snap, seed=seed, know=know)
    loop = run.loop
    seen, errors, done = [], [], threading.Event()

    def watch():  # the panel's thread: the removal so far, while the loop runs
        while not done.is_set():
            try:
                r = record_removal(loop, cfg, know.k_p)
                if r is not None and r.get("available"):
                    seen.append(r["volume_m3"])
            except Exception as exc:  # noqa: BLE001 - the test reports it
                errors.append(exc)
            time.sleep(0.05)

    th = threading.Thread(target=watch)
    th.start()
    try:
        summary = loop.run(run.script.t_end + 1.0, realtime=False)
    finally:
        done.set()
        th.join()
        log.close()
    assert not errors, errors
    rec = loop.record.arrays()
    # the snapshot holds the last tick the loop published
    t, f_ref, f_meas = snap.force
    assert (t, f_ref, f_meas) == (rec["t"][-1], rec["f_ref"][-1], rec["f_meas"][-1])
    assert snap.state == rec["state"][-1] == summary["final_state"]
    assert snap.position[1:] == (rec["pad_x"][-1], rec["pad_y"][-1])
    # ... and passed every message on: one force message per tick in the log
    logged = read_run(tmp_path / "run.mcap")
    assert logged.force.t.size == rec["t"].size
    assert np.array_equal(logged.force.measured_n, rec["f_meas"])
    # the removal so far grew while the loop ran and ended at the run's one number
    final = record_removal(loop, cfg, know.k_p)
    s = loop.samples()
    unreliable, _ = fault_spans(s, loop.supervisor.config, loop.supervisor.rpm_pinned)
    one = removed_depth(s, unreliable, cfg, k_p=know.k_p).summary
    assert final == one
    assert len(seen) >= 2 and all(b >= a - 1e-18 for a, b in zip(seen, seen[1:])) and seen[-1] <= one["volume_m3"]
    # Preston's sum (Eq. 3.1 with Eq. 3.8's mean speed) over the pressing samples is the volume
    R, E = cfg.sander.pad_radius, cfg.sander.eccentricity
    pressing = np.isin(s.state, ("approach", "sanding", "retract")) & ~unreliable & (s.measured_n > 0)
    dt = np.diff(s.t)
    v_l = np.hypot(*np.diff(s.xy, axis=0).T) / np.where(dt > 0, dt, np.inf)
    from robosand.calibration.estimator import clean_rpm

    omega = clean_rpm(s.rpm, cfg.trials.rpm_median_window, cfg.trials.rpm_pinned) * 2 * math.pi / 60
    f = np.where(pressing, s.measured_n, 0.0)[:-1]
    volume = float(np.sum(know.k_p * f * mean_velocity(omega[:-1], v_l, E) * dt))
    assert one["volume_m3"] == pytest.approx(volume, rel=1e-6) and volume > 1e-9  # it sanded (mm^3)
