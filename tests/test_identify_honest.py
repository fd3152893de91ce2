"""Identification is never confidently wrong: effects outside the library, sensor
artifacts and look-alikes are not named as library effects; the library's own
effects (the torque stream's time offset, turning resistance, tyre radii) are named
with their values; every estimate comes with its systematic check and the log's
detection limit.

The logs come from the simulator through ssmm/data/synth.py with the default
(realistic) sensor noise: position 2 cm, attitude 2 mrad, joint angles 1 mrad,
torques 1 % + 5 N m, 60 s of the exciting manoeuvre.
"""
from __future__ import annotations

import copy
import functools
import json

import pytest

from derive.model import load_model
from ssmm.cli import main
from ssmm.data import synth
from ssmm.data.identify import identify, public
from ssmm.data.logs import read_log
from ssmm.sim.sensors import Noise

DURATION = 60.0


def make(effects=None, outside=None, **kw):
    return synth.make_log(synth.Scenario(duration=DURATION, effects=effects or {}, outside=outside or {}, **kw))


@functools.lru_cache(maxsize=None)
def _identified(path) -> dict:
    return identify(read_log(path), load_model())


def identified(effects=None, outside=None, **kw) -> dict:
    """identify() of the log make(...) with the built-in model: once per log in this module
    (two tests read the same torque-offset log, two the same torque-gain log), a copy each."""
    return copy.deepcopy(_identified(make(effects, outside, **kw)))


@pytest.fixture(scope="module")
def model():
    return load_model()


def test_realistic_sensor_noise_is_the_default():
    n = Noise()
    assert (n.pos, n.att, n.omega, n.vel, n.joint, n.joint_rate, n.tau_rel, n.tau_abs, n.acc) == \
        (0.02, 0.002, 0.005, 0.02, 1e-3, 0.01, 0.01, 5.0, 0.05)
    assert synth.Scenario().noise == n


@pytest.mark.parametrize("eid, truth, outcome, tol", [
    ("torque_time_offset", {"dt": 0.04}, "sensor_artifact", 0.005),
    ("turning_resistance", {"M_tr": 3000.0}, "effect_found", 300.0),
    # both left tyres 6 % smaller (worn or soft): the machine stands on all four; every wheel's
    # radius within 10 % of the deviation, the untouched right ones too (the lateral channel's
    # biased regressor once split front from rear 0.011 wrong)
    ("wheel_radius", {"s_fl": 0.94, "s_rl": 0.94}, "effect_found", 0.006),
])
def test_new_library_effects_are_named(eid, truth, outcome, tol):
    res = identified({eid: truth})
    out = public(res)
    assert out["outcome"] == outcome, out
    assert [e["id"] for e in out["effects"]] == [eid], out
    got = out["effects"][0]
    nominal = 1.0 if eid == "wheel_radius" else 0.0
    for k in got["parameters"]:
        v = truth.get(k, nominal)
        assert abs(got["parameters"][k] - v) <= tol, (k, got["parameters"][k], v)
    for k, v in truth.items():
        # the confidence a user acts on: σ, the systematic check and the detection limit
        assert got["uncertainty"][k] > 0 and got["systematic"][k] >= 0
        assert 0 < got["detection_limit"][k] < abs(v - nominal)
        assert abs(got["parameters"][k] - v) <= 4 * (got["uncertainty"][k] + got["systematic"][k]) + 1e-9
    assert len(got["halves"]) == 2 and set(truth) <= set(got["window_halved"])


def test_torque_delay_is_a_sensor_artifact_never_friction():
    """A 40 ms delay of the torque stream looks like viscous arm friction on the arm alone; it
    is named as what it is, and no physical effect is reported."""
    res = identified({"torque_time_offset": {"dt": 0.04}})
    assert all(e["measurement"] for e in res["effects"]), public(res)
    viscous = res["candidates"]["arm_viscous_friction"]
    assert viscous["dbic"] > 10.0           # the look-alike alone would pass the information criterion ...
    assert "arm_viscous_friction" in {x["id"] for x in res["rejected"]}   # ... and is rejected


