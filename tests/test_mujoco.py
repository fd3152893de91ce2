"""The MuJoCo engine: ``ssmm mjcf`` output loads in MuJoCo with the
model's mass, joints and contact mapping; ``ssmm simulate --engine mujoco`` runs the scenario
files into the ssmm log schema; rest loads against the statics of the model's geometry; a
straight run at the commanded speed; the log passes ``ssmm residual``; bad input is one line,
exit 2, nothing written."""
import math

import mujoco
import numpy as np
import pytest

from derive.mjcf import contact_solref, to_mjcf
from derive.model import BUILTIN_MODELS, DEFAULT_MODEL, build_tree, load_model
from ssmm.cli import main
from ssmm.sim import scenario
from ssmm.sim.log import MEASURED_COLUMNS, SIM_COLUMNS, read_log
from ssmm.sim.mujoco_engine import MujocoSimulator
from ssmm.sim.simulate import run_scenario

JOINTS = ["wheel_fl", "wheel_fr", "wheel_rl", "wheel_rr", "arm"]


def _names(m, obj, n):
    return [mujoco.mj_id2name(m, obj, i) for i in range(n)]


def test_mjcf_loads_with_the_models_mass_joints_and_actuators(tmp_path, capsys):
    out = tmp_path / "cat262c.xml"
    assert main(["mjcf", "--out", str(out)]) == 0
    m = mujoco.MjModel.from_xml_string(out.read_text())
    assert math.isclose(m.body_mass.sum(), 3613.8, rel_tol=1e-12)
    assert _names(m, mujoco.mjtObj.mjOBJ_JOINT, m.njnt) == ["base"] + JOINTS
    assert m.jnt_type[0] == mujoco.mjtJoint.mjJNT_FREE
    assert all(t == mujoco.mjtJoint.mjJNT_HINGE for t in m.jnt_type[1:])
    assert _names(m, mujoco.mjtObj.mjOBJ_ACTUATOR, m.nu) == JOINTS
    model = load_model()
    np.testing.assert_allclose(m.opt.gravity, model.gravity)
    wheel = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "wheel_fl")
    assert m.geom_type[wheel] == mujoco.mjtGeom.mjGEOM_CYLINDER
    assert m.geom_friction[wheel][0] == model.contact.friction
    # the mapping of derive/mjcf.py: Hunt-Crossley linearised at the static sink, per wheel mass
    c = model.contact
    m_w = 3613.8 / 4
    sink = (m_w * 9.81 / c.stiffness) ** (2 / 3)
    np.testing.assert_allclose(m.geom_solref[wheel], [-1.5 * c.stiffness * math.sqrt(sink) / m_w,
                                                      -c.damping * math.sqrt(sink) / m_w], rtol=1e-9)
    assert contact_solref(model)["solref"][0] == pytest.approx(m.geom_solref[wheel][0])


def test_mjcf_of_the_papers_polygon_rims():
    model = load_model(BUILTIN_MODELS / "cat262c_paper.toml")
    m = mujoco.MjModel.from_xml_string(to_mjcf(model))
    assert math.isclose(m.body_mass.sum(), 3613.8, rel_tol=1e-12)
    spheres = [g for g in _names(m, mujoco.mjtObj.mjOBJ_GEOM, m.ngeom) if g and g.startswith("wheel_fl_p")]
    assert len(spheres) == model.contact.wheel_points
    wheel = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "wheel_fl")
    assert m.geom_contype[wheel] == 0                # drawn, the points collide


def _statics(model):
    """Wheel loads of the rigid machine at rest on flat ground (arm at 0): the weight split
    between the axles by the moment about them (left/right symmetric)."""
    tree = build_tree(model)
    from derive.mjcf import body_frames
    frames = body_frames(model, tree)
    mass = sum(I[3, 3] for I in tree.I)
    xc = sum(I[3, 3] * (o + R @ (np.array([I[2, 4], I[0, 5], I[1, 3]]) / I[3, 3]))[0]
             for I, (o, R) in zip(tree.I, frames)) / mass
    xs = {b.name: frames[i][0][0] for i, b in enumerate(model.bodies) if b.contact_kind == "rim"}
    xf, xr = max(xs.values()), min(xs.values())
    W = mass * 9.81
    front = W * (xc - xr) / (xf - xr) / 2
    return {n: front if x == xf else W / 2 - front for n, x in xs.items()}


