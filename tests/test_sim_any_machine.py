"""The standard scenarios on every machine (models/examples/*.toml and the built-in CAT 262C):
scenarios name the model's joints and groups, the gains they omit come from the model's
inertia (ssmm/sim/gains.py), and a run whose controller saturates or misses its target says so.

Per machine (one simulation of each standard scenario): at rest the base stays put and the
normal loads carry m g; on ``straight`` it drives at the commanded 2 m/s; in
``turn_in_place`` it yaws the commanded way (left); in ``arm_raise`` every manipulator joint
follows its target (clipped to its limits); and no run warns.  Rendering a machine's variant
is the cost of the first run (tests/conftest.py SLOW)."""
from __future__ import annotations

import json
import textwrap

import numpy as np
import pytest

from derive.dynamics import crba
from derive.model import DEFAULT_MODEL, ROOT
from ssmm.cli import main
from ssmm.sim import gains, scenario, tracking
from ssmm.sim.models import load_tree
from ssmm.sim.simulate import run_scenario

# the examples render a model variant on first use: `slow` (tests/conftest.py SLOW names whole
# tests; these are parameters of one), the built-in machine runs generated/
MACHINES = [DEFAULT_MODEL] + [pytest.param(p, marks=pytest.mark.slow, id=p.stem)
                              for p in sorted((ROOT / "models" / "examples").glob("*.toml"))]
DURATION = 2.0


def _run(name, model_path, duration=DURATION):
    traj, sim = run_scenario(scenario.load(name), model_path=model_path, duration=duration)
    assert traj.diverged is None, traj.diverged
    return traj, sim


def _mass(sim) -> float:
    q = np.zeros(sim.nq)
    q[3] = 1.0
    return float(np.asarray(crba(sim.tree, q), dtype=float)[3, 3])


@pytest.mark.parametrize("model_path", MACHINES, ids=lambda p: getattr(p, "stem", None))
def test_standard_scenarios_on_every_machine(model_path):
    # rest: the base stays within a millimetre, the loads sum to m g within 1 %
    traj, sim = _run("rest", model_path, 1.0)
    moved = np.abs(traj.q[-1, :3] - traj.q[0, :3])
    assert moved.max() < 1e-3, moved
    weight = _mass(sim) * float(np.linalg.norm(sim.gravity))
    assert traj.fn[-1].sum() == pytest.approx(weight, rel=0.01)
    checks = {"rest": traj.control_check}

    # straight: 2 m/s at the rim (ramped within 1 s) -> the base at ~2 m/s, ~3 m ahead, on its line
    traj, sim = _run("straight", model_path)
    assert traj.v[-1, 3] == pytest.approx(2.0, rel=0.1)
    assert traj.q[-1, 0] - traj.q[0, 0] == pytest.approx(3.0, rel=0.15)
    assert abs(traj.q[-1, 1] - traj.q[0, 1]) < 0.05
    checks["straight"] = traj.control_check

    # turn in place: left wheels back, right wheels forward -> a left turn, positive yaw rate
    traj, sim = _run("turn_in_place", model_path)
    assert np.mean(traj.v[-50:, 2]) > 0.1
    checks["turn_in_place"] = traj.control_check

    # arm_raise: every manipulator joint on its target ramp (-45 degrees over 3 s from t = 0.5 s,
    # inside the joint's limits) at t = 2 s, within a quarter of the way (the CAT's own gains
    # lag by 0.065 rad: no rate target); the wheels hold the base
    traj, sim = _run("arm_raise", model_path)
    target = -np.pi / 4 * (DURATION - 0.5) / 3.0
    for name in sim.model.drive.manipulator:
        lim = sim.model.joints[sim.model.joint_index(name)].joint.limits
        want = min(max(target, -np.inf if lim.lower is None else lim.lower), np.inf if lim.upper is None else lim.upper)
        assert traj.q[-1, sim.model.q_index(name)] == pytest.approx(want, abs=0.1), name
    assert np.abs(traj.q[-1, :2] - traj.q[0, :2]).max() < 0.01
    checks["arm_raise"] = traj.control_check
    assert {k: tracking.warning(c) for k, c in checks.items()} == dict.fromkeys(checks)


