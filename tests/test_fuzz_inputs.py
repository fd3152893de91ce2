"""Seeded fuzz of every input: model files, scenario files, NMPC task files,
measured logs and CLI options, mutated by a fixed-seed mutator.  Each case either
loads or fails with the project's own error — one line naming the file — never
another exception (a traceback), never a file written; the run is time-bounded.
The validators are called in-process (the CLI turns their errors into exit 2)."""
from __future__ import annotations

import contextlib
import io
import random
import time
from pathlib import Path

import numpy as np
import pytest

from derive.model import DEFAULT_MODEL, ROOT, ModelError, load_model
from ssmm.cli import main
from ssmm.data.errors import LogError
from ssmm.data.logs import STATE_COLUMNS, IMU_COLUMNS, read_log
from ssmm.mpc.task import SCENARIOS as TASKS
from ssmm.mpc.task import TaskError, load_task
from ssmm.sim import scenario
from ssmm.sim.errors import ScenarioError

SEED = 12
HOSTILE = ["[]", "{}", "[1, 2]", "[[1]]", "{ a = 1 }", '"x"', '"l6**l6**l6**l6**l6"', '"m1**m1**m1"',
           '"exp(exp(m1))"', '"1/0"', '"__import__"', "1e308", "-1e308", "nan", "inf", "-inf", "-1", "0",
           "1e300", "true", '""', "100000000", "-0.0", "1", "3", "0.5", '"rim"', '"points"', '"free"',
           '"arm"', '["x", 1]', '[["z", "pi"]]', "2389.0", '"sqrt(-1)"', '"log(0)"', '"m6 * 1e300"']
CASES = {"model": 800, "scenario": 450, "task": 450, "log": 450, "cli": 120, "size": 60}


def mutate_toml(text: str, rng: random.Random) -> str:
    lines = text.splitlines()
    for _ in range(rng.choice([1, 1, 1, 2, 3])):
        op = rng.random()
        idx = [i for i, ln in enumerate(lines) if "=" in ln and not ln.lstrip().startswith("#")]
        if op < 0.7 and idx:
            i = rng.choice(idx)
            key = lines[i].split("=", 1)[0]
            lines[i] = f"{key}= {rng.choice(HOSTILE)}"
        elif op < 0.8 and lines:
            del lines[rng.randrange(len(lines))]
        elif op < 0.88 and lines:
            i = rng.randrange(len(lines))
            lines.insert(i, lines[i])
        elif op < 0.94:
            cut = rng.randrange(max(1, len("\n".join(lines))))
            return "\n".join(lines)[:cut]
        else:
            lines.insert(rng.randrange(len(lines) + 1), rng.choice(["[", "x = = 1", "\x00", "[[body]]", "]]"]))
    return "\n".join(lines) + "\n"


def _one_line(msg: str, path: Path):
    assert "\n" not in msg.strip(), msg
    assert str(path) in msg, msg
    assert "np.float64" not in msg and "Traceback" not in msg, msg


def _files(d: Path):
    return sorted(p.name for p in d.iterdir())


def _run(kind, sources, loader, errors, rng, d, n):
    ok = bad = 0
    t0 = time.perf_counter()
    for k in range(n):
        src = rng.choice(sources)
        path = d / f"{kind}_{k % 7}{src.suffix}"
        path.write_text(mutate_toml(src.read_text(), rng))
        before = _files(d)
        tc = time.perf_counter()
        try:
            loader(path)
            ok += 1
        except errors as exc:
            _one_line(str(exc), path)
            bad += 1
        except Exception as exc:      # a traceback for the user
            raise AssertionError(f"{kind} case {k}: {exc.__class__.__name__}: {exc}\n{path.read_text()}") from exc
        assert time.perf_counter() - tc < 10.0, f"{kind} case {k} took too long"
        assert _files(d) == before, f"{kind} case {k} wrote files"
    return ok, bad, time.perf_counter() - t0


