"""One ground law for every consumer: change the ground (derive/ground.py: a slope and a
Gaussian bump, the parameter vector [z0, slope_x, slope_y, bump_height, bump_x, bump_y,
bump_sigma]) and the simulator's C loop, the residual (ssmm/data/channels.py) and the
NMPC's control model all follow, with no code of theirs touched: each is compared with
derive.ground evaluated directly, and each comparison is shown to fail against the flat
ground (a consumer with a ground of its own would miss the bump)."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from derive.ground import FLAT, frame, ground_vector, height_and_slope, is_flat, parameter
from derive.model import load_model
from ssmm.backends import load_model as load_generated
from ssmm.mpc.plant import rest_rotation, rot_to_quat
from ssmm.sim import scenario
from ssmm.sim.simulate import Simulator, run_scenario

# 10 % total slope under the machine at x = 0: a 5 % plane rising along x plus the flank
# of a 0.25 m bump 3 m ahead, centred on the machine's track (y = 0), so that the ground
# under the four wheels stays coplanar (the bump is symmetric about y = 0) and the wheel
# loads are decided by statics, not by the contact's compliance
GROUND = np.array([0.1, 0.05, 0.0, 0.25, 3.0, 0.0, 2.0])


def test_ground_parameters_by_name():
    """The parameter vector is built and read by name (derive/ground.py), in the order the
    ground law unpacks it."""
    g = ground_vector(z0=0.1, slope_x=0.05, bump_height=0.25, bump_x=3.0, bump_sigma=2.0)
    assert g == tuple(GROUND)
    assert ground_vector() == FLAT and parameter(g, "bump_sigma") == 2.0
    x, y = 0.7, -0.4
    assert height_and_slope(g, x, y)[0] == pytest.approx(0.1 + 0.05 * x + 0.25 * math.exp(-((x - 3) ** 2 + y * y) / 8))
    assert is_flat(FLAT) and is_flat(ground_vector(z0=2.0)) and not is_flat(g)
    assert not is_flat(ground_vector(slope_y=0.01)) and not is_flat(ground_vector(bump_height=0.1))
    with pytest.raises(KeyError, match="unknown slope"):
        ground_vector(slope=0.1)


@pytest.fixture(scope="module")
def held():
    """The full simulator (C loop) at rest on GROUND: wheels held by a position servo, arm
    at 0 with gravity compensation, settled and then run for 3 s without settling damping."""
    sim = Simulator(ground=GROUND)
    x = sim.initial_state(orientation=rot_to_quat(rest_rotation(GROUND, 0.0, 0.0, 0.0)))
    prog = sim.program()
    arm = sim.joint_names.index("arm")
    prog.set(arm, kp=2e5, kd=5e4, gravity_compensation=1, qref=0.0, limit=1e5)
    for b in sim.wheel_bodies:
        prog.set(sim.model.joint_index(sim.body_names[b]), kp=2e4, kd=2e3, qref=0.0, limit=1e5)
    sim.settle(x, prog, 1.0)
    traj = sim.run(x, 3.0, prog)
    assert traj.diverged is None
    x = traj.final_state
    assert np.abs(x[sim.nq:sim.nq + sim.nv]).max() < 1e-6          # at rest
    return sim, x


def _wheel_points(sim, x, ground):
    """The wheels' contact points (world) and velocities from the generated contact
    kinematics, which place the rim point against the given ground."""
    npm = load_generated(sim.name, "numpy", generated=sim.generated)
    p, pd = npm.contact_kinematics(x[:sim.nq], x[sim.nq:sim.nq + sim.nv], ground)
    rim = [k for k, b in enumerate(sim.point_body) if b in sim.wheel_bodies]
    return np.asarray(p)[rim], np.asarray(pd)[rim]


def _law_loads(sim, x, ground):
    """Normal force of each wheel by derive's law on `ground`: δ along the normal of
    derive.ground's tangent plane at the contact point, f_n = √δ (K δ + D δ̇)."""
    K, D = sim.model.contact.stiffness, sim.model.contact.damping
    out = []
    for p, pd in zip(*_wheel_points(sim, x, ground)):
        h, hx, hy = height_and_slope(ground, p[0], p[1])
        n = np.array(frame(hx, hy)[0], dtype=float)
        d, dd = max((h - p[2]) * n[2], 0.0), -float(n @ pd)
        out.append(max(math.sqrt(d) * (K * d + D * dd), 0.0))
    return np.array(out)


