"""``robosand teleop``: the operator loop of Fig. 2.1 on the twin (or hardware)."""

from __future__ import annotations

from pathlib import Path

import click

from ..control.laws import MODES
from .common import Quantity, config_option, emit, franka_cell_options, json_option, load_cfg, out_option, table
from .common import FiniteRange  # float options: finite only
from .common import output_dir, output_file  # output folders and files: --overwrite
from .common import busy, show_progress  # progress and the live panel on a terminal
from .live import LivePanel, live_panel, record_removal  # the live panel on a terminal


@click.command(name="teleop")
@click.option("--backend", type=click.Choice(["twin", "hardware", "franka"]), default="twin", show_default=True,
              help="The digital twin, the real cell through its drivers, or a Franka FR3 (--robot-ip).")
@franka_cell_options
@click.option("--ft", "ft_spec", default="twin", show_default=True, metavar="twin|franka|netft:HOST[:PORT]",
              help="franka: the force the loop controls on: the twin's part at the arm's measured pose, the arm's "
                   "estimated external wrench, or an ATI Net F/T at the flange.")
@click.option("--input", "input_spec", default="script:stroke", show_default=True,
              help="script:stroke | script:FILE.csv | gamepad | keyboard.")
@click.option("--wait-input", is_flag=True,
              help="gamepad: with no controller connected, wait for one (Ctrl-C to give up) instead of exit 1.")
@click.option("--mode", type=click.Choice(MODES), default="constant-mrr",
              show_default=True, help="Force law: constant force, constant depth per pass (Eq. 3.19), or map-aware.")
@click.option("--duration", type=Quantity("time", positive=True), default=None,
              help="Run length (default: the scripted stroke plus a second, or 20 s).")
@click.option("--rate", type=Quantity("frequency", positive=True, lo=1.0, hi=1e4, what="a loop rate"), default=None, help="Loop rate (default 100Hz).")
@click.option("--fast", is_flag=True, help="Run the twin on simulated time (batch work), not real time.")
@click.option("--busy-wait", is_flag=True,
              help="Real time: spin the whole period instead of sleeping (a dedicated core; lowest latency).")
@click.option("--headless", is_flag=True, help="No window (the twin never opens one; for the keyboard input).")
@click.option("--log", "log_path", type=click.Path(path_type=Path), default=None, help="Write the run log (MCAP).")
@click.option("--fault", "faults", multiple=True, metavar="KIND@T[:DURATION]",
              help="Inject a fault: ft-dropout, ft-nan, ft-spike, ft-stuck, rpm-pin, input-disconnect, loop-stall, ik-fail, "
                   "workspace, estop. It fires once, on the first tick at or after T (loop time, s), and lasts DURATION; "
                   "no DURATION: until the run ends (a loop-stall: 50ms). Repeatable; each is reported with its "
                   "outcome (detected, not active: the loop was idle, after the run).")
@click.option("--viz", is_flag=True, help="Serve a live Foxglove view (WebSocket) while running.")
@click.option("--viz-host", default="127.0.0.1", show_default=True, help="Address of the live view (loopback by default).")
@click.option("--viz-port", type=click.IntRange(1, 65535), default=8765, show_default=True, help="Port of the live view.")
@click.option("--viz-max-clients", type=click.IntRange(1, 64), default=4, show_default=True,
              help="Viewers of the live view at once; one more is refused (HTTP 503).")
@click.option("--panel", type=click.Choice(["flat", "moose-nose", "sidewall"]), default=None,
              help="The twin's part (default: config teleop.panel, flat).")
@click.option("--periods", type=FiniteRange(min=0, max=1000, min_open=True), default=1.0, show_default=True,
              help="Periods of the scripted stroke.")
@click.option("--trigger", type=FiniteRange(0, 1), default=None,
              help="Scripted trigger (default: the stroke's force or depth from config).")
@click.option("--target", "target_depth", type=Quantity("length", positive=True, hi=5e-3, what="a depth to sand"), default=None,
              help="map-aware: a uniform target depth over the part.")
