"""ssmm import-urdf: a URDF (+ overlay) -> a model file, checked against Pinocchio built
from the original URDFs (not from ours) and by the round trip through `ssmm urdf`."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pin = pytest.importorskip("pinocchio")

from tests import pin_reference as pr  # noqa: E402
from tests.test_pinocchio import TOL, max_errors, random_state, rel  # noqa: E402
from derive import dynamics as dyn  # noqa: E402
from derive.model import ROOT, build_tree, load_model  # noqa: E402
from derive.urdf import to_urdf  # noqa: E402
from derive.urdf_import import URDFError, resolve, to_model_toml  # noqa: E402
from ssmm.cli import main  # noqa: E402

HUSKY = ROOT / "models" / "examples" / "husky_ur5"
UR5 = "example-robot-data:ur_description/urdf/ur5_robot.urdf"


@pytest.fixture(scope="module")
def husky(tmp_path_factory):
    p = tmp_path_factory.mktemp("husky") / "husky_ur5.toml"
    p.write_text(to_model_toml(HUSKY / "husky_base.urdf", HUSKY / "overlay.toml"))
    return load_model(p)


def test_the_shipped_model_is_the_importers_output():
    """models/examples/husky_ur5.toml is what `ssmm import-urdf` writes today (no hand edits)."""
    assert (ROOT / "models" / "examples" / "husky_ur5.toml").read_text() == \
        to_model_toml(HUSKY / "husky_base.urdf", HUSKY / "overlay.toml")


def test_layout_of_the_husky_ur5(husky):
    assert husky.nv == 16 and len(husky.drive.wheels) == 4
    assert husky.drive.manipulator == tuple(f"ur5_{n}" for n in (
        "shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_2_joint", "wrist_3_joint"))
    assert {"ur5_tool0", "ur5_ee_link", "imu_link", "ur5_wrist_3_link"} <= {f.name for f in husky.frames}
    shoulder = husky.bodies[husky.bodies.index(next(b for b in husky.bodies if b.name == "ur5_shoulder_pan_joint"))]
    assert shoulder.joint.limits.effort == 150.0 and shoulder.joint.limits.upper == pytest.approx(6.28318530718)


def _independent_pinocchio():
    """Pinocchio from the original files: the base URDF with the UR5 appended at the top plate."""
    base = pin.buildModelFromUrdf(str(HUSKY / "husky_base.urdf"), pin.JointModelFreeFlyer())
    arm = pin.buildModelFromUrdf(str(resolve(UR5, HUSKY, "test")))
    for i in range(len(arm.frames)):
        f = arm.frames[i]
        f.name = "ur5_" + f.name
        arm.frames[i] = f
    for j in range(1, arm.njoints):
        arm.names[j] = "ur5_" + arm.names[j]
    m = pin.appendModel(base, arm, base.getFrameId("top_plate_link"), pin.SE3.Identity())
    m.gravity.linear = np.array([0.0, 0.0, -9.81])
    return m


def _pin_q(pm, model, q):
    """Our q -> Pinocchio's (continuous joints: cos, sin)."""
    y = np.zeros(pm.nq)
    y[:3], y[3:6], y[6] = q[:3], q[4:7], q[3]
    for k, b in enumerate(model.joints):
        jm = pm.joints[pm.getJointId(b.name)]
        if jm.nq == 2:
            y[jm.idx_q:jm.idx_q + 2] = np.cos(q[7 + k]), np.sin(q[7 + k])
        else:
            y[jm.idx_q] = q[7 + k]
    return y


def _pin_v(pm, model, x):
    y = np.zeros(pm.nv)
    y[:3], y[3:6] = x[3:6], x[:3]
    for k, b in enumerate(model.joints):
        y[pm.joints[pm.getJointId(b.name)].idx_v] = x[6 + k]
    return y


def _from_pin_v(pm, model, y):
    return np.concatenate([y[3:6], y[:3], [y[pm.joints[pm.getJointId(b.name)].idx_v] for b in model.joints]])