def test_simulator_rests_on_the_ground_law(held):
    """The C loop's wheel loads at rest are derive's contact law on derive.ground's height
    at the contact points; the machine sits on the bumped slope at its level-ground rest
    height; neither holds for the flat ground."""
    sim, x = held
    fn = sim.forces(x)[0][list(sim.wheel_bodies)]
    weight = float(np.linalg.norm(sim.gravity)) * sim.c.mass_matrix(x[:sim.nq])[3, 3]
    assert fn.min() > 0.15 * weight / 4                                  # every wheel loaded
    np.testing.assert_allclose(fn, _law_loads(sim, x, GROUND), rtol=1e-9)
    assert _law_loads(sim, x, np.array(FLAT)).max() == 0.0               # 0.1 m above the flat ground
    # the loads carry the weight across the ground normal; the base follows the ground
    h, hx, hy = height_and_slope(GROUND, x[0], x[1])
    n = np.array(frame(hx, hy)[0], dtype=float)
    assert abs(fn.sum() - weight * n[2]) < 0.02 * weight
    # F1's height above the ground along the normal is its level-ground rest height (the
    # static sink of an even load) within the 6 mm the bump's curvature (0.025 /m^2 here)
    # lifts the wheels above the tangent plane at F1
    above, above_flat = (x[2] - h) * n[2], Simulator().initial_state()[2]
    assert abs(above - above_flat) < 0.01


def test_residual_follows_the_ground_of_the_log(tmp_path):
    """A simulated drive over the bump (scenario bump: 0.25 m, σ = 2 m, 2 m/s), written as
    a log with its ground in the sidecar: the residual's contact_height channel has no
    structure (|r| < 0.1 mm, the order of the static sink it predicts from the
    inverse-dynamics loads; measured about 1 µm); told the ground is flat instead, the
    channel is the bump (above 0.2 m, correlated with it)."""
    from ssmm.data.channels import channels
    from ssmm.data.signals import prepare
    from ssmm.data.logs import read_log
    traj, sim = run_scenario(scenario.load("bump"))
    assert traj.diverged is None and sim.ground[3] == 0.25
    path = tmp_path / "bump.csv"
    traj.write(path)
    model = load_model()
    found = {}
    for name, ground in (("bump", [float(g) for g in sim.ground]), ("flat", list(FLAT))):
        path.with_suffix(".json").write_text(json.dumps({"ground": ground}))
        sig = prepare(read_log(path), model)
        ch = channels(sig, model)["contact_height"]
        bump = height_and_slope(np.array(sim.ground), sig.q[:, 0], sig.q[:, 1])[0][ch.mask]
        assert ch.mask.sum() > 500 and bump.max() > 0.24               # the log crosses the bump
        found[name] = (ch.values[ch.mask], bump)
    r, bump = found["bump"]
    assert np.abs(r).max() < 1e-4
    r, bump = found["flat"]
    assert np.abs(r).max() > 0.2 and np.corrcoef(r, bump)[0, 1] > 0.99


def test_control_model_loads_follow_the_ground(held):
    """The NMPC's control model at rest on the same ground, at the simulator's position,
    heading and arm angle: its wheel loads are the simulator's within the load transfer
    its softer contact explains.  The control model sinks Δz ≈ 3 cm (its tyre-like
    spring) where the plant sinks 0.1 mm, so its centre of mass is Δz lower above the
    contact plane and the slope's load transfer W sin θ h / L (per axle) is smaller by
    W sin θ Δz / L: allowed per wheel in full (twice its per-wheel share).  On the flat
    ground the loads miss the slope's transfer by far more."""
    from ssmm.mpc.controller import ControlModel, yaw
    sim, x = held
    cm = ControlModel()
    fn = sim.forces(x)[0][list(sim.wheel_bodies)]
    q_arm = float(x[cm.model.q_index("arm")])
    pose = (float(x[0]), float(x[1]), yaw(x[3:7]))
    xe, _, loads = cm.equilibrium(q_arm, 0.0, GROUND, *pose)
    weight = fn.sum()
    h, hx, _ = height_and_slope(GROUND, x[0], x[1])
    sin_t = math.sin(math.atan(hx))
    hubs = np.array([w.hub for w in cm.layout.wheels])
    wheelbase = hubs[:, 0].max() - hubs[:, 0].min()
    dz = abs((x[2] - h) - (xe[cm.ix["z"]] - height_and_slope(GROUND, xe[0], xe[1])[0]))
    assert 0.01 < dz < 0.05
    tol = weight * sin_t * dz / wheelbase
    assert np.abs(loads - fn).max() <= tol, (loads, fn, tol)
    _, _, flat = cm.equilibrium(q_arm, 0.0, np.array(FLAT), *pose)
    assert np.abs(flat - fn).max() > 5 * tol