@click.option("--bump-height", type=Quantity("length", positive=True, hi=0.02, what="a filler bump's height"), default=None, help="Add a Bondo bump to the twin's part.")
@click.option("--bump-sigma", type=Quantity("length", positive=True), default=None, help="The bump's sigma (default 60mm).")
@click.option("--bump-at", default="0,0", show_default=True, help="The bump's centre X,Y (m).")
@click.option("--thesis-controller", is_flag=True,
              help="The thesis's FF + PI only, without the rate feed-forward through the plant's slow pole.")
@click.option("--optimum", "with_optimum", is_flag=True,
              help="map-aware: also solve the non-causal optimum on the path the run took (seconds), for the ratio.")
@click.option("--profile", "profile_dir", type=click.Path(path_type=Path, file_okay=False), default=None,
              help="The cell profile (commission --out DIR) the stack runs on; default the thesis's values.")
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True)
@config_option
@json_option
@out_option
def teleop(backend, robot_ip, ft_spec, panel_at, input_spec, wait_input, mode, duration, rate, fast, busy_wait, headless, log_path, faults, viz, viz_host, viz_port, viz_max_clients,
           panel, periods, trigger, target_depth, bump_height, bump_sigma, bump_at, thesis_controller, with_optimum, profile_dir, seed,
           config_path,
           as_json, out):
    """Run the operator loop: input -> path -> f_ref -> force control -> pose -> IK -> joints.

    \b
    Examples:
      robosand teleop --backend twin --input script:stroke --mode constant-mrr --fast --json
      robosand teleop --mode constant-force --rate 500 --log run.mcap
      robosand teleop --fast --fault rpm-pin@6:0.2 --fault ft-dropout@9 --json
      robosand teleop --mode map-aware --target 25um --input script:stroke --periods 4 --fast
      robosand teleop --backend franka --robot-ip 172.16.0.2 --ft twin --rate 1000 --log run.mcap
    """
    from ..errors import InputError
    from ..io import check_output_file, ensure_out_dir
    from ..runtime.faults import FaultInjector

    from ..profile import knowledge

    cfg = load_cfg(config_path)
    know = knowledge(profile_dir, cfg)  # the stack's knowledge of the cell, checked before anything is written
    if busy_wait:
        cfg = cfg.replace("teleop", busy_wait=True)
    if backend == "hardware":
        raise InputError("--backend hardware: no arm driver is installed in this build (the interfaces are in "
                         "robosand.ports; see docs/devices.md)")
    arm_at = None
    if backend == "franka":
        from ..app.franka import parse_ft, parse_panel_at

        if not robot_ip:
            raise InputError("--backend franka: give --robot-ip HOST")
        parse_ft(ft_spec)
        arm_at = parse_panel_at(panel_at)
        if fast or faults:
            raise InputError("--backend franka: runs in real time, without injected faults (drop --fast / --fault)")
    elif robot_ip or ft_spec != "twin" or panel_at:
        raise InputError("--robot-ip, --ft, --panel-at: only with --backend franka")
    FaultInjector.parse(faults)  # validate before anything is written
    if wait_input and input_spec != "gamepad":
        raise InputError(f"--wait-input: only with --input gamepad (got --input {input_spec})")
    if log_path is not None:
        output_file(log_path, "--log")
    if out is not None:
        out = output_dir(out)
    bump = None
    if bump_height is not None:
        try:
            bx, by = (float(v) for v in bump_at.split(","))
        except ValueError:
            raise InputError(f"--bump-at: expected X,Y in metres, got {bump_at!r}") from None
        bump = (bump_height, bump_sigma if bump_sigma is not None else 0.06, bx, by)
    if mode == "map-aware" and target_depth is None and bump is None:
        raise InputError("--mode map-aware: give --target DEPTH or a bump (--bump-height ...)")
    from ..app.session import build_twin_run

    if wait_input:
        from ..devices.gamepad import Gamepad

        Gamepad.wait_for_controller(cfg, say=lambda m: click.echo(m, err=True))
    logger = view = estimate = None
    try:
        if log_path is not None:
            from ..runtime.runlog import RunLogger

            logger = RunLogger(log_path, chunk_seconds=cfg.devices.log_chunk_seconds,
                               metadata={"mode": mode, "input": input_spec, "backend": backend,
                                         # what `robosand analyze` predicts this run's removal with
                                         "k_p": repr(float(know.k_p)), "profile": str(know.source or "thesis")})
        if viz:
            from ..runtime.liveview import LiveView

            from ..runtime.liveview import exposure_warning

            warning = exposure_warning(viz_host)
            if warning:
                click.echo(f"robosand: warning: {warning}", err=True)
            view = LiveView(viz_host, viz_port, max_clients=viz_max_clients)
            if not as_json:
                click.echo(f"live view: {view.url} (Foxglove: open connection)", err=True)
        snap = None
        if show_progress(as_json):  # the live panel (real time) or a bar (--fast) reads the loop's snapshot
            from ..runtime.topics import Snapshot

            snap = Snapshot(_tee(logger, view))
        common = dict(mode=mode, input_spec=input_spec, rate=rate, logger=snap or _tee(logger, view), seed=seed,
                      panel=panel,
                      target_depth=target_depth, bump=bump, stroke_periods=periods, trigger=trigger,
                      rate_feedforward=False if thesis_controller else None, know=know)
        if backend == "franka":
            from ..app.franka import run_on_arm

            with live_panel(snap is not None, snap and LivePanel(snap, duration)) as finish:
                run, summary = run_on_arm(cfg, robot_ip, ft=ft_spec, panel_at=arm_at, duration=duration, **common)
                finish(summary)
        else:
            with busy(as_json, "teleop", "the twin's part, its scan and the laws"):
                run = build_twin_run(cfg, faults=faults, **common)
            if not any(v for a in know.normalization.values() for v in a.values()):  # the thesis's values (6.3)
                click.echo("robosand: notice: the normalization offsets are zero ("
                           + ("no --profile" if know.source is None else str(know.source)) + "): an arm that deflects "
                           "under load sands with the pad off square; commission the cell (robosand commission "
                           "--out DIR) and run with --profile DIR", err=True)
            estimate = _job_estimate(run, cfg, know)
            if estimate is not None and not as_json:  # before the run: what the target holds and needs
                click.echo("\n".join(_estimate_text(estimate)), err=True)
            if duration is None:
                duration = run.script.t_end + 1.0 if input_spec.startswith("script:") else 20.0
            panel = snap and LivePanel(snap, duration, realtime=not fast,
                                       removal=lambda: record_removal(run.loop, cfg, know.k_p))
            with live_panel(snap is not None, panel) as finish:
                summary = run.loop.run(duration, realtime=not fast)
                finish(summary)
    finally:
        if logger is not None:
            logger.close()
        if view is not None:
            view.close()
    summary["profile"] = know.source
    if backend != "franka" and estimate is not None:
        summary["job_estimate"] = estimate
    if log_path is not None:
        summary["log"] = str(log_path)
    summary["removal"] = _removal_metrics(run, cfg, know)
    summary["resumed"] = list(getattr(run.script, "resumed", None) or [])  # the script's re-presses after faults
    if backend == "twin":
        d = run.backend.removal.depth  # what the twin's world removed (its truth), beside the prediction
        summary["twin_removal"] = {"max_depth_m": float(d.max()), "volume_m3": float(d.sum() * run.backend.grid.dx ** 2)}
    if run.map_law is not None:
        from ..app.session import run_target_metrics

        summary["target"] = run_target_metrics(run, cfg, optimum=with_optimum)
    if out is not None:
        _figures(run, out, cfg)
        summary["figures"] = str(out)

    def human(s):
        rows = [("ticks", f"{s['ticks']} at {s['rate_hz']:g} Hz ({'real time' if s['realtime'] else 'simulated time'})"),
                ("mode", s["mode"]), ("sanding", f"{s['sanding_s']:.2f} s"),
                ("force tracking RMSE", "-" if s["force_tracking_rmse_n"] is None else f"{s['force_tracking_rmse_n']:.3f} N"
                 + " (measured vs reference, while sanding)"),
                ("max force", f"{s['max_force_n']:.2f} N"),
                ("tick compute p99", f"{s['tick_compute_p99_ms']:.3f} ms"),
                ("period jitter p99", f"{s['period_jitter_p99_ms']:.3f} ms"),
                ("removed (max)", _removed_text(s)),
                *_excluded_rows(s["excluded"]),
                *_target_rows(s.get("target")),
                ("final state", s["final_state"])]
        rows += [(f"fault {f.get('spec') or f['kind']}", _fault_text(f)) for f in s["faults"]]
        rows += [("resumed", f"after {r['after'] or 'a retract'}: released at {r['released_s']:.2f} s, pressing again at "
                  f"{r['t_s']:.2f} s") for r in s.get("resumed", ())]
        table(rows)

    emit(summary, as_json, human)


