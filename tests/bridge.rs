//! The bridge under faults: `limen serve` in its own process, and from this process
//! 100,000 mixed datagrams (valid, short, long, garbled, wrong magic or version, NaN and
//! infinite coordinates, out of order, duplicate, replayed, a second sender), then the
//! watchdog, then a clean shutdown. Every counter is checked against what was sent, and
//! every reply and robot command against the limits.

mod common;
use common::{device_state, start_server, wait_reply, Server};

use std::net::{SocketAddr, UdpSocket};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use limen::arm::{DriverAngles, LevelledArm};
use limen::bridge::protocol::*;
use limen::bridge::STATS_NAMES;
use limen::haptics::command_violation;
use limen::sampling::gap::SplitMix64;

fn start(robot: SocketAddr) -> Server {
    start_server(&["--robot-out", &robot.to_string()])
}

/// Wait for the reply to `seq` (skipping watchdog replies), checking every reply;
/// `None` on time-out.
fn reply_to(socket: &UdpSocket, seq: u32) -> Option<Reply> {
    wait_reply(socket, seq, check_reply)
}

fn arm() -> LevelledArm {
    LevelledArm::youbot()
}

fn check_reply(r: &Reply) {
    let f = (r.force_n[0].powi(2) + r.force_n[1].powi(2) + r.force_n[2].powi(2)).sqrt();
    assert!(f.is_finite() && f <= 3.3 + 1e-9, "force {f}");
    let angles = limen::arm::JointAngles {
        theta_rad: r.theta_rad,
    };
    assert!(
        command_violation(&arm(), &angles) <= 1e-9,
        "command beyond the limits: {:?}",
        r.theta_rad
    );
    assert_eq!(r.joint_count, 5, "the youBot commands q1..q5");
    assert!(r.q_rad.iter().all(|q| q.is_finite()));
    assert!(
        r.q_rad[5..].iter().all(|q| *q == 0.0),
        "unused slots are zero"
    );
}

fn stats(socket: &UdpSocket, server: SocketAddr) -> [u64; STATS_FIELDS] {
    let mut buf = [0u8; 512];
    socket
        .send_to(
            &encode_stats_request(99, 0, &limen::bridge::Authenticator::none()),
            server,
        )
        .unwrap();
    loop {
        let (n, _) = socket.recv_from(&mut buf).unwrap();
        if let Ok(f) = decode_stats_reply(&buf[..n], &limen::bridge::Authenticator::none()) {
            return f;
        }
    }
}

fn field(f: &[u64; STATS_FIELDS], name: &str) -> u64 {
    f[STATS_NAMES.iter().position(|n| *n == name).unwrap()]
}

/// The robot's side of the bridge: a socket and a thread that collects every command.
struct RobotSide {
    addr: SocketAddr,
    commands: Arc<Mutex<Vec<RobotCommand>>>,
    done: Arc<std::sync::atomic::AtomicBool>,
    collector: std::thread::JoinHandle<()>,
}

impl RobotSide {
    fn start() -> RobotSide {
        let robot = UdpSocket::bind("127.0.0.1:0").unwrap();
        robot
            .set_read_timeout(Some(Duration::from_millis(50)))
            .unwrap();
        let addr = robot.local_addr().unwrap();
        let commands: Arc<Mutex<Vec<RobotCommand>>> = Arc::default();
        let done = Arc::new(std::sync::atomic::AtomicBool::new(false));
        let collector = {
            let (commands, done) = (Arc::clone(&commands), Arc::clone(&done));
            std::thread::spawn(move || {
                let mut buf = [0u8; 512];
                while !done.load(std::sync::atomic::Ordering::Relaxed) {
                    if let Ok((n, _)) = robot.recv_from(&mut buf) {
                        commands.lock().unwrap().push(
                            decode_robot_command(&buf[..n], &limen::bridge::Authenticator::none())
                                .expect("robot commands decode"),
                        );
                    }
                }
            })
        };
        RobotSide {
            addr,
            commands,
            done,
            collector,
        }
    }
}

