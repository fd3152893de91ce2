"""``ssmm simulate``: the log schema, determinism, plots, bad input (exit 2, one line),
divergence (exit 1, message with the time and the quantity, log kept); scenario
validation and model-variant overrides."""
import math
import textwrap

import numpy as np
import pytest

from ssmm.cli import main
from ssmm.sim import scenario
from ssmm.sim.errors import ScenarioError
from ssmm.sim.log import MEASURED_COLUMNS, SIM_COLUMNS, read_log
from ssmm.sim.variants import apply_overrides

SCHEMA = ("t, x, y, z, qw, qx, qy, qz, wx, wy, wz, vx, vy, vz, q_fl, q_fr, q_rl, q_rr, q_arm, "
          "dq_fl, dq_fr, dq_rl, dq_rr, dq_arm, tau_fl, tau_fr, tau_rl, tau_rr, tau_arm, acc_x, acc_y, acc_z")


def _run(capsys, *argv):
    rc = main(["simulate", "--no-progress", *argv])
    out, err = capsys.readouterr()
    return rc, out, err


def test_log_schema_and_determinism(tmp_path, capsys):
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    for p in (a, b):
        rc, out, err = _run(capsys, "--scenario", "straight", "--duration", "0.5", "--out", str(p))
        assert rc == 0, err
    header = a.read_text().splitlines()[0].split(",")
    assert MEASURED_COLUMNS == [c.strip() for c in SCHEMA.split(",")]
    assert header == MEASURED_COLUMNS + SIM_COLUMNS
    assert a.read_bytes() == b.read_bytes()              # byte-identical
    d = read_log(a)
    assert len(d["t"]) == 51 and d["t"][0] == 0 and d["t"][-1] == 0.5   # 100 Hz, both ends
    np.testing.assert_allclose(np.diff(d["t"]), 0.01, atol=1e-12)
    q = np.stack([d[c] for c in ("qw", "qx", "qy", "qz")])
    np.testing.assert_allclose(np.linalg.norm(q, axis=0), 1, atol=1e-12)
    assert d["vx"][-1] > 0.5 and d["tau_fl"][5] > 0      # driving forward
    assert abs(np.median(d["acc_z"][:5]) - 9.81) < 0.05   # specific force at rest ~ +g


def test_plots(tmp_path, capsys):
    rc, out, err = _run(capsys, "--scenario", "rest", "--duration", "0.2", "--out", str(tmp_path / "r.csv"),
                        "--plot", str(tmp_path / "fig"))
    assert rc == 0, err
    pngs = sorted(p.name for p in (tmp_path / "fig").glob("*.png"))
    assert pngs == ["r_arm.png", "r_normal_forces.png", "r_trajectory.png", "r_velocities.png"]
    assert all((tmp_path / "fig" / p).read_bytes()[:4] == b"\x89PNG" for p in pngs)


def _bad(capsys, tmp_path, *argv):
    rc, out, err = _run(capsys, "--out", str(tmp_path / "x.csv"), *argv)
    lines = err.strip().splitlines()
    assert rc == 2, err
    assert len(lines) == 1 and lines[0].startswith("ssmm: error: "), err
    assert not (tmp_path / "x.csv").exists()
    return lines[0]


def test_unknown_scenario(capsys, tmp_path):
    msg = _bad(capsys, tmp_path, "--scenario", "nope")
    assert "unknown scenario 'nope'" in msg and "straight" in msg


@pytest.mark.parametrize("flag", ["--duration", "--dt"])
def test_negative_duration_or_step(capsys, tmp_path, flag):
    msg = _bad(capsys, tmp_path, "--scenario", "rest", flag, "-0.1")
    assert flag in msg and "positive" in msg


BASE = """
duration = 1.0
[[control]]
joints = ["left"]
type = "torque"
value = { t = [0.0, 1.0], value = [100.0, 100.0] }
"""


@pytest.mark.parametrize("text, field", [
    ("duration = [1.0", "not valid TOML"),
    (BASE.replace("duration = 1.0", "duration = -1.0"), "duration: must be positive"),
    (BASE.replace("duration = 1.0", "duration = 1.0\ndt = -1e-4"), "dt: must be positive"),
    (BASE.replace("duration = 1.0", "duration = 1.0\ndt = 3e-4"), "dt: must divide control_period"),
    (BASE.replace("[100.0, 100.0]", "[100.0, nan]"), "control[0].value.value[1]: must be finite"),
    (BASE.replace("[0.0, 1.0]", "[1.0, 0.5]"), "control[0].value.t[1]: times must be sorted"),
    (BASE.replace('["left"]', '["middle"]'), "control[0].joints: unknown joint or group 'middle'"),
    (BASE.replace('type = "torque"', 'type = "magic"'), "control[0].type: must be one of"),
    (BASE + "speed = 3\n", "control[0].speed: unknown key"),
    (BASE.replace("duration = 1.0", "duration = 1.0\nwind = 3"), "wind: unknown key"),
    (BASE.replace("duration = 1.0", "duration = 1.0\n[model]\nparameters = { nope = 1.0 }"),
     "model.parameters.nope: no such parameter"),
    (BASE.replace("duration = 1.0", "duration = 1.0\n[ground]\nbump = { height = 0.2, x = 1, sigma = 0 }"),
     "ground.bump.sigma: must be positive"),
])
def test_malformed_scenario_file(capsys, tmp_path, text, field):
    f = tmp_path / "bad.toml"
    f.write_text(textwrap.dedent(text))
    msg = _bad(capsys, tmp_path, "--scenario", str(f))
    assert field in msg, msg
    assert str(f) in msg or "model." in msg