@pytest.fixture(scope="module")
def stats():
    out = {}
    yield out
    total = sum(o + b for o, b, _ in out.values())
    print(f"\nfuzz: {total} cases, " + ", ".join(f"{k} {o}+{b} in {t:.1f}s" for k, (o, b, t) in out.items()))


def test_fuzz_model_files(tmp_path, stats):
    rng = random.Random(SEED)
    srcs = [DEFAULT_MODEL] + [p for p in sorted((ROOT / "models").glob("*.toml")) if p != DEFAULT_MODEL][:2]
    stats["model"] = _run("model", srcs, load_model, ModelError, rng, tmp_path, CASES["model"])


def test_fuzz_scenario_files(tmp_path, stats):
    rng = random.Random(SEED + 1)
    srcs = sorted((ROOT / "scenarios").glob("*.toml"))
    stats["scenario"] = _run("scenario", srcs, lambda p: scenario.load(str(p)), ScenarioError, rng, tmp_path,
                             CASES["scenario"])


def test_fuzz_task_files(tmp_path, stats):
    rng = random.Random(SEED + 2)
    srcs = sorted(TASKS.glob("*.toml"))
    stats["task"] = _run("task", srcs, lambda p: load_task(str(p)), TaskError, rng, tmp_path, CASES["task"])


def _log_text(n=300):
    t = np.arange(n) * 0.01
    cols = {c: np.zeros(n) for c in STATE_COLUMNS + IMU_COLUMNS}
    cols["t"], cols["qw"], cols["z"], cols["acc_z"] = t, np.ones(n), np.full(n, 0.65), np.full(n, 9.81)
    head = ",".join(cols)
    rows = [",".join(repr(float(cols[c][i])) for c in cols) for i in range(n)]
    return head, rows


LOG_HOSTILE = ["nan", "inf", "1e300", "-1e300", "abc", "", "1e", "0x10", "1,2", "None", "1e5", "-7"]


def mutate_log(rng, head, rows):
    head, rows = head.split(","), list(rows)
    for _ in range(rng.choice([1, 1, 2])):
        op = rng.random()
        if op < 0.55:
            i, j = rng.randrange(len(rows)), rng.randrange(len(head))
            f = rows[i].split(",")
            f[j] = rng.choice(LOG_HOSTILE)
            rows[i] = ",".join(f)
        elif op < 0.65:
            j = rng.randrange(len(head))
            head[j] = rng.choice(["", "tt", head[(j + 1) % len(head)], head[j] + "x"])
        elif op < 0.75:
            rows = rows[:rng.randrange(len(rows))]
        elif op < 0.85:                                   # a gap of up to an hour
            i = rng.randrange(1, len(rows))
            gap = rng.choice([0.5, 60.0, 3600.0])
            rows = rows[:i] + [",".join([repr(float(r.split(",")[0]) + gap)] + r.split(",")[1:]) for r in rows[i:]]
        elif op < 0.93:
            i = rng.randrange(len(rows))
            rows.insert(i, rows[i])
        else:
            i = rng.randrange(len(rows))
            rows[i] = rows[i][:rng.randrange(len(rows[i]) + 1)]
    return ",".join(head) + "\n" + "\n".join(rows) + "\n"


def test_fuzz_logs(tmp_path, stats):
    rng = random.Random(SEED + 3)
    head, rows = _log_text()
    ok = bad = 0
    t0 = time.perf_counter()
    for k in range(CASES["log"]):
        path = tmp_path / f"log_{k % 5}.csv"
        path.write_text(mutate_log(rng, head, rows))
        before = _files(tmp_path)
        try:
            log = read_log(path)
            assert np.all(np.isfinite(log.q)) and np.all(np.diff(log.t) > 0)
            ok += 1
        except LogError as exc:
            _one_line(str(exc), path)
            bad += 1
        assert _files(tmp_path) == before
    stats["log"] = (ok, bad, time.perf_counter() - t0)


