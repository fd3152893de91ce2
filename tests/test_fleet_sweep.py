"""``ssmm sweep`` (ssmm/fleet/sweep.py) on a LocalCluster with 2 workers: the table of a
seeded Monte-Carlo is the serial one byte for byte, a grid over a model parameter
(a model variant) and a scenario setting gives the physics' direction, bad input
is one line with exit 2 and nothing written."""
from __future__ import annotations

import csv
import io

import pytest

from derive.model import DEFAULT_MODEL
from ssmm.cli import main
from ssmm.fleet.sweep import parse_sample, runs, sweep
from ssmm.fleet.sweep_report import table_csv
from ssmm.sim.scenario import find

MC = ["--sample", "slope=uniform(0,0.15)", "--sample", "speed=uniform(1,3)", "--samples", "3", "--duration", "1.5"]


def test_monte_carlo_table_reproducible_serial_and_distributed(tmp_path):
    out = tmp_path / "mc"
    assert main(["sweep", "straight", *MC, "--seed", "7", "--workers", "2", "--out", str(out)]) == 0
    dist = (out / "runs.csv").read_text()
    axes = [parse_sample("slope=uniform(0,0.15)"), parse_sample("speed=uniform(1,3)")]
    plan = runs(axes, 3, 7)
    serial = sweep(str(find("straight")), DEFAULT_MODEL, plan, duration=1.5)
    assert table_csv(serial["runs"], ["slope", "speed"]) == dist
    rows = list(csv.DictReader(io.StringIO(dist)))
    assert len(rows) == 3 and all(r["error"] == "" for r in rows)
    assert all(0 <= float(r["slope"]) <= 0.15 and 1 <= float(r["speed"]) <= 3 for r in rows)
    # the peak pitch is at least the slope's inclination
    assert all(float(r["peak_pitch"]) > 0.9 * float(r["slope"]) for r in rows)
    assert runs(axes, 3, 8) != plan                  # another seed, another sample
    for f in ("sweep.json", "kpi_vs_slope.png", "kpi_vs_speed.png", "failure.png"):
        assert (out / f).stat().st_size > 0


def test_a_model_parameter_monte_carlo_renders_one_variant(tmp_path, monkeypatch):
    """payload, mu and m1 sampled: one model variant with them as run-time parameters serves
    every sample (no rendering per sample); distributed = serial; a sample that is not a
    valid machine (negative base mass) is that run's one-line error, the others run."""
    import ssmm.io
    out = tmp_path / "mc"
    args = ["--sample", "payload=uniform(0,400)", "--sample", "mu=uniform(0.5,0.9)",
            "--sample", "m1=uniform(-400,3000)", "--samples", "5", "--duration", "1.0"]
    rendered = []
    real = ssmm.io.regenerate
    monkeypatch.setattr(ssmm.io, "regenerate", lambda *a, **k: rendered.append(a[0].runtime) or real(*a, **k))
    axes = [parse_sample(a) for a in args[1:6:2]]
    plan = runs(axes, 5, 14)
    monkeypatch.setenv("SSMM_CACHE", str(tmp_path / "cache"))     # nothing rendered yet
    serial = sweep(str(find("straight")), DEFAULT_MODEL, plan, duration=1.0)
    assert rendered == [("damping", "friction", "m1", "payload")]   # one rendering for the five samples
    # (damping: run-time in every variant that has run-time values, ssmm/sim/variants.py)
    # the workers (which inherit this cache) find the variant rendered
    assert main(["sweep", "straight", *args, "--seed", "14", "--workers", "2", "--out", str(out)]) == 0
    dist = (out / "runs.csv").read_text()
    assert table_csv(serial["runs"], ["payload", "mu", "m1"]) == dist
    rows = list(csv.DictReader(io.StringIO(dist)))
    bad = [r for r in rows if float(r["m1"]) <= 0]
    good = [r for r in rows if float(r["m1"]) > 0]
    assert len(bad) == 1 and len(good) == 4         # seed 14 draws one negative mass
    assert all("body[0] (base).mass: must be positive" in r["error"] and "\n" not in r["error"] for r in bad)
    assert all(r["error"] == "" for r in good)
    loads = sorted((float(r["m1"]) + float(r["payload"]), float(r["min_wheel_load"])) for r in good)
    assert len({round(w) for _, w in loads}) == len(loads)   # every sample its own machine


def test_grid_over_payload_and_slope(tmp_path):
    """300 kg at the bucket tip unloads the rear wheels: a lower minimum wheel load."""
    out = tmp_path / "grid"
    assert main(["sweep", "straight", "--param", "payload=0:300:2", "--param", "slope=0:0.1:2",
                 "--duration", "1.5", "--workers", "2", "--out", str(out)]) == 0
    rows = list(csv.DictReader(io.StringIO((out / "runs.csv").read_text())))
    assert [(float(r["payload"]), float(r["slope"])) for r in rows] == [(0, 0), (0, 0.1), (300, 0), (300, 0.1)]
    assert all(r["error"] == "" and r["failed"] == "0" for r in rows)
    load = {(float(r["payload"]), float(r["slope"])): float(r["min_wheel_load"]) for r in rows}
    assert load[(300, 0)] < load[(0, 0)] and load[(300, 0.1)] < load[(0, 0.1)]
    assert float(rows[0]["path_error"]) < 1e-9        # the nominal run itself


@pytest.mark.parametrize("args, message", [
    (["--param", "paylod=0:1:2"], "--param paylod: unknown parameter (did you mean 'payload'?)"),
    (["--param", "payload=0:100:0"], "empty range (N = 0"),
    (["--param", "payload=100:0:3"], "empty range (HI 0 < LO 100)"),
    (["--param", "payload=0:x:3"], "HI must be a number"),
    (["--sample", "mu=uniform(0.8,0.5)", "--samples", "2"], "empty range"),
    (["--sample", "mu=beta(1,2)", "--samples", "2"], "unknown distribution 'beta'"),
    (["--sample", "mu=uniform(0.5,0.8)"], "--samples: must be a whole number >= 1"),
    (["--param", "mu=0.5:0.8:2", "--sample", "slope=uniform(0,1)", "--samples", "2"], "exclude each other"),
    ([], "give --param"),
    (["--param", "mu=0.5:0.8:2", "--scheduler", "tcp://127.0.0.1:9", "--connect-timeout", "1"],
     "--scheduler: tcp://127.0.0.1:9"),
])
def test_bad_input_one_line_exit_2_nothing_written(args, message, tmp_path, capsys):
    out = tmp_path / "out"
    capsys.readouterr()
    assert main(["sweep", "straight", *args, "--duration", "1", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("ssmm: error: ") and message in err[0], err
    assert not out.exists()


def test_speed_needs_a_speed_control(tmp_path, capsys):
    assert main(["sweep", "rest", "--param", "speed=1:2:2", "--out", str(tmp_path / "o")]) == 2
    assert "no wheel-speed control" in capsys.readouterr().err
