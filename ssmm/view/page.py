"""The page: page.html with three.js (vendor/three.min.js), uPlot (vendor/uplot.min.js and
its stylesheet) and the scene's data inlined.

Nothing is fetched when the page is viewed: the 3-D library, the model's shapes, the
ground and every frame are in the one file.  The data is JSON in a
``<script type="application/json">`` element, the frames inside it float32 base64
(scene.py), so that a 10-minute 100 Hz log writes in well under the 5 s budget
(bench/bench_view.py).
"""
from __future__ import annotations

import html
import json
import re
from functools import lru_cache
from pathlib import Path

from derive.model import load_model

from .logs import read_model_log
from ..transaction import write_atomic
from .scene import DEFAULT_RATE, Scene, build_scene

HERE = Path(__file__).resolve().parent
TEMPLATE = HERE / "page.html"
VENDOR = {"@@THREE@@": HERE / "vendor" / "three.min.js", "@@UPLOT@@": HERE / "vendor" / "uplot.min.js",
          "@@UPLOT_CSS@@": HERE / "vendor" / "uplot.min.css"}


@lru_cache(maxsize=1)
def _parts() -> tuple[str, dict]:
    return TEMPLATE.read_text(encoding="utf-8"), {k: p.read_text(encoding="utf-8") for k, p in VENDOR.items()}


def render_page(scene: Scene) -> str:
    template, vendor = _parts()
    # "</" cannot appear inside a <script> element; "<\/" is the same JSON string
    data = json.dumps(scene.data, separators=(",", ":"), allow_nan=False).replace("</", "<\\/")
    fill = {"@@TITLE@@": html.escape(scene.data["title"]), "@@DATA@@": data, **vendor}
    # each placeholder of the template filled once, never inside what was filled in
    parts = re.split("(" + "|".join(map(re.escape, fill)) + ")", template)
    return "".join(fill.get(p, p) for p in parts)


def write_page(path, scene: Scene) -> Path:
    path = Path(path)
    write_atomic(path, render_page(scene))
    return path


def write_view(path, log, model, ground=None, rate=None, title=None) -> tuple[Path, list]:
    """Build the scene of a log read for the model (ssmm/view/logs.py ModelLog) and write the
    page; returns (path, notices)."""
    scene = build_scene(log.log, model, ground=ground, rate=DEFAULT_RATE if rate is None else rate, title=title,
                        joints=log.joints)
    return write_page(path, scene), scene.notices


def view_of_log(log_path, out_path, model_path=None, ground=None, title=None) -> Path:
    """The view of a log file written by ssmm (``simulate --view``, ``mpc``): read, build, write."""
    model = load_model(model_path)
    path, _ = write_view(out_path, read_model_log(log_path, model), model, ground=ground, title=title)
    return path
