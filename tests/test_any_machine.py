"""Machines other than the CAT 262C: joints about any axis, prismatic stages, fixed bodies
merged into their parents, named frames, limits and the declared drive layout — the
derivation against Pinocchio (built from our URDF export) on random states."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pin = pytest.importorskip("pinocchio")

from tests import pin_reference as pr  # noqa: E402
from tests.test_pinocchio import TOL, max_errors  # noqa: E402
from derive.model import ROOT, ModelError, build_tree, load_model  # noqa: E402

EXAMPLES = sorted((ROOT / "models" / "examples").glob("*.toml"))

# a base with a tilted wheel axis, a massive fixed plate carrying a prismatic stage, a
# fixed massless tool frame and a joint about a general vector
ODD = """
name = "odd"
[parameters]
m1 = 80.0
[gravity]
vector = [0.0, 0.0, -9.81]
[drive]
left = ["wl"]
right = ["wr"]
[[body]]
name = "base"
joint = "free"
mass = "m1"
inertia = { box = [1.0, 0.6, 0.3] }
contact = { box_corners = [1.0, 0.6, 0.3] }
[[body]]
name = "wl"
parent = "base"
joint = "continuous"
axis = [0.0, 1.0, 0.05]
origin = [0.0, 0.35, -0.1]
mass = 3.0
inertia = { cylinder = [0.2, 0.1] }
contact = { rim = 0.2 }
[[body]]
name = "wr"
parent = "base"
joint = "continuous"
axis = "-y"
origin = [0.0, -0.35, -0.1]
mass = 3.0
inertia = { cylinder = [0.2, 0.1] }
contact = { rim = 0.2 }
[[body]]
name = "plate"
parent = "base"
joint = "fixed"
origin = [0.2, 0.0, 0.2]
rpy = [0.1, -0.2, 0.7]
mass = 5.0
com = [0.01, 0.02, 0.03]
inertia = { box = [0.4, 0.3, 0.02] }
[[body]]
name = "column"
parent = "plate"
joint = "prismatic"
axis = [0.3, 0.0, 1.0]
origin = [0.0, 0.1, 0.05]
rpy = [0.0, 0.0, 0.4]
mass = 4.0
com = [0.0, 0.0, 0.2]
inertia = { ixx = 0.05, iyy = 0.06, izz = 0.02, ixy = 0.001 }
limit = { lower = 0.0, upper = 0.5, velocity = 0.3, effort = 500.0 }
[[body]]
name = "wrist"
parent = "column"
joint = "revolute"
axis = [1.0, 1.0, 0.0]
origin = [0.0, 0.0, 0.4]
mass = 1.5
com = [0.05, 0.0, 0.0]
inertia = { box = [0.1, 0.05, 0.05] }
[[body]]
name = "tool"
parent = "wrist"
joint = "fixed"
origin = [0.1, 0.0, 0.0]
rotation = [["y", 1.5707963267948966]]
[[frame]]
name = "tcp"
body = "tool"
origin = [0.0, 0.0, 0.05]
"""


@pytest.fixture(scope="module")
def odd(tmp_path_factory):
    p = tmp_path_factory.mktemp("odd") / "odd.toml"
    p.write_text(ODD)
    return load_model(p)


def test_fixed_bodies_merge_into_frames(odd):
    names = [b.name for b in odd.bodies]
    assert names == ["base", "wl", "wr", "column", "wrist"]          # plate and tool merged
    assert [f.name for f in odd.frames] == ["plate", "tool", "tcp"]
    assert odd.frame("tcp").body == names.index("wrist")
    tree = build_tree(odd)
    assert sum(I[3, 3] for I in tree.I) == pytest.approx(80 + 3 + 3 + 5 + 4 + 1.5, rel=1e-14)
    col = odd.bodies[names.index("column")]
    assert col.joint.kind == "prismatic" and col.parent == 0
    assert col.joint.limits.upper == 0.5 and col.joint.limits.effort == 500.0
    assert np.linalg.norm(col.joint.direction) == pytest.approx(1.0)
    assert odd.drive.left == ("wl",) and odd.drive.manipulator == ("column", "wrist")


def test_odd_machine_against_pinocchio(odd):
    pm = pr.pin_model(odd)
    assert pin.computeTotalMass(pm.model) == pytest.approx(96.5, rel=1e-13)
    err = max_errors(odd, build_tree(odd), pm, np.random.default_rng(27), 200)
    assert max(err.values()) <= TOL, err


def test_frames_are_where_pinocchio_puts_them(odd):
    """The merged fixed bodies' frames (composed transforms) against Pinocchio's frame
    placements from the URDF's fixed joints."""
    from derive.fixed import rotation_matrix
    pm = pr.pin_model(odd)
    rng = np.random.default_rng(3)
    q = np.concatenate([[0.1, 0.2, 0.3], [1.0, 0, 0, 0], rng.uniform(-1, 1, odd.nv - 6)])
    pin.framesForwardKinematics(pm.model, pm.data, pr.to_pin_q(pm, q))
    for f in odd.frames:
        body = odd.bodies[f.body]
        ob = pm.data.oMi[pm.jid[f.body]] if f.body else pm.data.oMi[1]
        E = np.array(rotation_matrix(f.rotation), dtype=float)
        o = np.array([float(x) for x in f.origin])
        want = pm.data.oMf[pm.model.getFrameId(f.name)]
        assert np.allclose(ob.translation + ob.rotation @ o, want.translation, atol=1e-12), (f.name, body.name)
        assert np.allclose(ob.rotation @ E.T, want.rotation, atol=1e-12), f.name