#[test]
fn a_hundred_thousand_mixed_packets_then_watchdog_then_shutdown() {
    let RobotSide {
        addr: robot_addr,
        commands,
        done,
        collector,
    } = RobotSide::start();
    let mut server = start(robot_addr);
    let session = server.session;
    let state = move |seq: u32, hip: [f64; 3]| device_state(seq, hip, session);
    let device = UdpSocket::bind("127.0.0.1:0").unwrap();
    device
        .set_read_timeout(Some(Duration::from_millis(200)))
        .unwrap();
    let intruder = UdpSocket::bind("127.0.0.1:0").unwrap();
    let mut rng = SplitMix64::new(42);
    let mut expect = std::collections::HashMap::<&str, u64>::new();
    let mut sent = 0u64;
    let mut seq = 1000u32;
    let bump = |k: &'static str, expect: &mut std::collections::HashMap<&str, u64>| {
        *expect.entry(k).or_default() += 1
    };
    while sent < 100_000 {
        // A valid state along a path that goes in and out of the limits.
        seq = seq.wrapping_add(1);
        let t = f64::from(seq) * 1e-3;
        let hip = [
            0.03 * (0.9 * t).sin(),
            0.02 * (0.4 * t).cos(),
            -0.04 * (0.3 * t).sin().abs() - 0.01,
        ];
        device.send_to(&state(seq, hip), server.addr).unwrap();
        sent += 1;
        bump("accepted", &mut expect);
        assert!(reply_to(&device, seq).is_some(), "no reply to {seq}");
        // Then one bad datagram of a random kind.
        let good = state(seq, hip);
        let kind = rng.next_u64() % 11;
        let (bytes, from_intruder, name): (Vec<u8>, bool, &str) = match kind {
            0 => (
                good[..(rng.next_u64() % 44) as usize].to_vec(),
                false,
                "drop_short",
            ),
            1 => ([&good[..], &[0u8; 7][..]].concat(), false, "drop_long"),
            2 => {
                let mut b = good;
                b[1] ^= 0x55;
                (b.to_vec(), false, "drop_bad_magic")
            }
            3 => {
                let mut b = good;
                b[4] = VERSION.wrapping_add(1);
                (b.to_vec(), false, "drop_bad_version")
            }
            4 => {
                let bad =
                    [f64::NAN, f64::INFINITY, f64::NEG_INFINITY][(rng.next_u64() % 3) as usize];
                (
                    state(seq.wrapping_add(1), [hip[0], bad, hip[2]]).to_vec(),
                    false,
                    "drop_non_finite",
                )
            }
            5 => (
                state(seq.wrapping_sub(1 + (rng.next_u64() % 100) as u32), hip).to_vec(),
                false,
                "drop_out_of_order",
            ),
            6 => (good.to_vec(), false, "drop_duplicate"),
            7 => (
                state(seq.wrapping_add(1), hip).to_vec(),
                true,
                "drop_other_sender",
            ),
            8 => {
                let mut b = good;
                b[5] = 77;
                (b.to_vec(), false, "drop_bad_kind")
            }
            9 => (
                // An earlier session's (or a made-up one's).
                device_state(
                    seq.wrapping_add(1),
                    hip,
                    session ^ (1 + rng.next_u64() % 1000),
                )
                .to_vec(),
                false,
                "drop_bad_session",
            ),
            _ => {
                // Garbage: random bytes that are not a header, or a header of a kind limen
                // does not accept from a device.
                let mut b = vec![0u8; HEADER_LEN + (rng.next_u64() % 120) as usize];
                for x in b.iter_mut() {
                    *x = rng.next_u64() as u8;
                }
                b[0] = b'X';
                (b, false, "drop_bad_magic")
            }
        };
        let socket = if from_intruder { &intruder } else { &device };
        socket.send_to(&bytes, server.addr).unwrap();
        sent += 1;
        bump(name, &mut expect);
    }
    let f = stats(&device, server.addr);
    // (and the hello that asked for the session, and the statistics request itself)
    assert_eq!(field(&f, "packets"), sent + 2, "every datagram was read");
    assert_eq!(field(&f, "hellos"), 1);
    for (name, n) in &expect {
        assert_eq!(field(&f, name), *n, "{name}");
    }
    assert!(field(&f, "replies") >= expect["accepted"]);
    println!(
        "server latency: median {} ns, p99 {} ns, max {} ns",
        field(&f, "latency_median_ns"),
        field(&f, "latency_p99_ns"),
        field(&f, "latency_max_ns")
    );

    // Push hard into the workspace limit, so that there is a force to fade.
    for _ in 0..400 {
        seq = seq.wrapping_add(1);
        device
            .send_to(&state(seq, [0.0, 0.0, -0.07]), server.addr)
            .unwrap();
        reply_to(&device, seq).unwrap();
        std::thread::sleep(Duration::from_micros(700));
    }
    // The watchdog: silence. Replies keep coming, flagged, with the force fading to zero;
    // the robot is told to hold and brakes to rest (from the youBot's full speed that
    // takes 250 ticks). Counted, not timed: the silence lasts until the fade is over and
    // the robot at rest (generous deadline), however slowly a loaded machine gets there.
    let before = commands.lock().unwrap().len();
    // (A stalled sender on a loaded machine may have tripped the watchdog already: count
    // the trips of this silence only.)
    let trips_before = field(&stats(&device, server.addr), "watchdog_trips");
    let mut faded = Vec::new();
    let mut buf = [0u8; 512];
    let silence = Instant::now();
    let at_rest = || {
        let c = commands.lock().unwrap();
        c[before..]
            .iter()
            .rev()
            .find(|c| c.flags & FLAG_HOLD != 0)
            .is_some_and(|c| c.qd_rad_s.iter().all(|v| *v == 0.0))
    };
    while silence.elapsed() < Duration::from_secs(20) {
        if faded.len() >= 50 && faded.last() == Some(&0.0) && at_rest() {
            break;
        }
        if let Ok((n, _)) = device.recv_from(&mut buf) {
            let r = decode_reply(&buf[..n], &limen::bridge::Authenticator::none()).unwrap();
            check_reply(&r);
            if r.flags & FLAG_WATCHDOG != 0 {
                faded.push(
                    (r.force_n[0].powi(2) + r.force_n[1].powi(2) + r.force_n[2].powi(2)).sqrt(),
                );
            }
        }
    }
    assert!(
        faded.len() >= 50,
        "watchdog replies, once a tick: {}",
        faded.len()
    );
    assert!(
        faded.windows(2).all(|w| w[1] <= w[0] + 1e-12),
        "the force must fade, not jump: {faded:?}"
    );
    assert!(faded[0] > 1.0, "a real force to fade: {}", faded[0]);
    assert_eq!(*faded.last().unwrap(), 0.0);
    {
        let c = commands.lock().unwrap();
        let held: Vec<_> = c[before..]
            .iter()
            .filter(|c| c.flags & FLAG_HOLD != 0)
            .collect();
        assert!(held.len() > 20, "the robot is told to hold");
        // A hold brakes: every joint's speed only falls, to rest.
        let speed = |c: &&RobotCommand| c.qd_rad_s.iter().map(|v| v.abs()).fold(0.0, f64::max);
        assert!(
            held.windows(2)
                .all(|w| speed(&w[1]) <= speed(&w[0]) + 1e-12),
            "a held command slows down, never speeds up"
        );
        assert_eq!(
            speed(held.last().unwrap()),
            0.0,
            "the held arm comes to rest"
        );
    }
    assert_eq!(
        field(&stats(&device, server.addr), "watchdog_trips") - trips_before,
        1
    );
    // Resuming: the force ramps in from zero, never jumps. The ramp is timed in seconds,
    // so a state that arrives late (a loaded machine) may step it by as much as the time
    // since the last one allows: measured here between sends, with a millisecond to spare.
    let mut last = 0.0f64;
    let mut sent_last: Option<Instant> = None;
    for k in 0..400 {
        seq = seq.wrapping_add(1);
        device
            .send_to(&state(seq, [0.0, 0.0, -0.06]), server.addr)
            .unwrap();
        let sent = Instant::now();
        let r = reply_to(&device, seq).unwrap();
        let f = (r.force_n[0].powi(2) + r.force_n[1].powi(2) + r.force_n[2].powi(2)).sqrt();
        if k == 0 {
            assert!(f <= 3.3 * 0.001 / 0.25 + 1e-9, "a kick on resume: {f} N");
        }
        let gap_s = sent_last.map_or(0.001, |t| sent.duration_since(t).as_secs_f64());
        assert!(
            f - last <= 3.3 * (gap_s + 0.001) / 0.25 + 0.05,
            "force jumped from {last} to {f} in {gap_s} s"
        );
        sent_last = Some(sent);
        last = f;
        std::thread::sleep(Duration::from_micros(500));
    }
    assert!(last > 0.5, "forces came back: {last}");

    // Every robot command was within the limits, and the arm can follow the sequence:
    // each step is the command's velocity times the 1 ms tick, within every joint's
    // velocity limit, and the velocity changes by at most the acceleration limit per tick.
    let arm = arm();
    let commands_so_far = commands.lock().unwrap().clone();
    for c in &commands_so_far {
        assert_eq!(c.joint_count, 5);
        let angles = arm.from_driver(&DriverAngles {
            q_rad: c.joints().try_into().unwrap(),
        });
        assert!(
            command_violation(&arm, &angles) <= 1e-9,
            "robot command beyond the limits: {:?}",
            c.q_rad
        );
    }
    check_followable(&arm, &commands_so_far);

    // Clean shutdown: SIGTERM; the last datagram to the device is zero force, the robot holds.
    server.terminate();
    let mut final_reply = None;
    let deadline = Instant::now() + Duration::from_secs(5);
    while Instant::now() < deadline {
        if let Ok((n, _)) = device.recv_from(&mut buf) {
            let r = decode_reply(&buf[..n], &limen::bridge::Authenticator::none()).unwrap();
            if r.flags & FLAG_SHUTDOWN != 0 {
                final_reply = Some(r);
                break;
            }
        }
    }
    let r = final_reply.expect("a last, zero-force datagram on shutdown");
    assert_eq!(r.force_n, [0.0; 3]);
    assert!(server.child.wait().unwrap().success());
    let mut rest = String::new();
    use std::io::Read;
    server.out.read_to_string(&mut rest).unwrap();
    assert!(
        rest.contains("Statistics") && rest.contains("drop_duplicate"),
        "{rest}"
    );
    std::thread::sleep(Duration::from_millis(100));
    done.store(true, std::sync::atomic::Ordering::Relaxed);
    collector.join().unwrap();
    let c = commands.lock().unwrap();
    assert_eq!(
        c.last().unwrap().flags & FLAG_HOLD,
        FLAG_HOLD,
        "the robot's last command is hold"
    );
    assert_eq!(
        c.last().unwrap().qd_rad_s,
        [0.0; JOINT_SLOTS],
        "the robot is at rest when limen stops"
    );
    check_followable(&arm, &c);
}

