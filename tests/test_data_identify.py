"""Identification on simulated logs with an undeclared effect.

The logs come from the simulator (ssmm/sim: the full model with the continuous
rim contact, stepped in C at 1e-4 s) through ssmm/data/synth.py: the nominal
model plus one or two effects the identified model does not declare (through
the simulator's extra-force hook, its ground input, a model variant, or the
logged streams), realistic sensor noise, and a 31-s manoeuvre with forward and
reverse driving, turns and spot turns both ways and arm motion at varying speeds.
Logs are cached (~/.cache/ssmm/data/logs) by their scenario.

For each effect: the right effect is named, its parameter is within 10 %, and
the held-out error falls to near the noise level — the error of the true model
(the same log analysed with the effect declared at its true value).
"""
from __future__ import annotations

import dataclasses
import json

import pytest

from derive import effects as fx
from derive.model import load_model
from derive.validate import Fields
from ssmm.cli import main
from ssmm.data import synth
from ssmm.data.effects import EFFECTS
from ssmm.data.identify import Settings, identify, public
from ssmm.data.logs import read_log
from ssmm.data.log_format import sidecar_name

DURATION = 31.0

# effect -> true parameters; aero_drag at an exaggerated CdA (a realistic 4 m^2 is far below what
# a 31-s log can show at realistic sensor noise: the reported detection limit is about 23 m^2, and
# 40 m^2 is selected but kept in only ~60 % of the bootstrap replicates; 60 m^2 is found)
CASES = {
    "rolling_resistance": {"f_rr": 0.03},
    "arm_viscous_friction": {"b": 1500.0},
    "arm_coulomb_friction": {"c": 500.0},
    "payload": {"mass": 300.0},
    "ground_slope": {"slope_x": 0.05, "slope_y": -0.03},
    "drive_lag": {"T": 0.08},
    "friction_change": {"mu": 0.6},
    "aero_drag": {"CdA": 60.0},
    "imu_bias": {"bx": 0.2, "by": -0.1, "bz": 0.15},
    "time_offset": {"dt": 0.03},
}


def make(effects=None, **kw):
    return synth.make_log(synth.Scenario(duration=DURATION, effects=effects or {}, **kw))


@pytest.fixture(scope="module")
def model():
    return load_model()


@pytest.fixture(scope="module")
def nominal(model):
    log = read_log(make())
    return log, identify(log, model)


def true_model(model, effects):
    vals = {k: fx.validate({k: v}, Fields(), tuple(model.drive.wheels))[k] for k, v in effects.items()
            if not EFFECTS[k].measurement}
    return fx.apply_to_model(dataclasses.replace(model, effects=vals))


def test_no_undeclared_effect(nominal):
    _, res = nominal
    assert res["outcome"] == "no_significant_effect", public(res)
    assert res["effects"] == []


@pytest.mark.parametrize("eid", list(CASES))
def test_each_effect_is_found(eid, model, nominal):
    truth = CASES[eid]
    log = read_log(make({eid: truth}))
    res = identify(log, model)
    out = public(res)
    want = "sensor_artifact" if EFFECTS[eid].measurement else "effect_found"
    assert out["outcome"] == want, out
    assert [e["id"] for e in out["effects"]] == [eid], out
    got = out["effects"][0]["parameters"]
    for k, v in truth.items():
        assert abs(got[k] - v) <= 0.1 * abs(v), (k, got[k], v)
    # held-out error down to the noise level: that of the true model on the same log
    if EFFECTS[eid].measurement:
        floor = nominal[1]["rmse_before"]        # the same noise and motion without the sensor effect
    else:
        floor = identify(log, true_model(model, {eid: truth}), Settings(bootstrap=0))["rmse_before"]
    shown = [c for c in EFFECTS[eid].channels_on(model.drive.manipulator) if c in out["rmse_before"]]
    assert shown
    for c in shown:
        assert out["rmse_after"][c] <= 1.2 * floor[c] + 1e-12, (c, out["rmse_after"][c], floor[c])
    main_ch = max(shown, key=lambda c: out["rmse_before"][c] / floor[c])
    assert out["rmse_before"][main_ch] > 1.1 * out["rmse_after"][main_ch], out


