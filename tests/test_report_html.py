"""``ssmm identify --report DIR`` also writes report.html: one page with the figures inline, the
before/after table and the decision with its evidence; opened in headless Chromium."""
from __future__ import annotations

import json
import os
import re

import pytest

from ssmm.cli import main
from ssmm.data.report_html import render_html
from ssmm.view import headless


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    d = tmp_path_factory.mktemp("report")
    log = d / "mixed.csv"
    assert main(["simulate", "--scenario", "mixed", "--out", str(log), "--no-progress"]) == 0
    folder = d / "rep"
    assert main(["identify", str(log), "--report", str(folder), "--bootstrap", "20"]) == 0
    return folder


def test_the_page_carries_the_report(report):
    text = (report / "report.html").read_text(encoding="utf-8")
    decision = json.loads((report / "decision.json").read_text())
    pngs = sorted(p.name for p in report.glob("*.png"))
    assert pngs, "the report has figures"
    imgs = re.findall(r'<img src="([^"]*)"', text)
    assert len(imgs) == len(pngs) and all(s.startswith("data:image/png;base64,") for s in imgs)
    assert f"decision: <strong>{decision['outcome']}</strong>" in text
    for channel in decision["rmse_before"]:                 # the before/after table, one row a channel
        assert re.search(rf"<tr>\s*<td>{re.escape(channel)}</td>", text), channel
    assert "ΔBIC_eff" in text and "Ljung–Box" in text       # the candidates' evidence and the whiteness test
    assert not re.search(r'(src|href)="(?!data:)', text), "nothing fetched, no file beside it"


def test_markdown_images_outside_the_folder_are_not_inlined(tmp_path):
    (tmp_path / "a.png").write_bytes(b"\x89PNG\r\n\x1a\n")
    page = render_html("# R\n\n![a](a.png)\n\n![b](../b.png)\n", tmp_path, "effect_found")
    assert 'src="data:image/png;base64,' in page and 'src="../b.png"' in page
    assert '<div class="decision effect_found" id="decision">decision: <strong>effect_found</strong></div>' in page
    other = render_html("# R\n", tmp_path, "no_significant_effect")
    assert 'class="decision no_significant_effect"' in other            # its own colour (the style sheet)


def test_the_report_page_in_chromium(report):
    why = headless.available()
    if why:
        if os.environ.get("CI"):
            pytest.fail(f"headless browser test cannot run in CI: {why}")
        pytest.skip(why)
    decision = json.loads((report / "decision.json").read_text())
    with headless.open_page(report / "report.html", ready="document.readyState === 'complete'") as (page, problems):
        images = page.evaluate("[...document.images].map(i => [i.complete, i.naturalWidth])")
        assert images and all(ok and w > 100 for ok, w in images)          # every figure decoded
        assert page.inner_text("#decision") == f"decision: {decision['outcome']}"
        assert page.evaluate("document.querySelectorAll('table').length") >= 3
        assert page.evaluate("document.body.scrollHeight") > 2000           # the figures laid out
        assert problems == []


def test_an_effect_found_is_reported_with_units_size_and_the_snippet(tmp_path):
    """Rolling resistance on a synthetic log: the parameter's unit, its physical size (the
    traction force it adds, in N), the [effects] table to paste and the --apply command."""
    from ssmm.data import synth
    log = synth.make_log(synth.Scenario(duration=30.0, effects={"rolling_resistance": {"f_rr": 0.03}}),
                         tmp_path / "rr.csv")
    folder = tmp_path / "rep"
    assert main(["identify", str(log), "--report", str(folder), "--bootstrap", "20"]) == 0
    md = (folder / "README.md").read_text()
    decision = json.loads((folder / "decision.json").read_text())
    assert decision["outcome"] == "effect_found"
    assert re.search(r"\| rolling_resistance \| f_rr \| 0\.0[23]\d* \| – \|", md) or "| f_rr |" in md
    size = re.search(r"\| rolling_resistance \| traction \| ([0-9.e+]+) \| ([0-9.e+]+) \| N \|", md)
    assert size, md
    weight = 3613.8 * 9.81
    assert 0.3 * 0.03 * weight < float(size.group(2)) < 2 * 0.03 * weight       # ~f_rr x the machine's weight
    assert "[effects.rolling_resistance]\nf_rr = 0.0" in md and "--apply" in md
    assert "noise floor" in md or any(p.name.startswith("residual_") for p in folder.glob("*.png"))