def test_divergence_keeps_log(capsys, tmp_path):
    """A drop from 1.5 m with a 1 mm penetration limit: stops at the impact with the
    time and the offending quantity named; the log up to it is kept; exit 1."""
    f = tmp_path / "drop.toml"
    f.write_text(textwrap.dedent("""
        duration = 2.0
        max_penetration = 0.001
        [initial]
        z = 2.15
        settle = 0.0
        [[control]]
        joints = ["arm"]
        type = "pd"
        kp = 2.0e5
        kd = 5.0e4
        target = 0.0
        gravity_compensation = true
    """))
    out = tmp_path / "drop.csv"
    rc = main(["simulate", "--no-progress", "--scenario", str(f), "--out", str(out)])
    _, err = capsys.readouterr()
    assert rc == 1
    line = err.strip().splitlines()[-1]
    assert line.startswith("ssmm: error: simulation diverged at t = ")
    assert "penetration of contact point" in line and "wheel_" in line and str(out) in line
    t_fail = float(line.split("t = ")[1].split(" s")[0])
    assert abs(t_fail - math.sqrt(2 * 1.5 / 9.81)) < 0.02        # when it hits the ground
    d = read_log(out)
    assert 0.5 < d["t"][-1] <= t_fail and d["z"][-1] < 2.15


def test_scenarios_load():
    names = scenario.available()
    for n in ("rest", "straight", "turn_in_place", "arm_raise", "arm_raise_loaded", "bump", "lift_wheel"):
        assert n in names
        s = scenario.load(n)
        assert s.duration > 0 and s.controls
    assert scenario.load("arm_raise_loaded").model == {"parameters": {"payload": 500.0}}
    assert scenario.load("bump").ground == (0.0, 0.0, 0.0, 0.25, 8.0, 0.0, 2.0)


def test_apply_overrides():
    from derive.model import DEFAULT_MODEL
    text = DEFAULT_MODEL.read_text()
    new = apply_overrides(text, {"parameters": {"payload": 500.0}, "contact": {"wheel_contact": "rim",
                                                                               "wheel_points": 64}})
    import tomllib
    doc = tomllib.loads(new)
    assert doc["parameters"]["payload"] == 500.0 and doc["parameters"]["m1"] == 2389.0
    assert doc["contact"]["wheel_contact"] == "rim" and doc["contact"]["wheel_points"] == 64
    assert "# load carried at the bucket tip" in new          # comments kept
    assert len(new.splitlines()) == len(text.splitlines())
    with pytest.raises(ScenarioError, match="model.contact.spin: unknown key"):
        apply_overrides(text, {"contact": {"spin": 1}})
    with pytest.raises(ScenarioError, match="model.parameters.m1: expected a number"):
        apply_overrides(text, {"parameters": {"m1": "heavy"}})
    # an override with the file's own value (damping 1.0e7 written 10000000.0, payload 0 for
    # 0.0, the default rim) changes nothing: the built-in code, no new variant to render
    assert apply_overrides(text, {"contact": {"damping": 10000000.0, "wheel_contact": "rim"},
                                  "parameters": {"payload": 0}}) == text
    assert apply_overrides(text, {"contact": {"damping": 1e3}}) != text


def test_variant_is_cached_and_atomic(tmp_path, monkeypatch):
    """A variant renders once into the cache (here: a stub renderer), atomically."""
    from ssmm.sim import variants
    import ssmm.io as writer
    calls = []

    def fake_regenerate(model, out_dir, force=False, **kw):
        calls.append(out_dir)
        import json
        (out_dir / "c").mkdir(parents=True)
        (out_dir / "c" / "x.c").write_text("int x;\n")
        import hashlib
        (out_dir / f"manifest_{model.name}.json").write_text(json.dumps(
            {"content_hash": "c0de", "files": {"c/x.c": hashlib.sha256(b"int x;\n").hexdigest()}}))
        writer._produced(writer.subset_source(model)).parent.mkdir(parents=True, exist_ok=True)
        writer._produced(writer.subset_source(model)).write_text("c0de\n")
        return True, ["c/x.c"]

    monkeypatch.setenv("SSMM_CACHE", str(tmp_path))
    monkeypatch.setattr(writer, "regenerate", fake_regenerate)
    out1, name, src = variants.variant(None, {"parameters": {"payload": 250.0}})
    out2, _, _ = variants.variant(None, {"parameters": {"payload": 250.0}})
    assert out1 == out2 and len(calls) == 1 and calls[0] != out1
    assert out1.parent == tmp_path / "variants" and (out1 / "c" / "x.c").is_file()
    assert "payload = 250.0" in src.read_text()
    assert not [p for p in out1.parent.iterdir() if p.name.startswith(".")]   # no temp dirs left
    out3, _, _ = variants.variant(None, {})
    from ssmm.backends import GENERATED
    assert out3 == GENERATED


def test_log_reads_as_measured_log(tmp_path, capsys):
    """A simulated log is a valid measured log (same schema; fn_* as known extras)."""
    logs = pytest.importorskip("ssmm.data.logs")
    p = tmp_path / "s.csv"
    rc, out, err = _run(capsys, "--scenario", "straight", "--duration", "0.6", "--out", str(p))
    assert rc == 0, err
    assert logs.COLUMNS == MEASURED_COLUMNS
    log = logs.read_log(p)
    d = read_log(p)
    np.testing.assert_array_equal(log.t, d["t"])
    np.testing.assert_array_equal(log.acc[:, 2], d["acc_z"])
