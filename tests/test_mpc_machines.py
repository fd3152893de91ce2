"""The NMPC on machines other than the CAT 262C (ssmm/mpc/layout.py: the layout from the
model's drive layout and the task).

* the layout: the built-in machine's is the one the NMPC always had (4 wheel torques, then
  the arm; 6 reference rows); the telescopic loader's joints take the model's limits, the
  task's references, its end-effector frame's forward kinematics equals the full model's
  frame placement (an independent path: the full tree, wheels included);
* task errors about the machine: one line naming the field;
* the six-wheel carrier (6 wheels, slewing crane) solves its first OCP from a cold start;
* the command line runs a task on the machine it names;
* closed loop against the full simulator, each machine on its own task (slow): the
  telescopic loader (drive into a curve while lifting the bucket tip 2.8 m), the
  Husky + UR5 (six arm joints; the tool reaching forward left in a curve) and the
  six-wheel carrier (slewing crane): every step solved, 0 violations, the end-effector
  frame within 2 cm rms of its reference (the carrier's hook: at its target at the end).
"""
from __future__ import annotations

import json
import os

import numpy as np
import pytest
import sympy as sp

os.environ.setdefault("SSMM_MPC_CFLAGS", "-O0")      # compiles in seconds; the same code as -O1

from derive.model import ROOT                     # noqa: E402

LOADER = ROOT / "models" / "examples" / "loader_telescopic.toml"
SIX = ROOT / "models" / "examples" / "six_wheel.toml"


@pytest.fixture(scope="module")
def loader():
    from ssmm.mpc.controller import ControlModel
    return ControlModel(LOADER)


@pytest.fixture(scope="module")
def loader_task():
    from ssmm.mpc.task import load_task
    return load_task("loader_telescopic")


def test_the_built_in_machines_layout_is_unchanged():
    """The CAT 262C: the input is the four wheel torques, then the arm's; the reference rows
    are path x, y, heading, speed and the arm angle; the limits are the task's (the model
    gives none)."""
    from ssmm.mpc.controller import ControlModel
    from ssmm.mpc.layout import bind
    from ssmm.mpc.task import load_task
    cm = ControlModel()
    task = load_task("default")
    lay = bind(cm, task)
    assert cm.wheel_u == [0, 1, 2, 3] and cm.joint_u == [4] and cm.joints == ("arm",)
    assert lay.nr == 6 and lay.end_effector is None
    np.testing.assert_array_equal(lay.tau_max, [3000.0] * 4 + [60000.0])
    (arm,) = lay.joints
    L = task.limits
    assert (arm.lower, arm.upper, arm.rate, arm.torque) == (L.arm_min, L.arm_max, L.arm_rate, L.arm_torque)
    t = np.linspace(0, 10, 51)
    np.testing.assert_array_equal(lay.reference(task, t), task.reference(t))


def test_the_loaders_layout_comes_from_its_model_and_task(loader, loader_task):
    from ssmm.mpc.layout import bind
    lay = bind(loader, loader_task)
    assert loader.joints == ("boom", "stage", "bucket") and loader.nx == 19 and loader.nu == 7
    got = {j.name: (j.unit, j.start, j.target, j.lower, j.upper, j.rate, j.torque) for j in lay.joints}
    assert got == {"boom": ("rad", 0.2, -0.5, -1.0, 0.6, 0.8, 6.0e4),
                   "stage": ("m", 0.2, 0.6, 0.0, 1.0, 0.5, 2.0e4),
                   "bucket": ("rad", 0.0, 0.3, -1.2, 1.2, 1.5, 1.5e4)}
    np.testing.assert_array_equal(lay.tau_max, [3000.0] * 4 + [6.0e4, 2.0e4, 1.5e4])
    assert lay.nr == 5 + 3 + 3 and lay.end_effector.frame == "bucket_tip"
    ref = lay.reference(loader_task, [0.0, loader_task.duration])
    np.testing.assert_allclose(ref[0, 5:8], [0.2, 0.2, 0.0])
    np.testing.assert_allclose(ref[1, 5:8], [-0.5, 0.6, 0.3])
    np.testing.assert_allclose(ref[1, 8:], [2.490, 0.0, 2.608])
    # the task's target is where the joints' targets put the frame (to 1 mm)
    np.testing.assert_allclose(np.asarray(lay.end_effector.position([-0.5, 0.6, 0.3])).ravel(), ref[1, 8:],
                               atol=1e-3)


