"""Render sections to one self-contained HTML file (figures embedded, no external URLs)."""

from __future__ import annotations

import base64
import datetime as _dt
import html
import math

from . import FigureBlock, Section, TableBlock, TextBlock

_CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Roboto,sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;color:#222;line-height:1.45}
h1{border-bottom:2px solid #345;padding-bottom:.3em}h2{margin-top:2em;border-bottom:1px solid #ccc;color:#234}
figure{margin:1.2em 0;padding:.5em;border:1px solid #e3e3e3;border-radius:4px;background:#fcfcfc}
figure img{max-width:100%;height:auto;display:block;margin:auto}
figcaption{font-size:.92em;color:#444;margin-top:.4em}figcaption .ref{color:#777;font-style:italic}
table{border-collapse:collapse;margin:1em 0;font-size:.92em}th,td{border:1px solid #ccc;padding:.25em .6em;text-align:right}
th{background:#eef2f6}td:first-child,th:first-child{text-align:left}caption{caption-side:bottom;font-size:.88em;color:#555;padding-top:.3em}
nav ul{columns:2}.meta{color:#666;font-size:.9em}
"""


def _fmt(v) -> str:
    if isinstance(v, float):
        if v == 0 or not math.isfinite(v):
            return str(v)
        a = abs(v)
        return f"{v:.4g}" if 1e-3 <= a < 1e5 else f"{v:.4e}"
    return html.escape(str(v))


def render(sections: list[Section], title: str = "robosand report", meta: str = "") -> str:
    out = [f"<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><title>{html.escape(title)}</title>",
           f"<style>{_CSS}</style></head><body><h1>{html.escape(title)}</h1>"]
    stamp = _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    out.append(f"<p class='meta'>Generated {stamp}. {html.escape(meta)}</p>")
    out.append("<nav><ul>" + "".join(f"<li><a href='#{s.anchor}'>{html.escape(s.title)}</a></li>" for s in sections)
               + "</ul></nav>")
    nfig = 0
    for s in sections:
        out.append(f"<section id='{s.anchor}'><h2>{html.escape(s.title)}</h2>")
        if s.intro:
            out.append(f"<p>{html.escape(s.intro)}</p>")
        for b in s.blocks:
            if isinstance(b, FigureBlock):
                nfig += 1
                data = base64.b64encode(b.png).decode("ascii")
                ref = f" <span class='ref'>({html.escape(b.reproduces)})</span>" if b.reproduces else ""
                out.append(f"<figure id='{b.name}'><img alt='{html.escape(b.name)}' src='data:image/png;base64,{data}'>"
                           f"<figcaption><b>{html.escape(b.name)}.</b> {html.escape(b.caption)}{ref}</figcaption></figure>")
            elif isinstance(b, TableBlock):
                rows = "".join("<tr>" + "".join(f"<td>{_fmt(c)}</td>" for c in r) + "</tr>" for r in b.rows)
                head = "".join(f"<th>{html.escape(h)}</th>" for h in b.headers)
                cap = f"<caption>{html.escape(b.caption)}</caption>" if b.caption else ""
                out.append(f"<table>{cap}<thead><tr>{head}</tr></thead><tbody>{rows}</tbody></table>")
            elif isinstance(b, TextBlock):
                out.append(f"<p>{html.escape(b.text)}</p>")
        out.append("</section>")
    out.append("</body></html>")
    return "\n".join(out)
