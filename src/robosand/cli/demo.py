"""``robosand demo``: the main job on the twin, written as an HTML report."""

from __future__ import annotations

from pathlib import Path

import click

from .common import config_option, emit, json_option, load_cfg, show_progress


@click.command(name="demo")
@click.option("--out", type=click.Path(path_type=Path), default=Path("out/demo"), show_default=True,
              help="Folder for report.html, figures/ and data/.")
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True, help="Seed of the twin's random numbers.")
@click.option("--quick", is_flag=True, help="Smaller twin data sets (for tests).")
@click.option("--profile", "profile_dir", type=click.Path(path_type=Path, file_okay=False), default=None,
              help="Run on this cell profile (default: commission the twin first, into OUT/profile).")
@config_option
@json_option
def demo(out, seed, quick, profile_dir, config_path, as_json):
    """Run the main job on the digital twin and write report.html (figures embedded).

    \b
    Example:
      robosand demo --out out/demo && chromium out/demo/report.html
    """
    from ..report.demo import available_sections, run_demo

    from .common import stages

    cfg = load_cfg(config_path)
    total = len(available_sections()) + (profile_dir is None)  # the sections, after commissioning the twin
    done = [0]
    say = show_progress(as_json)
    with stages(say, "demo") as tell:  # one bar: the sections done of all
        tell("commissioning the twin" if profile_dir is None else "sections", 0, total)

        def on_section(title, secs):
            done[0] += 1
            if say:
                click.echo(f"  {title}: {secs:.1f} s", err=True)
            tell("sections", done[0], total)

        res = run_demo(cfg, out, seed=seed, quick=quick, on_section=on_section, profile=profile_dir)
    emit(res, as_json, lambda r: click.echo(r["report"]))
