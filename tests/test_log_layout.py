"""Layouts derived from the model, not typed: the columns of the C loop's log rows
(ssmm.sim.log.RowLayout), the joints' entries in q, v and tau (derive.model.Model), and
their agreement with the simulator's Trajectory and the control model's state map."""
from __future__ import annotations

import numpy as np
import pytest

from derive import control_model as ctl
from derive.model import load_model
from ssmm.sim.log import RowLayout
from ssmm.sim.simulate import Trajectory


@pytest.fixture(scope="module")
def model():
    return load_model()


def test_row_layout_matches_the_trajectory(model):
    """Every column RowLayout names holds what Trajectory's views hold, for rows of distinct numbers."""
    wheels = tuple(w.body for w in ctl.layout(model).wheels)
    L = RowLayout.of(model, wheels)
    rows = np.arange(3 * L.width, dtype=float).reshape(3, L.width)
    names = tuple(b.name for b in model.bodies[1:])
    traj = Trajectory(rows, model.nq, model.nv, names, wheels, tuple(names[b - 1] for b in wheels))
    assert L.columns() == traj.columns() and np.array_equal(L.table(rows), traj.table())
    assert np.array_equal(rows[:, L.wheel_fn], traj.fn_wheels)
    assert np.array_equal(rows[:, L.tau], traj.tau)
    for j, name in enumerate(names):
        assert np.array_equal(rows[:, L.joint_q(name)], traj.q[:, model.q_index(name)])
        assert np.array_equal(rows[:, L.joint_v(name)], traj.v[:, model.v_index(name)])
        assert np.array_equal(rows[:, L.joint_tau(name)], traj.tau[:, model.joint_index(name)])
    for k, name in enumerate(("x", "y", "z", "qw", "qx", "qy", "qz")):
        assert np.array_equal(rows[:, L.base(name)], traj.q[:, k])
    for k, name in enumerate(("wx", "wy", "wz", "vx", "vy", "vz")):
        assert np.array_equal(rows[:, L.base(name)], traj.v[:, k])
    assert np.array_equal(rows[:, L.wheel_tau], traj.tau[:, [b - 1 for b in wheels]])


def test_joint_entries_agree_with_the_control_state_map(model):
    """The control model's plant_to_control (derive/control_model.py) reads the arm where
    Model.q_index / v_index say it is."""
    lay = ctl.layout(model)
    ix = {n: i for i, n in enumerate(lay.state_names)}
    x = np.random.default_rng(3).normal(size=model.nq + model.nv)
    xc = ctl.plant_to_control(lay, model.nq, x)
    assert xc[ix["arm"]] == x[model.q_index("arm")]
    assert xc[ix["darm"]] == x[model.nq + model.v_index("arm")]
    assert [model.joint_index(model.bodies[w.body].name) for w in lay.wheels] == [w.tau_index for w in lay.wheels]
    with pytest.raises(KeyError, match="no joint body"):
        model.q_index("base")


def test_the_measured_log_schema_is_the_builtin_models(model, tmp_path):
    """The schema's default columns come from models/cat262c.toml's [[body]] tables, read
    without the derivation: the same joints and wheels as derive.model's reading, also with a
    body disabled, one added and a fixed one."""
    from ssmm.sim.log import CAT_JOINTS, CAT_WHEELS, builtin_joints
    assert CAT_JOINTS == tuple(model.joint_names) and CAT_WHEELS == tuple(model.drive.wheels)
    from derive.model import DEFAULT_MODEL
    text = DEFAULT_MODEL.read_text(encoding="utf-8").replace('name = "bucket"\nenabled = false', 'name = "bucket"')
    text += ('\n[[body]]\nname = "camera"\nparent = "base"\njoint = "fixed"\norigin = [0.1, 0.0, 0.5]\n'
             'mass = 0.0\n')
    p = tmp_path / "m.toml"
    p.write_text(text, encoding="utf-8")
    m = load_model(p)
    assert builtin_joints(p) == (tuple(m.joint_names), tuple(m.drive.wheels))
    assert "bucket" in m.joint_names
