"""bench/compare.py: lines of two trees' benchmark output paired by their shape, medians over
rounds, and what only one tree printed listed apart."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "bench"))
import compare  # noqa: E402


def test_a_line_pairs_with_the_same_shape_and_its_numbers_are_medians():
    before = [["step 1.0 us  ratio 2.0", "step 3.0 us  ratio 2.0", "header"],
              ["step 1.2 us  ratio 2.0", "step 3.0 us  ratio 2.0", "header"],
              ["step 5.0 us  ratio 2.0", "step 3.0 us  ratio 2.0", "header"]]
    after = [["step 0.5 us  ratio 1.0", "step 3.0 us  ratio 2.0", "header", "new line 7"]] * 3
    pairs, only_b, only_a = compare.pair(before, after)
    assert [p["line"] for p in pairs] == ["step 1.0 us  ratio 2.0", "step 3.0 us  ratio 2.0"]
    assert pairs[0]["before"] == [1.2, 2.0] and pairs[0]["after"] == [0.5, 1.0]       # medians
    assert pairs[1]["before"] == pairs[1]["after"] == [3.0, 2.0]                         # 2nd of its shape
    assert only_b == [] and only_a == ["new line #"]
    text = compare.report("b.py", pairs, only_b, only_a)
    assert "1.2 -> 0.5 (0.42)" in text and "1 with the same figures" in text and "only after:  new line #" in text


def test_numbers_in_exponent_and_signed_form_are_read():
    assert compare.numbers("x -1.5e-3 and +2 and .5") == [-1.5e-3, 2.0, 0.5]
    assert compare.shape("  a 1e-9 b 3  ") == "a # b #"


def test_a_bad_option_is_one_line_and_exit_2():
    for args, word in ((["--before", "no-such-ref"], "--before"), (["--only", "nope.py"], "--only"),
                       (["--rounds", "0"], "--rounds")):
        r = subprocess.run([sys.executable, "bench/compare.py", *args], cwd=ROOT, capture_output=True, text=True)
        assert r.returncode == 2 and f"error: {word}" in r.stderr.splitlines()[-1], r.stderr