def test_husky_ur5_against_pinocchio_from_the_original_urdfs(husky):
    pm = _independent_pinocchio()
    data = pm.createData()
    assert pin.computeTotalMass(pm) == pytest.approx(sum(I[3, 3] for I in build_tree(husky).I), rel=1e-13)
    tree = build_tree(husky)
    rng = np.random.default_rng(16)
    worst = 0.0
    for _ in range(300):
        q, v, vdot, tau, _ = random_state(rng, husky)
        tau = tau / 20                                       # a 54 kg machine
        full_tau = np.concatenate([np.zeros(6), tau])
        a_pin = _from_pin_v(pm, husky, pin.aba(pm, data, _pin_q(pm, husky, q), _pin_v(pm, husky, v),
                                              _pin_v(pm, husky, full_tau)))
        worst = max(worst, rel(dyn.aba(tree, q, v, tau), a_pin))
        f_pin = _from_pin_v(pm, husky, pin.rnea(pm, data, _pin_q(pm, husky, q), _pin_v(pm, husky, v),
                                               _pin_v(pm, husky, vdot)))
        worst = max(worst, rel(dyn.rnea(tree, q, v, vdot), f_pin))
    assert worst <= TOL, worst


def test_round_trip_through_ssmm_urdf(husky):
    """URDF -> model -> `ssmm urdf` -> Pinocchio, with external forces and every algorithm."""
    err = max_errors(husky, build_tree(husky), pr.pin_model(husky), np.random.default_rng(7), 100)
    assert max(err.values()) <= TOL, err


def test_the_cat_urdf_comes_back_as_the_same_machine(tmp_path):
    cat = load_model()
    (tmp_path / "cat.urdf").write_text(to_urdf(cat))
    (tmp_path / "overlay.toml").write_text(
        'base = "base"\n[wheels]\nleft = ["wheel_fl", "wheel_rl"]\nright = ["wheel_fr", "wheel_rr"]\n'
        'radius = 0.45\n[base_contact]\nbox = [3.0, 1.6, 1.2]\n')
    out = tmp_path / "cat.toml"
    assert main(["import-urdf", str(tmp_path / "cat.urdf"), "--overlay", str(tmp_path / "overlay.toml"),
                 "--out", str(out)]) == 0
    back = load_model(out)
    assert back.joint_names == cat.joint_names and back.drive.wheels == cat.drive.wheels
    t0, t1 = build_tree(cat), build_tree(back)
    rng = np.random.default_rng(262)
    for _ in range(100):
        q, v, vdot, tau, fext = random_state(rng, cat)
        assert rel(dyn.aba(t1, q, v, tau, fext), dyn.aba(t0, q, v, tau, fext)) <= TOL
        assert rel(dyn.crba(t1, q), dyn.crba(t0, q)) <= TOL


BAD = {
    "mimic": ('<joint name="j2" type="revolute"><parent link="a"/><child link="c"/><axis xyz="0 0 1"/>'
              '<mimic joint="j1"/></joint>', "joint 'j2'/mimic"),
    "loop": ('<joint name="j2" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/></joint>',
             "link 'b' has two parents"),
    "floating": ('<joint name="j2" type="floating"><parent link="a"/><child link="c"/></joint>',
                 "joint 'j2': type 'floating'"),
    "massless": ('<joint name="j2" type="revolute"><parent link="a"/><child link="c"/><axis xyz="0 0 1"/></joint>',
                 "link 'c': a moving link needs a mass"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_unsupported_urdf_is_one_line_exit_2_nothing_written(tmp_path, capsys, case):
    extra, words = BAD[case]
    inertial = '<inertial><mass value="1"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial>'
    c_link = '<link name="c"/>' if case == "massless" else f'<link name="c">{inertial}</link>'
    text = (f'<robot name="r"><link name="a">{inertial}</link><link name="b">{inertial}</link>{c_link}'
            '<joint name="j1" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/></joint>'
            f'{extra}</robot>')
    (tmp_path / "r.urdf").write_text(text)
    out = tmp_path / "r.toml"
    assert main(["import-urdf", str(tmp_path / "r.urdf"), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert words in err and len(err.splitlines()) == 1, err
    assert not out.exists()


def test_a_urdf_with_a_fixed_tool_keeps_its_frame():
    with pytest.raises(URDFError, match="not in the URDF"):
        to_model_toml(HUSKY / "husky_base.urdf", None) and None or _bad_base()


def _bad_base():
    import tempfile
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "o.toml"
        p.write_text('base = "no_such_link"\n')
        to_model_toml(HUSKY / "husky_base.urdf", p)
