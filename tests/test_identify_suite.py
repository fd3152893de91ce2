"""The identification benchmark suite (bench/identify_suite.py): the scoring on hand-made
results (no simulation), the suite's composition, the blind log identify sees, and the
quick suite end to end (three 20-s logs through worker processes, table and JSON)."""
from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

from derive.validate import Fields

BENCH = Path(__file__).resolve().parent.parent / "bench"
sys.path.insert(0, str(BENCH))

import bench_identify  # noqa: E402
import identify_suite as suite  # noqa: E402

NONE = {"effects": {}, "outside": {}, "disturbance": None}


def row(outcome, effects=(), magnitude="", engine="synth"):
    """A finished worker row with a hand-made result: effects = [(id, parameters)]."""
    return {"case": {"name": "hand", "magnitude": magnitude, "engine": engine, "effects": {}, "outside": {}},
            "result": {"outcome": outcome, "effects": [{"id": e, "parameters": p, "uncertainty": {}}
                                                       for e, p in effects], "unexplained": []}}


def truth(effects=None, outside=None):
    return {"effects": effects or {}, "outside": outside or {}, "disturbance": None}


def test_no_effect_log_with_an_effect_is_a_false_alarm_and_a_wrong_name():
    s = suite.score(NONE, row("effect_found", [("rolling_resistance", {"f_rr": 0.01})]))
    assert s["class"] == "none" and s["expected_outcome"] == "no_significant_effect"
    assert s["false_alarm_name"] and s["false_alarm_outcome"]
    assert s["wrong"] == ["rolling_resistance"] and not s["correct"]


def test_no_effect_log_unexplained_is_a_false_alarm_by_outcome_only():
    s = suite.score(NONE, row("unexplained"))
    assert s["false_alarm_outcome"] and not s["false_alarm_name"] and not s["wrong"] and not s["correct"]
    clean = suite.score(NONE, row("no_significant_effect"))
    assert clean["correct"] and not clean["false_alarm_outcome"] and not clean["false_alarm_name"]


def test_wrong_name_beside_the_right_one_and_parameter_error():
    t = truth({"arm_viscous_friction": {"b": 2000.0}})
    s = suite.score(t, row("confounded", [("arm_viscous_friction", {"b": 2100.0}),
                                          ("arm_coulomb_friction", {"c": 50.0})], "large"))
    assert s["detected"] == ["arm_viscous_friction"] and s["wrong"] == ["arm_coulomb_friction"]
    assert not s["missed"] and not s["correct"] and not s["false_alarm_name"]
    assert s["param_errors"] == {"arm_viscous_friction": {"b": pytest.approx(0.05)}}


def test_parameter_errors_against_the_deviation_from_nominal():
    # a radius ratio: |s_hat - s| / |s - 1|; an untouched wheel against the effect's largest deviation
    wr = suite.param_errors("wheel_radius", {"s_fl": 0.94, "s_rl": 0.94},
                            {"s_fl": 0.945, "s_fr": 1.003, "s_rl": 0.94, "s_rr": 1.0})
    assert wr == pytest.approx({"s_fl": 0.005 / 0.06, "s_fr": 0.003 / 0.06, "s_rl": 0.0, "s_rr": 0.0})
    assert suite.param_errors("friction_change", {"mu": 0.5}, {"mu": 0.52}) == pytest.approx({"mu": 0.04})
    # a slope: z0 (0 in the truth) against the larger slope
    gs = suite.param_errors("ground_slope", {"slope_x": 0.08, "slope_y": -0.05},
                            {"slope_x": 0.076, "slope_y": -0.05, "z0": 0.008})
    assert gs == pytest.approx({"slope_x": 0.05, "slope_y": 0.0, "z0": 0.1})


