"""Disturbance wrenches declared in scenario files (ssmm/sim/disturbance.py): statics of a
known push, world vs body axes, a side push that overcomes friction, bad input."""
import numpy as np
import pytest

from ssmm.cli import main
from ssmm.sim import scenario
from ssmm.sim.errors import ScenarioError
from ssmm.sim.simulate import run_scenario

REST = (scenario.SCENARIOS / "rest.toml").read_text() + '\n[model]\ncontact = { wheel_contact = "rim" }\n'


def _write(tmp_path, name, extra=""):
    p = tmp_path / f"{name}.toml"
    p.write_text(REST.replace("duration = 3.0", "duration = 1.5") + extra)
    return p


def _mean_loads(path):
    traj, _ = run_scenario(scenario.load(str(path)))
    assert traj.diverged is None
    late = traj.t > 1.0
    return traj.fn_wheels[late].mean(axis=0)


PUSH = """
[[disturbance]]
body = "base"
force = {force}
point = [0.5, 0.0, 0.0]     # above the front axle
frame = "{frame}"
start = 0.0
stop = 10.0
"""


def test_a_downward_push_over_the_front_axle_loads_the_front_wheels(tmp_path):
    """2 kN straight down over the front axle (the two axles make the front/rear split
    statically determinate): +1 kN on each front wheel, nothing on the rear ones."""
    base = _mean_loads(_write(tmp_path, "plain"))
    pushed = _mean_loads(_write(tmp_path, "push", PUSH.format(force="[0.0, 0.0, -2000.0]", frame="world")))
    np.testing.assert_allclose(pushed - base, [1000.0, 1000.0, 0.0, 0.0], atol=20.0)


def test_world_and_body_axes_agree_on_a_level_base(tmp_path):
    world = _mean_loads(_write(tmp_path, "w", PUSH.format(force="[0.0, 0.0, -2000.0]", frame="world")))
    body = _mean_loads(_write(tmp_path, "b", PUSH.format(force="[0.0, 0.0, -2000.0]", frame="body")))
    np.testing.assert_allclose(world, body, rtol=1e-3)


def test_side_push_slides_the_machine_only_while_it_beats_friction():
    """scenarios/side_push.toml: 40 kN sideways (more than mu W = 28.4 kN) for 0.3 s slides the
    machine to the left, and the sideways slide stops once the push ends; 20 kN (less than friction)
    moves it by no more than the contact's compliance; no push keeps it on its line."""
    import dataclasses
    scn = scenario.load("side_push")
    assert scn.disturbances and scn.disturbances[0].force[1] == 40000.0
    traj, _ = run_scenario(scn, duration=3.5)
    assert traj.diverged is None
    t, y = traj.t, traj.q[:, 1]
    at = lambda a: y[np.searchsorted(t, a)]                              # noqa: E731
    assert np.abs(y[t < 2.0]).max() < 1e-3
    assert at(2.3) > 0.1
    vy = traj.v[:, 4]                                                    # sideways speed of F1, body axes
    assert vy[(t > 2.0) & (t < 2.3)].max() > 0.5
    assert np.abs(vy[t > 3.0]).max() < 0.02                              # the slide stopped (it may drive
                                                                         # on at a new heading)
    half = dataclasses.replace(scn.disturbances[0], force=(0.0, 20000.0, 0.0))
    scn.disturbances = [half]
    held, _ = run_scenario(scn, duration=3.0)
    assert np.abs(held.q[:, 1]).max() < 0.01
    scn.disturbances = []
    calm, _ = run_scenario(scn, duration=3.0)
    assert np.abs(calm.q[:, 1]).max() < 1e-3


def test_world_axes_are_rotated_into_the_body():
    """extra_forces turns world axes into body axes: with the base yawed by 90 degrees a
    world +y force is a body +x force; on the front-left wheel turned by 0.7 rad about its
    axle (y), world -z becomes body (sin 0.7, 0, -cos 0.7); the moment of a force at a point."""
    from derive.model import load_model, build_tree
    from ssmm.sim.disturbance import Disturbance, extra_forces
    tree = build_tree(load_model())
    q, v = np.zeros(12), np.zeros(11)
    q[3], q[6] = np.cos(np.pi / 4), np.sin(np.pi / 4)                    # yaw 90 degrees
    push = extra_forces([Disturbance("base", (0.0, 1000.0, 0.0), point=(0.0, 0.0, -0.5), start=0.0, stop=1.0)],
                        tree)
    f = push(0.5, q, v)
    np.testing.assert_allclose(f[3:6], [1000.0, 0.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(f[0:3], np.cross([0.0, 0.0, -0.5], [1000.0, 0.0, 0.0]), atol=1e-9)
    assert np.all(push(1.0, q, v) == 0)                                   # stop is exclusive
    q = np.zeros(12)
    q[3] = 1.0
    q[7] = 0.7                                                            # wheel_fl angle
    wheel = tree.names.index("wheel_fl")
    down = extra_forces([Disturbance("wheel_fl", (0.0, 0.0, -1000.0), start=0.0, stop=1.0)], tree)(0.0, q, v)
    np.testing.assert_allclose(down[6 * wheel + 3:6 * wheel + 6], [1000 * np.sin(0.7), 0.0, -1000 * np.cos(0.7)],
                               atol=1e-9)
    assert np.abs(np.delete(down, range(6 * wheel, 6 * wheel + 6))).max() == 0


@pytest.mark.parametrize("table, msg", [
    ('body = "cab"\nforce = [0.0, 0.0, 1.0]\nstart = 0.0\nstop = 1.0', "disturbance[0].body: the model has no body 'cab'"),
    ('body = "base"\nforce = [0.0, 1.0]\nstart = 0.0\nstop = 1.0', "disturbance[0].force: expected a list of 3 numbers"),
    ('body = "base"\nforce = [0.0, 0.0, 1.0]\nstart = 1.0\nstop = 1.0', "disturbance[0].stop: must be after start"),
    ('body = "base"\nforce = [0.0, 0.0, 1.0]\nframe = "cab"\nstart = 0.0\nstop = 1.0', "disturbance[0].frame: must be one of"),
    ('body = "base"\nforce = [0.0, 0.0, 1.0]\nstop = 1.0', "disturbance[0].start: missing key"),
    ('body = "base"\nstart = 0.0\nstop = 1.0', "disturbance[0].force: missing key"),
    ('body = "base"\nforce = [0.0, "x", 1.0]\nstart = 0.0\nstop = 1.0', "disturbance[0].force[1]: expected a number"),
    ('body = "base"\nforce = [0.0, 0.0, 1.0]\ntorque = [0.0, 0.0, 1.0]\nstart = 0.0\nstop = 1.0',
     "disturbance[0].torque: unknown key"),
    ('body = "base"\nforce = [0.0, 0.0, 1.0]\nstart = 0.5\nstop = 0.5004', "disturbance[0].stop: the window must last"),
    ('body = "base"\nforce = [0.0, 0.0, 1.0]\nstart = 9.0\nstop = 10.0', "disturbance[0].start: must be before the end"),
])
def test_bad_disturbances_are_one_line_errors(tmp_path, capsys, table, msg):
    p = _write(tmp_path, "bad", "\n[[disturbance]]\n" + table + "\n")
    out = tmp_path / "out.csv"
    rc = main(["simulate", "--no-progress", "--scenario", str(p), "--out", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and msg in err[0], err
    assert str(p) in err[0]
    assert not out.exists()
    if "no body" not in msg:                  # the body is checked against the model when it runs
        with pytest.raises(ScenarioError):
            scenario.load(str(p))