def test_fuzz_cli_options(tmp_path, stats):
    """Bad option values through ssmm.cli.main: exit 2, one error line, nothing written."""
    rng = random.Random(SEED + 4)
    head, rows = _log_text()
    log = tmp_path / "ok.csv"
    log.write_text(head + "\n" + "\n".join(rows) + "\n")
    (tmp_path / "afile").write_text("x")
    (tmp_path / "adir").mkdir()
    bad_num = ["nan", "-1", "0", "abc", "inf", "-inf", "1e309", "", "[]", "-0"]
    t0 = time.perf_counter()
    n = 0
    for k in range(CASES["cli"]):
        choice = rng.randrange(6)
        v = rng.choice(bad_num)
        argv = [["residual", str(log), "--window", v], ["identify", str(log), "--holdout", v],
                ["identify", str(log), "--bootstrap", rng.choice(["-1", "abc", "1.5"])],
                ["urdf", "--out", str(tmp_path / "adir")],
                ["regenerate", "--out", str(tmp_path / "afile")],
                ["simulate", "--scenario", rng.choice(["nope", str(tmp_path / "afile"), str(tmp_path / "adir")]),
                 "--out", str(tmp_path / "o.csv")]][choice]
        before = _files(tmp_path)
        err = io.StringIO()
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            try:
                rc = main(argv)
            except SystemExit as exc:         # argparse: usage + one error line
                rc = exc.code
        lines = [ln for ln in err.getvalue().strip().splitlines() if not ln.startswith(("usage:", " "))]
        assert rc == 2, (argv, err.getvalue())
        assert len(lines) == 1 and "error" in lines[0] and "Traceback" not in err.getvalue(), (argv, err.getvalue())
        assert "np.float64" not in lines[0]
        assert _files(tmp_path) == before, argv
        n += 1
    stats["cli"] = (0, n, time.perf_counter() - t0)


RUN_CASES = 40


def test_fuzz_scenario_runs(tmp_path, stats):
    """Mutated scenario files that load are simulated for 0.3 s through ssmm.cli.main: each
    ends with exit 0 (log written), 1 (one line 'simulation diverged … at t = …' naming the
    quantity, the log up to it kept — none when it diverged while settling) or 2 (one line, nothing written) — never a traceback,
    each within a time bound."""
    rng = random.Random(SEED + 5)
    srcs = sorted((ROOT / "scenarios").glob("*.toml"))
    codes = {0: 0, 1: 0, 2: 0}
    t0 = time.perf_counter()
    k = 0
    while sum(codes.values()) < RUN_CASES:
        k += 1
        path = tmp_path / f"run_{k % 5}.toml"
        text = mutate_toml(rng.choice(srcs).read_text(), rng)
        if rng.random() < 0.3:             # valid but harsh: a tight penetration limit
            text = f"max_penetration = {rng.choice(['1e-07', '1e-06', '2e-05'])}\n" + text
        path.write_text(text)
        try:
            scenario.load(str(path))
        except ScenarioError:
            continue                       # the load fuzz above covers these
        out = tmp_path / "run.csv"
        out.unlink(missing_ok=True)
        err = io.StringIO()
        tc = time.perf_counter()
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            try:
                rc = main(["simulate", "--no-progress", "--scenario", str(path), "--duration", "0.3",
                           "--out", str(out)])
            except Exception as exc:       # a traceback for the user
                raise AssertionError(f"run case {k}: {exc.__class__.__name__}: {exc}\n{path.read_text()}") from exc
        assert time.perf_counter() - tc < 60.0, f"run case {k} took too long\n{path.read_text()}"
        lines = [ln for ln in err.getvalue().splitlines() if ln.startswith("ssmm: error")]
        assert rc in codes, (rc, err.getvalue())
        if rc == 0:
            assert out.is_file() and not lines, err.getvalue()
        else:
            assert len(lines) == 1 and "np.float64" not in lines[0], err.getvalue()
        if rc == 1:                        # the log up to the divergence is kept (none while settling)
            assert lines[0].startswith("ssmm: error: simulation diverged "), lines
            assert out.is_file() != ("during settling" in lines[0]), lines
        if rc == 2:
            assert not out.exists(), lines
        codes[rc] += 1
    stats["run"] = (codes[0], codes[1] + codes[2], time.perf_counter() - t0)
    assert codes[0] > 0 and codes[1] > 0   # the fuzz exercises real runs and divergences, not only refusals