def test_outside_and_artifacts_must_name_nothing():
    s = suite.score(truth(outside={"arm_spring": {"k": 3000.0}}), row("effect_found", [("payload", {"mass": 90.0})]))
    assert s["class"] == "outside" and s["expected_outcome"] == "unexplained" and s["wrong"] == ["payload"]
    g = suite.score(truth(outside={"torque_gain": {"gain": 0.05}}), row("unexplained"))
    assert g["class"] == "artifact_out" and g["correct"]
    a = suite.score(truth({"imu_bias": {"bx": 0.2, "by": -0.1, "bz": 0.15}}), row("effect_found", [
        ("imu_bias", {"bx": 0.2, "by": -0.1, "bz": 0.15})], "small"))
    assert a["class"] == "artifact_in" and a["expected_outcome"] == "sensor_artifact" and not a["correct"]
    assert suite.expected_class(truth({"payload": {"mass": 300.0}, "drive_lag": {"T": 0.08}})) == "pair"


def test_summary_rates_and_targets():
    scored = [suite.score(NONE, row("no_significant_effect")),
              suite.score(NONE, row("effect_found", [("drive_lag", {"T": 0.01})])),
              suite.score(truth({"payload": {"mass": 600.0}}), row("effect_found", [("payload", {"mass": 612.0})],
                                                                   "large")),
              suite.score(truth({"payload": {"mass": 150.0}}), row("no_significant_effect", magnitude="small")),
              suite.score(truth(outside={"brake_drag": {"wheel": 0, "b": 150.0}}), row("unexplained"))]
    summ = suite.summary(scored, [1.0, 2.0, 3.0])
    assert summ["detection_large"] == {"hits": 1, "total": 1, "rate": 1.0}
    assert summ["detection_small"] == {"hits": 0, "total": 1, "rate": 0.0}
    assert summ["false_alarm_name"]["rate"] == 0.5 and summ["false_alarm_outcome"]["rate"] == 0.5
    assert summ["wrong_name"] == {"hits": 1, "total": 5, "rate": 0.2}
    assert summ["param_error_median"] == pytest.approx(0.02) and summ["param_errors"] == 1
    assert summ["identify_s_median"] == 2.0
    verd = suite.verdicts(summ)
    assert verd["wrong_name_rate"]["met"] is False and verd["detection_large"]["met"] is True
    assert verd["false_alarm_name"]["met"] is False and verd["false_alarm_outcome"]["value"] == 0.5
    assert verd["detection_small"]["met"] is False and verd["param_error_worst"]["met"] is True
    table = suite.confusion_table(summ, verd)
    assert "| wrong name" in table and "20 % (1/5)" in table and "MISSED" in table


def test_the_suite_covers_the_issue():
    from ssmm.data.effects import EFFECTS
    from derive.model import load_model
    from ssmm.data.synth import OUTSIDE
    cs = suite.cases()
    assert len(cs) >= 40
    none = [c for c in cs if not c.effects and not c.outside and c.engine == "synth"]
    assert len({c.manoeuvre for c in none}) >= 4 and len(none) >= 8
    assert len({(c.manoeuvre, c.seed) for c in none}) == len(none)
    # (a plant's compliance is synth.py's outside one, the library's arm_compliance: library_truth)
    truths = [(suite.library_truth({"effects": c.effects, "outside": c.outside}), c) for c in cs]
    single = {(next(iter(t["effects"])), c.magnitude) for t, c in truths
              if len(t["effects"]) == 1 and not t["outside"] and not c.spoil and not c.model}
    assert single == {(e, m) for e in EFFECTS for m in ("small", "large")}
    assert sum(len(c.effects) == 2 for c in cs) >= 4
    assert {k for c in cs for k in c.outside} == set(OUTSIDE)
    assert {k for t, _ in truths for k in t["outside"]} == set(OUTSIDE) - {"arm_compliance"}
    assert sum(c.engine == "mujoco" for c in cs) >= 2
    assert len({c.name for c in cs}) == len(cs)
    for eid, (small, large) in suite.MAGNITUDES.items():        # inside the effects' physical bounds
        params = {p.name: p for p in EFFECTS[eid].for_model(load_model()).params}
        for mag in (small, large):
            for k, v in mag.items():
                params[k].check(f"{eid}.{k}", v, Fields())
        nominal = {k: (p.default or 0.0) for k, p in params.items()}
        if eid == "friction_change":
            nominal["mu"] = load_model().contact.friction
        dev = [max(abs(m[k] - nominal[k]) for k in m) for m in (small, large)]
        assert dev[0] < dev[1], eid


