"""Offsets are evidence (ssmm/data/offsets.py): a channel's mean, judged against its standard
error over correlated samples and the noise floor, and stable under the smoothing window, makes
a channel unexplained even when its spread sits at the noise — one tyre 3 % smaller (traction),
an arm joint compliance (the arm torque); the smoothing's own bias on a no-effect log (the arm
at constant speed, a triangular profile) moves with the window and is no evidence."""
from __future__ import annotations

import numpy as np
import pytest

from derive.model import load_model
from ssmm.data import offsets, synth
from ssmm.data.identify import identify, public
from ssmm.data.logs import read_log
from ssmm.data.report import structure_line


@pytest.fixture(scope="module")
def model():
    return load_model()


def _run(model, log):
    res = identify(log, model)
    return res, public(res)


def test_the_standard_error_counts_correlated_samples():
    rng = np.random.default_rng(0)
    t = np.arange(20000) * 0.01
    white = rng.normal(0, 1, len(t))
    smooth = np.convolve(rng.normal(0, 1, len(t) + 99), np.ones(100) / 10, mode="valid")   # sd 1, 100-sample memory
    _, se_w, dof = offsets.mean_and_se(white, t)
    _, se_s, _ = offsets.mean_and_se(smooth, t)
    assert dof == 99                                 # 100 blocks of 2 s
    assert se_w == pytest.approx(1 / np.sqrt(len(t)), rel=0.2)
    assert se_s > 5 * se_w                          # ~100 samples per independent one: ~10x the white SE
    o = offsets.offset(smooth + 0.5, t, floor=1.0, channels=8, alpha=1e-3)
    assert o["significant"] and o["mean"] == pytest.approx(0.5, abs=0.1)
    assert not offsets.offset(smooth, t, floor=1.0, channels=8, alpha=1e-3)["significant"]
    assert not offsets.offset(smooth + 0.05, t, floor=1.0, channels=8, alpha=1e-3)["significant"]  # < 0.1 floor


def test_a_smaller_tyre_leaves_a_traction_offset(model):
    log = read_log(synth.make_log(synth.Scenario(duration=60.0, effects={"wheel_radius": {"s_fl": 0.97}})))
    res, out = _run(model, log)
    assert out["outcome"] == "unexplained" and out["effects"] == [], out
    (tr,) = [u for u in out["unexplained"] if u["channel"] == "traction"]
    assert tr["offset"]["mean"] > 3 * tr["offset"]["se"] and tr["offset"]["mean"] > tr["offset"]["floor"]
    assert set(tr["by_wheel"]) == set(model.drive.wheels)          # the per-wheel split of the offset
    assert "a constant offset +" in structure_line(tr)
    assert "wheel_radius" in {x["id"] for x in out["rejected"]}     # the per-wheel effect was tried


def test_an_arm_compliance_leaves_an_arm_offset(model):
    """The arm's angle measured at the actuator, a 2e6 N m/rad compliance between it and the arm
    (synth.py ``arm_compliance``: the logged angle leads the arm's by tau / k)."""
    log = read_log(synth.make_log(synth.Scenario(duration=60.0, outside={"arm_compliance": {"k": 2e6}}, seed=401)))
    res, out = _run(model, log)
    assert out["outcome"] == "unexplained" and out["effects"] == [], out
    (arm,) = [u for u in out["unexplained"] if u["channel"] == "arm"]
    o = arm["offset"]
    assert o["mean"] < -3 * o["se"]
    assert all(m < 0 and abs(m) > 0.5 * abs(o["mean"]) for m in o["window_means"].values())
    # the same log without the compliance: no offset, nothing missing
    clean = read_log(synth.make_log(synth.Scenario(duration=60.0, seed=401)))
    res0, out0 = _run(model, clean)
    assert out0["outcome"] == "no_significant_effect", out0
    assert not res0["offsets"]["arm"]["significant"]