def test_fuzz_run_sizes(tmp_path, stats, monkeypatch):
    """Hostile run sizes (issue 30): steps, steps per control period, log rows, bootstrap
    replicates, workers, sweep runs, seeds.  Each is refused in one line naming the option
    or field (exit 2, nothing written) or, within the limits, runs to the end quickly: with
    SSMM_MAX_STEPS at 2e5 no accepted simulation can take long."""
    monkeypatch.setenv("SSMM_MAX_STEPS", "2e5")
    rng = random.Random(SEED + 6)
    src = (ROOT / "scenarios" / "rest.toml").read_text()
    numbers = {"dt": ["1e-12", "1e-9", "1e-8", "2.5e-4", "5e-4", "1e-3"],
               "duration": ["1e9", "1e6", "1e3", "0.2", "0.05"],
               "log_rate": ["1e-9", "1e-3", "0.5", "100.0", "1000.0"]}
    d = tmp_path / "w"
    d.mkdir()
    n = {0: 0, 1: 0, 2: 0}
    t0 = time.perf_counter()
    for k in range(CASES["size"]):
        kind = rng.randrange(3)
        out = d / "o.csv"
        if kind == 0:
            text = src
            for key, vals in numbers.items():
                if rng.random() < 0.6:         # as written: some cases run
                    continue
                text = text.replace(next(ln for ln in src.splitlines() if ln.startswith(f"{key} = ")),
                                    f"{key} = {rng.choice(vals)}")
            f = tmp_path / "s.toml"
            f.write_text(text)
            argv = ["simulate", "--no-progress", "--scenario", str(f), "--out", str(out)]
            if rng.random() < 0.3:
                argv += ["--duration", rng.choice(numbers["duration"])]
        elif kind == 1:
            big = str(10 ** rng.randint(5, 12))
            argv = rng.choice([["identify", "x.csv", "--bootstrap", big],
                               ["identify", "x.csv", "y.csv", "--workers", big, "--out", str(d / "f")],
                               ["sweep", "rest", "--param", f"payload=0:600:{big}", "--out", str(d / "s")],
                               ["sweep", "rest", "--sample", "mu=uniform(0.3,0.9)", "--samples", big,
                                "--out", str(d / "s")]])
        else:
            argv = rng.choice([["identify", "x.csv"], ["sweep", "rest", "--sample", "mu=uniform(0.3,0.9)",
                               "--samples", "2", "--out", str(d / "s")],
                               ["simulate", "--scenario", "rest", "--sensor-noise", "--out", str(out)]])
            argv += ["--seed", str(-rng.randint(1, 10 ** 6))]
        err = io.StringIO()
        tc = time.perf_counter()
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            try:
                rc = main(argv)
            except SystemExit as exc:
                rc = exc.code
        text = err.getvalue()
        assert time.perf_counter() - tc < 30, (argv, text)
        assert "Traceback" not in text and rc in n, (argv, rc, text)
        lines = [ln for ln in text.strip().splitlines() if ln.startswith("ssmm: error")]
        if rc == 2:
            assert len(lines) == 1 and any(w in lines[0] for w in ("--", "dt", "duration", "log_rate")), (argv, text)
            assert not list(d.iterdir()), (argv, text)
        else:                              # ran: to the end, or diverged (a coarse step), the log kept
            assert (not lines) if rc == 0 else (len(lines) == 1 and "simulation diverged" in lines[0]), (argv, text)
            for p in d.iterdir():
                p.unlink()
        n[rc] += 1
    stats["size"] = (n[0] + n[1], n[2], time.perf_counter() - t0)
    assert n[0] > 0 and n[2] > 0
