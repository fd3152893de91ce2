"""Residual, identification and synthetic logs on any machine, from the model's own names
(issue 27): the log's columns follow model.joint_names (a log of another machine is refused
naming the model), the residual channels follow model.drive (any number of wheels, one
channel per manipulator joint named after it, the tip kinematics along the manipulator's
chain), and the synthetic logs (ssmm/data/synth.py) drive any machine.  Self-consistency on
the example machines: a noise-free log without an effect gives ``no_significant_effect``;
rolling resistance is found within 5 % (six wheels; the Husky); viscous friction in ONE joint of
a multi-joint arm is found in that joint (``arm_viscous_friction@<joint>``), within 5 % (a crane's
boom, a telescopic loader's prismatic stage, the UR5's elbow on the Husky).

The self-consistency tests simulate a model variant and derive its residual kernels on first
use (the cache then holds them): they carry the slow mark (tests/conftest.py SLOW)."""
import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from derive import effects as fx
from derive import forces
from derive.model import BUILTIN_MODELS, ModelError, build_tree, load_model
from ssmm.cli import main
from ssmm.data import axles, channels, geometry, kernels, signals
from ssmm.data import effects as identified
from ssmm.data.errors import LogError
from ssmm.data.identify import Settings, identify, public
from ssmm.data.logs import Log, layout, read_log, write_log
from ssmm.data.synth import Noise, Scenario, make_log

EXAMPLES = BUILTIN_MODELS / "examples"
SIX, LOADER, HUSKY = EXAMPLES / "six_wheel.toml", EXAMPLES / "loader_telescopic.toml", EXAMPLES / "husky_ur5.toml"
# a log with nothing missing: no_significant_effect where every effect of the library is observable
# (every example machine: the six-wheeler's yaw balance holds over three axles, axles.yaw_balance)
UNOBSERVABLE = {}


def assert_nothing_missing(out, model_path):
    """No effect named; the outcome no_significant_effect, or inconclusive naming exactly the
    effects the left-out channels would show."""
    unseen = UNOBSERVABLE.get(model_path, {})
    assert out["effects"] == [] and out["unexplained"] == [], out
    assert out["outcome"] == ("inconclusive" if unseen else "no_significant_effect"), out
    assert out.get("unobservable", {}) == unseen, out


def _cat_log(path: Path) -> Path:
    """A short CAT-layout log at rest (its columns: q_fl ... q_arm)."""
    n = 120
    q, v = np.zeros((n, 12)), np.zeros((n, 11))
    q[:, 3], q[:, 2] = 1.0, 0.65
    return write_log(path, np.arange(n) * 0.01, q, v, np.zeros((n, 5)))


def test_a_log_of_another_machine_names_the_model(tmp_path):
    six = load_model(SIX)
    log = _cat_log(tmp_path / "cat.csv")
    with pytest.raises(LogError) as e:
        read_log(log, model=six)
    msg = str(e.value)
    assert "missing column 'q_l1'" in msg and "the model six_wheel" in msg and "l1, l2, l3, r1, r2, r3, slew, boom" in msg
    with pytest.raises(LogError) as e:            # read without its model: the residual names both
        signals.prepare(read_log(log), six)
    assert "the log has the joints fl, fr, rl, rr, arm; the model six_wheel" in str(e.value)
    assert main(["residual", str(log), "--model", str(SIX)]) == 2


def test_the_channels_follow_the_drive_layout():
    g = geometry.geometry(load_model(SIX))
    assert g.joints == ("slew", "boom") and len(g.wheel_radius) == 6
    assert list(g.left) == [True] * 3 + [False] * 3
    assert np.allclose(g.wheel_axis, [0, 1, 0]) and np.allclose(g.tip, [1.2, 0, -0.05])     # the hook frame
    assert channels.unusable(load_model(SIX), g) == {}                          # three axles: the yaw balance holds
    assert list(g.axle) == [0, 1, 2] * 2 and np.all(np.diff(g.axle_x) < 0)     # front to back
    gl = geometry.geometry(load_model(LOADER))
    assert gl.joints == ("boom", "stage", "bucket") and list(gl.prismatic) == [False, True, False]
    assert np.allclose(gl.joint_dir[2], [0, -1, 0]) and np.allclose(gl.tip, [0.6, 0, 0])  # bucket_tip
    assert channels.unusable(load_model(LOADER), gl) == {}
    gh = geometry.geometry(load_model(HUSKY))
    assert len(gh.joints) == 6 and gh.joints[0] == "ur5_shoulder_pan_joint" and gh.tip_chain.all()