def test_the_suite_has_the_soft_tyres_sensor_limits_frames_and_unchecked_channels():
    cs = {c.name: c for c in suite.cases()}
    soft = [c for c in cs.values() if c.tyre_stiffness]
    assert {c.engine for c in soft} == {"mujoco"} and {c.magnitude for c in soft} == {"small", "large"}
    assert sorted(f for c in soft for f in c.tyre_stiffness.values()) == pytest.approx([0.1, 1 / 3])
    kinds = {k for c in cs.values() for k in c.spoil}
    assert {"clip_acc", "pin_torque", "drop_rows", "imu_yaw", "odom_offset", "no_imu"} <= kinds
    paper = [c for c in cs.values() if c.model]
    assert paper and all(c.unobservable and set(c.unobservable) <= set(c.effects) for c in paper)
    assert not [c for c in suite.cases(mujoco=False) if c.engine == "mujoco"]


def _fake_log(n=2000):
    from types import SimpleNamespace
    rng = np.random.default_rng(0)
    t = np.arange(n) * 0.01
    return SimpleNamespace(t=t, q=rng.normal(size=(n, 9)), v=rng.normal(size=(n, 8)),
                           tau=rng.normal(size=(n, 6)), acc=rng.normal(0, 1, (n, 3)) + [0, 0, 9.81])


def test_spoil_does_what_a_sensor_does():
    from derive.model import load_model
    model, log = load_model(), _fake_log()
    g0 = suite.G0
    t, q, v, tau, acc = suite.spoil(log, {"clip_acc": {"axis": "z", "limit": g0}}, model, 1)
    assert acc[:, 2].max() == g0 and np.mean(acc[:, 2] == g0) > 0.3 and log.acc[:, 2].max() > g0   # a copy
    np.testing.assert_array_equal(acc[:, :2], log.acc[:, :2])
    k = list(model.joint_names).index("arm")
    _, _, _, tau, _ = suite.spoil(log, {"pin_torque": {"joint": "arm", "quantile": 0.9}}, model, 1)
    assert np.mean(tau[:, k] == tau[:, k].max()) == pytest.approx(0.1, abs=0.002)
    t, q, v, tau, acc = suite.spoil(log, {"drop_rows": {"share": 0.01}}, model, 1)
    assert len(t) == len(q) == len(tau) == len(acc) == 2000 - 20 and t[0] == 0.0 and t[-1] == log.t[-1]
    _, _, _, _, acc = suite.spoil(log, {"imu_yaw": {"deg": 90.0}}, model, 1)
    np.testing.assert_allclose(acc[:, 0], log.acc[:, 1], atol=1e-12)     # axes yawed +90: x reads the base's y
    np.testing.assert_allclose(acc[:, 1], -log.acc[:, 0], atol=1e-12)
    _, q, _, _, _ = suite.spoil(log, {"odom_offset": {"dz": -0.65}}, model, 1)
    np.testing.assert_allclose(q[:, 2], log.q[:, 2] - 0.65)
    assert suite.spoil(log, {"no_imu": {}}, model, 1)[4] is None
    with pytest.raises(ValueError, match="unknown kind"):
        suite.spoil(log, {"gremlin": {}}, model, 1)


def srow(outcome, effects=(), magnitude="", engine="synth", **result):
    r = row(outcome, effects, magnitude, engine)
    r["result"].update(result)
    return r


