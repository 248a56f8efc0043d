"""ROS 2 bags in and out (docs/ROS.md), checked with an independent reader and writer:
the `rosbags` package (PyPI), with its own ROS 2 type store.

LIMEN_BIN names the limen binary, as in test_limen.py.
"""

import csv
import math
import shutil
from pathlib import Path

import numpy as np
import pytest
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from binary import ROOT, run, run_fails, write_path_csv

STORE = get_typestore(Stores.ROS2_HUMBLE)
PER_TICK = [
    "/limen/stylus",
    "/limen/stylus_in_robot",
    "/limen/proxy",
    "/limen/force",
    "/joint_states",
    "/limen/proxy_joint_states",
    "/limen/limits",
]
ONCE = ["/robot_description", "/tf_static"]


def stylus_path(n=3000):
    t = np.arange(n) * 1e-3
    return np.stack([0.01 * np.sin(t), 0.0 * t, -0.08 * t / t[-1]], axis=1)


def read_log(path):
    with open(path) as f:
        return list(csv.DictReader(f))


def read_bag(path):
    """Every message of the bag, deserialised by rosbags: {topic: [(time_ns, msg)]}, and
    each topic's type."""
    out, types = {}, {}
    with AnyReader([Path(path)], default_typestore=STORE) as reader:
        for c in reader.connections:
            types[c.topic] = c.msgtype
        for conn, t, raw in reader.messages():
            out.setdefault(conn.topic, []).append((t, reader.deserialize(raw, conn.msgtype)))
    return out, types


def xyz(v):
    return [v.x, v.y, v.z]


def stamp_ns(header):
    return header.stamp.sec * 1_000_000_000 + header.stamp.nanosec


@pytest.fixture(scope="module")
def youbot_session(tmp_path_factory):
    d = tmp_path_factory.mktemp("youbot")
    write_path_csv(d / "hip.csv", stylus_path())
    run("simulate", "--input", d / "hip.csv", "--output", d / "ticks.csv", "--record", d / "s.mcap", "--spacing", "5mm")
    return read_bag(d / "s.mcap"), read_log(d / "ticks.csv"), d


def test_every_message_deserialises_with_the_standard_types(youbot_session):
    (bag, types), log, _ = youbot_session
    assert types["/limen/stylus"] == "geometry_msgs/msg/PointStamped"
    assert types["/limen/force"] == "geometry_msgs/msg/WrenchStamped"
    assert types["/joint_states"] == types["/limen/proxy_joint_states"] == "sensor_msgs/msg/JointState"
    assert types["/limen/cloud"] == "sensor_msgs/msg/PointCloud2"
    assert types["/robot_description"] == "std_msgs/msg/String"
    assert types["/tf_static"] == types["/tf"] == "tf2_msgs/msg/TFMessage"
    assert types["/limen/limits"] == "limen_msgs/msg/LimitState"
    for topic in PER_TICK:
        assert len(bag[topic]) == len(log), topic
    for topic in ONCE + ["/limen/cloud", "/limen/surface_labels", "/limen/session"]:
        assert len(bag[topic]) == 1, topic
    assert len(bag["/tf"]) == math.ceil(len(log) / 10)


