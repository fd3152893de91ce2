"""The `slow` marks (tests/conftest.py: SLOW) name tests that exist: a renamed or removed
test would otherwise silently leave the quick loop (`pytest -m "not slow"`) slower."""
import re
from pathlib import Path

from tests.conftest import SLOW

ROOT = Path(__file__).resolve().parents[1]


def test_every_slow_mark_names_a_test():
    missing = []
    for node in sorted(SLOW):
        path, name = node.split("::")
        text = (ROOT / path).read_text(encoding="utf-8") if (ROOT / path).is_file() else ""
        if not re.search(rf"^def {re.escape(name)}\(", text, re.M):
            missing.append(node)
    assert len(SLOW) > 10 and missing == []