/// Consecutive robot commands (by sequence number; a lost datagram breaks the chain, it
/// does not fail the check) step by their velocity times 1 ms, within every joint's
/// velocity and acceleration limits (A4's limits apply to q4 = theta4 + offset).
fn check_followable(arm: &LevelledArm, commands: &[RobotCommand]) {
    use limen::arm::ArmModel;
    let dt = 0.001;
    // The first command starts from rest at the home configuration (docs/protocol.md).
    let home = arm.to_driver(&arm.angles(&limen::arm::home_configuration(arm)));
    let first = &commands[0];
    for j in 0..4 {
        let rate = arm.rate_limit(j);
        assert!(
            first.qd_rad_s[j].abs() <= rate.max_acceleration_rad_s2 * dt * (1.0 + 1e-6),
            "the first command starts joint {j} at {} rad/s",
            first.qd_rad_s[j]
        );
        assert!((first.q_rad[j] - first.qd_rad_s[j] * dt - home.q_rad[j]).abs() <= 1e-9);
    }
    let mut pairs = 0;
    for w in commands.windows(2) {
        let (a, b) = (&w[0], &w[1]);
        for j in 0..4 {
            let rate = arm.rate_limit(j);
            assert!(
                b.qd_rad_s[j].abs() <= rate.max_velocity_rad_s * (1.0 + 1e-9),
                "joint {j} commanded at {} rad/s",
                b.qd_rad_s[j]
            );
        }
        if b.seq != a.seq.wrapping_add(1) {
            continue;
        }
        pairs += 1;
        for j in 0..4 {
            let rate = arm.rate_limit(j);
            let step = b.q_rad[j] - a.q_rad[j];
            assert!(
                (step - b.qd_rad_s[j] * dt).abs() <= 1e-9,
                "joint {j}: step {step} rad, velocity {} rad/s",
                b.qd_rad_s[j]
            );
            assert!(
                (b.qd_rad_s[j] - a.qd_rad_s[j]).abs()
                    <= rate.max_acceleration_rad_s2 * dt * (1.0 + 1e-6) + 1e-9,
                "joint {j} accelerated from {} to {} rad/s in one tick",
                a.qd_rad_s[j],
                b.qd_rad_s[j]
            );
        }
    }
    assert!(pairs > commands.len() / 2, "{pairs} consecutive pairs");
}