def test_values_match_the_csv_of_the_same_run(youbot_session):
    (bag, _), log, _ = youbot_session
    for k, row in enumerate(log):
        for topic, frame, columns in [
            ("/limen/stylus", "haptic_device", ("hip_device_x", "hip_device_y", "hip_device_z")),
            ("/limen/stylus_in_robot", "arm_link_0", ("hip_robot_x", "hip_robot_y", "hip_robot_z")),
            ("/limen/proxy", "arm_link_0", ("proxy_robot_x", "proxy_robot_y", "proxy_robot_z")),
        ]:
            t, msg = bag[topic][k]
            assert msg.header.frame_id == frame
            assert t == stamp_ns(msg.header) == k * 1_000_000
            assert np.allclose(xyz(msg.point), [float(row[c]) for c in columns], atol=1e-9), (topic, k)
        _, wrench = bag["/limen/force"][k]
        assert wrench.header.frame_id == "haptic_device"
        assert np.allclose(xyz(wrench.wrench.force), [float(row[c]) for c in ("force_x", "force_y", "force_z")], atol=1e-6)
        assert xyz(wrench.wrench.torque) == [0.0, 0.0, 0.0]
        _, joints = bag["/joint_states"][k]
        assert list(joints.name) == [f"arm_joint_{j}" for j in range(1, 6)]
        assert np.allclose(joints.position, [float(row[f"q_{n}"]) for n in joints.name], atol=1e-9)
        assert np.allclose(joints.velocity, [float(row[f"dq_{n}"]) for n in joints.name], atol=1e-9)
        _, limits = bag["/limen/limits"][k]
        assert limits.state == row["state"]
        assert ("+".join(limits.active) or "-") == row["active"]
        assert math.isclose(limits.force_scale, float(row["force_scale"]), abs_tol=1e-4)
        assert limits.input_valid == (row["input_valid"] == "1")