def test_rest_wheel_loads_match_the_statics():
    traj, sim = run_scenario(scenario.load("rest"), engine="mujoco", duration=1.0)
    assert isinstance(sim, MujocoSimulator) and traj.diverged is None
    ref = _statics(load_model())
    got = traj.fn_wheels[traj.t >= 0.5].mean(axis=0)
    for name, f in zip(sim.wheel_names, got):
        assert f == pytest.approx(ref[name], rel=0.02), name
    assert abs(traj.v[:, 3:6]).max() < 1e-3          # standing still
    np.testing.assert_allclose(traj.imu[-1], [0, 0, 9.81], atol=1e-3)   # specific force in F1


def test_simulate_engine_mujoco_straight_speed_and_residual(tmp_path, capsys):
    log = tmp_path / "straight.csv"
    rc = main(["simulate", "--engine", "mujoco", "--no-progress", "--scenario", "straight",
               "--duration", "4", "--out", str(log)])
    out, err = capsys.readouterr()
    assert rc == 0, err
    header = log.read_text().splitlines()[0].split(",")
    assert header == MEASURED_COLUMNS + SIM_COLUMNS
    d = read_log(log)
    sel = d["t"] >= 2.0
    r = load_model().values()["r"]
    assert np.mean(d["vx"][sel]) == pytest.approx(4.444444444444445 * r, rel=0.01)   # the command
    assert np.all(np.hstack([d[c][sel] for c in ("fn_fl", "fn_fr", "fn_rl", "fn_rr")]) > 0)
    rc = main(["residual", str(log)])
    out, err = capsys.readouterr()
    assert rc == 0, err
    assert "residual of cat262c" in out


def _one_line_exit_2(capsys, argv, path):
    rc = main(argv)
    out, err = capsys.readouterr()
    assert rc == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("ssmm: error:"), err
    assert not path.exists()
    return lines[0]


def test_bad_input_is_one_line_exit_2_and_nothing_written(tmp_path, capsys):
    out = tmp_path / "x.csv"
    msg = _one_line_exit_2(capsys, ["simulate", "--engine", "bullet", "--scenario", "rest",
                                    "--out", str(out)], out)
    assert "--engine" in msg and "bullet" in msg
    msg = _one_line_exit_2(capsys, ["simulate", "--engine", "mujoco", "--scenario", "bump",
                                    "--out", str(out)], out)
    assert "ground.bump" in msg
    # a model MJCF cannot express: an effect that adds a contact force
    bad = tmp_path / "rolling.toml"
    bad.write_text(DEFAULT_MODEL.read_text() + "\n[effects.rolling_resistance]\nf_rr = 0.02\n")
    xml = tmp_path / "x.xml"
    msg = _one_line_exit_2(capsys, ["mjcf", "--model", str(bad), "--out", str(xml)], xml)
    assert "effects.rolling_resistance" in msg and "MJCF" in msg
    msg = _one_line_exit_2(capsys, ["simulate", "--engine", "mujoco", "--model", str(bad),
                                    "--scenario", "rest", "--out", str(out)], out)
    assert "effects.rolling_resistance" in msg
    with pytest.raises(Exception, match="unknown engine"):
        run_scenario(scenario.load("rest"), engine="bullet")


def test_scenario_features_slope_payload_and_push(tmp_path):
    """[ground] slope, [model] parameters and [[disturbance]] reach the MuJoCo run."""
    scn = tmp_path / "push.toml"
    scn.write_text('''duration = 2.5
log_rate = 1000.0     # every step: time averages, no aliasing of the wheels' stick-slip
[model]
parameters = { payload = 500.0 }
[ground]
slope_x = 0.1
[initial]
settle = 0.5
[[control]]
joints = ["arm"]
type = "pd"
kp = 2.0e5
kd = 5.0e4
target = 0.0
gravity_compensation = true
[[control]]
joints = ["wheels"]
type = "pd"
kp = 2.0e4
kd = 2000.0
target = 0.0
[[disturbance]]
body = "base"
force = [0.0, 0.0, -10000.0]
start = 1.8
stop = 2.5
''')
    traj, sim = run_scenario(scenario.load(str(scn)), engine="mujoco")
    assert traj.diverged is None
    assert math.isclose(sim.m.body_mass.sum(), 4113.8, rel_tol=1e-12)
    W = 4113.8 * 9.81 / math.sqrt(1 + 0.1 ** 2)          # normal to the 10 % slope
    fn = traj.fn_wheels.sum(axis=1)
    assert fn[(traj.t > 1.2) & (traj.t < 1.8)].mean() == pytest.approx(W, rel=0.02)   # tipped onto the slope
    assert fn[(traj.t > 2.0) & (traj.t < 2.5)].mean() == pytest.approx(W + 10000 / math.sqrt(1.01), rel=0.02)
    assert traj.q[-1, 5] == pytest.approx(-math.sin(math.atan(0.1) / 2), abs=2e-3)    # pitched with it