def _job_estimate(run, cfg, know):
    """The map-aware run's job estimate (robosand.depthmap.estimate) from its target and the script's plan."""
    if run.map_law is None:
        return None
    from ..depthmap.estimate import job_estimate, raster_plan, stroke_plan

    sc, plan = run.script, None
    if hasattr(sc, "peak_speed") and hasattr(sc, "periods"):  # the scripted stroke
        plan = stroke_plan(sc.amplitude, sc.peak_speed, sc.periods)
    elif getattr(sc, "plan", None):  # a scripted raster
        p = sc.plan
        plan = raster_plan(p["half"], p["lane"], p["speed"], cfg.teleop.max_acceleration, cfg.sander.pad_radius,
                           p["coverages"])
    return job_estimate(run.map_law.target, plan, k_p=know.k_p, rpm=know.rpm, R=cfg.sander.pad_radius,
                        E=cfg.sander.eccentricity, max_force=cfg.safety.max_force)


def _estimate_text(e):
    from ..depthmap.estimate import estimate_text

    return estimate_text(e)


def _fault_text(f: dict) -> str:
    if f.get("outcome", "detected") != "detected" or f.get("t_s") is None:
        return f["outcome"]
    after = f.get("detected_after_ms")
    return (f"detected at {f['t_s']:.3f} s" + ("" if after is None else f" ({after:.0f} ms after it fired)")
            + f" -> {f['action']}" + ("" if f.get("injected", True) else " (not injected)"))


