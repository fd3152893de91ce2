"""Issue 29's done-when: a bag written with rosbags the way a robot records — epoch stamps,
/odom at 50 Hz for base_footprint, /joint_states at 100 Hz with extra joints in another order
and wrapped wheel angles, /imu/data at 200 Hz in a yawed imu_link, /tf_static with the
extrinsics, dropped messages — imports with no map at all and identifies as its source CSV
does (same outcome and effects, rolling resistance within 1 %); the same bag without
/tf_static gives sensor-frame artifacts with their rotation and offset, never physics."""
from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from ssmm.data import synth
from ssmm.data.logs import read_log, write_log
from tests.test_bag import _tf_static, imu, joint_state, odometry, run, typestore, write_bag

START = 1_734_000_000_000_000_000          # ns: a wall clock (2024-12-12)
P_FP = np.array([0.0, 0.0, -0.65])         # base_footprint in the base frame
P_IMU = np.array([0.2, 0.0, 0.1])          # imu_link in the base frame ...
R_IMU = Rotation.from_euler("z", 90, degrees=True)     # ... yawed 90 degrees
NAMES = ["arm", "wheel_rr", "extra_joint", "wheel_fl", "wheel_rl", "wheel_fr", "gripper"]   # another order, more


@pytest.fixture(scope="module")
def source(tmp_path_factory):
    """A synthetic log with rolling resistance at 200 Hz (the IMU's rate) and its 100-Hz CSV
    (what the joint states carry), written as a robot's logger would (no sidecar)."""
    d = tmp_path_factory.mktemp("robot_bag")
    log = read_log(synth.make_log(synth.Scenario(duration=40.0, rate=200.0, control_period=1e-3,
                                                 effects={"rolling_resistance": {"f_rr": 0.03}})))
    k = np.arange(0, log.n, 2)
    csv = write_log(d / "source.csv", log.t[k], log.q[k], log.v[k], log.tau[k], log.acc[k])
    return d, log, csv


def _robot_bag(path, log, with_tf=True, seed=5):
    """The log as a robot records it (module docstring); 0.5 % of each topic's messages dropped."""
    T = typestore().types
    rng = np.random.default_rng(seed)
    ns = START + np.rint(log.t * 1e9).astype(np.int64)
    quat_xyzw = log.q[:, [4, 5, 6, 3]]
    R = Rotation.from_quat(quat_xyzw).as_matrix()
    w, v = log.v[:, :3], log.v[:, 3:6]
    pos_fp = log.q[:, :3] + np.einsum("nij,j->ni", R, P_FP)
    v_fp = v + np.cross(w, P_FP)
    alpha = np.gradient(w, log.t, axis=0)
    f_imu = (log.acc + np.cross(alpha, P_IMU) + np.cross(w, np.cross(w, P_IMU))) @ R_IMU.as_matrix()   # R_sᵀ f
    joints = ["wheel_fl", "wheel_fr", "wheel_rl", "wheel_rr", "arm"]
    q = {j: log.q[:, 7 + i] for i, j in enumerate(joints)}
    dq = {j: log.v[:, 6 + i] for i, j in enumerate(joints)}
    tau = {j: log.tau[:, i] for i, j in enumerate(joints)}
    for j in joints[:4]:
        q[j] = np.angle(np.exp(1j * q[j]))                              # wheel angles modulo a turn

    def kept(step):
        idx = np.arange(0, log.n, step)
        return np.sort(rng.choice(idx, int(0.995 * len(idx)), replace=False))
    odo = [(int(ns[k]), odometry(T, int(ns[k]), pos_fp[k], quat_xyzw[k], w[k], v_fp[k], child="base_footprint"))
           for k in kept(4)]
    js = [(int(ns[k]), joint_state(T, int(ns[k]), NAMES, [q[n][k] if n in q else 0.0 for n in NAMES],
                                   [dq[n][k] if n in dq else 0.0 for n in NAMES],
                                   [tau[n][k] if n in tau else 0.0 for n in NAMES])) for k in kept(2)]
    im = [(int(ns[k]), imu(T, int(ns[k]), w[k] @ R_IMU.as_matrix(), f_imu[k])) for k in kept(1)]
    topics = {"/odom": ("nav_msgs/msg/Odometry", odo), "/joint_states": ("sensor_msgs/msg/JointState", js),
              "/imu/data": ("sensor_msgs/msg/Imu", im)}
    if with_tf:
        topics["/tf_static"] = ("tf2_msgs/msg/TFMessage", [(int(ns[0]), _tf_static(T, int(ns[0]), [
            ("base", "base_footprint", P_FP, [0, 0, 0, 1]), ("base", "imu_link", P_IMU, R_IMU.as_quat())]))])
    return write_bag(path, topics)


def _identify(path):
    rc, out, err = run(["identify", path, "--json"])
    assert rc == 0, err
    return json.loads(out)


def test_a_robots_bag_imports_with_no_map_and_identifies_as_its_csv(source):
    d, log, csv = source
    bag = _robot_bag(d / "robot", log)
    rc, out, err = run(["bag", "import", bag, "--out", d / "robot.csv", "--json"])
    assert rc == 0, err
    rep = json.loads(out)
    assert rep["start_time"].startswith("2024-12-12T") and rep["rate"] == pytest.approx(100.0)
    assert rep["frames"] == {"pose": {"frame": "base_footprint", "moved": True},
                             "imu": {"frame": "imu_link", "moved": True}}
    assert rep["unwrapped"] == ["fl", "fr", "rl", "rr"]
    assert all(s["dropped"] > 0 for s in rep["streams"])
    ref, got = _identify(csv), _identify(d / "robot.csv")
    assert ref["outcome"] == "effect_found" and [e["id"] for e in ref["effects"]] == ["rolling_resistance"], ref
    assert got["outcome"] == ref["outcome"] and [e["id"] for e in got["effects"]] == ["rolling_resistance"], got
    f_ref, f_got = ref["effects"][0]["parameters"]["f_rr"], got["effects"][0]["parameters"]["f_rr"]
    assert abs(f_got / f_ref - 1) < 0.01, (f_got, f_ref)
    assert "sensor_frames" not in got and "unexplained" not in got.get("outcome")
    # identify reads the bag itself the same; the drops the importer interpolated are on its notices
    rc, out, err = run(["identify", bag, "--json"])
    assert rc == 0 and json.loads(out)["effects"] == got["effects"], err
    assert "dropped messages: /odom:" in err and "/joint_states:" in err and "/imu/data:" in err


def test_the_same_bag_without_tf_static_is_a_sensor_frame_artifact_never_physics(source):
    d, log, _ = source
    bag = _robot_bag(d / "robot_notf", log, with_tf=False)
    out = _identify(bag)
    frames = {f["sensor"]: f for f in out["sensor_frames"]}
    assert set(frames) == {"imu", "odometry"}, out
    assert abs(frames["imu"]["rpy_deg"][2] - 90.0) < 2.0        # the imu_link's yaw in /tf_static (R_IMU)
    assert frames["odometry"]["offset_z"] == pytest.approx(-0.65, abs=0.02)
    # the misplaced frames are named as such, never as physics; what the other channels show stays
    assert all(e["id"] != "ground_slope" for e in out["effects"]) and out["unexplained"] == [], out
    assert [e["id"] for e in out["effects"]] == ["rolling_resistance"], out
    assert {"imu_x", "imu_y", "imu_z", "contact_height"} <= set(out["left_out"])
