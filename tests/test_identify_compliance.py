"""Arm joint compliance as a library effect (issue 33 item 4; ssmm/data/effects/arm_compliance.py):
the regressor against the pipeline's own response to a logged lead, a compliant arm found with
its stiffness, a payload not taken for a compliance, nothing of it written into a model file."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from derive.model import load_model
from ssmm.data import channels as C, signals as S
from ssmm.data import synth
from ssmm.data.apply import apply
from ssmm.data.effects import EFFECTS
from ssmm.data.identify import identify
from ssmm.data.logs import read_log


@pytest.fixture(scope="module")
def model():
    return load_model()


def _blind(path):
    log = read_log(path)
    return dataclasses.replace(log, meta={k: v for k, v in log.meta.items() if k not in ("truth", "source")},
                               extra={})


def test_the_regressor_is_the_pipelines_response_to_a_lead(model):
    """A noise-free log with the arm's logged angle and rate shifted by c tau and c dtau/dt (as a
    compliant joint measured at its actuator logs them): the change of every manipulator joint's
    channel and of the traction channel, through the whole pipeline (smoothing, differentiation,
    inverse dynamics, the wheel forces), is c times the effect's regressor on the unshifted log."""
    log = read_log(synth.make_log(synth.Scenario(duration=20.0, seed=11, noise=synth.Noise.none())))
    c = 2e-7
    sig0 = S.prepare(log, model)
    ch0 = C.channels(sig0, model)
    g = sig0.geom
    jt, jq, jv = g.joint_tau[0], g.joint_q[0], g.joint_v[0]
    q, v = log.q.copy(), log.v.copy()
    q[:, jq] += c * log.tau[:, jt]
    v[:, jv] += c * np.gradient(log.tau[:, jt], log.t)
    ch1 = C.channels(S.prepare(dataclasses.replace(log, q=q, v=v), model), model)
    X = EFFECTS["arm_compliance"].regressors(sig0, {})
    assert set(X) == set(g.joints) | {"traction", "lateral"}
    for j in g.joints + ("traction",):
        m = ch0[j].mask & ch1[j].mask
        d = (ch1[j].values - ch0[j].values)[m]
        x = c * X[j][0][m, 0]
        assert np.std(d) > (10.0 if j in g.joints else 1.0)     # N m, N: the lead shows (the arm's torque ~4e4 N m)
        slope = float(d @ x / (x @ x))
        assert abs(slope - 1.0) < 0.03, (j, slope)
        assert np.corrcoef(d, x)[0, 1] > 0.99


def test_a_compliant_arm_is_found_with_its_stiffness(model):
    """k = 5e5 N m/rad between the arm's actuator and the arm (synth.py's arm_compliance) on a
    30-s log: arm_compliance, c within 15 % of 1/k (a payload was named here before)."""
    log = _blind(synth.make_log(synth.Scenario(duration=30.0, outside={"arm_compliance": {"k": 5e5}}, seed=402)))
    res = identify(log, model)
    assert res["outcome"] == "effect_found"
    assert [e["id"] for e in res["effects"]] == ["arm_compliance"]
    c = res["effects"][0]["parameters"]["c"]
    assert abs(c * 5e5 - 1.0) < 0.15, c


def test_a_payload_is_not_taken_for_a_compliance(model):
    log = _blind(synth.make_log(synth.Scenario(duration=30.0, effects={"payload": {"mass": 600.0}}, seed=403)))
    res = identify(log, model)
    assert [e["id"] for e in res["effects"]] == ["payload"]
    assert abs(res["effects"][0]["parameters"]["mass"] / 600.0 - 1.0) < 0.05


def test_a_compliance_is_reported_not_written_into_the_model(tmp_path):
    """The rigid tree has no term for it: apply writes nothing (and a model file naming it is
    refused: tests/test_data_effects.py)."""
    res = {"outcome": "effect_found", "effects": [{"id": "arm_compliance", "parameters": {"c": 2e-6},
                                                    "uncertainty": {"c": 1e-7}, "measurement": False}]}
    out = apply(tmp_path / "unused.toml", res, "log.csv")
    assert out["effects"] == [] and out["generated"] is None
    assert "nothing applied" in out["note"] and "arm_compliance: identified from logs only" in out["note"]
    assert not EFFECTS["arm_compliance"].in_model and EFFECTS["arm_compliance"].kind == "machine"


def test_a_torque_gain_is_not_a_compliance(model):
    """A torque sensor reading 5 % high looks like a compliance on the arm alone (a residual
    ∝ the torque); the base channels, which a compliance moves too, contradict it."""
    res = identify(_blind(synth.make_log(synth.Scenario(duration=30.0, outside={"torque_gain": {"gain": 0.05}}))),
                   model)
    assert "arm_compliance" not in {e["id"] for e in res["effects"]}
    assert res["outcome"] == "unexplained"


def test_a_joint_torque_at_its_noise_leaves_no_compliance_candidate():
    """Where a joint's torque does not stand above its sensor's noise, the lead's regressor
    would be that noise's own derivative (correlated with the residual's noise): not excited."""
    m = load_model()
    log = read_log(synth.make_log(synth.Scenario(duration=20.0, seed=11)))
    sig = S.prepare(log, m)
    jt = sig.geom.joint_tau[0]
    quiet = dataclasses.replace(sig, tau_raw=sig.tau_raw.copy(), tau_logged=sig.tau_logged.copy())
    rng = np.random.default_rng(0)
    quiet.tau_raw[:, jt] = 5.0 * rng.standard_normal(len(sig.t))       # N m: the sensor's noise alone
    quiet.tau_logged[:, jt] = quiet.smooth(quiet.tau_raw[:, jt])
    X = EFFECTS["arm_compliance"].regressors(quiet, {})
    assert all(not np.any(x) for x, _ in X.values())
    assert any(np.any(x) for x, _ in EFFECTS["arm_compliance"].regressors(sig, {}).values())