@pytest.mark.parametrize("outside, channel", [
    ({"torque_gain": {"gain": 0.05}}, "arm"),        # sensor artifact outside the library
    ({"arm_spring": {"k": 3000.0}}, "arm"),
    ({"brake_drag": {"wheel": 0, "b": 300.0}}, "traction"),
])
def test_outside_the_library_is_unexplained_and_described(outside, channel):
    res = identified(outside=outside)
    out = public(res)
    assert out["outcome"] == "unexplained", out
    assert not [e for e in res["effects"] if not e["measurement"]], out
    assert channel in res["unexplained_channels"]
    u = next(x for x in out["unexplained"] if x["channel"] == channel)
    assert u["spectrum_peak_hz"] > 0 and u["correlates"] and u["best_lag"]["signal"]
    assert out["rejected"] and all(x["reason"] for x in out["rejected"])


def test_a_torque_gain_is_not_a_payload():
    """5 % gain error of the arm's torque sensor: the arm channel alone would read it as a
    payload of some 25 kg, but the wheel loads contradict that mass."""
    res = identified(outside={"torque_gain": {"gain": 0.05}})
    row = res["candidates"]["payload"]
    assert row["dbic"] > 100 and row["consistency_p"] < 1e-3, row
    reason = next(x["reason"] for x in res["rejected"] if x["id"] == "payload")
    assert "disagree" in reason and "arm" in reason


def test_detection_limits_on_a_clean_log(model):
    """On a log with nothing missing, every candidate's estimate lies below the detection limit
    that the log reports for it (else the selection would have been entitled to name it)."""
    res = identify(read_log(make()), model)
    assert res["outcome"] == "no_significant_effect", public(res)
    lim = public(res)["detection_limits"]
    assert set(lim) >= {"payload", "turning_resistance", "torque_time_offset", "wheel_radius"}
    for e, row in res["candidates"].items():
        if not row["excited"]:
            continue
        base = {"friction_change": {"mu": 0.8}}.get(e, {})
        for k, v in row["values"].items():
            dev = v - base.get(k, 1.0 if e == "wheel_radius" else 0.0)
            assert abs(dev) < lim[e][k], (e, k, v, lim[e][k])


def test_cli_prints_what_remains(tmp_path, capsys):
    p = make(outside={"arm_spring": {"k": 3000.0}})
    assert main(["identify", str(p), "--report", str(tmp_path / "rep")]) == 0
    text = capsys.readouterr().out
    assert "outcome: unexplained" in text and "spectrum peak" in text and "tried and rejected" in text
    rep = (tmp_path / "rep" / "README.md").read_text()
    assert "## Unexplained" in rep and "## Tried and rejected" in rep
    assert main(["identify", str(p), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["outcome"] == "unexplained" and out["unexplained"][0]["channel"] == "arm"


def test_stepwise_selection_ends_when_forward_and_backward_tests_disagree():
    """An effect the forward test admits but the backward test rejects (their effective
    sample sizes differ) was added and dropped for ever: the selection of the paper's
    polygon log read without its guard never ended.  A dropped effect is retired."""
    from types import SimpleNamespace
    from ssmm.data.identify import Settings
    from ssmm.data.identify.selection import Selector
    calls = []

    class Stub(Selector):
        def __init__(self):
            self.st, self.pool, self.m = Settings(), ["a", "x"], 2

        def evaluate(self, S, e, tot, ratio, folds=None):
            calls.append((tuple(S), e, folds is not None))
            assert len(calls) < 1000, "stepwise selection does not end"
            return {"dbic": {"a": 50.0, "x": 40.0}[e], "forward": folds is not None}

        def eligible(self, ev, e, check_cv=True):
            # x: admitted by the full-data forward test, rejected whenever judged backward
            return ev["forward"] or e == "a"

    S, trace = Stub().forward(tot=None, ratio={}, folds=[SimpleNamespace()])
    assert S == ["a"]
    assert [e for e, _ in trace] == ["a", "x"]          # the path shows x tried and dropped
    assert sum(1 for _, e, fwd in calls if e == "x" and fwd) == 2   # offered twice: before and after a


def test_a_heavy_payload_is_judged_against_the_loaded_machines_floor(model):
    """600 kg at the bucket tip (the suite's payload/large log): the arm residual left after
    the payload is 2.3x the *unloaded* machine's noise floor — its inertia carries the
    joint-acceleration noise into the arm torque — and the log was called unexplained.
    Judged against the floor of the machine with the payload, it is found."""
    out = public(identify(read_log(make({"payload": {"mass": 600.0}}, seed=107)), model))
    assert out["outcome"] == "effect_found", out
    assert [e["id"] for e in out["effects"]] == ["payload"] and out["unexplained"] == []
    assert abs(out["effects"][0]["parameters"]["mass"] - 600.0) <= 0.03 * 600.0, out["effects"]
