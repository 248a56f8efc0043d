//! ROS 2 bags: what limen writes reads back (with the mcap crate's reader and the CDR
//! here), `limen serve --record` records every tick of a live session, and bad bags are
//! refused with the topic and what was found, never a panic. The bags are also read and
//! written by the independent `rosbags` package in python/tests/test_ros_bags.py.

mod common;
use common::{device_state, scratch, start_server, wait_reply};

use std::collections::BTreeMap;
use std::net::UdpSocket;
use std::path::Path;
use std::time::Duration;

use limen::ros::{messages, read_stylus, DeviceFrame};
use nalgebra::Point3;
use proptest::prelude::*;

/// A bag of `data` messages on `topic`, its channel as given, written with the mcap crate.
fn bag_with(
    path: &Path,
    topic: &str,
    schema: Option<(&str, &str, &[u8])>,
    message_encoding: &str,
    data: &[Vec<u8>],
) {
    let mut out = mcap::Writer::new(std::io::BufWriter::new(
        std::fs::File::create(path).unwrap(),
    ))
    .unwrap();
    let schema_id = match schema {
        Some((name, encoding, text)) => out.add_schema(name, encoding, text).unwrap(),
        None => 0,
    };
    let channel = out
        .add_channel(schema_id, topic, message_encoding, &BTreeMap::new())
        .unwrap();
    for (k, d) in data.iter().enumerate() {
        let header = mcap::records::MessageHeader {
            channel_id: channel,
            sequence: k as u32,
            log_time: 1_000_000 * k as u64,
            publish_time: 1_000_000 * k as u64,
        };
        out.write_to_known_channel(&header, d).unwrap();
    }
    out.finish().unwrap();
}

/// A bag of `data` on `/stylus`, as ROS 2 messages of type `ty`.
fn stylus_bag(path: &Path, ty: messages::MessageType, data: &[Vec<u8>]) {
    let schema = ty.schema();
    bag_with(
        path,
        "/stylus",
        Some((ty.name, "ros2msg", schema.as_bytes())),
        "cdr",
        data,
    );
}

fn stamp() -> messages::Stamp<'static> {
    messages::Stamp {
        time_ns: 0,
        frame_id: "base",
    }
}

fn pose_schema() -> String {
    messages::POSE_STAMPED.schema()
}