def test_the_cat_gains_on_a_husky_are_named(tmp_path, capsys):
    """The CAT 262C's wheel gain (2000 N m s/rad, 3 kN m) on the Husky's 2.6 kg wheels: the run
    goes wild; it says so on stderr and in the sidecar, not quietly."""
    f = tmp_path / "cat_gains.toml"
    f.write_text(textwrap.dedent("""
        duration = 1.0
        [[control]]
        joints = ["wheels"]
        type = "speed"
        gain = 2000.0
        target = { t = [0.0, 1.0], value = [0.0, 4.444444444444445] }
        limit = 3000.0
        [[control]]
        joints = ["manipulator"]
        type = "pd"
        target = 0.0
    """))
    out = tmp_path / "h.csv"
    rc = main(["simulate", "--no-progress", "--scenario", str(f), "--model",
               str(ROOT / "models" / "examples" / "husky_ur5.toml"), "--out", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 0
    (line,) = [e for e in err if "warning" in e]
    assert "saturates" in line and "front_left_wheel" in line and "misses its target" in line
    assert json.loads(out.with_suffix(".json").read_text())["notes"] in line


# --- fast: the built-in machine ----------------------------------------------------------------
def test_the_cats_program_is_what_it_was():
    """target_speed (m/s) through the CAT's r = 0.45 m is the old rad/s table to the bit; the
    per-joint tables give the old gains (the identification tests rely on these logs)."""
    p = scenario.load("straight").program()
    for j in range(4):
        assert [a.tolist() for a in p.tables[j][2]] == [[0.0, 1.0], [0.0, 4.444444444444445]]
        assert p.gains[j].tolist() == [0.0, 2000.0, 3000.0, 0.0]
    assert p.gains[4].tolist() == [2.0e5, 5.0e4, 1.0e5, 1.0]
    t = scenario.load("turn_in_place").program()
    assert t.tables[0][2][1].tolist() == [0.0, -2.0] and t.tables[1][2][1].tolist() == [0.0, 2.0]


def test_model_gains_follow_the_inertia():
    """Gains omitted: the arm's PD has its natural frequency at the bandwidth, critically damped,
    about the arm's reflected inertia; a wheel's loop is its inertia plus a quarter of the
    machine's mass at r², and its rate target the target's own rate."""
    model, tree = load_tree(DEFAULT_MODEL)
    d = gains.defaults(model, tree, [0.0] * 5, 1e-3)
    q = np.zeros(12)
    q[3] = 1.0
    H = np.asarray(crba(tree, q), dtype=float)
    w = gains.MANIPULATOR_BANDWIDTH
    assert np.sqrt(d["arm"].kp / H[10, 10]) == pytest.approx(w)
    assert d["arm"].kd / (2 * np.sqrt(d["arm"].kp * H[10, 10])) == pytest.approx(1.0)
    J = H[6, 6] + H[3, 3] / 4 * 0.45 ** 2
    assert d["wheel_fl"].inertia == pytest.approx(J)
    assert d["wheel_fl"].gain == pytest.approx(min(J * gains.WHEEL_BANDWIDTH, 0.5 * H[6, 6] / 1e-3))


def _scenario(tmp_path, body: str):
    f = tmp_path / "s.toml"
    f.write_text(textwrap.dedent(body))
    return scenario.load(str(f))


def test_model_defaults_initial_joints_and_front_group(tmp_path):
    scn = _scenario(tmp_path, """
        duration = 1.0
        [initial]
        joints = { manipulator = -0.2 }
        [[control]]
        joints = ["manipulator"]
        type = "pd"
        target = { t = [0.0, 1.0], value = [-0.2, -0.4] }
        [[control]]
        joints = ["front"]
        type = "speed"
        target = 0.0
    """)
    model, _ = load_tree(DEFAULT_MODEL)
    assert scn.bind(model) == [("arm",), ("wheel_fl", "wheel_fr")]
    p = scn.program()
    assert p.gains[4, 3] == 1.0 and p.tables[4][2][1].tolist() == [0.0, -0.2, -0.2, 0.0]   # gravity, the ramp's rate
    assert p.gains[0, 0] > 0 and p.tables[0][1][1][0] == 0.0                     # PI: the integrated target
    assert p.gains[2].tolist() == [0.0] * 4                                     # rear wheels: no control
    traj, _ = run_scenario(scn, duration=1.0)
    assert traj.q[0, 11] == pytest.approx(-0.2, abs=2e-3)
    assert traj.q[-1, 11] == pytest.approx(-0.4, abs=0.02)
    assert tracking.warning(traj.control_check) is None


@pytest.mark.parametrize("body, message", [
    ('joints = ["boon"]', "control[0].joints: unknown joint or group 'boon' (did you mean 'boom'?) "
                          "(joints: wheel_l1, wheel_l2, wheel_l3, wheel_r1, wheel_r2, wheel_r3, slew, boom; "
                          "groups: left, right, wheels, manipulator"),
    ('joints = ["slew"]\nkp = { boom = 1.0 }', "control[0].kp.boom: joint 'boom' is not driven by this control"),
    ('joints = ["slew"]\ntype = "speed"\ntarget_speed = 1.0', "target_speed: joint 'slew' is not a wheel"),
])
def test_names_are_the_models_one_line_and_before_rendering(tmp_path, capsys, body, message):
    f = tmp_path / "bad.toml"
    text = "duration = 1.0\n[[control]]\n" + body + "\n"
    if "type" not in body:
        text += 'type = "pd"\ntarget = 0.0\n'
    f.write_text(text)
    out = tmp_path / "x.csv"
    rc = main(["simulate", "--no-progress", "--scenario", str(f), "--model",
               str(ROOT / "models" / "examples" / "six_wheel.toml"), "--out", str(out)])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and err.count("\n") == 0 and message in err, err
    assert not out.exists()


def test_a_saturated_run_warns_and_a_clean_one_clears_the_note(tmp_path, capsys):
    """The CAT on straight with 50 N m at each wheel: at the limit all the run and far below
    2 m/s -- one warning line, kept in the sidecar; the next clean run to the same log removes it."""
    f = tmp_path / "weak.toml"
    f.write_text(scenario.find("straight").read_text().replace("3000.0", "50.0"))
    out = tmp_path / "w.csv"
    assert main(["simulate", "--no-progress", "--scenario", str(f), "--duration", "2", "--out", str(out)]) == 0
    lines = [e for e in capsys.readouterr().err.splitlines() if "warning" in e]
    assert len(lines) == 1 and "wheel_fl 100%" in lines[0] and "misses its target: wheel_fl" in lines[0]
    assert json.loads(out.with_suffix(".json").read_text()) == {"notes": lines[0].split(": ", 2)[2],
                                                                 "scenario": "weak"}
    assert main(["simulate", "--no-progress", "--scenario", "straight", "--duration", "0.2", "--out", str(out)]) == 0
    assert "warning" not in capsys.readouterr().err and not out.with_suffix(".json").exists()


# --- the view and the bag export of another machine's log (a synthetic log: no rendering) -------
def _synthetic_log(path, model_path, n=60):
    """A log in the columns ssmm simulate writes for the model: the base rolling forward, every
    joint at its index times 0.01 (rad or m)."""
    from derive.model import load_model
    from ssmm.sim.log import columns, write_log
    model = load_model(model_path)
    cols = columns(model.joint_names, model.drive.wheels)
    data = np.zeros((n, len(cols)))
    data[:, 0] = np.arange(n) * 0.01
    data[:, 1] = data[:, 0] * 0.5
    data[:, 4] = 1.0
    nj = len(model.joint_names)
    data[:, 14:14 + nj] = 0.01 * np.arange(1, nj + 1)
    data[:, cols.index("acc_z")] = 9.81
    return model, write_log(path, cols, data)


def test_the_view_of_another_machine_reads_its_joints(tmp_path):
    from tests.test_view import _page_data, _unpack
    path = ROOT / "models" / "examples" / "loader_telescopic.toml"
    model, log = _synthetic_log(tmp_path / "l.csv", path)
    out = tmp_path / "l.html"
    assert main(["view", str(log), "--model", str(path), "--out", str(out)]) == 0
    _, data = _page_data(out)
    bodies = {b["name"]: b for b in data["bodies"]}
    assert [bodies[n]["column"] for n in model.joint_names] == ["q_fl", "q_fr", "q_rl", "q_rr", "q_boom",
                                                               "q_stage", "q_bucket"]
    assert bodies["stage"]["kind"] == "prismatic" and bodies["wheel_fl"]["load"] == "fn_fl"
    f = data["frames"]
    cols = dict(zip(f["columns"], _unpack(f["data"]).reshape(len(f["columns"]), f["n"])))
    assert cols["q_stage"][0] == pytest.approx(0.06) and cols["q_bucket"][-1] == pytest.approx(0.07)
    plots = data["plots"]    # the panels: the model's wheels and joints, values as logged
    series = {p["title"]: [s["column"] for s in p["series"]] for p in plots["panels"]}
    assert series["wheel speeds"] == ["dq_fl", "dq_fr", "dq_rl", "dq_rr"]
    assert series["joint positions"] == ["q_boom", "q_stage", "q_bucket"]
    assert series["joint torques"] == [f"tau_{j}" for j in ("fl", "fr", "rl", "rr", "boom", "stage", "bucket")]
    values = dict(zip(plots["columns"], _unpack(plots["data"]).reshape(len(plots["columns"]), plots["n"])))
    np.testing.assert_allclose(values["q_stage"], 0.06, rtol=1e-6)
    np.testing.assert_allclose(values["q_bucket"], 0.07, rtol=1e-6)


def test_the_bag_of_another_machine_names_its_joints(tmp_path):
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore
    path = ROOT / "models" / "examples" / "husky_ur5.toml"
    model, log = _synthetic_log(tmp_path / "h.csv", path)
    bag = tmp_path / "h"
    assert main(["bag", "export", str(log), "--model", str(path), "--out", str(bag)]) == 0
    store = get_typestore(Stores.ROS2_HUMBLE)
    with Reader(bag) as r:
        msg = next(store.deserialize_cdr(raw, c.msgtype) for c, _, raw in r.messages()
                   if c.msgtype == "sensor_msgs/msg/JointState")
    assert list(msg.name) == list(model.joint_names) and msg.header.frame_id == model.bodies[0].name
    np.testing.assert_allclose(msg.position, 0.01 * np.arange(1, len(model.joint_names) + 1))


BASE_ONLY = """
name = "base_only"
[parameters]
r = 0.2
[gravity]
vector = [0.0, 0.0, -9.81]
[drive]
left = ["wl"]
right = ["wr"]
[[body]]
name = "base"
joint = "free"
mass = 80.0
inertia = { box = [1.0, 0.6, 0.3] }
contact = { box_corners = [1.0, 0.6, 0.3] }
[[body]]
name = "wl"
parent = "base"
joint = "continuous"
axis = "y"
origin = [0.0, 0.4, -0.1]
mass = 3.0
inertia = { cylinder = [0.2, 0.1] }
contact = { rim = 0.2 }
[[body]]
name = "wr"
parent = "base"
joint = "continuous"
axis = "y"
origin = [0.0, -0.4, -0.1]
mass = 3.0
inertia = { cylinder = [0.2, 0.1] }
contact = { rim = 0.2 }
"""


def test_a_machine_without_a_manipulator_runs_the_standard_programs(tmp_path, capsys):
    """No manipulator: the group is empty (its controls drive nothing); no front/rear (both wheels
    at x = 0); the CAT's numbers are ignored with a note; speeds through r = 0.2 m."""
    from types import SimpleNamespace

    from derive.model import build_tree, load_model
    f = tmp_path / "m.toml"
    f.write_text(BASE_ONLY)
    model = load_model(f)
    sim = SimpleNamespace(model=model, tree=build_tree(model), control_period=1e-3)
    for name in ("rest", "straight", "turn_in_place", "arm_raise"):
        scn = scenario.load(name)
        assert scn.program(sim).gains.shape == (2, 4)
        assert scenario.ignored(scn, model)[:1] == ["arm"]
    p = scenario.load("turn_in_place").program(sim)
    assert [p.tables[j][2][1][-1] for j in (0, 1)] == pytest.approx([-0.9 / 0.2, 0.9 / 0.2])
    assert "front" not in scenario.load("rest").groups(model)


def test_base_names_the_floating_base_of_any_model():
    """side_push's body = "base" on the Husky, whose root body is base_link: the push lands on it."""
    from derive.model import build_tree, load_model
    from ssmm.sim.disturbance import extra_forces
    tree = build_tree(load_model(ROOT / "models" / "examples" / "husky_ur5.toml"))
    push = extra_forces(scenario.load("side_push").disturbances, tree)
    q = np.zeros(7 + tree.nb - 1)
    q[3] = 1.0
    f = push(2.1, q, np.zeros(6 + tree.nb - 1)).reshape(tree.nb, 6)
    assert tree.names[0] == "base_link" and f[0, 4] == 40000.0 and not f[1:].any()


def test_group_entries_in_gain_tables(tmp_path):
    scn = _scenario(tmp_path, """
        duration = 1.0
        [[control]]
        joints = ["wheels"]
        type = "speed"
        gain = { left = 100.0, wheel_fl = 300.0 }
        limit = { wheels = 50.0 }
        target = 1.0
    """)
    p = scn.program()
    assert p.gains[:4, 1].tolist()[0] == 300.0 and p.gains[2, 1] == 100.0   # the joint's own entry first
    assert p.gains[1, 1] == p.gains[3, 1] > 0 and p.gains[1, 0] > 0         # right: the model's PI loop
    assert p.gains[:4, 2].tolist() == [50.0] * 4
    bad = _scenario(tmp_path, """
        duration = 1.0
        [[control]]
        joints = ["left"]
        type = "speed"
        gain = { right = 100.0 }
        target = 1.0
    """)
    with pytest.raises(scenario.ScenarioError, match=r"control\[0\].gain.right: no joint of group 'right'"):
        bad.program()


def test_the_tipover_margin_takes_the_models_wheel_groups():
    """Six wheels evenly loaded: every group (front and rear pairs, sides of three) at its even
    share, margin 1; the front pair unloaded: 0 (ssmm/fleet/kpi.py)."""
    from types import SimpleNamespace

    from derive.model import load_model
    from ssmm.fleet.kpi import kpis
    model = load_model(ROOT / "models" / "examples" / "six_wheel.toml")
    fn = np.full((5, 6), 2000.0)
    q = np.zeros((5, 15))
    q[:, 3] = 1.0
    traj = SimpleNamespace(fn_wheels=fn, wheel_names=model.drive.wheels, t=np.arange(5) * 0.01, q=q,
                           diverged=None, wheel_groups=scenario.wheel_groups(model))
    assert traj.wheel_groups["front"] == ("wheel_l1", "wheel_r1") and len(traj.wheel_groups["left"]) == 3
    assert kpis(traj)["tipover_margin"] == pytest.approx(1.0)
    fn[-1, [0, 3]] = 0.0
    assert kpis(traj)["tipover_margin"] == 0.0 and kpis(traj)["failed"]
