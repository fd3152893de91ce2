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
    """scenarios/side_push.toml: 40 kN sideways (more than mu W = 29 kN) for 0.3 s slides the
    machine to the left; the same scenario without the push keeps it on its line."""
    scn = scenario.load("side_push")
    assert scn.disturbances and scn.disturbances[0].force[1] == 40000.0
    traj, _ = run_scenario(scn, duration=3.0)
    assert traj.diverged is None
    t, y = traj.t, traj.q[:, 1]
    assert np.abs(y[t < 2.0]).max() < 1e-3
    assert y[np.searchsorted(t, 2.3)] > 0.1
    scn.disturbances = []
    calm, _ = run_scenario(scn, duration=3.0)
    assert np.abs(calm.q[:, 1]).max() < 1e-3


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
])
def test_bad_disturbances_are_one_line_errors(tmp_path, capsys, table, msg):
    p = _write(tmp_path, "bad", "\n[[disturbance]]\n" + table + "\n")
    out = tmp_path / "out.csv"
    rc = main(["simulate", "--no-progress", "--scenario", str(p), "--out", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and msg in err[0], err
    assert str(p) in err[0]
    assert not out.exists()
    if "no body" not in msg:
        with pytest.raises(ScenarioError):
            scenario.load(str(p))