def test_effect_outside_the_library_is_not_named(model):
    """A periodic disturbance torque on the arm (800 N m, 2.3 s) is in no library effect."""
    log = read_log(make(disturbance={"amplitude": 800.0, "period": 2.3}))
    res = identify(log, model)
    assert res["outcome"] == "unexplained", public(res)
    assert res["effects"] == [] and "arm" in res["unexplained_channels"]


def test_two_effects_at_once(model):
    truth = {"arm_viscous_friction": {"b": 1500.0}, "rolling_resistance": {"f_rr": 0.03}}
    res = identify(read_log(make(truth)), model)
    out = public(res)
    assert out["outcome"] == "effect_found"
    got = {e["id"]: e["parameters"] for e in out["effects"]}
    assert set(got) == set(truth)
    for eid, pars in truth.items():
        for k, v in pars.items():
            assert abs(got[eid][k] - v) <= 0.1 * v


def test_confounded_when_the_manoeuvre_cannot_separate(model):
    """Arm moving at a constant speed (triangle): viscous and Coulomb friction look the same."""
    res = identify(read_log(make({"arm_viscous_friction": {"b": 1500.0}}, arm_profile="triangle")), model)
    assert res["outcome"] == "confounded", public(res)
    pair = res["confounded"][0]
    assert set(pair["effects"]) == {"arm_viscous_friction", "arm_coulomb_friction"}
    assert "speed" in pair["separate_by"]


def test_cli_json_and_report(tmp_path, capsys):
    p = make({"arm_coulomb_friction": {"c": 500.0}})
    log = tmp_path / "run.csv"
    log.write_bytes(p.read_bytes())
    assert main(["identify", str(log), "--json", "--report", str(tmp_path / "rep")]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out) == {"outcome", "effects", "unexplained", "rejected", "detection_limits", "rmse_before",
                        "rmse_after", "left_out"}
    assert out["left_out"] == {}                      # round tyres: every channel is usable
    assert out["outcome"] == "effect_found"
    assert set(out["effects"][0]) == {"id", "parameters", "uncertainty", "systematic", "detection_limit", "halves",
                                      "window_halved", "window_doubled"}
    rep = tmp_path / "rep"
    text = (rep / "README.md").read_text()
    assert "arm_coulomb_friction" in text and "Held-out error" in text and "ΔBIC_eff" in text
    assert (rep / "heldout_error.png").is_file() and (rep / "residual_arm.png").is_file()
    assert main(["residual", str(log), "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert {"arm", "traction", "lateral", "rolling", "contact_height"} <= set(r["channels"])
    assert {"rms", "bias", "whiteness_p", "correlation"} <= set(r["channels"]["arm"])


def test_declared_payload_in_the_sidecar(tmp_path, model):
    """The sidecar's declared payload is part of the model's prediction: nothing is missing."""
    p = synth.make_log(synth.Scenario(duration=DURATION, effects={"payload": {"mass": 300.0}}), tmp_path / "p.csv")
    meta = json.loads(sidecar_name(p).read_text())
    meta["payload"] = 300.0
    sidecar_name(p).write_text(json.dumps(meta))
    res = identify(read_log(p), model)
    assert res["outcome"] == "no_significant_effect", public(res)


def test_non_uniform_sampling_without_imu(tmp_path, model):
    """Rows dropped at random (non-uniform time) and no IMU columns: resampled, same decision."""
    import numpy as np

    from ssmm.data.logs import write_log
    log = read_log(make({"arm_viscous_friction": {"b": 1500.0}}))
    keep = np.sort(np.random.default_rng(0).choice(log.n, int(0.8 * log.n), replace=False))
    p = write_log(tmp_path / "sparse.csv", log.t[keep], log.q[keep], log.v[keep], log.tau[keep], None)
    res = identify(read_log(p), model)
    out = public(res)
    assert out["outcome"] == "effect_found" and [e["id"] for e in out["effects"]] == ["arm_viscous_friction"]
    assert abs(out["effects"][0]["parameters"]["b"] - 1500.0) < 150.0
    assert not any(c.startswith("imu") for c in out["rmse_before"])