def test_the_smoothings_own_bias_is_no_offset(model):
    """The arm at constant speed between reversals: a mean arm residual that the window moves.
    (This 240-s log's IMU carries the same kind of bias, −0.03 m/s² in z, which the selection
    names imu_bias — on main before the offset test too; not the arm's business here.)"""
    log = read_log(synth.make_log(synth.Scenario(duration=240.0, effects={}, arm_profile="triangle")))
    res, out = _run(model, log)
    assert out["outcome"] != "unexplained" and "arm" not in res["unexplained_channels"], out
    assert all(e["id"] == "imu_bias" for e in out["effects"])
    o = res["offsets"]["arm"]
    assert o["z"] > o["z_min"] and abs(o["mean"]) > 0.1 * o["floor"]       # it would count at one window
    assert not o["significant"] and min(abs(m) for m in o["window_means"].values()) < 0.5 * abs(o["mean"])


def _sliding(warp=0.0, mu_scale=1.0, wheels=4, seed=0):
    """A hand-made signal set of a skid-steering machine: every wheel sliding in a turning
    direction, the model's loads N_hat, each wheel's longitudinal force its friction under the
    true loads (N_hat plus ``warp`` × the mean load on the first wheel's diagonal, minus on the
    other) with noise."""
    from types import SimpleNamespace
    rng = np.random.default_rng(seed)
    n = 4000
    t = np.arange(n) * 0.01
    left = np.array([True, False, True, False, True, False][:wheels])
    front = np.array([True, True, False, False, False, False][:wheels])
    N_hat = 8000.0 + 2000.0 * np.sin(0.3 * t)[:, None] * np.where(front, 1.0, -1.0)
    sign = np.where(left == front, 1.0, -1.0)
    true = N_hat + warp * 8000.0 * sign
    ang = 0.7 * t[:, None] + np.arange(wheels)
    sdir = np.stack([np.cos(ang), np.sin(ang)], axis=-1)
    fx = -0.8 * mu_scale * true * sdir[..., 0] + rng.normal(0, 300.0, (n, wheels))
    return SimpleNamespace(t=t, N_hat=N_hat, wheel_force=fx, slip=0.5 * sdir, mu=0.8,
                           loaded=np.ones(n, bool), opts=SimpleNamespace(slide_speed=0.05),
                           geom=SimpleNamespace(left=left, front=front))


NAMES = ["wheel_fl", "wheel_fr", "wheel_rl", "wheel_rr"]


def test_a_diagonal_warp_shows_in_each_sliding_wheels_friction():
    use = np.ones(4000, bool)
    none = offsets.diagonal_loads(_sliding(), use, NAMES, 8, 1e-3)
    assert not none["significant"] and abs(none["contrast"]) < 3 * none["se"]
    assert none["gains"] == pytest.approx(dict.fromkeys(NAMES, 1.0), abs=0.02)
    # fl/rr carry 10 % of the mean load less, fr/rl more: c = -4 * 0.1 * 8000 / 8000
    w = offsets.diagonal_loads(_sliding(-0.1), use, NAMES, 8, 1e-3)
    assert w["significant"] and w["light"] == ["wheel_fl", "wheel_rr"]
    assert w["contrast"] == pytest.approx(-0.4, abs=0.05) and w["blocks"] == 20
    assert offsets.diagonal_loads(_sliding(0.1), use, NAMES, 8, 1e-3)["light"] == ["wheel_fr", "wheel_rl"]
    # a changed friction scales every wheel alike: no warp
    mu = offsets.diagonal_loads(_sliding(mu_scale=0.7), use, NAMES, 8, 1e-3)
    assert not mu["significant"] and mu["gains"]["wheel_fl"] == pytest.approx(0.7, abs=0.02)
    # too few sliding blocks, or not four wheels: no test
    assert offsets.diagonal_loads(_sliding(-0.1), use & (np.arange(4000) < 1000), NAMES, 8, 1e-3) is None
    assert offsets.diagonal_loads(_sliding(wheels=6), use, NAMES + ["wheel_ml", "wheel_mr"], 8, 1e-3) is None


def test_the_report_names_the_lighter_diagonal():
    w = offsets.diagonal_loads(_sliding(-0.1), np.ones(4000, bool), NAMES, 8, 1e-3)
    line = structure_line({"channel": "wheel_loads", "warp": w,
                           "wheels": {"pattern": "diagonal", "wheels": w["light"], "evidence": "sliding_friction"}})
    assert line.startswith("wheel_loads:") and "the diagonal wheel_fl / wheel_rr carries less load" in line
    assert "softer or smaller" in line
