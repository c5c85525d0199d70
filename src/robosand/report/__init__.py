"""Figures (one function per thesis figure) and the self-contained HTML report.

A report is a list of :class:`Section`; each section is made by one function
``section(ctx) -> Section`` listed in :data:`robosand.report.demo.SECTIONS`.
Figures are matplotlib figures saved as PNG and SVG by :func:`save_figure` and
embedded in the HTML as base64 PNG, so ``report.html`` needs nothing else.
"""

from __future__ import annotations

import io
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..io import atomic_write_bytes


@dataclass
class FigureBlock:
    """A saved figure: name, PNG bytes for embedding, and its caption (two lines)."""

    name: str
    png: bytes
    caption: str
    reproduces: str = ""
    files: list[Path] = field(default_factory=list)


@dataclass
class TableBlock:
    headers: list[str]
    rows: list[list[Any]]
    caption: str = ""


@dataclass
class TextBlock:
    text: str


@dataclass
class Section:
    title: str
    anchor: str
    intro: str = ""
    blocks: list = field(default_factory=list)
    metrics: dict = field(default_factory=dict)

    def figure(self, fig, name: str, out: Path | None, caption: str, reproduces: str = "") -> FigureBlock:
        blk = save_figure(fig, out, name, caption, reproduces)
        self.blocks.append(blk)
        return blk

    def table(self, headers: list[str], rows: list[list[Any]], caption: str = "") -> None:
        self.blocks.append(TableBlock(headers, rows, caption))

    def text(self, text: str) -> None:
        self.blocks.append(TextBlock(text))


def mpl():
    """matplotlib.pyplot with the non-interactive Agg backend (imported on first use)."""
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    plt.rcParams.update({"figure.dpi": 100, "savefig.dpi": 110, "font.size": 9,
                         "axes.grid": True, "grid.alpha": 0.3, "svg.hashsalt": "robosand"})
    return plt


def save_figure(fig, out: Path | None, name: str, caption: str = "", reproduces: str = "") -> FigureBlock:
    """Save ``fig`` as ``out/name.png`` and ``out/name.svg`` (if ``out``) and close it."""
    plt = mpl()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", bbox_inches="tight")
    png = buf.getvalue()
    files = []
    if out is not None:
        out = Path(out)
        files.append(atomic_write_bytes(out / f"{name}.png", png))
        sbuf = io.BytesIO()
        fig.savefig(sbuf, format="svg", bbox_inches="tight", metadata={"Date": None})
        files.append(atomic_write_bytes(out / f"{name}.svg", sbuf.getvalue()))
    plt.close(fig)
    return FigureBlock(name, png, caption, reproduces, files)
