"""The README and the manuals in docs/ hold together: every relative link resolves (the file,
and the heading its #anchor names), every page of docs/ is reachable from the README, the
README's quick start is what CI runs (.ci/run), and every shell block marked runnable — a
``<!-- runnable -->`` line right before a fenced ```sh block — runs on a copy of the checkout
(its outputs in the copy, never in this tree).  Blocks left unmarked show heavy commands (the
main job, the suite, benchmarks, a cluster) that other tests run: the quick start's `make` and
`make test` are CI itself, its `ssmm import-urdf` and `ssmm demo --model` of the Husky are
tests/test_urdf_import.py and tests/test_readme_on_husky.py."""
from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
MARKER = "<!-- runnable -->"
FENCE = re.compile(r"^(```|~~~)")
LINK = re.compile(r"(?<!!)\[[^\]]*\]\(([^)\s]+)\)|!\[[^\]]*\]\(([^)\s]+)\)")
CODE_SPAN = re.compile(r"`[^`]*`")


def pages(root: Path) -> list[Path]:
    return [root / "README.md", *sorted((root / "docs").glob("*.md"))]


def prose_lines(text: str, spans: bool = False):
    """(line number, line) outside fenced code blocks, code spans blanked (``spans``: kept)."""
    fenced = False
    for n, line in enumerate(text.splitlines(), 1):
        if FENCE.match(line.strip()):
            fenced = not fenced
            continue
        if not fenced:
            yield n, line if spans else CODE_SPAN.sub("", line)


