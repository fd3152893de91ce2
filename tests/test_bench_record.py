"""`make bench` writes what the benchmarks print to one file with the commit, the date and the
machine (bench/record.py): the file the docs quote.  Tested on two stand-in benchmarks (one
failing), not on the real ones (those are long and their figures are not a test's business)."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "bench"))
import record  # noqa: E402


def test_the_results_file_has_commit_date_machine_and_every_output(tmp_path, capsys):
    (tmp_path / "bench").mkdir()
    (tmp_path / "bench" / "fast.py").write_text("import sys\nprint('fd  123 ns/call', sys.argv[1:])\n")
    (tmp_path / "bench" / "broken.py").write_text("print('half way')\nraise SystemExit(3)\n")
    (tmp_path / "bench" / "long.py").write_text("raise SystemExit('must not run in --quick')\n")
    benches = [("fast.py", ["--full"], ["--short"]), ("broken.py", [], []), ("long.py", [], None)]
    out = tmp_path / "res" / "results.md"
    assert record.record(benches, out, quick=True, cwd=tmp_path) == 1          # broken.py failed
    text = out.read_text()
    assert "- commit: unknown (not a git checkout)" in text and "- mode: quick" in text
    assert "- date: 20" in text and " UTC" in text and " cores" in text and "Python " in text
    assert "fd  123 ns/call ['--short']" in text and "python bench/fast.py --short`: exit status 0" in text
    assert "python bench/broken.py`: exit status 3" in text and "half way" in text
    assert "long.py" not in text                                             # no quick mode: left out
    assert "fd  123 ns/call" in capsys.readouterr().out                      # shown while it runs
    assert record.record(benches[:1], out, quick=False, cwd=tmp_path) == 0
    assert "['--full']" in out.read_text() and "broken" not in out.read_text()
    assert not list(out.parent.glob(".*.tmp"))


def test_the_commit_is_the_checkouts():
    head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True, text=True).stdout.strip()
    if not head:
        pytest.skip("not a git checkout")
    assert record.commit(ROOT).split()[0] == head


def test_every_benchmark_of_make_bench_exists_and_only_names_them():
    assert all((ROOT / "bench" / name).is_file() for name, *_ in record.BENCHES)
    assert "record.py" in (ROOT / "Makefile").read_text()
    with pytest.raises(SystemExit):
        record.main(["--only", "bench_nothing.py"])