def test_a_sensor_case_needs_its_finding_and_the_outcome_of_what_is_left():
    clip = {**NONE, "sensor": {"clip_acc": {"axis": "z", "limit": suite.G0}}}
    assert suite.expected_class(clip) == "sensor" and suite.expected_outcome(clip) == "data_quality"
    f = {"id": "clipping", "column": "acc_z", "limit": suite.G0, "samples": 100, "share": 0.6}
    assert suite.score(clip, srow("data_quality", data_quality=[f]))["correct"]
    s = suite.score(clip, srow("data_quality"))
    assert not s["correct"] and s["missing_findings"] == ["clipping of acc_z at 9.80665"]
    s = suite.score(clip, srow("sensor_artifact", [("imu_bias", {"bx": 0, "by": 0, "bz": -0.06})], data_quality=[f]))
    assert not s["correct"] and s["wrong"] == ["imu_bias"]                  # the issue's misreading
    drop = {"effects": {"rolling_resistance": {"f_rr": 0.03}}, "outside": {}, "sensor": {"drop_rows": {"share": 0.01}}}
    assert suite.expected_outcome(drop) == "effect_found"
    d = {"id": "dropped_rows", "rows": 60, "holes": 60, "share": 0.01, "first_at": 1.0}
    ok = suite.score(drop, srow("effect_found", [("rolling_resistance", {"f_rr": 0.0301})], data_quality=[d]))
    assert ok["correct"] and ok["param_errors"]["rolling_resistance"]["f_rr"] == pytest.approx(1 / 300)
    half = dict(d, rows=30, share=0.005)
    assert suite.score(drop, srow("effect_found", [("rolling_resistance", {"f_rr": 0.03})],
                                  data_quality=[half]))["missing_findings"] == ["1 % dropped rows"]
    pinned = {**NONE, "sensor": {"pin_torque": {"joint": "arm", "quantile": 0.9}}}
    p = {"id": "saturated_torque", "column": "tau_arm", "limit": 5e4, "share": 0.1, "effort_limit": False}
    assert suite.expected_outcome(pinned) == "no_significant_effect"
    assert suite.score(pinned, srow("no_significant_effect", data_quality=[p]))["correct"]
    assert not suite.score(pinned, srow("no_significant_effect", data_quality=[dict(p, effort_limit=True)]))["correct"]


def test_a_frame_case_needs_the_rotation_or_the_offset():
    yaw = {**NONE, "sensor": {"imu_yaw": {"deg": 90.0}}}
    assert suite.expected_outcome(yaw) == "sensor_artifact"
    imu = {"id": "sensor_frame", "sensor": "imu", "angle_deg": 90.0, "rpy_deg": [0.1, -0.2, 89.5]}
    assert suite.score(yaw, srow("sensor_artifact", sensor_frames=[imu]))["correct"]
    assert suite.score(yaw, srow("sensor_artifact", sensor_frames=[dict(imu, rpy_deg=[0, 0, -89.5])]))[
        "missing_findings"] == ["the IMU yawed 90 deg"]
    odo = {**NONE, "sensor": {"odom_offset": {"dz": -0.65}}}
    f = {"id": "sensor_frame", "sensor": "odometry", "offset_z": -0.652}
    assert suite.score(odo, srow("sensor_artifact", sensor_frames=[f]))["correct"]
    assert not suite.score(odo, srow("sensor_artifact", sensor_frames=[dict(f, offset_z=-0.5)]))["correct"]
    s = suite.score(odo, srow("effect_found", [("ground_slope", {"slope_x": 0.0, "slope_y": 0.0, "z0": -0.65})],
                              sensor_frames=[f]))
    assert s["wrong"] == ["ground_slope"] and not s["correct"]


def test_a_soft_tyre_is_unexplained_with_its_wheel_named():
    tyre = {**NONE, "tyre": {"wheel_fl": 0.1}}
    assert suite.expected_class(tyre) == "soft_tyre" and suite.expected_outcome(tyre) == "unexplained"
    u = {"channel": "wheel_loads", "wheels": {"pattern": "diagonal", "wheels": ["wheel_fl", "wheel_rr"]}}
    assert suite.score(tyre, srow("unexplained", unexplained=[u]))["correct"]
    s = suite.score(tyre, srow("unexplained", unexplained=[{"channel": "traction"}]))
    assert not s["correct"] and s["missing_findings"] == ["wheel_fl named"]
    other = dict(u, wheels={"pattern": "diagonal", "wheels": ["wheel_fr", "wheel_rl"]})
    assert not suite.score(tyre, srow("unexplained", unexplained=[other]))["correct"]
    s = suite.score(tyre, srow("effect_found", [("rolling_resistance", {"f_rr": 0.0028})], "large", "mujoco"))
    assert s["wrong"] == ["rolling_resistance"] and not s["false_alarm_name"]          # the issue's wrong name
    summ = suite.summary([suite.score(tyre, srow("unexplained", unexplained=[u])), s])
    assert summ["correct_soft_tyre"] == {"hits": 1, "total": 2, "rate": 0.5}
    assert summ["wrong_name"]["hits"] == 1