def slug(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, code marks and punctuation dropped (letters,
    digits, spaces, hyphens and underscores kept), spaces as hyphens."""
    h = heading.strip().lower().replace("`", "")
    h = "".join(c for c in h if c.isalnum() or c in " -_")
    return h.replace(" ", "-")


def anchors(path: Path) -> set[str]:
    """The anchors of a page's headings (a repeated heading gets -1, -2, ... as on GitHub)."""
    seen: dict[str, int] = {}
    out = set()
    for _, line in prose_lines(path.read_text(encoding="utf-8"), spans=True):
        m = re.match(r"^#{1,6}\s+(.*?)\s*#*\s*$", line)
        if m:
            s = slug(m.group(1))
            k = seen.get(s, 0)
            out.add(s if k == 0 else f"{s}-{k}")
            seen[s] = k + 1
    return out


def links(path: Path):
    """(line, target) of every link and image of a page, outside code."""
    for n, line in prose_lines(path.read_text(encoding="utf-8")):
        for m in LINK.finditer(line):
            yield n, m.group(1) or m.group(2)


def broken_links(root: Path) -> list[str]:
    """``page:line: target: why`` for every relative link that does not resolve."""
    bad = []
    for page in pages(root):
        for n, target in links(page):
            if re.match(r"^[a-z][a-z0-9+.-]*:", target):          # http:, https:, mailto: ...
                continue
            where, _, anchor = target.partition("#")
            dest = (page.parent / where).resolve() if where else page
            rel = f"{page.relative_to(root)}:{n}: {target}"
            if root.resolve() not in (dest, *dest.parents):
                bad.append(f"{rel}: outside the repository")
            elif not dest.exists():
                bad.append(f"{rel}: no such file")
            elif anchor and dest.suffix == ".md" and anchor not in anchors(dest):
                bad.append(f"{rel}: no heading with the anchor #{anchor} in {dest.relative_to(root.resolve())}")
    return bad


def unreachable(root: Path) -> list[str]:
    """The docs/ pages no chain of links from the README reaches."""
    seen, todo = set(), [root / "README.md"]
    while todo:
        page = todo.pop()
        if page in seen or not page.is_file():
            continue
        seen.add(page)
        for _, target in links(page):
            where = target.partition("#")[0]
            if where.endswith(".md") and not re.match(r"^[a-z][a-z0-9+.-]*:", where):
                todo.append((page.parent / where).resolve())
    return [str(p.relative_to(root)) for p in sorted((root / "docs").glob("*.md")) if p.resolve() not in seen]


def runnable_blocks(root: Path) -> list[tuple[str, str]]:
    """(page:line, text) of every fenced sh block right after a runnable marker."""
    out = []
    for page in pages(root):
        lines = page.read_text(encoding="utf-8").splitlines()
        for i, line in enumerate(lines):
            if line.strip() != MARKER:
                continue
            j = i + 1
            if j >= len(lines) or not re.match(r"^```(sh|bash)\s*$", lines[j].strip()):
                out.append((f"{page.relative_to(root)}:{i + 1}", ""))      # a marker on no sh block
                continue
            end = next(k for k in range(j + 1, len(lines)) if lines[k].strip().startswith("```"))
            out.append((f"{page.relative_to(root)}:{j + 1}", "\n".join(lines[j + 1:end])))
    return out


def test_every_link_resolves():
    assert len(pages(ROOT)) >= 10 and any(True for p in pages(ROOT) for _ in links(p))
    assert broken_links(ROOT) == []


def test_every_docs_page_is_reachable_from_the_readme():
    assert unreachable(ROOT) == []


def test_the_readme_is_short():
    assert len((ROOT / "README.md").read_text(encoding="utf-8").splitlines()) <= 150


def test_the_quick_start_is_what_ci_runs():
    """The README's two commands (set-up plus main job, and the suite) are .ci/run's."""
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    quick = text[text.index("## Quick start"):]
    block = quick[quick.index("```sh") + 5:quick.index("```", quick.index("```sh") + 5)]
    commands = [ln.split("#")[0].strip() for ln in block.strip().splitlines()]
    assert commands == ["make", "make test"]
    ci = [ln.strip() for ln in (ROOT / ".ci" / "run").read_text().splitlines()]
    assert "make setup" in ci and all(c in ci for c in commands)
    assert ci.index("make test") < ci.index("make")               # the suite, then the main job


def test_the_checks_see_what_they_check(tmp_path):
    """A missing file, a missing anchor, a link out of the repository, an unreachable page and a
    marker on no sh block are each found; a link in code, a URL and a good anchor are not."""
    (tmp_path / "docs").mkdir()
    (tmp_path / "README.md").write_text(
        "# T\n## Quick start: `make`\n[a](docs/a.md#the-part) [b](docs/b.md) [c](docs/a.md#nothing)\n"
        "[u](https://x.org/y) `[z](docs/z.md)` [o](../../etc/passwd) [q](#quick-start-make)\n"
        "```sh\n[k](docs/k.md)\n```\n<!-- runnable -->\n```sh\necho hi > out.txt\n```\n<!-- runnable -->\ntext\n")
    (tmp_path / "docs" / "a.md").write_text("# A\n## The part\n## The part\n[r](../README.md#t) [s](#the-part-1)\n")
    (tmp_path / "docs" / "lone.md").write_text("# nobody links here\n")
    assert broken_links(tmp_path) == [
        "README.md:3: docs/b.md: no such file",
        "README.md:3: docs/a.md#nothing: no heading with the anchor #nothing in docs/a.md",
        "README.md:4: ../../etc/passwd: outside the repository"]
    assert unreachable(tmp_path) == ["docs/lone.md"]
    assert runnable_blocks(tmp_path) == [("README.md:9", "echo hi > out.txt"), ("README.md:12", "")]


def _checkout_copy(dest: Path) -> Path:
    """The tracked and new (not ignored) files of this tree, as they are now, in ``dest``;
    ``.venv`` linked, not copied."""
    files = subprocess.run(["git", "ls-files", "-co", "--exclude-standard", "-z"], cwd=ROOT,
                           capture_output=True, check=True).stdout.decode().split("\0")
    for rel in filter(None, files):
        src = ROOT / rel
        if src.is_file() and not src.is_symlink() and rel != ".venv":
            (dest / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest / rel)
    (dest / ".venv").symlink_to((ROOT / ".venv").resolve())
    return dest


@pytest.mark.skipif(shutil.which("git") is None or not (ROOT / ".git").exists(), reason="needs a git checkout")
def test_every_runnable_block_runs_on_a_copy_of_the_checkout(tmp_path):
    blocks = runnable_blocks(ROOT)
    assert blocks and all(text for _, text in blocks), [w for w, t in blocks if not t]
    copy = _checkout_copy(tmp_path / "checkout")
    env = {**os.environ, "PYTHONPATH": str(copy), "PYTHONDONTWRITEBYTECODE": "1"}
    before = subprocess.run(["git", "status", "--porcelain"], cwd=ROOT, capture_output=True, text=True).stdout
    for where, text in blocks:
        p = subprocess.run(["bash", "-euo", "pipefail", "-c", text], cwd=copy, env=env,
                           capture_output=True, text=True, timeout=900)
        assert p.returncode == 0, f"{where}: exit {p.returncode}\n{p.stdout[-2000:]}\n{p.stderr[-2000:]}"
    after = subprocess.run(["git", "status", "--porcelain"], cwd=ROOT, capture_output=True, text=True).stdout
    assert after == before                         # the blocks wrote into the copy only


if __name__ == "__main__":
    sys.exit(pytest.main([__file__, "-q"]))
