"""The identification report as one HTML page to share: ``report.html`` beside README.md.

The page is the report's Markdown (ssmm/data/report.py: the decision, the effects with
their uncertainty, the held-out error before/after, the candidate table with every
criterion, whiteness) rendered by markdown-it-py, its figures inlined as base64 PNG, so
that the one file carries everything (no file beside it, nothing fetched).  The decision
stands in a box at the top.
"""
from __future__ import annotations

import base64
import html
import mimetypes
from pathlib import Path

from ..transaction import write_atomic

STYLE = """
body { font: 15px/1.45 system-ui, sans-serif; color: #212121; max-width: 1100px; margin: 24px auto; padding: 0 16px; }
h1 { font-size: 1.6em; } h2 { font-size: 1.25em; margin-top: 1.8em; border-bottom: 1px solid #cfd8dc; }
table { border-collapse: collapse; margin: 8px 0 16px; font-size: 13px; }
th, td { border: 1px solid #cfd8dc; padding: 3px 8px; text-align: left; font-variant-numeric: tabular-nums; }
th { background: #eceff1; } tr:nth-child(even) td { background: #fafafa; }
code { background: #eceff1; padding: 0 3px; border-radius: 3px; }
img { max-width: 100%; display: block; margin: 8px 0 20px; border: 1px solid #eceff1; }
.decision { background: #fff8e1; border-left: 6px solid #eeb021; padding: 10px 14px; font-size: 1.15em; margin: 12px 0; }
.decision.effect_found { background: #e8f5e9; border-left-color: #2e7d32; }
.decision.no_significant_effect { background: #e3f2fd; border-left-color: #1565c0; }
.decision.sensor_artifact { background: #f3e5f5; border-left-color: #6a1b9a; }
.decision.unexplained, .decision.confounded, .decision.inconclusive, .decision.data_quality { background: #fff3e0; border-left-color: #e65100; }
.decision.data_quality { background: #ffebee; border-left-color: #c62828; }
pre { background: #eceff1; padding: 8px 12px; border-radius: 4px; }
"""


def _markdown():
    from markdown_it import MarkdownIt  # lazy: Markdown only for the HTML report
    return MarkdownIt("commonmark", {"html": False}).enable("table")


def _inline_images(tokens, folder: Path) -> list[str]:
    """Every image of the report's folder as a data: URI (in place); the names inlined."""
    done = []
    for tok in tokens:
        for child in tok.children or ():
            if child.type != "image":
                continue
            src = child.attrGet("src")
            path = folder / str(src)
            if src and "/" not in str(src) and path.is_file():
                mime = mimetypes.guess_type(path.name)[0] or "application/octet-stream"
                child.attrSet("src", f"data:{mime};base64," + base64.b64encode(path.read_bytes()).decode("ascii"))
                done.append(str(src))
    return done


def render_html(markdown_text: str, folder: Path, outcome: str | None = None) -> str:
    md = _markdown()
    tokens = md.parse(markdown_text)
    _inline_images(tokens, Path(folder))
    body = md.renderer.render(tokens, md.options, {})
    title = next((ln[2:].strip() for ln in markdown_text.splitlines() if ln.startswith("# ")), "Identification report")
    box = (f'<div class="decision {html.escape(outcome)}" id="decision">decision: '
           f'<strong>{html.escape(outcome)}</strong></div>\n' if outcome else "")
    return ("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
            f"<title>{html.escape(title.replace('`', ''))}</title>\n<style>{STYLE}</style>\n</head>\n<body>\n"
            f"{box}{body}</body>\n</html>\n")


def write_html(folder, markdown_text: str, outcome: str | None = None) -> Path:
    folder = Path(folder)
    path = folder / "report.html"
    write_atomic(path, render_html(markdown_text, folder, outcome))
    return path