def test_payload_regressor_is_exact_along_a_chain():
    """The payload's regressors (the tip kinematics along boom, a prismatic stage and a bucket
    about -y) equal the change of the derived inverse dynamics per kg, in every joint's row
    and the base's."""
    m = load_model(LOADER)
    g = geometry.geometry(m)
    rng = np.random.default_rng(3)
    n = 300
    t = np.arange(n) * 0.01
    q, v = np.zeros((n, m.nq)), np.zeros((n, m.nv))
    q[:, 2], q[:, 3] = 0.65, 1.0
    for k in range(len(g.joints)):
        q[:, g.joint_q[k]] = 0.2 + 0.3 * np.sin(t + k)
        v[:, g.joint_v[k]] = 0.3 * np.cos(t + k)
    v[:, 0], v[:, 2], v[:, 3] = 0.1 * np.cos(3 * t), 0.2 * np.sin(2 * t), 1 + 0.5 * np.sin(t)
    q[:, g.wheel_v + 1] = rng.normal(size=(n, 4))
    sig = signals.prepare(Log(Path("x"), t, q, v, rng.normal(size=(n, 7)), None, layout=layout(m)), m)
    m1 = fx.apply_to_model(dataclasses.replace(m, effects={"payload": {"mass": 1.0}}))
    d = kernels.kernel(m1)(sig.q, sig.v, sig.vdot) - sig.id
    regs = identified.EFFECTS["payload"].regressors(sig, {})
    for k, j in enumerate(g.joints):
        assert np.allclose(regs[j][0][:, 0], d[:, g.joint_v[k]], atol=1e-9 * np.abs(d[:, g.joint_v[k]]).max()), j
    f = sig.tip_load
    assert np.allclose(np.hstack([np.cross(sig.tip_F1, f), f]), d[:, :6], atol=1e-8)



def test_the_wheel_reference_is_the_cycle_rate_limited():
    """The synthetic logs' wheel-speed references (synth_manoeuvre.wheel_reference), on a 1-ms
    grid over two cycles: in each segment, the previous segment's value (the last one's before
    the first) moved towards the segment's own by at most 4 rad/s² times the time since the
    segment began — so never faster than the ramp inside a segment — and periodic."""
    from ssmm.data.synth_manoeuvre import CYCLE, wheel_reference
    h, period = 1e-3, sum(c[0] for c in CYCLE)
    starts = np.cumsum([0.0] + [c[0] for c in CYCLE])
    t = np.arange(0.0, 2 * period, h)
    y = np.array([wheel_reference(x) for x in t])
    tc = t % period
    k = np.searchsorted(starts, tc, side="right") - 1
    vals = np.array([c[1:] for c in CYCLE])
    before, target = vals[k - 1], vals[k]                  # k - 1 = -1: the last segment's
    reach = 4.0 * (tc - starts[k])[:, None]
    assert np.allclose(y, before + np.clip(target - before, -reach, reach), rtol=0, atol=1e-12)
    same = k[1:] == k[:-1]
    assert np.abs(np.diff(y, axis=0))[same].max() <= 4.0 * h * (1 + 1e-9)
    half = len(t) // 2
    assert np.allclose(y[:half], [wheel_reference(x + period) for x in t[:half]], rtol=0, atol=1e-12)


@pytest.mark.parametrize("model_path", [SIX, LOADER, HUSKY], ids=["six_wheel", "loader", "husky_ur5"])
def test_the_gravity_feed_forward_is_the_plants_inverse_dynamics_at_rest(model_path):
    """The synthetic logs' manipulator feed-forward two ways: the chain's kinematics (-Σ m J_jᵀ g,
    ssmm/data/kinematics.py) and the compiled plant's inverse dynamics at rest (the simulator's
    control program with only its gravity gain).  Equal to 1e-12 of the largest torque at random
    joint angles, with the base anywhere and tilted (both hold it level); not all zero."""
    from ssmm.data.synth import plant_variant
    from ssmm.data.synth_control import _ArmPD
    from ssmm.sim.simulate import Simulator
    sc = Scenario(duration=1.0, base_model=model_path)
    sim = Simulator(*plant_variant(sc))
    kinematic, compiled = _ArmPD(sc, sim.model), _ArmPD(sc, sim.model, sim.c)
    assert kinematic.static is None and compiled.static is not None
    rng = np.random.default_rng(7)
    for _ in range(50):
        q = np.zeros(sim.model.nq)
        q[:3], q[3:7] = rng.normal(size=3), rng.normal(size=4)
        q[3:7] /= np.linalg.norm(q[3:7])
        q[7:] = rng.uniform(-np.pi, np.pi, size=sim.model.nq - 7)
        a, b = kinematic.gravity_torque(q[None, :]), compiled.static(q)
        assert np.abs(a).max() > 1.0
        assert np.allclose(a, b, rtol=0, atol=1e-12 * np.abs(a).max()), (a, b)