def test_the_arm_and_the_cloud_are_in_the_bag(youbot_session):
    (bag, _), _, d = youbot_session
    urdf = bag["/robot_description"][0][1].data
    assert urdf == (ROOT / "arms" / "urdf" / "youbot_arm.urdf").read_text()
    statics = bag["/tf_static"][0][1].transforms
    assert statics[0].header.frame_id == "arm_link_0" and statics[0].child_frame_id == "haptic_device"
    links = {t.child_frame_id for t in bag["/tf"][0][1].transforms}
    assert {f"arm_link_{j}" for j in range(1, 6)} <= links
    cloud = bag["/limen/cloud"][0][1]
    assert [f.name for f in cloud.fields] == ["x", "y", "z", "label"]
    points = np.frombuffer(bytes(cloud.data), dtype=[("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("label", "u1"), ("pad", "V3")])
    assert cloud.width == len(points) and cloud.point_step == 16
    labels = bag["/limen/surface_labels"][0][1].data
    table = {int(k): v for k, v in __import__("json").loads(labels).items()}
    assert table[3] == "A2max" and set(np.unique(points["label"])) <= set(table)
    # The same cloud as `limen sample` writes at that spacing.
    run("sample", "--spacing", "5mm", "--out", d / "cloud.csv")
    rows = np.loadtxt(d / "cloud.csv", delimiter=",", skiprows=1, usecols=(0, 1, 2), comments="#")
    assert len(rows) == len(points)
    assert np.allclose(np.stack([points["x"], points["y"], points["z"]], axis=1), rows, atol=1e-6)


def compose(transforms, root, tip):
    """The transform from `root` to `tip` through a list of TransformStamped."""
    parent_of = {t.child_frame_id: t for t in transforms}
    chain = []
    frame = tip
    while frame != root:
        t = parent_of[frame]
        chain.append(t)
        frame = t.header.frame_id
    m = np.eye(4)
    for t in reversed(chain):
        q = t.transform.rotation
        x, y, z, w = q.x, q.y, q.z, q.w
        r = np.array(
            [
                [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
            ]
        )
        step = np.eye(4)
        step[:3, :3] = r
        step[:3, 3] = xyz(t.transform.translation)
        m = m @ step
    return m


def test_a_whole_arm_session(tmp_path):
    arm = ROOT / "arms" / "panda-7dof.toml"
    hips = stylus_path(2000)
    hips[:, 2] = 0.12 * np.sin(np.linspace(0, np.pi, 2000))
    write_path_csv(tmp_path / "hip.csv", hips)
    run("simulate", "--arm", arm, "--input", tmp_path / "hip.csv", "--output", tmp_path / "t.csv", "--record", tmp_path / "w.mcap")
    (bag, types), log = read_bag(tmp_path / "w.mcap"), read_log(tmp_path / "t.csv")
    assert "/limen/cloud" not in types, "the joint-space proxy has no cloud, nor its topic"
    for topic in PER_TICK:
        assert len(bag[topic]) == len(log), topic
    names = [f"panda_joint{j}" for j in range(1, 8)]
    for k, row in enumerate(log):
        _, joints = bag["/joint_states"][k]
        assert list(joints.name) == names
        assert np.allclose(joints.position, [float(row[f"q_{n}"]) for n in names], atol=1e-12)
        _, limits = bag["/limen/limits"][k]
        assert ("+".join(limits.active) or "-") == row["active"]
        assert math.isclose(limits.orientation_error_rad, float(row["orientation_error_rad"]), abs_tol=2e-9)
    # The proxy's configuration puts the tool's point on the recorded proxy.
    import limen as lm

    whole = lm.WholeArm.from_file(arm)
    proxy_q = np.array([list(m.position) for _, m in bag["/limen/proxy_joint_states"]])
    assert list(bag["/limen/proxy_joint_states"][0][1].name) == names
    poses = whole.tool_pose(proxy_q)
    proxy = np.array([xyz(m.point) for _, m in bag["/limen/proxy"]])
    assert np.allclose(poses[:, :3, 3], proxy, atol=1e-9)
    # The links on /tf put the hand where the joint command does: FK through the bag's own
    # transforms (fixed joints from /tf_static) against limen's tool pose.
    statics = bag["/tf_static"][0][1].transforms
    for t_ns, tf in bag["/tf"][::20]:
        k = t_ns // 1_000_000
        q = np.array([float(log[k][f"q_{n}"]) for n in names])
        m = compose(list(tf.transforms) + list(statics), "panda_link0", "panda_hand_tcp")
        assert np.allclose(m, whole.tool_pose(q[None, :])[0], atol=1e-9)


def test_a_demo_records_every_session_one_after_another(tmp_path):
    run("demo", "--out", tmp_path / "d", "--record", tmp_path / "d.mcap", "--spacing", "5mm")
    bag, _ = read_bag(tmp_path / "d.mcap")
    names = [m.data for _, m in bag["/limen/session"]]
    logs = {n: read_log(tmp_path / "d" / f"ticks-{n}-cloud.csv") for n in names}
    assert len(names) >= 5
    assert len(bag["/limen/stylus"]) == sum(len(v) for v in logs.values())
    times = [t for t, _ in bag["/limen/stylus"]]
    assert times == sorted(times)
    # Each session starts at its announcement, a second after the last one ended.
    starts = [t for t, _ in bag["/limen/session"]]
    for a, b, n in zip(starts, starts[1:], names):
        assert b - a == (len(logs[n]) + 1000) * 1_000_000


def write_stylus_bag(path, hips, msgtype, period_ns=1_000_000, start_ns=5_000_000_000):
    """A bag of `hips` on /phantom/pose as rosbags writes one (rosbag2 layout, MCAP)."""
    shutil.rmtree(path, ignore_errors=True)
    T = STORE.types
    Header, Time = T["std_msgs/msg/Header"], T["builtin_interfaces/msg/Time"]
    Point = T["geometry_msgs/msg/Point"]
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        c = w.add_connection("/phantom/pose", msgtype, typestore=STORE)
        for k, (x, y, z) in enumerate(hips.tolist()):
            ns = start_ns + k * period_ns
            header = Header(stamp=Time(sec=ns // 10**9, nanosec=ns % 10**9), frame_id="base")
            p = Point(x=x, y=y, z=z)
            if msgtype.endswith("PoseStamped"):
                pose = T["geometry_msgs/msg/Pose"](position=p, orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0))
                msg = T[msgtype](header=header, pose=pose)
            else:
                msg = T[msgtype](header=header, point=p)
            w.write(c, ns, STORE.serialize_cdr(msg, msgtype))
    return next(path.glob("*.mcap"))


def test_a_recorded_pose_stamped_stylus_replays_as_the_same_path_from_csv(tmp_path):
    hips = stylus_path()
    write_path_csv(tmp_path / "hip.csv", hips)
    bag = write_stylus_bag(tmp_path / "bag", hips, "geometry_msgs/msg/PoseStamped")
    run("simulate", "--input", tmp_path / "hip.csv", "--output", tmp_path / "from-csv.csv")
    run("simulate", "--input", bag, "--topic", "/phantom/pose", "--output", tmp_path / "from-bag.csv")
    assert (tmp_path / "from-bag.csv").read_text() == (tmp_path / "from-csv.csv").read_text()
    # rosbag2's folder (metadata.yaml and the .mcap) is taken as the bag.
    run("simulate", "--input", tmp_path / "bag", "--topic", "/phantom/pose", "--output", tmp_path / "from-folder.csv")
    assert (tmp_path / "from-folder.csv").read_text() == (tmp_path / "from-csv.csv").read_text()


def test_a_500_hz_point_stamped_stylus_in_ros_axes_is_held_for_two_ticks(tmp_path):
    hips = stylus_path(1500)
    # REP 103 on the device's base: x towards the operator (OpenHaptics z), y left
    # (OpenHaptics x), z up (OpenHaptics y).
    in_ros = hips[:, [2, 0, 1]]
    bag = write_stylus_bag(tmp_path / "bag", in_ros, "geometry_msgs/msg/PointStamped", period_ns=2_000_000)
    run("simulate", "--input", bag, "--topic", "/phantom/pose", "--device-frame", "ros", "--output", tmp_path / "from-bag.csv")
    held = np.repeat(hips, 2, axis=0)[: 2 * len(hips) - 1]
    write_path_csv(tmp_path / "held.csv", held)
    run("simulate", "--input", tmp_path / "held.csv", "--output", tmp_path / "from-csv.csv")
    assert (tmp_path / "from-bag.csv").read_text() == (tmp_path / "from-csv.csv").read_text()


def test_bad_bags_name_the_topic_and_what_was_found(tmp_path, youbot_session):
    _, _, d = youbot_session
    good = d / "s.mcap"
    err = run_fails("simulate", "--input", good, "--topic", "/no/such", "--output", tmp_path / "x.csv")
    assert "/no/such" in err and "/limen/stylus (geometry_msgs/msg/PointStamped)" in err
    err = run_fails("simulate", "--input", good, "--topic", "/limen/force", "--output", tmp_path / "x.csv")
    assert "/limen/force" in err and "WrenchStamped" in err and "PoseStamped" in err
    data = good.read_bytes()
    for cut in (len(data) // 3, len(data) - 100):
        (tmp_path / "cut.mcap").write_bytes(data[:cut])
        err = run_fails("simulate", "--input", tmp_path / "cut.mcap", "--topic", "/limen/stylus", "--output", tmp_path / "x.csv")
        assert "truncated" in err
    (tmp_path / "junk.mcap").write_bytes(b"not a bag at all")
    err = run_fails("simulate", "--input", tmp_path / "junk.mcap", "--topic", "/limen/stylus", "--output", tmp_path / "x.csv")
    assert "not an MCAP file" in err
    err = run_fails("simulate", "--input", good, "--output", tmp_path / "x.csv")
    assert "--topic" in err
    # A recording must be named .mcap, checked before anything runs.
    write_path_csv(tmp_path / "hip.csv", stylus_path(10))
    for command in (["simulate", "--input", tmp_path / "hip.csv", "--output", tmp_path / "x.csv"], ["serve", "--bind", "127.0.0.1:0"]):
        err = run_fails(*command, "--record", tmp_path / "s.txt")
        assert "FILE.mcap" in err, err
    assert not (tmp_path / "x.csv").exists() and not (tmp_path / "s.txt").exists()
    # A sqlite3 bag (rosbag2's storage before Iron), as its folder or its file.
    with Writer(tmp_path / "sql", version=8, storage_plugin=StoragePlugin.SQLITE3) as w:
        w.add_connection("/phantom/pose", "geometry_msgs/msg/PoseStamped", typestore=STORE)
    for given in (tmp_path / "sql", next((tmp_path / "sql").glob("*.db3"))):
        err = run_fails("simulate", "--input", given, "--topic", "/phantom/pose", "--output", tmp_path / "x.csv")
        assert "sqlite3" in err and "ros2 bag convert" in err, err
    assert not (tmp_path / "x.csv").exists()