/// `limen serve --arm arms/FILE` (a Panda arm file) sending commands to `robot`: the
/// server, after checking that it names the seven joints it commands in chain order; the
/// joints' names; and each joint's range and velocity limit, read here with urdf-rs.
fn serve_panda(file: &str, robot: &RobotSide) -> (Server, Vec<String>, Vec<(f64, f64, f64)>) {
    use std::io::BufRead;
    let root = env!("CARGO_MANIFEST_DIR");
    let mut server = start_server(&[
        "--arm",
        &format!("{root}/arms/{file}"),
        "--robot-out",
        &robot.addr.to_string(),
    ]);
    let mut line = String::new();
    server.out.read_line(&mut line).unwrap();
    let names: Vec<String> = (1..=7).map(|k| format!("panda_joint{k}")).collect();
    assert!(
        line.starts_with("joint command: 7 slots") && line.trim_end().ends_with(&names.join(", ")),
        "limen serve names the command's joints in order: {line}"
    );
    let urdf = urdf_rs::read_file(format!("{root}/arms/urdf/panda.urdf")).unwrap();
    let limits = names
        .iter()
        .map(|n| {
            let j = urdf.joints.iter().find(|j| &j.name == n).unwrap();
            (j.limit.lower, j.limit.upper, j.limit.velocity)
        })
        .collect();
    (server, names, limits)
}