def test_the_joint_option_of_the_arm_effects(tmp_path):
    text = SIX.read_text(encoding="utf-8")
    for value, msg in (('"jib"', "effects.arm_viscous_friction.joint: 'jib' is not a manipulator joint"),
                       ("3", "effects.arm_viscous_friction.joint: expected a joint name, got 3"),
                       ('"wheel_l1"', "'wheel_l1' is not a manipulator joint")):
        p = tmp_path / "m.toml"
        p.write_text(text + f"\n[effects.arm_viscous_friction]\nb = 50.0\njoint = {value}\n", encoding="utf-8")
        with pytest.raises(ModelError, match=msg):
            load_model(p)
    p.write_text(text + '\n[effects.arm_viscous_friction]\nb = 50.0\njoint = "boom"\n', encoding="utf-8")
    m = load_model(p)
    v = np.zeros(m.nv)
    v[m.v_index("boom")], v[m.v_index("slew")] = 0.5, 0.3
    tau, _ = forces.applied(build_tree(m), np.zeros(m.nq), v, np.zeros(m.nv - 6), np.zeros(6 * len(m.bodies)))
    assert tau[m.joint_index("boom")] == -25.0 and sum(abs(x) for x in tau) == 25.0
    default = fx.EFFECTS["arm_viscous_friction"].joint_of({}, m)
    assert default == "slew"                       # the first manipulator joint


# --- self-consistency on the example machines (slow: a simulation variant and kernels each) ---------
def _identify(model_path, effects=None, noise=None, **kw):
    m = load_model(model_path)
    sc = Scenario(base_model=model_path, effects=effects or {}, noise=Noise.none() if noise is None else noise,
                  duration=30.0, **kw)
    res = identify(read_log(make_log(sc), model=m), m, Settings(bootstrap=50))
    return res, public(res)


@pytest.mark.parametrize("model_path", [SIX, LOADER, HUSKY], ids=lambda p: p.stem)
def test_a_noise_free_log_of_any_machine_has_no_effect(model_path):
    res, out = _identify(model_path)
    assert_nothing_missing(out, model_path)
    joints = load_model(model_path).drive.manipulator
    assert set(joints) | {"traction", "rolling", "contact_height", "imu_x"} <= set(out["rmse_before"])


@pytest.mark.parametrize("model_path", [SIX, LOADER, HUSKY], ids=lambda p: p.stem)
def test_rolling_resistance_on_any_machine(model_path):
    _, out = _identify(model_path, {"rolling_resistance": {"f_rr": 0.03}}, Noise())
    assert out["outcome"] == "effect_found" and [e["id"] for e in out["effects"]] == ["rolling_resistance"]
    assert abs(out["effects"][0]["parameters"]["f_rr"] / 0.03 - 1) < 0.05


@pytest.mark.parametrize("model_path, joint, b", [(SIX, "boom", 200.0), (LOADER, "stage", 2000.0),
                                                 (HUSKY, "ur5_elbow_joint", 20.0)],
                         ids=["six_wheel-boom", "loader-prismatic_stage", "husky_ur5-elbow"])
def test_viscous_friction_in_one_joint_is_found_in_that_joint(model_path, joint, b):
    _, out = _identify(model_path, {"arm_viscous_friction": {"b": b, "joint": joint}}, Noise())
    assert out["outcome"] == "effect_found", out
    (e,) = out["effects"]
    assert e["id"] == f"arm_viscous_friction@{joint}" and e["options"] == {"joint": joint}
    assert abs(e["parameters"]["b"] / b - 1) < 0.05


def test_identify_cli_on_another_machine(tmp_path, capsys):
    """``ssmm identify`` reads the log for the model it is given (its joints' columns)."""
    log = make_log(Scenario(base_model=SIX, noise=Noise.none(), duration=30.0), tmp_path / "six.csv")
    capsys.readouterr()
    assert main(["identify", str(log), "--model", str(SIX), "--json"]) == 0
    out = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert_nothing_missing(out, SIX)
    assert "slew" in out["rmse_before"]


def test_apply_writes_the_joint_of_an_effect_found_in_another_joint(tmp_path):
    """``--apply``'s model text: an effect found as ``<id>@<joint>`` is written as [effects.<id>]
    with its ``joint``; the file loads with the effect in that joint."""
    from ssmm.data.apply import new_model_text
    p = tmp_path / "six.toml"
    p.write_text(SIX.read_text(encoding="utf-8"), encoding="utf-8")
    found = {"id": "arm_viscous_friction@boom", "effect": "arm_viscous_friction", "options": {"joint": "boom"},
             "parameters": {"b": 199.2}, "uncertainty": {"b": 0.5}}
    p.write_text(new_model_text(p, [found], "six.csv"), encoding="utf-8")
    m = load_model(p)
    assert m.effects["arm_viscous_friction"] == {"b": 199.2, "joint": "boom"}