@pytest.mark.parametrize("path, frame", [(LOADER, "bucket_tip"), (SIX, "hook"), (LOADER, "stage")])
def test_end_effector_kinematics_is_the_full_models_frame_placement(path, frame):
    """The control tree's forward kinematics of a frame (a [[frame]] or a body's own frame) equals
    its placement by the full model's tree, wheels turned, at random joint positions."""
    from derive import spatial as sv
    from derive.contact import body_poses_and_velocities
    from derive.model import build_tree, load_model
    from ssmm.mpc.controller import ControlModel
    from ssmm.mpc.layout import bind
    from ssmm.mpc.task import ArmRef, EndEffector, JointRef, Task
    cm = ControlModel(path)
    joints = tuple((n, JointRef(0.0, torque=1.0)) for n in cm.joints)
    lay = bind(cm, Task(payload=0.0, arm=ArmRef(cm.joints[0]), joints=joints, end_effector=EndEffector(frame)))
    model = load_model(path)
    tree, fr = build_tree(model), model.frame(frame)
    vals = {model.symbol(k): v for k, v in model.values().items()}
    point = [float(sp.sympify(e).subs(vals)) for e in fr.origin]
    rng = np.random.default_rng(3)
    for _ in range(5):
        q = np.concatenate([[0, 0, 0, 1, 0, 0, 0], rng.uniform(-1, 1, model.nq - 7)])
        X1, _ = body_poses_and_velocities(tree, q, np.zeros(model.nv))
        want = np.array(sv.transform_point(sv.inv_plux(np.array(X1[fr.body], dtype=float)), point), dtype=float)
        got = np.asarray(lay.end_effector.position(q[7:][cm.joint_u])).ravel()
        np.testing.assert_allclose(got, want, atol=1e-12)


@pytest.mark.parametrize("body, msg", [
    ('[arm]\njoint = "wheel_fl"\n', "arm.joint: 'wheel_fl' is not a manipulator joint of loader_telescopic "
                                    "(joints: boom, stage, bucket)"),
    ("[joints.crane]\nstart = 0.0\n", "joints.crane: not a manipulator joint of loader_telescopic"),
    ('[end_effector]\nframe = "hook"\n', "end_effector.frame: loader_telescopic has no body or frame 'hook'"),
    ('[end_effector]\nframe = "wheel_fl"\n', "end_effector.frame: 'wheel_fl' is on a wheel"),
    ('[end_effector]\nframe = "bucket_tip"\ntarget = [1.0, 2.0]\n', "end_effector.target: expected a list of 3"),
    ("[end_effector]\ntarget = [1.0, 2.0, 3.0]\n", "end_effector.frame: missing key"),
    ("[joints.stage]\nmin = 0.5\nmax = 0.2\n", "joints.stage.min: must be below joints.stage.max"),
    ("[joints.stage]\nrate = 0.0\n", "joints.stage.rate: must be positive"),
    ("[task]\npayload = 100.0\n", "task.payload: loader_telescopic has no [payload] table"),
    ('[task]\nmodel = "examples/no_such_machine"\n', "task.model: no such model file"),
])
def test_machine_task_errors_name_the_field(tmp_path, loader, body, msg):
    from ssmm.mpc.layout import bind
    from ssmm.mpc.task import TaskError, load_task
    if "[task]" not in body:
        body = "[task]\npayload = 0.0\n" + body
    p = tmp_path / "t.toml"
    p.write_text(body)
    with pytest.raises(TaskError) as exc:
        bind(loader, load_task(str(p)))
    assert msg in str(exc.value) and "\n" not in str(exc.value)


def test_a_joint_reference_outside_the_models_limits_is_reported(tmp_path, loader):
    from ssmm.mpc.layout import bind
    from ssmm.mpc.task import load_task
    p = tmp_path / "t.toml"
    p.write_text("[task]\npayload = 0.0\n[joints.stage]\ntarget = 1.5\n[arm]\nt_raise = 0.5\n")
    task = load_task(str(p))
    problems = task.reference_problems(bind(loader, task).joints)
    assert "joints.stage.target = 1.5 m is outside the stage limits [0, 1] m" in problems
    assert any(p.startswith("the stage reference needs 4.71 m/s > loader_telescopic's stage velocity limit")
               for p in problems)


