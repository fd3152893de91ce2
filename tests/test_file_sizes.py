"""One job per file (issue 32): no Python file of derive/ or ssmm/ is over MAX_LINES lines.  A
file that grows past it holds more than one job: split it by job (ssmm/data/identify/ by stage,
the residual's signals, channels, kernels and geometry each in its own module).  Generated code
(a ``generated`` folder) and vendored files (a ``vendor`` folder) are not written by hand and
are left out."""
from __future__ import annotations

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MAX_LINES = 500
PACKAGES = ("derive", "ssmm")
NOT_HAND_WRITTEN = {"generated", "vendor"}


def _lines(path: Path) -> int:
    with path.open("rb") as f:
        return sum(1 for _ in f)


def oversized(root: Path, limit: int = MAX_LINES) -> list[tuple[str, int]]:
    """(file, lines) of every hand-written .py file below the packages at root over `limit` lines."""
    found = []
    for pkg in PACKAGES:
        for f in sorted((root / pkg).rglob("*.py")):
            rel = f.relative_to(root)
            if NOT_HAND_WRITTEN & set(rel.parts[:-1]):
                continue
            n = _lines(f)
            if n > limit:
                found.append((rel.as_posix(), n))
    return found


def test_no_file_is_over_the_limit():
    assert len(list((ROOT / "ssmm").rglob("*.py"))) > 50
    assert oversized(ROOT) == []


def test_the_size_check_sees_a_long_file(tmp_path):
    """A file one line over is found, in either package and below a subpackage; one at the limit,
    a long file in a generated or vendor folder and a long file of another kind are not."""
    files = {
        "ssmm/data/long.py": MAX_LINES + 1,
        "derive/emit/deep/long.py": MAX_LINES + 7,
        "ssmm/data/at_limit.py": MAX_LINES,
        "ssmm/generated/big.py": 3 * MAX_LINES,
        "ssmm/view/vendor/lib.py": 3 * MAX_LINES,
        "ssmm/view/vendor.js": 3 * MAX_LINES,
    }
    for rel, n in files.items():
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text("x = 1\n" * n)
    assert oversized(tmp_path) == [("derive/emit/deep/long.py", MAX_LINES + 7), ("ssmm/data/long.py", MAX_LINES + 1)]
