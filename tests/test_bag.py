"""ROS 2 bags in and out (ssmm/bag): round trips for MCAP and sqlite3, a bag of another
tool's conventions through its map, the recording's faults, identify on a bag, bad input."""
from __future__ import annotations

import contextlib
import io
import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rosbags")

from ssmm.bag.messages import typestore  # noqa: E402
from ssmm.cli import main  # noqa: E402
from ssmm.data.logs import IMU_COLUMNS, STATE_COLUMNS  # noqa: E402
from ssmm.sim.log import format_csv  # noqa: E402
from ssmm.sim.log import read_log as read_columns  # noqa: E402
from ssmm.data.log_format import sidecar_name

MEASURED = STATE_COLUMNS + IMU_COLUMNS


def run(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
        rc = main([str(a) for a in argv])
    return rc, out.getvalue(), err.getvalue().strip()


@pytest.fixture(scope="module")
def sim_log(tmp_path_factory):
    """3 s of the mixed scenario with the default sensor noise (fn_* columns included)."""
    d = tmp_path_factory.mktemp("bag")
    p = d / "mixed.csv"
    rc, _, err = run(["simulate", "--scenario", "mixed", "--duration", "3", "--sensor-noise", "--out", p])
    assert rc == 0, err
    return p


def write_bag(path: Path, topics: dict, storage: str = "mcap"):
    """topics: name -> (msgtype, [(record time ns, message)]); messages written in time order."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    store = typestore()
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    with Writer(path, version=9, storage_plugin=plugin) as w:
        conns = {t: w.add_connection(t, typ, typestore=store) for t, (typ, _) in topics.items()}
        events = sorted((ns, t, k) for t, (_, msgs) in topics.items() for k, (ns, _) in enumerate(msgs))
        for ns, t, k in events:
            typ, msgs = topics[t]
            w.write(conns[t], ns, bytes(store.serialize_cdr(msgs[k][1], typ)))
    return path


def _stamp(T, ns):
    return T["builtin_interfaces/msg/Time"](sec=int(ns // 10**9), nanosec=int(ns % 10**9))


def _header(T, ns, frame):
    return T["std_msgs/msg/Header"](stamp=_stamp(T, ns), frame_id=frame)


def _vec(T, name, v):
    return T[name](*[float(x) for x in v])


def odometry(T, ns, pos, quat_xyzw, ang, lin, child="base_link"):
    P = T["geometry_msgs/msg/Pose"](position=_vec(T, "geometry_msgs/msg/Point", pos),
                                    orientation=_vec(T, "geometry_msgs/msg/Quaternion", quat_xyzw))
    tw = T["geometry_msgs/msg/Twist"](linear=_vec(T, "geometry_msgs/msg/Vector3", lin),
                                      angular=_vec(T, "geometry_msgs/msg/Vector3", ang))
    return T["nav_msgs/msg/Odometry"](
        header=_header(T, ns, "map"), child_frame_id=child,
        pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=P, covariance=np.zeros(36)),
        twist=T["geometry_msgs/msg/TwistWithCovariance"](twist=tw, covariance=np.zeros(36)))


def joint_state(T, ns, names, pos, vel, eff):
    return T["sensor_msgs/msg/JointState"](header=_header(T, ns, ""), name=list(names),
                                           position=np.asarray(pos, float), velocity=np.asarray(vel, float),
                                           effort=np.asarray(eff, float))


def imu(T, ns, gyro, acc):
    return T["sensor_msgs/msg/Imu"](
        header=_header(T, ns, "imu_link"), orientation=T["geometry_msgs/msg/Quaternion"](0.0, 0.0, 0.0, 1.0),
        orientation_covariance=np.zeros(9), angular_velocity=_vec(T, "geometry_msgs/msg/Vector3", gyro),
        angular_velocity_covariance=np.zeros(9), linear_acceleration=_vec(T, "geometry_msgs/msg/Vector3", acc),
        linear_acceleration_covariance=np.zeros(9))


def default_bag(path, cols, rows=None, stamp=None, joint_names=None, odom_type=None, storage="mcap"):
    """A bag in the default map's conventions from log columns, optionally with rows left out
    per topic (rows: topic -> index array) and other header stamps (stamp: topic -> ns array)."""
    T = typestore().types
    n = len(cols["t"])
    ns = np.rint(np.asarray(cols["t"]) * 1e9).astype(np.int64)
    names = joint_names or ["wheel_fl", "wheel_fr", "wheel_rl", "wheel_rr", "arm"]
    js = ["fl", "fr", "rl", "rr", "arm"]
    rows = rows or {}
    stamp = stamp or {}

    def sel(topic):
        return rows.get(topic, np.arange(n))

    def hdr(topic, k):
        return int(stamp[topic][k]) if topic in stamp else int(ns[k])

    odo = [(int(ns[k]), odometry(T, hdr("/ssmm/odom", k), [cols[c][k] for c in "xyz"],
                                 [cols[c][k] for c in ("qx", "qy", "qz", "qw")],
                                 [cols[c][k] for c in ("wx", "wy", "wz")], [cols[c][k] for c in ("vx", "vy", "vz")]))
           for k in sel("/ssmm/odom")]
    if odom_type == "sensor_msgs/msg/Imu":
        odo = [(t, imu(T, t, [0, 0, 0], [0, 0, 0])) for t, _ in odo]
    jst = [(int(ns[k]), joint_state(T, hdr("/ssmm/joint_states", k), names, [cols[f"q_{j}"][k] for j in js],
                                    [cols[f"dq_{j}"][k] for j in js], [cols[f"tau_{j}"][k] for j in js]))
           for k in sel("/ssmm/joint_states")]
    im = [(int(ns[k]), imu(T, hdr("/ssmm/imu", k), [cols[c][k] for c in ("wx", "wy", "wz")],
                           [cols[c][k] for c in IMU_COLUMNS])) for k in sel("/ssmm/imu")]
    return write_bag(path, {"/ssmm/odom": (odom_type or "nav_msgs/msg/Odometry", odo),
                            "/ssmm/joint_states": ("sensor_msgs/msg/JointState", jst),
                            "/ssmm/imu": ("sensor_msgs/msg/Imu", im)}, storage)


# --- conventions -----------------------------------------------------------------------------
def test_log_quaternion_is_ros_quaternion_reordered():
    """derive/spatial.py's (qw, qx, qy, qz) F1 -> world is ROS's / scipy's (x, y, z, w), Hamilton."""
    from scipy.spatial.transform import Rotation

    from derive.spatial import quat_to_rot
    rng = np.random.default_rng(3)
    for q in rng.normal(size=(20, 4)):
        q /= np.linalg.norm(q)
        qw, qx, qy, qz = q
        R = np.asarray(quat_to_rot(qw, qx, qy, qz), dtype=float)
        np.testing.assert_allclose(R, Rotation.from_quat([qx, qy, qz, qw]).as_matrix(), atol=1e-14)


# --- round trips -------------------------------------------------------------------------------
@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_round_trip_csv_bag_csv_is_exact(sim_log, tmp_path, storage):
    bag, back = tmp_path / "run", tmp_path / "back.csv"
    rc, out, err = run(["bag", "export", sim_log, "--out", bag, "--storage", storage, "--json"])
    assert rc == 0, err
    summary = json.loads(out)
    assert summary["topics"]["/ssmm/odom"] == "nav_msgs/msg/Odometry"
    assert summary["topics"]["/ssmm/joint_states"] == "sensor_msgs/msg/JointState"
    assert (bag / "metadata.yaml").is_file()
    assert any(p.suffix == (".mcap" if storage == "mcap" else ".db3") for p in bag.iterdir())
    rc, out, err = run(["bag", "import", bag, "--out", back])
    assert rc == 0, err
    assert "dropped messages: none" in out and "gaps: none" in out and "clock jumps: none" in out
    a, b = read_columns(sim_log), read_columns(back)
    loads = [c for c in a if c.startswith("fn_") and c != "fn_base" and c != "fn_arm"]
    assert list(b) == MEASURED + loads              # the wheel loads as WrenchStamped and back
    for c in MEASURED + loads:
        assert np.array_equal(a[c], b[c]), c        # bit for bit, time included
    # and the standard messages hold the log's numbers where ROS expects them
    from rosbags.highlevel import AnyReader
    with AnyReader([bag]) as r:
        conn = next(c for c in r.connections if c.topic == "/ssmm/odom")
        _, ts, raw = next(iter(r.messages(connections=[conn])))
        m = r.deserialize(raw, conn.msgtype)
    assert (m.header.frame_id, m.child_frame_id) == ("odom", "base")
    assert m.pose.pose.orientation.w == a["qw"][0] and m.pose.pose.orientation.z == a["qz"][0]
    assert m.twist.twist.linear.x == a["vx"][0] and ts == summary["start_ns"] > 1.7e18   # now, as a robot
    assert m.pose.covariance[0] == pytest.approx(0.02 ** 2) and m.twist.covariance[35] > 0


def test_export_carries_the_sidecar_and_replaces_a_bag(sim_log, tmp_path):
    log = tmp_path / "m.csv"
    shutil.copy(sim_log, log)
    meta = {"payload": 250.0, "notes": "from the yard"}
    log.with_suffix(".json").write_text(json.dumps(meta))
    bag = tmp_path / "run"
    assert run(["bag", "export", log, "--out", bag])[0] == 0
    rc, out, _ = run(["bag", "export", log, "--out", bag, "--storage", "sqlite3", "--json"])     # replaced
    summary = json.loads(out)
    # odometry, joints, IMU, /tf, four wheel loads per sample; /robot_description once
    assert rc == 0 and summary["storage"] == "sqlite3" and summary["messages"] == 8 * len(read_columns(log)["t"]) + 1
    assert sorted(p.suffix for p in bag.iterdir()) == [".db3", ".yaml"]
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []
    back = tmp_path / "back.csv"
    assert run(["bag", "import", bag, "--out", back])[0] == 0
    side = json.loads(sidecar_name(back).read_text())
    assert side.pop("start_time").startswith("20") and side == meta      # + the recording's start
    # stamped from a given start: the log's t back exactly, the start in the sidecar
    assert run(["bag", "export", log, "--out", bag, "--start", "2025-06-01T12:00:00Z"])[0] == 0
    assert run(["bag", "import", bag, "--out", back])[0] == 0
    assert json.loads(sidecar_name(back).read_text())["start_time"] == "2025-06-01T12:00:00.000000000Z"
    assert np.array_equal(read_columns(back)["t"], read_columns(log)["t"])


# --- another tool's conventions -------------------------------------------------------------------
OTHER_MAP = """
[clock]
stamp = "header"

[pose]
topic = "/robot/odometry/filtered"
type = "nav_msgs/msg/Odometry"
position = "pose.pose.position"
orientation = "pose.pose.orientation"
length_unit = "mm"

[twist]
topic = "/robot/odometry/filtered"
type = "nav_msgs/msg/Odometry"
angular = "twist.twist.angular"
linear = "twist.twist.linear"
frame = "world"
angle_unit = "deg"

[joints]
topic = "/robot/joint_states"
type = "sensor_msgs/msg/JointState"
names = "name"
position = "position"
velocity = "velocity"
effort = "effort"
angle_unit = "deg"
effort_unit = "kN m"

[joints.map]
fl = "front_left_wheel_joint"
fr = "front_right_wheel_joint"
rl = "rear_left_wheel_joint"
rr = "rear_right_wheel_joint"
arm = "boom_joint"

[imu]
topic = "/robot/imu/data"
type = "sensor_msgs/msg/Imu"
specific_force = "linear_acceleration"
acceleration_unit = "g"
"""


def test_a_bag_of_another_tool_imports_through_its_map(sim_log, tmp_path):
    """World-frame twist, mm, degrees, kN m, g; joints named otherwise, in other orders (one per
    message) with an extra joint; IMU at twice the rate; record times 3 ms after the stamps."""
    from scipy.spatial.transform import Rotation
    T = typestore().types
    c = read_columns(sim_log)
    n = len(c["t"])
    ns = np.rint(c["t"] * 1e9).astype(np.int64)
    quat = np.column_stack([c["qx"], c["qy"], c["qz"], c["qw"]])
    R = Rotation.from_quat(quat).as_matrix()
    w_world = np.einsum("nij,nj->ni", R, np.column_stack([c["wx"], c["wy"], c["wz"]]))
    v_world = np.einsum("nij,nj->ni", R, np.column_stack([c["vx"], c["vy"], c["vz"]]))
    deg = 180 / math.pi
    names = {"fl": "front_left_wheel_joint", "fr": "front_right_wheel_joint", "rl": "rear_left_wheel_joint",
             "rr": "rear_right_wheel_joint", "arm": "boom_joint", "bucket": "bucket_joint"}
    orders = [["arm", "rr", "fl", "bucket", "rl", "fr"], ["bucket", "fr", "fl", "rr", "rl", "arm"]]
    lat = 3_000_000
    odo, js, im = [], [], []
    for k in range(n):
        pos = [1000 * c[a][k] for a in "xyz"]
        odo.append((int(ns[k]) + lat, odometry(T, int(ns[k]), pos, quat[k], w_world[k] * deg, v_world[k],
                                               child=["base_link", "base_footprint"][k % 3 == 0])))
        order = orders[k % 2]
        val = {j: (c[f"q_{j}"][k] * deg, c[f"dq_{j}"][k] * deg, c[f"tau_{j}"][k] / 1000) for j in order if j != "bucket"}
        val["bucket"] = (0.1, 0.0, 0.0)
        js.append((int(ns[k]) + lat, joint_state(T, int(ns[k]), [names[j] for j in order],
                                                 *[[val[j][i] for j in order] for i in range(3)])))
        acc_g = [c[a][k] / 9.80665 for a in IMU_COLUMNS]
        im.append((int(ns[k]) + lat, imu(T, int(ns[k]), [0, 0, 0], acc_g)))
        if k + 1 < n:                                # a sample half-way: the IMU runs at twice the rate
            mid = [(c[a][k] + c[a][k + 1]) / 2 / 9.80665 for a in IMU_COLUMNS]
            im.append((int(ns[k] + ns[k + 1]) // 2 + lat, imu(T, int(ns[k] + ns[k + 1]) // 2, [0, 0, 0], mid)))
    bag = write_bag(tmp_path / "other", {"/robot/odometry/filtered": ("nav_msgs/msg/Odometry", odo),
                                          "/robot/joint_states": ("sensor_msgs/msg/JointState", js),
                                          "/robot/imu/data": ("sensor_msgs/msg/Imu", im),
                                          "/tf_unused": ("sensor_msgs/msg/Imu", im[:3])}, "sqlite3")
    tmap = tmp_path / "other.toml"
    tmap.write_text(OTHER_MAP)
    back = tmp_path / "back.csv"
    rc, out, err = run(["bag", "import", bag, "--map", tmap, "--out", back, "--json"])
    assert rc == 0, err
    rep = json.loads(out)
    imu_rep = next(s for s in rep["streams"] if s["table"] == "imu")
    assert imu_rep["rate"] == pytest.approx(200.0) and rep["rate"] == pytest.approx(100.0)
    assert all(s["dropped"] == 0 and not s["gaps"] and not s["clock_jumps"] for s in rep["streams"])
    b = read_columns(back)
    assert np.array_equal(b["t"], c["t"])
    for col in ("qw", "qx", "qy", "qz"):
        assert np.array_equal(b[col], c[col]), col
    for col in MEASURED[1:]:
        scale = max(1.0, float(np.max(np.abs(c[col]))))
        np.testing.assert_allclose(b[col], c[col], rtol=0, atol=1e-12 * scale, err_msg=col)
    # the batch decoder (two layouts here: child frames of two lengths) and the general
    # deserialiser message by message give the same log
    import ssmm.bag.read as read

    def unsupported(*a):
        raise read.Unsupported("forced")
    orig = read._decode_batch
    read._decode_batch = unsupported
    try:
        rc, _, err = run(["bag", "import", bag, "--map", tmap, "--out", tmp_path / "slow.csv"])
    finally:
        read._decode_batch = orig
    assert rc == 0, err
    assert (tmp_path / "slow.csv").read_text() == back.read_text()
    # on the record time instead: the same log 3 ms later
    rmap = tmp_path / "receive.toml"
    rmap.write_text(OTHER_MAP.replace('stamp = "header"', 'stamp = "receive"'))
    assert run(["bag", "import", bag, "--map", rmap, "--out", tmp_path / "rcv.csv"])[0] == 0
    r = read_columns(tmp_path / "rcv.csv")
    np.testing.assert_allclose(r["t"], c["t"] + 0.003, rtol=0, atol=1e-12)
    assert np.array_equal(r["qz"], c["qz"])


def test_rate_option_resamples(sim_log, tmp_path, good_bag):
    out = tmp_path / "half.csv"
    rc, text, err = run(["bag", "import", good_bag, "--out", out, "--rate", "50"])
    assert rc == 0 and "at 50 Hz" in text, err
    a, b = read_columns(sim_log), read_columns(out)
    for col in MEASURED:
        assert np.array_equal(b[col], a[col][::2]), col       # every other sample, unchanged
    _bad(tmp_path, ["bag", "import", good_bag, "--out", tmp_path / "x.csv", "--rate", "0"], "--rate")


def test_pose_and_twist_from_stamped_messages_without_an_imu(sim_log, tmp_path):
    T = typestore().types
    c = read_columns(sim_log)
    ns = np.rint(c["t"] * 1e9).astype(np.int64)
    poses, twists = [], []
    for k, t in enumerate(ns.tolist()):
        pose = T["geometry_msgs/msg/Pose"](position=_vec(T, "geometry_msgs/msg/Point", [c[a][k] for a in "xyz"]),
                                           orientation=_vec(T, "geometry_msgs/msg/Quaternion",
                                                            [c[a][k] for a in ("qx", "qy", "qz", "qw")]))
        poses.append((t, T["geometry_msgs/msg/PoseStamped"](header=_header(T, t, "odom"), pose=pose)))
        tw = T["geometry_msgs/msg/Twist"](linear=_vec(T, "geometry_msgs/msg/Vector3", [c[a][k] for a in ("vx", "vy", "vz")]),
                                          angular=_vec(T, "geometry_msgs/msg/Vector3",
                                                       [c[a][k] for a in ("wx", "wy", "wz")]))
        twists.append((t, T["geometry_msgs/msg/TwistStamped"](header=_header(T, t, "base"), twist=tw)))
    full = default_bag(tmp_path / "full", c)
    from rosbags.highlevel import AnyReader
    with AnyReader([full]) as r:
        conn = [x for x in r.connections if x.topic == "/ssmm/joint_states"]
        js = [(ts, r.deserialize(raw, x.msgtype)) for x, ts, raw in r.messages(connections=conn)]
    bag = write_bag(tmp_path / "stamped", {"/pose": ("geometry_msgs/msg/PoseStamped", poses),
                                            "/twist": ("geometry_msgs/msg/TwistStamped", twists),
                                            "/joint_states": ("sensor_msgs/msg/JointState", js)})
    text = OTHER_MAP.split("[imu]")[0]
    for old, new in [('topic = "/robot/odometry/filtered"\ntype = "nav_msgs/msg/Odometry"\nposition',
                      'topic = "/pose"\ntype = "geometry_msgs/msg/PoseStamped"\nposition'),
                     ('topic = "/robot/odometry/filtered"\ntype = "nav_msgs/msg/Odometry"\nangular',
                      'topic = "/twist"\ntype = "geometry_msgs/msg/TwistStamped"\nangular'),
                     ('"pose.pose.', '"pose.'), ('"twist.twist.', '"twist.'), ('"mm"', '"m"'), ('"world"', '"body"'),
                     ('/robot/joint_states', '/joint_states'), ('angle_unit = "deg"', 'angle_unit = "rad"'),
                     ('"kN m"', '"N m"'), ('front_left_wheel_joint', 'wheel_fl'), ('front_right_wheel_joint', 'wheel_fr'),
                     ('rear_left_wheel_joint', 'wheel_rl'), ('rear_right_wheel_joint', 'wheel_rr'), ('boom_joint', 'arm')]:
        assert old in text, old
        text = text.replace(old, new)
    m = tmp_path / "stamped.toml"
    m.write_text(text)
    out = tmp_path / "s.csv"
    rc, _, err = run(["bag", "import", bag, "--map", m, "--out", out])
    assert rc == 0, err
    b = read_columns(out)
    assert list(b) == STATE_COLUMNS
    for col in STATE_COLUMNS:
        assert np.array_equal(b[col], c[col]), col


def test_batch_decoder_reads_nested_sequences_like_the_deserialiser():
    """tf2_msgs/TFMessage: a sequence of messages with strings of varying length; JointState
    with an empty sequence (aligned only when non-empty)."""
    from ssmm.bag.cdr import Batch
    store = typestore()
    T = store.types
    msgs = []
    for k in range(6):
        tfs = []
        for i in range(1 + k % 3):
            tr = T["geometry_msgs/msg/Transform"](translation=_vec(T, "geometry_msgs/msg/Vector3", [k, i, 0.5]),
                                                  rotation=_vec(T, "geometry_msgs/msg/Quaternion", [0, 0, 0, 1]))
            tfs.append(T["geometry_msgs/msg/TransformStamped"](header=_header(T, k * 10**7, "odom" * (1 + i)),
                                                                child_frame_id="b" * (k + 1), transform=tr))
        msgs.append(T["tf2_msgs/msg/TFMessage"](transforms=tfs))
    bufs = [bytes(store.serialize_cdr(m, "tf2_msgs/msg/TFMessage")) for m in msgs]
    path = "transforms[0].transform.translation.x"
    b = Batch(store.fielddefs, "tf2_msgs/msg/TFMessage", bufs, store.deserialize_cdr,
              {path: lambda m: m.transforms[0].transform.translation.x})
    assert len(b.layouts) == 6
    assert b.numbers(path)[:, 0].tolist() == [0, 1, 2, 3, 4, 5]
    assert b.numbers("transforms[0].header.stamp.nanosec")[:, 0].tolist() == [k * 10**7 for k in range(6)]
    js = [joint_state(T, 0, ["a", "bb"], [1.0, 2.0], [3.0, 4.0], []) for _ in range(3)]
    bufs = [bytes(store.serialize_cdr(m, "sensor_msgs/msg/JointState")) for m in js]
    b = Batch(store.fielddefs, "sensor_msgs/msg/JointState", bufs, store.deserialize_cdr,
              {"velocity": lambda m: m.velocity, "effort": lambda m: m.effort})
    assert b.numbers("velocity").tolist() == [[3.0, 4.0]] * 3 and b.numbers("effort").shape == (3, 0)
    assert b.strings("name") == [("a", "bb")] * 3


def test_wrapped_joint_angles_are_unwrapped(sim_log, tmp_path):
    c = read_columns(sim_log)
    wrapped = {k: v.copy() for k, v in c.items()}
    for j in ("fl", "fr", "rl", "rr", "arm"):
        wrapped[f"q_{j}"] = np.angle(np.exp(1j * (c[f"q_{j}"] + 3.0))) - 3.0     # a turn crossed near -3 rad
    assert np.ptp(np.diff(wrapped["q_fl"])) > 6                                    # the log turns the wheels
    bag = default_bag(tmp_path / "w", wrapped)
    m = _map(tmp_path, "wrapped = \"auto\"", "wrapped = true")
    out = tmp_path / "w.csv"
    assert run(["bag", "import", bag, "--map", m, "--out", out])[0] == 0
    b = read_columns(out)
    for j in ("fl", "fr", "rl", "rr", "arm"):
        np.testing.assert_allclose(b[f"q_{j}"], c[f"q_{j}"], rtol=0, atol=1e-12)


def test_resampling_interpolates_and_slerps_between_messages(tmp_path):
    """Joint states at 50 Hz, shifted by 5 ms against a 100 Hz odometry: linear in between; the
    attitude by slerp (a constant yaw rate gives the exact intermediate yaw)."""
    from ssmm.bag.importer import import_bag
    from ssmm.bag.topic_map import load_map
    t = np.arange(101) * 0.01
    yaw = 0.8 * t
    cols = {"t": t, "x": 2 * t, "y": 0 * t, "z": 0.65 + 0 * t, "qw": np.cos(yaw / 2), "qx": 0 * t, "qy": 0 * t,
            "qz": np.sin(yaw / 2), "wx": 0 * t, "wy": 0 * t, "wz": 0.8 + 0 * t, "vx": 2 + 0 * t, "vy": 0 * t,
            "vz": 0 * t}
    for j in ("fl", "fr", "rl", "rr", "arm"):
        cols[f"q_{j}"], cols[f"dq_{j}"], cols[f"tau_{j}"] = 3 * t, 3 + 0 * t, 100 * t ** 2
    for a in IMU_COLUMNS:
        cols[a] = 0 * t
    T = typestore().types
    odo = [(int(round(tk * 1e9)), odometry(T, int(round(tk * 1e9)), [2 * tk, 0, 0.65],
                                           [0, 0, math.sin(yk / 2), math.cos(yk / 2)], [0, 0, 0.8], [2, 0, 0]))
           for tk, yk in zip(t, yaw) if round(tk * 100) % 2 == 0]           # odometry at 50 Hz
    tj = np.arange(50) * 0.02 + 0.005
    js = [(int(round(tk * 1e9)), joint_state(T, int(round(tk * 1e9)), ["wheel_fl", "wheel_fr", "wheel_rl",
                                                                        "wheel_rr", "arm"],
                                             [3 * tk] * 5, [3] * 5, [100 * tk ** 2] * 5)) for tk in tj]
    im = [(ns, imu(T, ns, [0, 0, 0.8], [0, 0, 9.81])) for ns, _ in odo]
    bag = write_bag(tmp_path / "r", {"/ssmm/odom": ("nav_msgs/msg/Odometry", odo),
                                     "/ssmm/joint_states": ("sensor_msgs/msg/JointState", js),
                                     "/ssmm/imu": ("sensor_msgs/msg/Imu", im)})
    tm = load_map()
    from dataclasses import replace
    res = import_bag(bag, replace(tm, rate=100.0))
    b = dict(zip(res.columns, res.table.T))
    assert b["t"][0] == pytest.approx(0.005) and np.allclose(np.diff(b["t"]), 0.01)
    yaw_b = 2 * np.arctan2(b["qz"], b["qw"])
    np.testing.assert_allclose(yaw_b, 0.8 * b["t"], atol=1e-12)              # slerp: exact for constant rate
    np.testing.assert_allclose(b["q_fl"], 3 * b["t"], atol=1e-12)            # linear: exact for linear data
    np.testing.assert_allclose(b["x"], 2 * b["t"], atol=1e-12)
    assert np.all(b["tau_arm"] >= 100 * b["t"] ** 2 - 1e-9)                   # chord above a convex curve
    assert np.max(b["tau_arm"] - 100 * b["t"] ** 2) == pytest.approx(100 * 0.01 ** 2, rel=1e-6)


def test_dropped_messages_gaps_and_clock_jumps_are_reported(sim_log, tmp_path):
    c = read_columns(sim_log)
    n = len(c["t"])
    ns = np.rint(c["t"] * 1e9).astype(np.int64)
    keep = np.flatnonzero((c["t"] < 1.0) | (c["t"] > 1.6))                # a 0.6 s gap on every topic
    joints = np.setdiff1d(keep, [50, 51])                                 # two dropped joint states
    imu_stamp = ns + np.where(c["t"] > 2.2, 400_000_000, 0)               # the IMU clock set 0.4 s ahead
    bag = default_bag(tmp_path / "f", c, rows={"/ssmm/odom": keep, "/ssmm/joint_states": joints, "/ssmm/imu": keep},
                      stamp={"/ssmm/imu": imu_stamp})
    back = tmp_path / "f.csv"
    rc, out, err = run(["bag", "import", bag, "--out", back])
    assert rc == 0, err
    lines = out.splitlines()
    assert lines[1].strip() == "dropped messages: /ssmm/joint_states: 2 in 1 hole(s), interpolated"
    assert lines[2].strip().startswith("gaps: 4 (") and "left out of the log" in lines[2]
    assert lines[3].strip().startswith("clock jumps: 1 (/ssmm/imu: +0.4 s at t = 2.6")
    rc, out, _ = run(["bag", "import", bag, "--out", back, "--json"])
    rep = json.loads(out)
    by = {s["table"]: s for s in rep["streams"]}
    assert by["joints"]["dropped"] == 2 and by["pose"]["dropped"] == 0
    assert [g["at"] for g in by["pose"]["gaps"]] == [pytest.approx(0.99, abs=1e-9)]
    assert by["imu"]["clock_jumps"] == [{"at": pytest.approx(2.61, abs=1e-9), "jump": pytest.approx(0.4, abs=1e-9)}]
    t = read_columns(back)["t"]
    assert not np.any((t > 0.99 + 1e-9) & (t < 1.61 - 1e-9))             # nothing interpolated across the gap
    assert t[-1] <= c["t"][-1] and n > len(t)


# --- identify on a bag -------------------------------------------------------------------------------
def test_identify_on_an_exported_bag_equals_identify_on_the_csv(tmp_path):
    """A synthetic log with a known effect (arm viscous friction) and its sidecar: the same
    decision, estimates and held-out errors from the CSV and from its bag; the same residual."""
    from ssmm.bag.topic_map import DEFAULT_MAP
    from ssmm.data import synth
    src = synth.make_log(synth.Scenario(duration=31.0, effects={"arm_viscous_friction": {"b": 1500.0}}))
    log = tmp_path / "id.csv"
    shutil.copy(src, log)
    shutil.copy(sidecar_name(src), sidecar_name(log))
    bag = tmp_path / "idrun"
    assert run(["bag", "export", log, "--out", bag])[0] == 0
    rc, csv_json, err = run(["identify", log, "--json", "--bootstrap", "20"])
    assert rc == 0, err
    rc, bag_json, err = run(["identify", bag, "--map", DEFAULT_MAP, "--json", "--bootstrap", "20"])
    assert rc == 0, err
    res = json.loads(csv_json)
    assert res["outcome"] == "effect_found" and [e["id"] for e in res["effects"]] == ["arm_viscous_friction"]
    assert json.loads(bag_json) == res
    rc, res_bag, err = run(["residual", bag, "--map", DEFAULT_MAP, "--json"])
    assert rc == 0, err
    rc, res_csv, err = run(["residual", log, "--json"])
    a, b = json.loads(res_csv), json.loads(res_bag)
    assert (a.pop("log"), b.pop("log")) == (str(log), str(bag))
    assert a == b
    _bad(tmp_path, ["residual", log, "--map", DEFAULT_MAP], "not a ROS 2 bag")


# --- bad input -----------------------------------------------------------------------------------------
def _bad(tmp_path, argv, *names):
    before = set(tmp_path.rglob("*"))
    rc, out, err = run(argv)
    assert rc == 2, (out, err)
    assert len(err.splitlines()) == 1 and err.startswith("ssmm: error: "), err
    for n in names:
        assert n in err, (n, err)
    assert set(tmp_path.rglob("*")) == before, "something was written"
    return err


@pytest.fixture
def good_bag(sim_log, tmp_path):
    bag = tmp_path / "good"
    assert run(["bag", "export", sim_log, "--out", bag])[0] == 0
    return bag


def _map(tmp_path, old, new):
    from ssmm.bag.topic_map import DEFAULT_MAP
    text = DEFAULT_MAP.read_text()
    assert old in text, old
    p = tmp_path / "bad_map.toml"
    p.write_text(text.replace(old, new, 1))
    return p


def test_bad_bag_missing_topic(tmp_path, good_bag):
    m = _map(tmp_path, 'topic = "/ssmm/joint_states"', 'topic = "/robot/joint_states"')
    _bad(tmp_path, ["bag", "import", good_bag, "--map", m, "--out", tmp_path / "o.csv"],
         "'/robot/joint_states'", "[joints] topic", "not in the bag")
    m = _map(tmp_path, 'required = false', 'required = true\ntopic = "/robot/imu"')
    m.write_text(m.read_text().replace('topic = "/ssmm/imu"\n', ''))
    _bad(tmp_path, ["bag", "import", good_bag, "--map", m, "--out", tmp_path / "o.csv"],
         "'/robot/imu'", "[imu] topic", "not in the bag")


def test_a_log_without_imu_columns_round_trips(sim_log, tmp_path):
    cols = read_columns(sim_log)
    log = tmp_path / "noimu.csv"
    log.write_text(format_csv(STATE_COLUMNS, np.column_stack([cols[c] for c in STATE_COLUMNS])))
    bag, back = tmp_path / "run", tmp_path / "back.csv"
    rc, out, err = run(["bag", "export", log, "--out", bag])
    assert rc == 0 and "/ssmm/imu" not in out, err
    rc, out, err = run(["bag", "import", bag, "--out", back])
    assert rc == 0, err
    assert "optional topic /ssmm/imu not in the bag: the log has no IMU columns" in out
    assert back.read_text() == log.read_text()


def test_bad_bag_wrong_message_type(sim_log, tmp_path):
    bag = default_bag(tmp_path / "b", read_columns(sim_log), odom_type="sensor_msgs/msg/Imu")
    _bad(tmp_path, ["bag", "import", bag, "--out", tmp_path / "o.csv"],
         "'/ssmm/odom'", "sensor_msgs/msg/Imu", "nav_msgs/msg/Odometry")


def test_bad_bag_unknown_joint_name(sim_log, tmp_path):
    bag = default_bag(tmp_path / "b", read_columns(sim_log),
                      joint_names=["front_left", "wheel_fr", "wheel_rl", "wheel_rr", "arm"])
    _bad(tmp_path, ["bag", "import", bag, "--out", tmp_path / "o.csv"], "'wheel_fl'", "[joints.map] fl",
         "'front_left'")


def test_bad_bag_joint_states_without_efforts(sim_log, tmp_path):
    T = typestore().types
    c = read_columns(sim_log)
    js = [(int(round(t * 1e9)), joint_state(T, int(round(t * 1e9)), ["wheel_fl", "wheel_fr", "wheel_rl", "wheel_rr",
                                                                      "arm"], [0] * 5, [0] * 5, []))
          for t in c["t"]]
    other = tmp_path / "b2"
    odo = [(ns, odometry(T, ns, [0, 0, 0], [0, 0, 0, 1], [0] * 3, [0] * 3)) for ns, _ in js]
    write_bag(other, {"/ssmm/odom": ("nav_msgs/msg/Odometry", odo),
        "/ssmm/joint_states": ("sensor_msgs/msg/JointState", js)})
    m = _map(tmp_path, "[imu]", "[imu_unused]")
    m.write_text(m.read_text().split("[imu_unused]")[0])
    _bad(tmp_path, ["bag", "import", other, "--map", m, "--out", tmp_path / "o.csv"], "'/ssmm/joint_states'",
         "effort has 0 value(s) for 5 joint name(s)", "[joints] effort")


@pytest.mark.parametrize("column,value,names", [
    ("vy", float("nan"), ["'/ssmm/odom'", "message 7", "twist.twist.linear is not finite"]),
    ("qw", 0.5, ["'/ssmm/odom'", "message 7", "not a unit quaternion"]),
    ("acc_z", float("inf"), ["'/ssmm/imu'", "message 7", "linear_acceleration is not finite"]),
])
def test_bad_bag_values(sim_log, tmp_path, column, value, names):
    c = read_columns(sim_log)
    c[column] = c[column].copy()
    c[column][7] = value
    bag = default_bag(tmp_path / "b", c)
    _bad(tmp_path, ["bag", "import", bag, "--out", tmp_path / "o.csv"], *names)


def test_bad_bag_non_monotonic_stamps(sim_log, tmp_path):
    c = read_columns(sim_log)
    ns = np.rint(c["t"] * 1e9).astype(np.int64)
    ns[[40, 41]] = ns[[41, 40]]
    bag = default_bag(tmp_path / "b", c, stamp={"/ssmm/joint_states": ns})
    _bad(tmp_path, ["bag", "import", bag, "--out", tmp_path / "o.csv"], "'/ssmm/joint_states'", "message 41",
         "stamps must increase")


def test_bad_bag_empty(tmp_path):
    bag = write_bag(tmp_path / "empty", {"/ssmm/odom": ("nav_msgs/msg/Odometry", [])})
    _bad(tmp_path, ["bag", "import", bag, "--out", tmp_path / "o.csv"], "has no messages")


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_bad_bag_truncated(sim_log, tmp_path, storage):
    bag = tmp_path / "t"
    assert run(["bag", "export", sim_log, "--out", bag, "--storage", storage])[0] == 0
    f = next(p for p in bag.iterdir() if p.suffix in (".mcap", ".db3"))
    f.write_bytes(f.read_bytes()[: f.stat().st_size // 2])
    _bad(tmp_path, ["bag", "import", bag, "--out", tmp_path / "o.csv"], str(bag), "truncated or damaged")
    _bad(tmp_path, ["residual", bag], "truncated or damaged")


def test_bad_bag_not_a_bag_and_missing(tmp_path):
    (tmp_path / "x.mcap").write_bytes(b"not an mcap file at all")
    _bad(tmp_path, ["bag", "import", tmp_path / "x.mcap", "--out", tmp_path / "o.csv"], "x.mcap")
    _bad(tmp_path, ["bag", "import", tmp_path / "nothere", "--out", tmp_path / "o.csv"], "no such bag")


@pytest.mark.parametrize("old,new,names", [
    ('position = "pose.pose.position"', 'positon = "pose.pose.position"', ["[pose] positon", "'position'"]),
    ('position = "pose.pose.position"', 'position = "pose.pose.place"', ["[pose] position", "no 'place'"]),
    ('angle_unit = "rad"     # "rad" or "deg" (rad/s', 'angle_unit = "grad" #', ["[twist] angle_unit", "'grad'"]),
    ('frame = "body"', 'frame = "odom"', ["[twist] frame", "'odom'"]),
    ('wrapped = "auto"', 'wrapped = false\n[joints.map]\nboom = "arm"', ["[joints.map] boom", "unknown key", "arm"]),
    ('wrapped = "auto"', 'wrapped = false\n[joints.map]\nfr = "wheel_fl"', ["[joints.map] fr", "'wheel_fl'"]),
    ('wrapped = "auto"', 'wrapped = false\n[joints.sign]\nfr = 2', ["[joints.sign] fr", "1 or -1"]),
    ('# [frames]', '[frames]\nbase = 3\n#', ["[frames] base"]),
    ('type = "sensor_msgs/msg/Imu"', 'type = "Imu"', ["[imu] type", "'Imu'"]),
    ('rate = 0.0', 'rate = -5', ["[clock] rate"]),
    ('required = false', 'required = "no"', ["[imu] required"]),
    ('wrapped = "auto"', 'wrapped = 1', ["[joints] wrapped"]),
    ('wrapped = "auto"', 'wrapped = "yes"', ["[joints] wrapped"]),
    ('[imu]', '[imu_data]', ["[imu_data]", "unknown table"]),
    ('stamp = "header"', 'stamp = header', ["not valid TOML"]),
])
def test_bad_map_fields(tmp_path, good_bag, old, new, names):
    m = _map(tmp_path, old, new)
    _bad(tmp_path, ["bag", "import", good_bag, "--map", m, "--out", tmp_path / "o.csv"], str(m), *names)


def test_bad_export_input(sim_log, tmp_path):
    text = sim_log.read_text().replace("qw,", "qW,", 1)
    bad = tmp_path / "bad.csv"
    bad.write_text(text)
    _bad(tmp_path, ["bag", "export", bad, "--out", tmp_path / "r"], "'qw'")
    _bad(tmp_path, ["bag", "export", sim_log, "--out", tmp_path / "r", "--storage", "rosbag1"], "--storage")
    (tmp_path / "folder").mkdir()
    (tmp_path / "folder" / "keep.txt").write_text("mine")
    _bad(tmp_path, ["bag", "export", sim_log, "--out", tmp_path / "folder"], "not a ROS 2 bag")
    neg = tmp_path / "neg.csv"
    lines = sim_log.read_text().splitlines()
    neg.write_text("\n".join([lines[0]] + [ln.replace(ln.split(",")[0], repr(float(ln.split(",")[0]) - 1), 1)
                                           for ln in lines[1:]]) + "\n")
    _bad(tmp_path, ["bag", "export", neg, "--out", tmp_path / "r"], "negative")
    rc, _, err = run(["bag", "import", tmp_path / "nothere", "--map", tmp_path / "nomap.toml", "--out", tmp_path])
    assert rc == 2 and "--out" in err


def test_a_wall_clock_recording_starts_at_zero_and_keeps_its_start(sim_log, tmp_path):
    """A bag stamped the way robots record (epoch time): the log's t from 0, the absolute
    start in the sidecar (ISO 8601, to the nanosecond), the values those of the source."""
    c = read_columns(sim_log)
    start = 1_734_000_000_123_456_789                     # 2024-12-12T10:40:00.123456789Z
    ns = np.rint(np.asarray(c["t"]) * 1e9).astype(np.int64) + start
    shifted = {k: v for k, v in c.items()}
    bag = default_bag(tmp_path / "epoch", shifted, stamp={t: ns for t in ("/ssmm/odom", "/ssmm/joint_states",
                                                                           "/ssmm/imu")})
    # the record times too (rosbag2 records the receive time): write them at the epoch
    from rosbags.rosbag2 import Reader
    with Reader(bag) as r:
        assert r.start_time == int(np.rint(c["t"][0] * 1e9))
    rc, out, err = run(["bag", "import", bag, "--out", tmp_path / "epoch.csv", "--json"])
    assert rc == 0, err
    rep = json.loads(out)
    assert rep["start_time"] == "2024-12-12T10:40:00.123456789Z"
    b = read_columns(tmp_path / "epoch.csv")
    assert b["t"][0] == 0.0
    np.testing.assert_allclose(b["t"], c["t"] - c["t"][0], rtol=0, atol=1e-9)
    np.testing.assert_array_equal(b["x"], c["x"])
    side = json.loads(sidecar_name(tmp_path / "epoch.csv").read_text())
    assert side["start_time"] == rep["start_time"]


def _tf_static(T, ns, edges):
    """A tf2_msgs/TFMessage: (parent, child, xyz, quaternion xyzw) each."""
    ts = [T["geometry_msgs/msg/TransformStamped"](
        header=_header(T, ns, parent), child_frame_id=child,
        transform=T["geometry_msgs/msg/Transform"](translation=_vec(T, "geometry_msgs/msg/Vector3", xyz),
                                                   rotation=_vec(T, "geometry_msgs/msg/Quaternion", q)))
          for parent, child, xyz, q in edges]
    return T["tf2_msgs/msg/TFMessage"](transforms=ts)


def _robot_frames_bag(path, c, with_tf=True, sign=None, names_as=None,
                      topic_names=("/ssmm/odom", "/ssmm/joint_states", "/ssmm/imu")):
    """The log as a robot records it: odometry of base_footprint (0.65 m below the base
    frame), the IMU in imu_link (yawed 90 degrees, 0.3 m ahead), /tf_static with both."""
    from scipy.spatial.transform import Rotation
    T = typestore().types
    ns = np.rint(np.asarray(c["t"]) * 1e9).astype(np.int64)
    quat = np.column_stack([c["qx"], c["qy"], c["qz"], c["qw"]])
    R = Rotation.from_quat(quat).as_matrix()
    w = np.column_stack([c["wx"], c["wy"], c["wz"]])
    v = np.column_stack([c["vx"], c["vy"], c["vz"]])
    p_fp = np.array([0.0, 0.0, -0.65])                          # base_footprint in the base frame
    pos_fp = np.column_stack([c["x"], c["y"], c["z"]]) + np.einsum("nij,j->ni", R, p_fp)
    v_fp = v + np.cross(w, p_fp)
    p_s = np.array([0.3, 0.1, 0.2])                             # imu_link in the base frame
    R_s = Rotation.from_euler("z", 90, degrees=True).as_matrix()
    alpha = np.gradient(w, np.asarray(c["t"]), axis=0)
    f_b = np.column_stack([c[a] for a in IMU_COLUMNS])
    f_s = (f_b + np.cross(alpha, p_s) + np.cross(w, np.cross(w, p_s))) @ R_s   # R_sᵀ (...)
    names = ["arm", "wheel_rr", "wheel_fl", "extra_joint", "wheel_rl", "wheel_fr"]   # another order, one more
    signs = sign or {}
    odo, js, im = [], [], []
    for k in range(len(ns)):
        odo.append((int(ns[k]), odometry(T, int(ns[k]), pos_fp[k], quat[k], w[k], v_fp[k], child="base_footprint")))
        val = {n: [signs.get(n, 1) * c[f"{p}_{n.replace('wheel_', '')}"][k] for p in ("q", "dq", "tau")]
               for n in names if n != "extra_joint"}
        val["extra_joint"] = [0.0, 0.0, 0.0]
        js.append((int(ns[k]), joint_state(T, int(ns[k]), names, *[[val[n][i] for n in names] for i in range(3)])))
        im.append((int(ns[k]), imu(T, int(ns[k]), [0, 0, 0], f_s[k])))
    if names_as:
        js = [(t, joint_state(T, t, [names_as.get(n, n) for n in m.name], m.position, m.velocity, m.effort))
              for t, m in js]
    to, tj, ti = topic_names
    topics = {to: ("nav_msgs/msg/Odometry", odo), tj: ("sensor_msgs/msg/JointState", js),
              ti: ("sensor_msgs/msg/Imu", im)}
    if with_tf:
        qs = Rotation.from_matrix(R_s).as_quat()
        topics["/tf_static"] = ("tf2_msgs/msg/TFMessage", [(int(ns[0]), _tf_static(T, int(ns[0]), [
            ("base", "base_footprint", p_fp, [0, 0, 0, 1]), ("base", "imu_link", p_s, qs)]))])
    return write_bag(path, topics)


def test_sensor_frames_from_tf_static_are_moved_into_the_base_frame(sim_log, tmp_path):
    c = read_columns(sim_log)
    bag = _robot_frames_bag(tmp_path / "robot", c)
    rc, out, err = run(["bag", "import", bag, "--out", tmp_path / "robot.csv", "--json"])
    assert rc == 0, err
    rep = json.loads(out)
    assert rep["frames"] == {"pose": {"frame": "base_footprint", "moved": True},
                             "imu": {"frame": "imu_link", "moved": True}}
    b = read_columns(tmp_path / "robot.csv")
    for col in MEASURED[1:]:
        scale = max(1.0, float(np.max(np.abs(c[col]))))
        np.testing.assert_allclose(b[col], c[col], rtol=0, atol=1e-9 * scale, err_msg=col)
    # without /tf_static the frames are reported as unknown and the data left as given
    bag2 = _robot_frames_bag(tmp_path / "robot_notf", c, with_tf=False)
    rc, out, err = run(["bag", "import", bag2, "--out", tmp_path / "notf.csv", "--json"])
    assert rc == 0, err
    assert json.loads(out)["frames"]["imu"] == {"frame": "imu_link", "moved": False}
    # ... or given in the map
    m = _map(tmp_path, "# [extrinsics.imu_link]", "[extrinsics.imu_link]\nparent = \"base\"\nxyz = [0.3, 0.1, 0.2]\n"
             "rpy = [0.0, 0.0, 1.5707963267948966]\n[extrinsics.base_footprint]\nparent = \"base\"\n"
             "xyz = [0.0, 0.0, -0.65]\n#")
    rc, out, err = run(["bag", "import", bag2, "--map", m, "--out", tmp_path / "mapped.csv", "--json"])
    assert rc == 0, err
    d = read_columns(tmp_path / "mapped.csv")
    np.testing.assert_allclose(d["acc_x"], c["acc_x"], rtol=0, atol=1e-9 * max(1.0, np.max(np.abs(c["acc_x"]))))
    np.testing.assert_allclose(d["z"], c["z"], rtol=0, atol=1e-12)


def test_a_joint_counted_the_other_way_and_wrapped_angles(sim_log, tmp_path):
    c = read_columns(sim_log)
    bag = _robot_frames_bag(tmp_path / "signed", c, sign={"arm": -1})
    m = _map(tmp_path, "wrapped = \"auto\"", "wrapped = false\n[joints.sign]\narm = -1")
    rc, out, err = run(["bag", "import", bag, "--map", m, "--out", tmp_path / "s.csv"])
    assert rc == 0, err
    b = read_columns(tmp_path / "s.csv")
    np.testing.assert_allclose(b["q_arm"], c["q_arm"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(b["tau_arm"], c["tau_arm"], rtol=0, atol=1e-9)
    # wrapped wheel angles: unwrapped by default (wrapped = "auto", reported), refused with wrapped = false
    w = {k: v.copy() for k, v in c.items()}
    turns = np.asarray(w["q_fl"]) + np.linspace(0, 40, len(w["t"]))     # several turns
    w["q_fl"] = (turns + np.pi) % (2 * np.pi) - np.pi
    bag = default_bag(tmp_path / "wrapped", w)
    rc, out, err = run(["bag", "import", bag, "--out", tmp_path / "w.csv"])
    assert rc == 0, err
    assert "wrapped joint angles unwrapped: fl" in out
    b = read_columns(tmp_path / "w.csv")
    np.testing.assert_allclose(b["q_fl"] - b["q_fl"][0], turns - turns[0], rtol=0, atol=1e-9)
    np.testing.assert_array_equal(b["q_fr"], c["q_fr"])                   # the others as given
    m = _map(tmp_path, 'wrapped = "auto"', "wrapped = false")
    _bad(tmp_path, ["bag", "import", bag, "--map", m, "--out", tmp_path / "w.csv"], "[joints] wrapped", "'wheel_fl'",
         "wrapped = true")


def test_a_robots_bag_imports_with_no_map_at_all(sim_log, tmp_path):
    """Standard topics of any names, one of each type: no map; `bag info` lists them and
    prints the map it reads them with; joints named otherwise: a map of a few lines."""
    c = read_columns(sim_log)
    bag = _robot_frames_bag(tmp_path / "robot", c, topic_names=("/odom", "/joint_states", "/imu/data"))
    rc, out, err = run(["bag", "info", bag])
    assert rc == 0, err
    assert "/joint_states" in out and "sensor_msgs/msg/JointState" in out and "[joints]" in out
    rc, out, err = run(["bag", "import", bag, "--out", tmp_path / "robot.csv"])
    assert rc == 0, err
    b = read_columns(tmp_path / "robot.csv")
    for col in MEASURED[1:]:
        scale = max(1.0, float(np.max(np.abs(c[col]))))
        np.testing.assert_allclose(b[col], c[col], rtol=0, atol=1e-9 * scale, err_msg=col)
    renamed = {"arm": "boom_joint", "wheel_fl": "front_left_wheel"}
    bag2 = _robot_frames_bag(tmp_path / "renamed", c, names_as=renamed, topic_names=("/odom", "/js", "/imu"))
    short_map = tmp_path / "short.toml"
    short_map.write_text('[pose]\ntopic = "/odom"\n[joints]\ntopic = "/js"\n[joints.map]\narm = "boom_joint"\n'
                         'wheel_fl = "front_left_wheel"\n[imu]\ntopic = "/imu"\n')
    assert len(short_map.read_text().splitlines()) <= 10
    rc, out, err = run(["bag", "import", bag2, "--map", short_map, "--out", tmp_path / "renamed.csv"])
    assert rc == 0, err
    assert read_columns(tmp_path / "renamed.csv")["q_arm"].tolist() == b["q_arm"].tolist()
    # two JointState topics: no guess, one line naming the way out
    _bad(tmp_path, ["bag", "import", _two_joint_topics(tmp_path, c), "--out", tmp_path / "x.csv"],
         "sensor_msgs/msg/JointState topics: 2", "[joints]")


def _two_joint_topics(tmp_path, c):
    T = typestore().types
    ns = np.rint(np.asarray(c["t"]) * 1e9).astype(np.int64)[:5]
    js = [(int(t), joint_state(T, int(t), ["arm"], [0.0], [0.0], [0.0])) for t in ns]
    odo = [(int(t), odometry(T, int(t), [0, 0, 0], [0, 0, 0, 1], [0] * 3, [0] * 3)) for t in ns]
    return write_bag(tmp_path / "two", {"/odom": ("nav_msgs/msg/Odometry", odo), "/a": ("sensor_msgs/msg/JointState", js),
                                        "/b": ("sensor_msgs/msg/JointState", js)})


def test_an_exported_mcap_is_robot_ready(sim_log, tmp_path):
    """Read by the mcap library's own ROS 2 decoder (not rosbags): /tf every sample,
    /tf_static with the model's frames, /robot_description a URDF Pinocchio loads, non-zero
    covariances, the wheel loads; JointState names are the model's joints."""
    pytest.importorskip("mcap_ros2")
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    from derive.model import DEFAULT_MODEL
    model_file = tmp_path / "cat_imu.toml"
    model_file.write_text(DEFAULT_MODEL.read_text() + '\n[[frame]]\nname = "imu_link"\nbody = "base"\n'
                          'origin = [0.5, 0.0, 0.6]\nrpy = [0.0, 0.0, 1.5707963267948966]\n')
    bag = tmp_path / "robot"
    rc, out, err = run(["bag", "export", sim_log, "--out", bag, "--model", model_file, "--json"])
    assert rc == 0, err
    mcap_file = next(bag.glob("*.mcap"))
    seen = {}
    with open(mcap_file, "rb") as f:
        for _, channel, _, msg in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
            seen.setdefault(channel.topic, []).append(msg)
    n = len(read_columns(sim_log)["t"])
    assert len(seen["/tf"]) == n and seen["/tf"][0].transforms[0].child_frame_id == "base"
    st = seen["/tf_static"][0].transforms
    assert [(t.header.frame_id, t.child_frame_id) for t in st] == [("base", "imu_link")]
    assert st[0].transform.translation.x == pytest.approx(0.5) and st[0].transform.rotation.z == pytest.approx(2 ** -0.5)
    urdf = seen["/robot_description"][0].data
    assert urdf.startswith("<?xml") and "wheel_fl" in urdf
    import pinocchio as pin
    assert pin.buildModelFromXML(urdf).nq == 5
    imu = seen["/ssmm/imu"][0]
    assert imu.linear_acceleration_covariance[0] == pytest.approx(0.05 ** 2)
    assert imu.angular_velocity_covariance[8] == pytest.approx(0.005 ** 2)
    assert list(seen["/ssmm/joint_states"][0].name) == ["wheel_fl", "wheel_fr", "wheel_rl", "wheel_rr", "arm"]
    fn = read_columns(sim_log)["fn_fl"]
    assert [w.wrench.force.z for w in seen["/ssmm/wheel_loads/wheel_fl"]] == fn.tolist()


def test_a_rate_that_would_exhaust_memory_is_refused_before_allocating(good_bag, tmp_path):
    err = _bad(tmp_path, ["bag", "import", good_bag, "--rate", "1e9", "--out", tmp_path / "huge.csv"], "--rate",
               "samples", "GiB", "limit")
    assert "3e+09 samples" in err or "3.00" in err or "e+09" in err