#[test]
fn a_pose_stamped_topic_reads_back_one_position_per_tick() {
    let dir = scratch("ros-pose");
    let path = dir.join("pose.mcap");
    let points: Vec<Point3<f64>> = (0..50)
        .map(|k| Point3::new(0.001 * f64::from(k), -0.02, 0.03))
        .collect();
    let data: Vec<Vec<u8>> = points
        .iter()
        .map(|p| messages::pose_stamped(&stamp(), p))
        .collect();
    let schema = pose_schema();
    bag_with(
        &path,
        "/phantom/pose",
        Some((messages::POSE_STAMPED.name, "ros2msg", schema.as_bytes())),
        "cdr",
        &data,
    );
    let read = read_stylus(&path, "/phantom/pose", DeviceFrame::OpenHaptics, 1e-3).unwrap();
    assert_eq!(read, points);
    // At 2 ms a tick every message is held for two ticks; the last message ends it.
    let held = read_stylus(&path, "/phantom/pose", DeviceFrame::OpenHaptics, 0.5e-3).unwrap();
    assert_eq!(held.len(), 2 * points.len() - 1);
    assert!(held.iter().enumerate().all(|(k, p)| *p == points[k / 2]));
    // REP 103 axes: (x, y, z) is OpenHaptics' (y, z, x).
    let ros = read_stylus(&path, "/phantom/pose", DeviceFrame::Ros, 1e-3).unwrap();
    assert!(ros
        .iter()
        .zip(&points)
        .all(|(r, p)| *r == Point3::new(p.y, p.z, p.x)));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A bad bag: its name, its channel's schema (name, encoding, text) and message encoding,
/// its messages, and the words its error must say.
type BadCase<'a> = (
    &'a str,
    Option<(&'a str, &'a str, &'a [u8])>,
    &'a str,
    Vec<Vec<u8>>,
    Vec<&'a str>,
);

#[test]
fn bad_bags_name_the_topic_and_what_was_found() {
    let dir = scratch("ros-bad");
    let point = messages::point_stamped(&stamp(), &Point3::new(0.1, 0.2, 0.3));
    let schema = pose_schema();
    let cases: Vec<BadCase> = vec![
        (
            "json",
            Some(("Pose", "jsonschema", b"{}".as_slice())),
            "json",
            vec![b"{\"x\": 1}".to_vec()],
            vec!["/stylus", "`json`", "jsonschema", "cdr"],
        ),
        (
            "no-schema",
            None,
            "cdr",
            vec![point.clone()],
            vec!["/stylus", "(none)"],
        ),
        (
            "wrong-type",
            Some((
                "sensor_msgs/msg/Joy",
                "ros2msg",
                b"float32[] axes".as_slice(),
            )),
            "cdr",
            vec![point.clone()],
            vec!["/stylus", "sensor_msgs/msg/Joy", "PoseStamped"],
        ),
        (
            "short",
            Some((messages::POSE_STAMPED.name, "ros2msg", schema.as_bytes())),
            "cdr",
            vec![point[..20].to_vec()],
            vec!["/stylus", "message 0", "does not decode"],
        ),
    ];
    for (name, schema, encoding, data, words) in cases {
        let path = dir.join(format!("{name}.mcap"));
        bag_with(&path, "/stylus", schema, encoding, &data);
        let e = read_stylus(&path, "/stylus", DeviceFrame::OpenHaptics, 1e-3)
            .unwrap_err()
            .to_string();
        for w in words {
            assert!(e.contains(w), "{name}: `{w}` not in: {e}");
        }
    }
    // No such topic: the topics the bag has, with their types.
    let path = dir.join("wrong-type.mcap");
    let e = read_stylus(&path, "/phantom/pose", DeviceFrame::OpenHaptics, 1e-3)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("/phantom/pose") && e.contains("/stylus (sensor_msgs/msg/Joy)"),
        "{e}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_bag_cut_anywhere_is_an_error_never_a_panic() {
    let dir = scratch("ros-cut");
    let path = dir.join("whole.mcap");
    let data: Vec<Vec<u8>> = (0..20)
        .map(|k| messages::point_stamped(&stamp(), &Point3::new(f64::from(k), 0.0, 0.0)))
        .collect();
    stylus_bag(&path, messages::POINT_STAMPED, &data);
    let bytes = std::fs::read(&path).unwrap();
    assert_eq!(
        read_stylus(&path, "/stylus", DeviceFrame::OpenHaptics, 1e-3)
            .unwrap()
            .len(),
        20
    );
    let cut = dir.join("cut.mcap");
    for n in 0..bytes.len() {
        std::fs::write(&cut, &bytes[..n]).unwrap();
        let e = read_stylus(&cut, "/stylus", DeviceFrame::OpenHaptics, 1e-3);
        assert!(
            e.is_err(),
            "a bag cut at {n} of {} bytes was read",
            bytes.len()
        );
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

proptest! {
    #[test]
    fn any_message_bytes_decode_or_are_refused(bytes in proptest::collection::vec(any::<u8>(), 0..80)) {
        let _ = messages::stamped_position(&bytes);
        let mut with_header = vec![0u8, 1, 0, 0];
        with_header.extend(&bytes);
        let _ = messages::stamped_position(&with_header);
    }
}

/// The messages of `topic` in a bag limen wrote, read with the mcap crate.
fn messages_on(bytes: &[u8], topic: &str) -> Vec<(u64, Vec<u8>)> {
    mcap::MessageStream::new(bytes)
        .unwrap()
        .map(|m| m.unwrap())
        .filter(|m| m.channel.topic == topic)
        .map(|m| (m.log_time, m.data.into_owned()))
        .collect()
}

/// The positions and velocities of a `sensor_msgs/msg/JointState` (read with the CDR
/// reader: header, names, positions, then velocities).
fn joint_arrays(data: &[u8]) -> (Vec<f64>, Vec<f64>) {
    let mut r = limen::ros::cdr::CdrReader::new(data).unwrap();
    r.i32().unwrap();
    r.u32().unwrap();
    r.string().unwrap();
    for _ in 0..r.u32().unwrap() {
        r.string().unwrap();
    }
    let mut values = || -> Vec<f64> { (0..r.u32().unwrap()).map(|_| r.f64().unwrap()).collect() };
    let positions = values();
    (positions, values())
}

/// The velocities of a `sensor_msgs/msg/JointState`.
fn joint_velocities(data: &[u8]) -> Vec<f64> {
    joint_arrays(data).1
}

/// The positions of a `sensor_msgs/msg/JointState`.
fn joint_positions(data: &[u8]) -> Vec<f64> {
    joint_arrays(data).0
}

/// `limen serve --record`: every state the bridge answers is a tick in the bag, in order,
/// stamped with the wall clock, with the force the reply carried, then the shutdown's
/// braking to rest; the bag is closed at shutdown.
#[test]
fn serve_records_every_tick_of_a_live_session() {
    let dir = scratch("ros-serve");
    let path = dir.join("live.mcap");
    let before = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .as_nanos() as u64;
    let mut server = start_server(&["--record", path.to_str().unwrap()]);
    let device = UdpSocket::bind("127.0.0.1:0").unwrap();
    device
        .set_read_timeout(Some(Duration::from_millis(200)))
        .unwrap();
    let mut answered: Vec<([f64; 3], [f64; 3])> = Vec::new();
    for seq in 1..=1500u32 {
        let t = f64::from(seq) * 1e-3;
        let hip = [0.01 * t.sin(), 0.005 * t, -0.06 * t / 1.5];
        device
            .send_to(&device_state(seq, hip, server.session), server.addr)
            .unwrap();
        if let Some(r) = wait_reply(&device, seq, |_| {}) {
            answered.push((hip, r.force_n));
        }
        std::thread::sleep(Duration::from_micros(300));
    }
    assert!(
        answered.len() >= 1450,
        "{} of 1500 answered",
        answered.len()
    );
    server.stop();
    let after = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .as_nanos() as u64;
    let bytes = std::fs::read(&path).expect("the bag is in place after shutdown");
    let summary = mcap::Summary::read(&bytes)
        .unwrap()
        .expect("a closed bag has a summary");
    assert!(summary.stats.is_some());
    let stylus = messages_on(&bytes, "/limen/stylus");
    let force = messages_on(&bytes, "/limen/force");
    assert_eq!(stylus.len(), force.len());
    assert!(stylus.windows(2).all(|w| w[0].0 <= w[1].0), "in time order");
    assert!(stylus.iter().all(|(t, _)| (before..=after).contains(t)));
    // The answered states, in order, among the recorded ticks (others are holds), each
    // with the force its reply carried (the force is the first field after the header).
    let mut k = 0;
    for ((_, stylus), (_, wrench)) in stylus.iter().zip(&force) {
        let hip = messages::stamped_position(stylus).unwrap();
        if k < answered.len() && hip == Point3::from(answered[k].0) {
            // A WrenchStamped's force is the first three float64 after its header.
            let f = messages::stamped_position(wrench).unwrap();
            for a in 0..3 {
                assert!(
                    (f[a] - answered[k].1[a]).abs() < 1e-5,
                    "tick {k}: force {f:?} against the reply's {:?}",
                    answered[k].1
                );
            }
            k += 1;
        }
    }
    assert_eq!(k, answered.len(), "every answered state is a recorded tick");
    // The shutdown's braking is recorded too: the last joint command is at rest.
    let joints = messages_on(&bytes, "/joint_states");
    assert_eq!(joints.len(), stylus.len());
    let last = joint_velocities(&joints.last().unwrap().1);
    assert!(
        last.iter().all(|v| v.abs() < 1e-9),
        "the last recorded command is at rest: {last:?}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A recording is whole or absent: one dropped before `finish` leaves nothing, and one
/// that cannot be created says where.
#[test]
fn an_unfinished_recording_leaves_nothing() {
    let dir = scratch("ros-unfinished");
    let loaded = limen::arm::LoadedArm::youbot();
    let mapping = limen::haptics::DeviceMapping::default();
    let arm = limen::ros::BagArm {
        urdf: &loaded.urdf,
        chain: loaded.arm.chain(),
        mapping: &mapping,
    };
    let bag = limen::ros::SessionBag::create(&dir.join("s.mcap"), &arm, 0).unwrap();
    drop(bag);
    assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 0);
    let e = limen::ros::SessionBag::create(&dir.join("no/such/dir/s.mcap"), &arm, 0)
        .unwrap_err()
        .to_string();
    assert!(e.contains("no/such/dir"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A bag whose chunks are compressed (here: an uncompressed chunk relabelled `zstd`) is
/// refused with the compression named and what to do.
#[test]
fn compressed_chunks_are_refused_by_name() {
    let dir = scratch("ros-zstd");
    let path = dir.join("plain.mcap");
    let data = vec![messages::point_stamped(
        &stamp(),
        &Point3::new(0.1, 0.2, 0.3),
    )];
    stylus_bag(&path, messages::POINT_STAMPED, &data);
    let mut bytes = std::fs::read(&path).unwrap();
    // Walk the records after the 8 magic bytes (opcode, u64 length, body) to the first
    // chunk (0x06); its compression string follows three u64 and a u32 in the body.
    let mut at = 8;
    loop {
        let len = u64::from_le_bytes(bytes[at + 1..at + 9].try_into().unwrap()) as usize;
        if bytes[at] == 0x06 {
            let name = at + 9 + 28;
            assert_eq!(
                &bytes[name..name + 4],
                &[0, 0, 0, 0],
                "an uncompressed chunk"
            );
            bytes.splice(name..name + 4, [4, 0, 0, 0, b'z', b's', b't', b'd']);
            bytes[at + 1..at + 9].copy_from_slice(&((len + 4) as u64).to_le_bytes());
            break;
        }
        at += 9 + len;
    }
    let zstd = dir.join("zstd.mcap");
    std::fs::write(&zstd, &bytes).unwrap();
    let e = read_stylus(&zstd, "/stylus", DeviceFrame::OpenHaptics, 1e-3)
        .unwrap_err()
        .to_string();
    assert!(e.contains("`zstd`") && e.contains("convert"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A `limen_msgs/msg/LimitState` read with the CDR reader: its state, active limits and
/// the commanded tool's orientation error (docs/ROS.md gives the layout).
fn limit_state(data: &[u8]) -> (String, Vec<String>, f64) {
    let mut r = limen::ros::cdr::CdrReader::new(data).unwrap();
    r.i32().unwrap();
    r.u32().unwrap();
    r.string().unwrap();
    let state = r.string().unwrap();
    let active = (0..r.u32().unwrap()).map(|_| r.string().unwrap()).collect();
    for _ in 0..3 {
        r.f64().unwrap(); // force_scale, penetration_m, lag_m
    }
    r.bool().unwrap();
    (state, active, r.f64().unwrap())
}

/// `limen serve --record` with an arm positioned by all its joints records what the demo's
/// bags do, nothing dropped on the way through the bridge: the speed and reach words among
/// the active limits, the commanded tool's orientation error, and the proxy's
/// configuration, whose tool point is the recorded proxy. (The bridge's tick once dropped
/// the proxy's configuration, the orientation and the speed flags.)
#[test]
fn serve_records_a_whole_arm_with_nothing_dropped() {
    use limen::arm::{ArmFile, Orientation};
    let dir = scratch("ros-serve-whole");
    let path = dir.join("panda.mcap");
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("arms/panda-7dof.toml");
    let ArmFile::Whole(whole) = ArmFile::from_file(&file).unwrap() else {
        panic!("panda-7dof.toml positions with all joints")
    };
    let arm = &whole.arm;
    let Orientation::Held { tolerance_rad } = arm.orientation() else {
        panic!("panda-7dof.toml holds its orientation")
    };
    let mapping = limen::haptics::DeviceMapping::from_defaults(&whole.device).unwrap();
    let mut server = start_server(&[
        "--arm",
        file.to_str().unwrap(),
        "--record",
        path.to_str().unwrap(),
    ]);
    let device = UdpSocket::bind("127.0.0.1:0").unwrap();
    device
        .set_read_timeout(Some(Duration::from_millis(200)))
        .unwrap();
    // At home, then a jump of 25 cm that the joints cannot keep up with (speed), then a
    // metre out of reach (reach).
    let home = arm.point_in_root(arm.home());
    let mut answered = 0;
    for seq in 1..=1800u32 {
        let at = match seq {
            0..=300 => home,
            301..=1000 => home + nalgebra::Vector3::new(0.0, 0.25, 0.0),
            _ => home + nalgebra::Vector3::new(1.0, 0.0, 0.0),
        };
        let hip = mapping.device_from_robot(&at);
        device
            .send_to(
                &device_state(seq, [hip.x, hip.y, hip.z], server.session),
                server.addr,
            )
            .unwrap();
        answered += usize::from(wait_reply(&device, seq, |_| {}).is_some());
        std::thread::sleep(Duration::from_micros(300));
    }
    assert!(answered >= 1700, "{answered} of 1800 answered");
    server.stop();
    let bytes = std::fs::read(&path).expect("the bag is in place after shutdown");
    let limits = messages_on(&bytes, "/limen/limits");
    let proxy = messages_on(&bytes, "/limen/proxy");
    let proxy_q = messages_on(&bytes, "/limen/proxy_joint_states");
    let command = messages_on(&bytes, "/joint_states");
    assert_eq!(proxy_q.len(), limits.len());
    assert_eq!(command.len(), limits.len());
    let words: std::collections::BTreeSet<String> =
        limits.iter().flat_map(|(_, d)| limit_state(d).1).collect();
    for word in ["speed", "reach"] {
        assert!(words.contains(word), "no `{word}` among {words:?}");
    }
    let mut worst = 0.0f64;
    for (((_, l), (_, p)), ((_, q), (_, c))) in
        limits.iter().zip(&proxy).zip(proxy_q.iter().zip(&command))
    {
        let (_, _, orientation_error_rad) = limit_state(l);
        let q = joint_positions(q);
        assert_eq!(q.len(), arm.dof());
        let mut config = [0.0; limen::arm::MAX_CHAIN_JOINTS];
        config[..q.len()].copy_from_slice(&q);
        // The proxy's configuration puts the tool on the recorded proxy point.
        let at = arm.point_in_root(&config);
        let recorded = messages::stamped_position(p).unwrap();
        assert!((at - recorded).norm() < 1e-9, "{at} against {recorded}");
        // The command is the proxy's configuration, and the error is the command's tool's.
        let c = joint_positions(c);
        assert!(c.iter().zip(&q).all(|(a, b)| (a - b).abs() < 1e-9));
        let angle = arm
            .tool_in_root(&config)
            .rotation
            .angle_to(arm.tool_at_home());
        assert!((angle - orientation_error_rad).abs() < 1e-9);
        worst = worst.max(orientation_error_rad);
    }
    assert!(worst <= tolerance_rad + 1e-9 && worst > 0.0, "{worst}");
    std::fs::remove_dir_all(&dir).unwrap();
}
