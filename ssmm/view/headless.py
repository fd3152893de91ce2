"""A page in a real headless Chromium, for the tests and the benchmark of the pages ssmm
writes (``ssmm view``, the identification report).

Driven by Playwright (the ``dev`` extra) with the system's Chromium (Debian's package
``chromium``, installed by .ci/run): Playwright cannot download its own browser build here,
and ``executable_path`` makes it drive any recent Chromium over the DevTools protocol.
WebGL runs on SwiftShader (software), the GPU-less machines' renderer.

    with open_page("view.html") as (page, problems):
        page.screenshot(path="x.png")
    # problems: console errors, uncaught exceptions and failed requests, as text
"""
from __future__ import annotations

import os
import shutil
from contextlib import contextmanager
from pathlib import Path

CANDIDATES = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")
# WebGL on SwiftShader; the page composited in software (on a GPU-less machine the GPU
# compositor is SwiftShader too, and a blank page's frame rate drops from 60 to ~25 with it)
ARGS = ["--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--ignore-gpu-blocklist",
        "--disable-gpu-compositing", "--no-sandbox", "--disable-dev-shm-usage"]


def find_chromium() -> str | None:
    """The Chromium to drive: $SSMM_CHROMIUM, else the first of CANDIDATES on PATH."""
    env = os.environ.get("SSMM_CHROMIUM")
    if env:
        return env if Path(env).is_file() else None
    for name in CANDIDATES:
        p = shutil.which(name)
        if p:
            return p
    return None


def available() -> str | None:
    """Why a headless page cannot be opened here, or None when it can."""
    try:
        import playwright.sync_api  # noqa: F401  # lazy: Playwright, an optional browser
    except ImportError:
        return "playwright is not installed (pip install -e '.[dev]')"
    if find_chromium() is None:
        return "no Chromium on PATH (Debian: apt-get install chromium; or set SSMM_CHROMIUM)"
    return None


@contextmanager
def browser():
    from playwright.sync_api import sync_playwright  # lazy: Playwright, an optional browser
    with sync_playwright() as pw:
        b = pw.chromium.launch(executable_path=find_chromium(), headless=True, args=ARGS)
        try:
            yield b
        finally:
            b.close()


@contextmanager
def open_page(path, width: int = 1280, height: int = 720, browser_=None, ready: str | None = None,
              timeout_ms: int = 60_000, fragment: str = ""):
    """(page, problems) for a local file; ``ready``: a JavaScript expression to wait for;
    ``fragment``: the address's part after '#' (``t=12.3``: the view at that time)."""
    url = Path(path).resolve().as_uri() + (f"#{fragment}" if fragment else "")
    problems: list[str] = []

    def run(b):
        ctx = b.new_context(viewport={"width": width, "height": height})
        page = ctx.new_page()
        page.on("console", lambda m: problems.append(f"console {m.type}: {m.text}") if m.type == "error" else None)
        page.on("pageerror", lambda e: problems.append(f"page error: {e}"))
        page.on("requestfailed", lambda r: problems.append(f"request failed: {r.url}"))
        page.on("request", lambda r: None if r.url.startswith(("file:", "data:", "blob:", "about:"))
                else problems.append(f"network request: {r.url}"))
        page.goto(url, wait_until="load", timeout=timeout_ms)
        if ready:
            page.wait_for_function(ready, timeout=timeout_ms)
        return ctx, page

    if browser_ is not None:
        ctx, page = run(browser_)
        try:
            yield page, problems
        finally:
            ctx.close()
        return
    with browser() as b:
        ctx, page = run(b)
        try:
            yield page, problems
        finally:
            ctx.close()
