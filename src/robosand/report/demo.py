"""``robosand demo``: the main job on the digital twin, as one HTML report.

Each report section is one function ``section(ctx) -> Section``, listed here by
import path so that the demo imports only what it runs. A subsystem adds its
chapter by adding one line.
"""

from __future__ import annotations

import importlib
import importlib.util
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from ..config import Config
from ..io import atomic_write_text, ensure_out_dir

# In report order. A listed module that is not installed is skipped.
SECTIONS: list[str] = [
    "robosand.report.sections:section_model",
    "robosand.report.sections_calibration:section_calibration",
    "robosand.report.sections_identification:section_identification",
    "robosand.report.sections_control:section_control",
    "robosand.report.sections:section_stroke_ideal",
    "robosand.report.sections_control:section_stroke_closed_loop",
    "robosand.report.sections_scan:section_scan",
    "robosand.report.sections_teleop:section_teleop",
    "robosand.report.sections_target:section_target",
    "robosand.report.sections_contact:section_contact",
    "robosand.report.sections_sweep:section_sweep",
]


@dataclass
class DemoContext:
    """What a section gets: the configuration, where to put figures, a seed, a shared cache."""

    cfg: Config
    out: Path
    seed: int = 0
    quick: bool = False
    cache: dict = field(default_factory=dict)

    @property
    def fig_dir(self) -> Path:
        return self.out / "figures"

    @property
    def data_dir(self) -> Path:
        d = self.out / "data"
        d.mkdir(parents=True, exist_ok=True)
        return d


def available_sections() -> list[tuple[str, Callable]]:
    out = []
    for spec in SECTIONS:
        mod, _, attr = spec.partition(":")
        if importlib.util.find_spec(mod) is None:
            continue
        out.append((spec, getattr(importlib.import_module(mod), attr)))
    return out


def run_demo(cfg: Config, out: Path, *, seed: int = 0, quick: bool = False,
             on_section: Callable[[str, float], None] | None = None, profile: str | Path | None = None) -> dict:
    """Run every available section and write ``out/report.html``; returns a summary.

    The stack runs on a cell profile: ``profile``, or (without one) the twin commissioned first into
    ``out/profile``."""
    from ..profile import load_profile

    know = load_profile(profile) if profile is not None else None  # a bad profile: an error before any work
    out = ensure_out_dir(out)
    if know is None:
        from ..app.commission import commission_twin

        t0 = time.perf_counter()
        commission_twin(cfg, out / "profile", seed=seed)
        know = load_profile(out / "profile")
        if on_section:
            on_section("commissioning", time.perf_counter() - t0)
    ctx = DemoContext(cfg, out, seed, quick)
    ctx.cache["knowledge"] = know
    ensure_out_dir(ctx.fig_dir)
    sections = []
    timings = {}
    for spec, fn in available_sections():
        t0 = time.perf_counter()
        sec = fn(ctx)
        timings[sec.anchor] = time.perf_counter() - t0
        sections.append(sec)
        if on_section:
            on_section(sec.title, timings[sec.anchor])
    from .html import render

    html = render(sections, "robosand: MRR control on the digital twin",
                  "Reproduces the figures of C. Devine, Material Removal Rate Control for a Teleoperated Robotic "
                  "Sander (UW, 2018) on robosand's digital twin.")
    report = atomic_write_text(out / "report.html", html)
    return {"report": str(report), "profile": know.source, "sections": [s.title for s in sections], "timings_s": timings,
            "metrics": {s.anchor: s.metrics for s in sections}}