/// A seven-joint arm goes through the bridge whole: `limen serve --arm arms/panda.toml`
/// names the seven joints it commands, every reply and robot command fills seven slots in
/// that order, every command is within the URDF's limits (read here with urdf-rs), the held
/// joints stay at their values, joint 6 follows q2 - q4, and consecutive commands step by
/// their velocity times the 1 ms tick.
#[test]
fn a_seven_joint_arm_is_served_whole() {
    let robot = RobotSide::start();
    let (mut server, names, limits) = serve_panda("panda.toml", &robot);
    let within = |q: &[f64], what: &str| {
        assert_eq!(q.len(), 7, "{what}: seven joints");
        for (k, (&v, &(lo, hi, _))) in q.iter().zip(&limits).enumerate() {
            assert!(
                v >= lo - 1e-9 && v <= hi + 1e-9,
                "{what}: {} = {v} rad, outside [{lo}, {hi}]",
                names[k]
            );
        }
        assert_eq!(q[2], 0.0, "{what}: joint 3 held at 0");
        assert_eq!(q[4], 0.0, "{what}: joint 5 held at 0");
        assert_eq!(q[6], 0.0, "{what}: joint 7 held at 0");
        assert!(
            (q[5] - (q[1] - q[3])).abs() < 1e-12,
            "{what}: joint 6 = q2 - q4"
        );
    };
    let session = server.session;
    let state = move |seq: u32, hip: [f64; 3]| device_state(seq, hip, session);
    let device = UdpSocket::bind("127.0.0.1:0").unwrap();
    device
        .set_read_timeout(Some(Duration::from_millis(200)))
        .unwrap();
    // Rest while the arm comes over from home, then circle wide enough to meet the limits.
    let (mut replies, mut limited) = (0, 0);
    for seq in 1..=3000u32 {
        let t = f64::from(seq.saturating_sub(1500)) * 1e-3;
        let hip = [
            0.09 * (2.0 * t).sin(),
            0.07 * (1.3 * t).sin(),
            0.09 * (1.7 * t).cos() - 0.09,
        ];
        device.send_to(&state(seq, hip), server.addr).unwrap();
        let reply = wait_reply(&device, seq, |r| {
            assert_eq!(r.joint_count, 7);
            assert!(r.q_rad[7] == 0.0, "the unused slot is zero");
            within(r.joints(), "reply");
        });
        if let Some(r) = reply {
            replies += 1;
            limited += usize::from(r.active != 0);
        }
        std::thread::sleep(Duration::from_micros(300));
    }
    assert!(replies >= 2900, "{replies} of 3000 states answered");
    assert!(
        limited > 100,
        "the path met the limits ({limited} replies in contact)"
    );
    server.stop();
    std::thread::sleep(Duration::from_millis(100));
    robot.done.store(true, std::sync::atomic::Ordering::Relaxed);
    robot.collector.join().unwrap();
    let commands = robot.commands.lock().unwrap();
    assert!(commands.len() >= 2900, "{} robot commands", commands.len());
    let mut pairs = 0;
    for w in commands.windows(2) {
        let (a, b) = (&w[0], &w[1]);
        assert_eq!(b.joint_count, 7);
        within(b.joints(), "robot command");
        if b.seq != a.seq.wrapping_add(1) {
            continue;
        }
        pairs += 1;
        for (k, name) in names.iter().enumerate() {
            let step = b.q_rad[k] - a.q_rad[k];
            assert!(
                (step - b.qd_rad_s[k] * 0.001).abs() <= 1e-9,
                "{name}: step {step} rad at {} rad/s",
                b.qd_rad_s[k]
            );
        }
    }
    assert!(pairs > commands.len() / 2, "{pairs} consecutive pairs");
    assert_eq!(
        commands.last().unwrap().velocities(),
        &[0.0; 7],
        "at rest at the end"
    );
}

