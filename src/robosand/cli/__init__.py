"""The ``robosand`` command.

Commands are loaded lazily: ``robosand --help`` imports only click. Each
command lives in its own module of this package and is listed in
:data:`COMMANDS` (top level) or in a group's table below; a listed module that
is not installed is simply not offered.
"""

from __future__ import annotations

import importlib
import importlib.util
import sys

import click

# name -> ("module:attribute", short help). Groups of commands are LazyGroups too.
COMMANDS: dict[str, tuple[str, str]] = {
    "model": ("robosand.cli.model_cmd:model", "Evaluate the MRR model (Eqs. 3.8-3.19) for given speeds and forces."),
    "simulate": ("robosand.cli.simulate:simulate", "Removal-map simulations (thesis ch. 7)."),
    "twin": ("robosand.cli.twin:twin", "Generate data from the digital twin (trials, sweeps, logs)."),
    "calibrate": ("robosand.cli.calibrate:calibrate", "Estimate k_p from sanding trials (thesis ch. 4)."),
    "identify": ("robosand.cli.identify:identify", "System identification: plant, rpm model, normalization (ch. 5, 6.3)."),
    "design": ("robosand.cli.design:design", "Design the FF + PI force controller for a plant (ch. 6.1)."),
    "commission": ("robosand.cli.commission:commission", "Commission a cell: calibrate, identify, design; write its profile."),
    "profile": ("robosand.cli.profile_cmd:profile", "Check a cell profile and print what it knows (none: the thesis's values)."),
    "scan": ("robosand.cli.scan:scan", "LIDAR scans: simulate and process point clouds (2.2.1)."),
    "teleop": ("robosand.cli.teleop:teleop", "Run the operator loop (Fig. 2.1) on the twin or hardware."),
    "ft": ("robosand.cli.ft:ft", "ATI Net F/T sensor (RDT over UDP)."),
    "arm": ("robosand.cli.arm:arm", "The arm on its own (Franka FR3 through libfranka): status, home."),
    "analyze": ("robosand.cli.analyze:analyze", "Analyze a run log (MCAP): force tracking, removal, safety."),
    "log": ("robosand.cli.log:log", "Run logs (MCAP): recover a killed log."),
    "config": ("robosand.cli.config_cmd:config", "Show the configuration and the sources of its defaults."),
    "demo": ("robosand.cli.demo:demo", "Run the main job on the digital twin and write an HTML report."),
    "sweep": ("robosand.cli.sweep:sweep", "A study of many runs on Dask (results.parquet); sweep report DIR."),
}

# Subcommands of groups, by group: name -> ("module:attribute", short help)
SUBCOMMANDS: dict[str, dict[str, tuple[str, str]]] = {
    "simulate": {
        "stroke": ("robosand.cli.simulate:stroke", "The sinusoidal stroke of 6.2/7.1, constant force or constant MRR."),
        "target": ("robosand.cli.simulate_target:target", "Sand toward a target depth map (beyond the thesis)."),
    },
    "twin": {
        "trials": ("robosand.cli.twin_trials:trials", "The 32 sanding trials of App. A, as a real cell would log them."),
        "sweep": ("robosand.cli.twin_ident:sweep", "A sinusoidal frequency sweep of push depth (Fig. 5.1)."),
        "rpm-log": ("robosand.cli.twin_ident:rpm_log", "A force and rpm log (Fig. 5.3)."),
        "normalization": ("robosand.cli.twin_ident:normalization", "Manual normalization data (Fig. 6.9)."),
        "pad-sweep": ("robosand.cli.twin_ident:pad_sweep", "Force against approach of the pad on a test part (8.1)."),
        "panel": ("robosand.cli.twin_panel:panel", "A test article of App. A and its nominal (CAD) surface as points."),
    },
}


def _resolve(spec: str):
    mod, _, attr = spec.partition(":")
    return getattr(importlib.import_module(mod), attr)


def _available(spec: str) -> bool:
    mod = spec.partition(":")[0]
    try:
        return importlib.util.find_spec(mod) is not None
    except ModuleNotFoundError:
        return False


class LazyGroup(click.Group):
    """A click group whose subcommands are imported only when used."""

    def __init__(self, *args, lazy: dict[str, tuple[str, str]] | None = None, **kwargs):
        super().__init__(*args, **kwargs)
        self.lazy = lazy or {}

    def list_commands(self, ctx):
        names = set(super().list_commands(ctx))
        names.update(n for n, (spec, _) in self.lazy.items() if _available(spec))
        return sorted(names)

    def get_command(self, ctx, name):
        cmd = super().get_command(ctx, name)
        if cmd is not None:
            return cmd
        if name in self.lazy and _available(self.lazy[name][0]):
            return _resolve(self.lazy[name][0])
        return None

    def format_commands(self, ctx, formatter):
        rows = []
        for name in self.list_commands(ctx):
            if name in self.lazy:
                rows.append((name, self.lazy[name][1]))
            else:
                cmd = super().get_command(ctx, name)
                if cmd is not None and not cmd.hidden:
                    rows.append((name, cmd.get_short_help_str(limit=formatter.width - 6)))
        if rows:
            with formatter.section("Commands"):
                formatter.write_dl(rows)


def lazy_group(name: str, help: str):
    """Decorator: a LazyGroup whose subcommands come from :data:`SUBCOMMANDS` [name]."""
    return click.group(name=name, cls=LazyGroup, lazy=SUBCOMMANDS.get(name, {}), help=help)


@click.group(cls=LazyGroup, lazy=COMMANDS, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="robosand", message="robosand %(version)s")
def cli():
    """robosand: material removal rate control for a teleoperated robotic sander.

    Runs on the digital twin by default. Quantities accept units: 5um,
    0.135m/s, 5946rpm, 6lbf, 1.13g/cm^3 (a bare number is SI).
    """


def main(argv: list[str] | None = None) -> int:
    """Entry point: runs the CLI; user errors are one line on stderr with exit status 2."""
    from ..errors import RobosandError

    try:
        rv = cli.main(args=argv, prog_name="robosand", standalone_mode=False)
    except click.exceptions.Exit as exc:
        return int(exc.exit_code or 0)
    except click.exceptions.Abort:
        click.echo("robosand: aborted", err=True)
        return 130
    except click.ClickException as exc:  # usage errors: bad option, missing argument, bad value
        where = f" {exc.ctx.command_path.removeprefix('robosand').strip()}" if getattr(exc, "ctx", None) else ""
        click.echo(f"robosand{where}: error: {exc.format_message()}", err=True)
        return exc.exit_code if exc.exit_code else 2
    except RobosandError as exc:
        click.echo(f"robosand: error: {exc}", err=True)
        return exc.exit_code
    except KeyboardInterrupt:
        click.echo("robosand: interrupted", err=True)
        return 130
    except BrokenPipeError:
        return 0
    except OSError as exc:  # a file the checks could not foresee: one line, the file and the reason
        name = f"{exc.filename}: " if getattr(exc, "filename", None) else ""
        click.echo(f"robosand: error: {str(name)[:200]}{exc.strerror or exc}", err=True)
        return 2
    return int(rv) if isinstance(rv, int) else 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