def test_an_unobservable_effect_must_not_be_cleared():
    t = {"effects": {"rolling_resistance": {"f_rr": 0.04}}, "outside": {}, "unobservable": ["rolling_resistance"]}
    assert suite.expected_class(t) == "unobservable" and suite.expected_outcome(t) == "inconclusive"
    ok = suite.score(t, srow("inconclusive", unobservable={"rolling_resistance": ["traction", "lateral"]}))
    assert ok["correct"] and not ok["missed"] and not ok["unobservable_cleared"]
    cleared = suite.score(t, srow("no_significant_effect"))
    assert cleared["unobservable_cleared"] and not cleared["correct"]
    other = suite.score(t, srow("unexplained", unobservable={"rolling_resistance": ["traction"]}))
    assert not other["correct"] and not other["unobservable_cleared"] and not other["missing_findings"]
    summ = suite.summary([ok, cleared, other])
    assert summ["unobservable_cleared"] == {"hits": 1, "total": 3, "rate": pytest.approx(1 / 3)}
    assert summ["correct_unobservable"]["hits"] == 1
    verd = suite.verdicts(summ)
    assert verd["unobservable_cleared"]["met"] is False
    table = suite.confusion_table(summ, verd)
    assert "| no_significant_effect with an effect unobservable | 33 % (1/3) | 0 | MISSED |" in table
    assert "unchecked channels right" in table


def test_identify_sees_a_blind_log(monkeypatch, tmp_path):
    """run_case hands identify the log without the truth, the generator's name and the
    simulator's normal forces; the truth is read only by the scorer, from the sidecar."""
    import ssmm.data.identify as ident
    seen = {}

    def fake_identify(log, model, st=None):
        seen["meta"], seen["extra"] = dict(log.meta), dict(log.extra)
        return {"outcome": "no_significant_effect", "effects": [], "unexplained_channels": []}
    monkeypatch.setattr(ident, "identify", fake_identify)
    monkeypatch.setattr(ident, "public", lambda r: {"outcome": r["outcome"], "effects": [], "unexplained": []})
    case = suite.cases(quick=True)[1]
    r = suite.run_case(case, 20.0, str(tmp_path))
    assert "error" not in r, r.get("error")
    assert "truth" not in seen["meta"] and "source" not in seen["meta"] and seen["extra"] == {}
    t = suite.truth_of(r)
    assert t["effects"] == case.effects
    s = suite.score(t, r)
    assert s["missed"] == ["arm_viscous_friction"] and not s["correct"]


def test_quick_suite_end_to_end(tmp_path, capsys):
    out = tmp_path / "suite.json"
    rc = bench_identify.main(["--suite", "--quick", "--jobs", "1", "--out", str(out)])
    text = capsys.readouterr().out
    data = json.loads(out.read_text())
    assert rc == (0 if suite.all_met(data) else 1)
    assert data["complete"] and len(data["rows"]) == 3 and data["summary"]["logs"] == 3
    for r in data["rows"]:
        assert "error" not in r, r["error"]
        assert r["truth"]["effects"] == r["case"]["effects"] and r["truth"]["outside"] == r["case"]["outside"]
        assert r["score"]["outcome"] == r["result"]["outcome"] and r["identify_s"] > 0
    classes = sorted(r["score"]["class"] for r in data["rows"])
    assert classes == ["library", "none", "outside"]
    assert "| detection, large magnitudes |" in text and "none/default/s11" in text


@pytest.mark.parametrize("argv, what", [(["--jobs", "0"], "--jobs"), (["--duration", "5"], "--duration"),
                                         (["--duration", "nan"], "--duration"), (["--out", "."], "--out")])
def test_bad_options(argv, what, capsys):
    assert bench_identify.main(["--suite", "--quick", *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and what in err