def test_the_imu_is_the_mean_over_the_log_interval_around_each_row():
    """interval_mean against a direct sum: steps of 1 ms, rows every 10 ms, the window
    [t - 5 ms, t + 5 ms) clipped at the ends of the run; a ringing at 200 Hz (whole
    periods in every full window) averages out, the slow part stays."""
    from ssmm.sim.mujoco_engine import interval_mean
    h, period = 1e-3, 1e-2
    ts = np.arange(2001) * h
    samples = np.stack([9.81 + 0.3 * ts + 2.0 * np.sin(2 * np.pi * 200 * ts), np.cos(ts), ts ** 2], axis=1)
    t = np.arange(0, 2.0 + 1e-12, period)
    got = interval_mean(samples, h, t, period, np.full((len(t), 3), np.nan))
    for k, tk in enumerate(t):
        sel = (ts >= tk - period / 2 - 1e-12) & (ts < tk + period / 2 - 1e-12)
        np.testing.assert_allclose(got[k], samples[sel].mean(axis=0), rtol=1e-12, atol=1e-12)
    inner = slice(1, -1)                                    # full windows: the 200 Hz ringing cancels
    np.testing.assert_allclose(got[inner, 0], 9.81 + 0.3 * t[inner] - 0.3 * h / 2, atol=1e-9)
    assert np.isnan(interval_mean(samples[:0], h, t[:1], period, np.full((1, 3), np.nan))).all()


def test_a_soft_tyre_moves_the_load_onto_the_other_diagonal():
    """--tyre-stiffness: one wheel's contact stiffness x 1/3 on a rigid chassis.  Four springs
    under a rigid plate: the equal-spring loads f0 plus a warp ±Δ along the diagonals, with
    Δ = f0_k (1 − κ) / (3κ + 1) off the soft wheel k and its diagonal partner (compatibility
    Σ s_i f_i / k_i = 0): κ = 1/3 moves a third of its load."""
    traj0, sim0 = run_scenario(scenario.load("rest"), engine="mujoco", duration=1.0)
    traj, sim = run_scenario(scenario.load("rest"), engine="mujoco", duration=1.0,
                             tyre_stiffness={"wheel_fl": 1 / 3})
    assert traj.diverged is None and sim.tyre_stiffness == {"wheel_fl": 1 / 3}
    f0 = dict(zip(sim0.wheel_names, traj0.fn_wheels[traj0.t >= 0.5].mean(axis=0)))
    f = dict(zip(sim.wheel_names, traj.fn_wheels[traj.t >= 0.5].mean(axis=0)))
    warp = f0["wheel_fl"] * (1 - 1 / 3) / (3 / 3 + 1)
    for w, s in (("wheel_fl", -1), ("wheel_fr", 1), ("wheel_rl", 1), ("wheel_rr", -1)):
        assert f[w] == pytest.approx(f0[w] + s * warp, rel=0.03), w
    assert sum(f.values()) == pytest.approx(sum(f0.values()), rel=1e-3)
    soft = [g for g in sim.contact_geoms if sim.geom_to_body[g] == sim.body_names.index("wheel_fl")]
    assert soft and all(sim.m.geom_priority[g] == 1 for g in soft)


@pytest.mark.parametrize("arg, what", [("wheel_zz=0.1", "tyre_stiffness.wheel_zz"), ("wheel_fl=0", "wheel_fl: 0.0"),
                                       ("wheel_fl=nan", "wheel_fl: nan"), ("wheel_fl", "WHEEL=FACTOR")])
def test_a_bad_tyre_stiffness_is_one_line_exit_2(tmp_path, capsys, arg, what):
    out = tmp_path / "x.csv"
    msg = _one_line_exit_2(capsys, ["simulate", "--engine", "mujoco", "--scenario", "rest", "--no-progress",
                                    "--tyre-stiffness", arg, "--out", str(out)], out)
    assert what in msg and "tyre" in msg.lower()
    msg = _one_line_exit_2(capsys, ["simulate", "--scenario", "rest", "--tyre-stiffness", "wheel_fl=0.5",
                                    "--out", str(out)], out)
    assert "--tyre-stiffness" in msg and "--engine mujoco" in msg