def test_the_six_wheel_carrier_solves_from_a_cold_start():
    """Six wheels, a slewing crane: the first OCP converges, the plan keeps every wheel above
    the load margin, every torque and the joints within their limits, and slews left."""
    from ssmm.mpc.controller import MPC, ControlModel
    from ssmm.mpc.task import load_task
    task = load_task("six_wheel")
    cm = ControlModel(task.model_file())
    assert cm.nw == 6 and cm.joints == ("slew", "boom")
    m = MPC(task, cm)
    xe, tau, fn = cm.equilibrium([0.0, 0.0], 0.0)
    assert abs(fn.sum() - cm.layout.mass * 9.81) < 1.0 and abs(tau[0]) < 1e-6      # the slew holds nothing
    ok, status, w, *_ = m.solve(1.0, xe, 0.0, warm=False)
    assert ok, status
    X, U = m.plan()
    assert min(cm.wheel_loads(x).min() for x in X[2:]) >= task.limits.load_margin - 1e-3
    assert np.all(np.abs(U) <= m.tau_max + 1e-6)
    lo, hi = m.lay.joint_array("lower"), m.lay.joint_array("upper")
    assert np.all((X[:, cm.iq] >= lo - 1e-6) & (X[:, cm.iq] <= hi + 1e-6))
    assert X[-1, cm.iq[0]] > 0.01 and X[-1, cm.ix["vx"]] > 0.05         # slewing left, driving off


def test_the_command_line_runs_a_task_on_its_machine(tmp_path):
    """`ssmm mpc --scenario loader_telescopic` runs on the loader (the task's [task] model);
    the per-step file has a column per joint."""
    import contextlib
    import io
    from ssmm.cli import main
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main(["mpc", "--scenario", "loader_telescopic", "--plant", "model", "--duration", "0.4", "--json",
                   "--quiet", "--out", str(tmp_path)])
    assert rc == 0, err.getvalue()
    assert json.loads(out.getvalue())["violations"] == 0
    head = (tmp_path / "loader_telescopic_mpc.csv").read_text().splitlines()[0].split(",")
    assert {"ref_boom", "ref_stage", "ref_bucket", "stage", "tau_stage", "tau_wheel_rr"} <= set(head)
    summary = json.loads((tmp_path / "loader_telescopic_summary.json").read_text())
    assert summary["end_effector"] == "bucket_tip" and summary["end_effector_max_m"] < 0.01


def test_closed_loop_on_the_loader_against_the_full_simulator(loader, loader_task):
    """The telescopic loader's own task against the full simulator (rim wheels, stiff contact):
    every step solved, no limit violated (loads, the three joints' positions, rates and
    torques, the wheel torques), the bucket tip within 2 cm rms (4 cm max) of its reference,
    the path within 15 cm."""
    from ssmm.mpc.run import run
    res = run(loader_task, cm=loader)
    s = res.summary
    assert s["steps"]["ok"] == len(res.steps) == 200, s["events"]
    assert s["violations"] == 0, s["violations_by_limit"]
    assert s["end_effector_rms_m"] < 0.02 and s["end_effector_max_m"] < 0.04, s
    assert s["tracking_max_m"] < 0.15 and s["min_wheel_load_N"] >= loader_task.limits.load_margin
    rows, c = res.rows, res.layout
    assert abs(rows[-1, c.joint_q("stage")] - 0.6) < 0.05                   # the stage went out


def test_closed_loop_on_the_husky_ur5_against_the_full_simulator():
    """The Husky-class base with a UR5 (six arm joints, imported from URDFs) on its own task
    against the full simulator: every step solved, no limit violated, the tool0 frame within
    2 cm rms (5 cm max, 5 mm at the end) of its reference, the path within 5 cm."""
    from ssmm.mpc.controller import ControlModel
    from ssmm.mpc.run import run
    from ssmm.mpc.task import load_task
    task = load_task("husky_ur5")
    cm = ControlModel(task.model_file())
    assert cm.nj == 6 and cm.nx == 25 and cm.nu == 10
    s = run(task, cm=cm).summary
    assert s["steps"]["ok"] == 150, s["events"]
    assert s["violations"] == 0, s["violations_by_limit"]
    assert s["end_effector_rms_m"] < 0.02 and s["end_effector_max_m"] < 0.05, s
    assert s["end_effector_final_m"] < 0.005 and s["tracking_max_m"] < 0.05, s


def test_closed_loop_on_the_six_wheel_carrier_against_the_full_simulator():
    """Six wheels and a slewing crane on their own task against the full simulator: every step
    solved, no limit violated, the path within 1 cm, the hook at its target at the end (to
    5 mm).  On the way the hook trails its reference by up to ~26 cm: a straight line from
    start to target that the slewing boom (a fixed radius about the column) cannot follow."""
    from ssmm.mpc.controller import ControlModel
    from ssmm.mpc.run import run
    from ssmm.mpc.task import load_task
    task = load_task("six_wheel")
    s = run(task, cm=ControlModel(task.model_file())).summary
    assert s["steps"]["ok"] == 150, s["events"]
    assert s["violations"] == 0, s["violations_by_limit"]
    assert s["tracking_max_m"] < 0.01 and s["end_effector_final_m"] < 0.005, s