@pytest.mark.parametrize("effect, param, value", [("friction_change", "mu", 0.6), ("turning_resistance", "M_tr", 3000.0)])
def test_the_yaw_balance_on_three_axles_finds_what_only_it_shows(effect, param, value):
    """The six-wheeler's lateral channel (axles.yaw_balance: the moment about its one
    gripping axle, or its total lateral force while every axle slides) sees a changed ground
    friction and a turning resistance, which no other channel shows."""
    _, out = _identify(SIX, {effect: {param: value}}, Noise())
    assert out["outcome"] == "effect_found" and [e["id"] for e in out["effects"]] == [effect], out
    assert abs(out["effects"][0]["parameters"][param] / value - 1) < 0.05


@pytest.mark.parametrize("axle_x", [[1.0, -0.8], [1.1, 0.05, -0.9], [1.2, 0.4, -0.3, -1.0]], ids=["2", "3", "4"])
def test_the_yaw_balance_is_an_identity_of_the_axle_forces(axle_x):
    """For any lateral axle forces F_a, the balances Fy = Σ F_a and Mz' = Σ x_a F_a give
    c_M Mz' + c_F Fy = Σ_a w_a F_a, with no weight on a gripping axle's (unknown) force;
    two axles and one gripping: the sliding axle's own force; two gripping: no check."""
    x = np.array(axle_x)
    A = len(x)
    rng = np.random.default_rng(A)
    patterns = np.array([[bool(b >> a & 1) for a in range(A)] for b in range(2 ** A)])
    F = rng.normal(size=(len(patterns), A))
    cM, cF, w, checked = axles.yaw_balance(x, patterns)
    assert np.allclose(cM * (F @ x) + cF * F.sum(axis=1), (w * F).sum(axis=1))
    assert not (w * ~patterns).any()                       # a gripping axle's force never enters
    assert list(checked) == list((~patterns).sum(axis=1) <= 1)
    assert (np.abs(w[checked]).sum(axis=1) > 0).all() and not (w[~checked].any() or cM[~checked].any())
    if A == 2:
        one = (~patterns).sum(axis=1) == 1
        assert np.allclose(w[one], patterns[one].astype(float))   # the sliding axle's force itself


def test_wheel_radius_has_one_parameter_per_declared_wheel(tmp_path):
    """wheel_radius on any machine: s_<wheel> for each of model.drive.wheels (a leading
    ``wheel_`` dropped), validated against them in a model file, scaling that wheel's rim."""
    six = load_model(SIX)
    eff = fx.EFFECTS["wheel_radius"].for_model(six)
    assert [p.name for p in eff.params] == ["s_l1", "s_l2", "s_l3", "s_r1", "s_r2", "s_r3"] and eff.applies(six)
    assert [p.name for p in fx.EFFECTS["wheel_radius"].for_model(load_model(HUSKY)).params][:2] == \
        ["s_front_left_wheel", "s_front_right_wheel"]
    text = SIX.read_text(encoding="utf-8")
    p = tmp_path / "m.toml"
    p.write_text(text + "\n[effects.wheel_radius]\ns_fl = 0.97\n", encoding="utf-8")
    with pytest.raises(ModelError, match=r"effects.wheel_radius.*s_fl"):
        load_model(p)
    p.write_text(text + "\n[effects.wheel_radius]\ns_l2 = 0.97\n", encoding="utf-8")
    m = load_model(p)
    radius = dict(fx.base.wheels(m))
    nominal = dict(fx.base.wheels(six))
    names = [b.name for b in m.bodies]
    for w in six.drive.wheels:
        i = names.index(w)
        assert radius[i] == pytest.approx(nominal[i] * (0.97 if w == "wheel_l2" else 1.0), rel=1e-12), w


def test_wheel_radius_on_six_wheels_is_named_with_each_sides_radius():
    """The left tyres of the six-wheeler 5 % smaller: named wheel_radius; each side's mean
    radius within 1 % (what a skid-steer side's common ground speed determines; the split
    along a side is weakly determined and not asserted)."""
    _, out = _identify(SIX, {"wheel_radius": {"s_l1": 0.95, "s_l2": 0.95, "s_l3": 0.95}}, Noise())
    assert out["outcome"] == "effect_found" and [e["id"] for e in out["effects"]] == ["wheel_radius"], out
    s = out["effects"][0]["parameters"]
    assert abs(np.mean([s["s_l1"], s["s_l2"], s["s_l3"]]) - 0.95) < 0.01
    assert abs(np.mean([s["s_r1"], s["s_r2"], s["s_r3"]]) - 1.0) < 0.01