/// An arm positioned by all of its joints goes through the bridge: `limen serve --arm
/// arms/panda-7dof.toml` drives the joint-space proxy; replies and robot commands carry all
/// seven joints in chain order, every one within the URDF's range (read here with urdf-rs)
/// and velocity limit, joints 3, 5 and 7 moving too (the whole arm positions the point);
/// a push past the reach is answered with a force back and the reply flags contact.
#[test]
fn an_arm_positioned_by_all_joints_is_served() {
    let robot = RobotSide::start();
    let (mut server, names, limits) = serve_panda("panda-7dof.toml", &robot);
    let within = |q: &[f64], what: &str| {
        assert_eq!(q.len(), 7, "{what}: seven joints");
        for (k, (&v, &(lo, hi, _))) in q.iter().zip(&limits).enumerate() {
            assert!(
                v >= lo - 1e-9 && v <= hi + 1e-9,
                "{what}: {} = {v}",
                names[k]
            );
        }
    };
    let session = server.session;
    let device = UdpSocket::bind("127.0.0.1:0").unwrap();
    device
        .set_read_timeout(Some(Duration::from_millis(200)))
        .unwrap();
    // Rest while the proxy comes over from home, circle, then push far out along the
    // device's -z (the robot's +x): past the reach.
    let (mut replies, mut pushed_back) = (0, 0);
    for seq in 1..=4000u32 {
        let t = f64::from(seq.saturating_sub(1000)) * 1e-3;
        let hip = if seq <= 3000 {
            [0.02 * (2.0 * t).sin(), 0.02 * (1.3 * t).sin(), 0.0]
        } else {
            [0.0, 0.0, -0.1 * f64::from(seq - 3000) / 1000.0]
        };
        device
            .send_to(&device_state(seq, hip, session), server.addr)
            .unwrap();
        let reply = wait_reply(&device, seq, |r| {
            assert_eq!(r.joint_count, 7);
            within(r.joints(), "reply");
        });
        if let Some(r) = reply {
            replies += 1;
            // Past the reach: contact, and the force pushes the stylus back (+z).
            if seq > 3900 && r.state == 1 && r.force_n[2] > 0.5 {
                pushed_back += 1;
            }
        }
        std::thread::sleep(Duration::from_micros(300));
    }
    assert!(replies >= 3900, "{replies} of 4000 states answered");
    assert!(
        pushed_back > 50,
        "{pushed_back} replies pushed back past the reach"
    );
    // Set the whole arm moving (a jump back and to the side), then stop limen at once:
    // every joint, the wrist's too, brakes to rest.
    for seq in 4001..=4100u32 {
        device
            .send_to(&device_state(seq, [0.05, 0.03, 0.02], session), server.addr)
            .unwrap();
        std::thread::sleep(Duration::from_micros(900));
    }
    server.stop();
    std::thread::sleep(Duration::from_millis(100));
    robot.done.store(true, std::sync::atomic::Ordering::Relaxed);
    robot.collector.join().unwrap();
    let commands = robot.commands.lock().unwrap();
    assert!(commands.len() >= 3900, "{} robot commands", commands.len());
    let mut moved = [0.0f64; 7];
    let home = &commands[0].q_rad;
    for w in commands.windows(2) {
        let (a, b) = (&w[0], &w[1]);
        assert_eq!(b.joint_count, 7);
        within(b.joints(), "robot command");
        for k in 0..7 {
            moved[k] = moved[k].max((b.q_rad[k] - home[k]).abs());
            if b.seq == a.seq.wrapping_add(1) {
                let speed = (b.q_rad[k] - a.q_rad[k]).abs() / 0.001;
                assert!(
                    speed <= limits[k].2 * (1.0 + 1e-9),
                    "{}: {speed} rad/s",
                    names[k]
                );
            }
        }
    }
    for k in [2, 4, 6] {
        assert!(moved[k] > 1e-3, "{} never moved: {moved:?}", names[k]);
    }
    // The shutdown's holds: braking at most at the acceleration limit (4 x the URDF's
    // velocity, the arm file's default), down to rest in every joint.
    let last = commands.last().unwrap();
    assert_eq!(last.velocities(), &[0.0; 7], "at rest at the end: {last:?}");
    let holds: Vec<_> = commands.iter().filter(|c| c.flags & 1 != 0).collect();
    assert!(holds.len() > 5, "{} hold commands", holds.len());
    for w in holds.windows(2) {
        if w[1].seq != w[0].seq.wrapping_add(1) {
            continue;
        }
        for k in 0..7 {
            let dv = (w[1].qd_rad_s[k] - w[0].qd_rad_s[k]).abs();
            assert!(
                dv <= 4.0 * limits[k].2 * 0.001 * (1.0 + 1e-9),
                "{}: {dv} rad/s in a tick",
                names[k]
            );
        }
    }
}