@pytest.mark.parametrize("path", EXAMPLES, ids=[p.stem for p in EXAMPLES])
def test_examples_against_pinocchio(path):
    model = load_model(path)
    err = max_errors(model, build_tree(model), pr.pin_model(model), np.random.default_rng(5), 100)
    assert max(err.values()) <= TOL, err


@pytest.mark.parametrize("edit, field", [
    (('axis = "-y"', 'axis = [0, 0, 0]'), "body[2] (wr).axis"),
    (('axis = "-y"', 'axis = "-w"'), "body[2] (wr).axis"),
    (('lower = 0.0, upper = 0.5', 'lower = 0.6, upper = 0.5'), "body[4] (column).limit.upper"),
    (('velocity = 0.3', 'velocity = -0.3'), "body[4] (column).limit.velocity"),
    (('left = ["wl"]', 'left = ["wrist"]'), "drive.left[0]"),
    (('left = ["wl"]', 'left = []'), "drive.left"),
    (('right = ["wr"]', 'right = ["wr", "wl"]'), "drive.right[1]"),
    (('body = "tool"', 'body = "nowhere"'), "frame[0].body"),
    (('name = "tcp"', 'name = "plate"'), "frame[0].name"),
    (('rpy = [0.1, -0.2, 0.7]', 'rpy = [0.1, -0.2, 0.7]\nrotation = []'), "body[3] (plate).rpy"),
    (('joint = "prismatic"', 'joint = "fixed"'), "body[4] (column).axis"),
])
def test_bad_new_fields_are_one_line_errors(tmp_path, edit, field):
    p = tmp_path / "bad.toml"
    assert edit[0] in ODD
    p.write_text(ODD.replace(edit[0], edit[1], 1))
    with pytest.raises(ModelError) as e:
        load_model(p)
    msg = str(e.value)
    assert "\n" not in msg and f"{p}: {field}:" in msg, msg


def test_drive_inferred_from_geometry_without_a_table(tmp_path):
    p = tmp_path / "nodrive.toml"
    p.write_text(ODD.replace('[drive]\nleft = ["wl"]\nright = ["wr"]\n', ""))
    m = load_model(p)
    assert m.drive.left == ("wl",) and m.drive.right == ("wr",) and m.drive.wheels == ("wl", "wr")


@pytest.mark.parametrize("path", EXAMPLES, ids=[p.stem for p in EXAMPLES])
def test_examples_in_mujoco(path):
    """`ssmm mjcf` of each example: MuJoCo's joints, actuators (effort limits as ctrlrange),
    total mass, and its joint-space mass matrix against ours (the joint-joint block does not
    depend on how the free joint's velocity is parameterised)."""
    mujoco = pytest.importorskip("mujoco")
    from derive import dynamics as dyn
    from derive.mjcf import to_mjcf
    model = load_model(path)
    m = mujoco.MjModel.from_xml_string(to_mjcf(model))
    d = mujoco.MjData(m)
    tree = build_tree(model)
    assert m.body_mass.sum() == pytest.approx(sum(I[3, 3] for I in tree.I), rel=1e-12)
    names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, i) for i in range(m.njnt)]
    assert names[1:] == list(model.joint_names) or sorted(names[1:]) == sorted(model.joint_names)
    for b in model.joints:
        j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, b.name)
        want = mujoco.mjtJoint.mjJNT_SLIDE if b.joint.kind == "prismatic" else mujoco.mjtJoint.mjJNT_HINGE
        assert m.jnt_type[j] == want, b.name
        if b.joint.limits.effort is not None:
            a = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, b.name)
            assert list(m.actuator_ctrlrange[a]) == [-b.joint.limits.effort, b.joint.limits.effort]
    rng = np.random.default_rng(11)
    for _ in range(5):
        qj = rng.uniform(-1, 1, model.nv - 6)
        quat = rng.normal(size=4)
        quat /= np.linalg.norm(quat)
        q = np.concatenate([[0.3, -0.2, 1.0], quat, qj])
        d.qpos[:7] = q[:7]
        dof = []
        for k, b in enumerate(model.joints):
            j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, b.name)
            d.qpos[m.jnt_qposadr[j]] = qj[k]
            dof.append(m.jnt_dofadr[j])
        mujoco.mj_forward(m, d)
        M = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, M)
        H = np.asarray(dyn.crba(tree, q), dtype=float)
        mine, theirs = H[6:, 6:], M[np.ix_(dof, dof)]
        assert np.max(np.abs(mine - theirs)) <= 1e-10 * np.max(np.abs(mine)), np.max(np.abs(mine - theirs))