def _tee(logger, view):
    if logger is not None and view is not None:
        from ..runtime.topics import Tee

        return Tee(logger, view)
    return logger if logger is not None else view


def _removal_metrics(run, cfg, know) -> dict:
    """The removed depth predicted from the run's samples: `robosand analyze`'s number on this run's log."""
    from ..runtime.numbers import fault_spans, removed_depth

    loop = run.loop
    samples = loop.samples()
    unreliable, _ = fault_spans(samples, loop.supervisor.config, loop.supervisor.rpm_pinned)
    return removed_depth(samples, unreliable, cfg, k_p=know.k_p).summary


def _removed_text(s: dict) -> str:
    r = s["removal"]
    if not r.get("available"):
        return r.get("reason", "not available")
    text = f"{r['max_depth_m'] * 1e6:.2f} um predicted from the measured force (k_p {r['k_p']:.4g})"
    tw = s.get("twin_removal")
    if tw is not None:
        text += f"; the twin removed {tw['max_depth_m'] * 1e6:.2f} um"
    return text


def _excluded_rows(x: dict) -> list:
    if not x["spans"]:
        return []
    spans = ", ".join(f"{sp['t_start_s']:.2f}-{sp['t_end_s']:.2f} s" for sp in x["spans"])
    return [("excluded", f"{x['seconds']:.2f} s the faults made unreliable ({', '.join(x['faults'])}): {spans}")]


def _target_rows(m) -> list:
    if not m:
        return []
    if "reason" in m:
        return [("target", m["reason"])]
    rows = [("target RMS error", f"{m['rms_error_m'] * 1e6:.3f} um (left {m['residual_max_m'] * 1e6:.2f} um, "
                                 f"over {m['oversand_max_m'] * 1e6:.2f} um)")]
    if "rms_over_optimum" in m:
        rows.append(("optimum on this path", f"{m['optimum_rms_error_m'] * 1e6:.3f} um "
                                             f"(run / optimum {m['rms_over_optimum']:.2f})"))
    return rows


def _figures(run, out, cfg) -> None:
    from ..report import save_figure
    from ..report.figures_teleop import fig_force_tracking, fig_run_heatmap

    save_figure(fig_run_heatmap(run, run.loop.s.mode), out, "run_removal")
    save_figure(fig_force_tracking(run.loop.record.arrays(), cfg.devices.force_average_window), out, "run_force")
