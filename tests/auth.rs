//! Authenticated datagrams, from another process: `limen serve` with a key, an operator
//! streaming states, and between each of its states one attack: a forgery, a valid
//! datagram with a bit flipped, a replay within the session (from the operator's own
//! address and from another), a replay of an earlier session's datagram (a server run
//! before, with the same key), a datagram tagged with another key, one with its tag cut
//! short, a forged hello or stats request. 100,000 datagrams in all: not one forged
//! datagram is accepted, every counter is exact, the operator gets every reply and never
//! a force from anyone else, and nothing the attacker sends keeps the watchdog quiet or
//! takes over the device after the operator's silence.

mod common;
use common::{new_key_file, scratch, start_server, Server};

use std::net::{SocketAddr, UdpSocket};
use std::time::{Duration, Instant};

use limen::bridge::client::{DeviceClient, RobotReceiver};
use limen::bridge::protocol::*;
use limen::bridge::{Authenticator, Key, STATS_NAMES, TAG_LEN};
use limen::sampling::gap::SplitMix64;

fn field(f: &[u64; STATS_FIELDS], name: &str) -> u64 {
    f[STATS_NAMES.iter().position(|n| *n == name).unwrap()]
}

/// `limen serve` with the key in `key_file`, robot commands to `robot`.
fn keyed_server(key_file: &std::path::Path, robot: SocketAddr) -> Server {
    start_server(&[
        "--key-file",
        key_file.to_str().unwrap(),
        "--robot-out",
        &robot.to_string(),
        "--watchdog-ms",
        "200",
    ])
}

/// The operator's next state and its reply (resent as the next state if the reply is
/// lost), what went on the wire last, and how many states it took.
fn exchange(
    client: &mut DeviceClient,
    auth: &Authenticator,
    hip: [f64; 3],
) -> (Vec<u8>, Reply, u64) {
    for sends in 1..=20 {
        let seq = client.next_seq();
        let state = DeviceState {
            seq,
            t_us: u64::from(seq),
            hip_in_device: hip,
            session: client.session(),
        };
        let sent = client.send(hip, u64::from(seq)).unwrap();
        assert_eq!(sent, seq);
        while let Some(r) = client.recv_reply() {
            if r.seq == seq && r.flags & FLAG_WATCHDOG == 0 {
                // What went on the wire, for the attacker to replay.
                return (encode_device_state(&state, auth).to_vec(), r, sends);
            }
        }
    }
    panic!("the operator's states went unanswered");
}

fn key() -> Key {
    Key::load(&key_path()).unwrap()
}

fn key_path() -> std::path::PathBuf {
    static DIR: std::sync::OnceLock<std::path::PathBuf> = std::sync::OnceLock::new();
    DIR.get_or_init(|| new_key_file(&scratch("auth"))).clone()
}

#[test]
fn a_hundred_thousand_attacks_leave_the_operator_alone() {
    let auth = Authenticator::new(&key());
    let other_key = Authenticator::new(&Key::generate().unwrap());
    let robot = UdpSocket::bind("127.0.0.1:0").unwrap();
    robot
        .set_read_timeout(Some(Duration::from_millis(100)))
        .unwrap();

    // An earlier run of the server, with the same key: its datagrams are the replays
    // across sessions.
    let mut earlier_session = Vec::new();
    {
        let server = keyed_server(&key_path(), robot.local_addr().unwrap());
        let mut client =
            DeviceClient::connect(server.addr, auth.clone(), Duration::from_secs(20)).unwrap();
        client
            .socket()
            .set_read_timeout(Some(Duration::from_millis(500)))
            .unwrap();
        for k in 0..50 {
            earlier_session.push(exchange(&mut client, &auth, [0.0, 0.0, -0.001 * f64::from(k)]).0);
        }
    }

    let mut server = keyed_server(&key_path(), robot.local_addr().unwrap());
    let mut robot_side =
        RobotReceiver::connect(&robot, server.addr, auth.clone(), Duration::from_secs(20)).unwrap();
    let mut operator =
        DeviceClient::connect(server.addr, auth.clone(), Duration::from_secs(20)).unwrap();
    operator
        .socket()
        .set_read_timeout(Some(Duration::from_millis(500)))
        .unwrap();
    assert_ne!(
        operator.session(),
        limen::bridge::protocol::session_of(&earlier_session[0]),
        "each run has its own session"
    );
    let intruder = UdpSocket::bind("127.0.0.1:0").unwrap();
    intruder
        .set_read_timeout(Some(Duration::from_millis(1)))
        .unwrap();
    let mut rng = SplitMix64::new(2026);
    let mut expect = std::collections::HashMap::<&str, u64>::new();
    let (mut sent, mut valid) = (0u64, 0u64);
    let mut captured: Vec<Vec<u8>> = Vec::new();
    let session = operator.session();
    while sent < 100_000 {
        let t = sent as f64 * 1e-3;
        let hip = [
            0.03 * (0.9 * t).sin(),
            0.02 * (0.4 * t).cos(),
            -0.04 * (0.3 * t).sin().abs() - 0.01,
        ];
        let (bytes, reply, sends) = exchange(&mut operator, &auth, hip);
        assert_eq!(reply.session, session);
        captured.push(bytes.clone());
        if captured.len() > 64 {
            captured.remove(0);
        }
        sent += sends;
        valid += sends;
        // One attack.
        let pick = rng.next_u64();
        let old = &captured[(pick >> 8) as usize % captured.len()];
        let (attack, from_operator, counter): (Vec<u8>, bool, &str) = match pick % 9 {
            0 => {
                // A forgery: a well-formed state for this session, with a made-up tag.
                let mut b = encode_device_state(
                    &DeviceState {
                        seq: operator.next_seq().wrapping_add(5),
                        t_us: 0,
                        hip_in_device: [0.0, 0.0, 0.09],
                        session,
                    },
                    &Authenticator::none(),
                );
                for x in b[DEVICE_STATE_LEN - TAG_LEN..].iter_mut() {
                    *x = rng.next_u64() as u8;
                }
                (b.to_vec(), false, "drop_bad_tag")
            }
            1 => {
                // A valid datagram with one bit flipped after the kind byte (tag included).
                let mut b = bytes.clone();
                let at = 6 + (rng.next_u64() as usize) % (b.len() - 6);
                b[at] ^= 1 << (rng.next_u64() % 8);
                (b, rng.next_u64() % 2 == 0, "drop_bad_tag")
            }
            2 => (bytes.clone(), true, "drop_duplicate"),
            3 => (old.clone(), false, "drop_other_sender"),
            4 => {
                let is_latest = *old == bytes;
                (
                    old.clone(),
                    true,
                    if is_latest {
                        "drop_duplicate"
                    } else {
                        "drop_out_of_order"
                    },
                )
            }
            5 => (
                earlier_session[(pick >> 8) as usize % earlier_session.len()].clone(),
                rng.next_u64() % 2 == 0,
                "drop_bad_session",
            ),
            6 => {
                // Tagged with another key, for this session and ahead in sequence.
                let s = DeviceState {
                    seq: operator.next_seq().wrapping_add(1),
                    t_us: 0,
                    hip_in_device: [0.0, 0.0, 0.09],
                    session,
                };
                (
                    encode_device_state(&s, &other_key).to_vec(),
                    false,
                    "drop_bad_tag",
                )
            }
            7 => {
                // The tag cut short.
                let cut = 1 + (rng.next_u64() as usize) % TAG_LEN;
                (bytes[..bytes.len() - cut].to_vec(), true, "drop_short")
            }
            _ => {
                // A hello or a stats request with a forged tag: no answer.
                let mut b = if pick % 2 == 0 {
                    encode_hello(&Hello { seq: 1, nonce: 2 }, &other_key).to_vec()
                } else {
                    encode_stats_request(1, session, &other_key).to_vec()
                };
                let n = b.len();
                b[n - 1] ^= 1;
                (b, false, "drop_bad_tag")
            }
        };
        let socket = if from_operator {
            operator.socket()
        } else {
            &intruder
        };
        socket.send_to(&attack, server.addr).unwrap();
        sent += 1;
        *expect.entry(counter).or_default() += 1;
    }
    let f = operator
        .stats()
        .expect("the operator's stats request is answered");
    // Every datagram was read: the attacks, the operator's states, three hellos (robot,
    // operator, and the earlier run's did not count here) and this request.
    assert_eq!(field(&f, "packets"), sent + 3, "every datagram was read");
    assert_eq!(
        field(&f, "accepted"),
        valid,
        "only the operator's states were taken"
    );
    for (name, n) in &expect {
        assert_eq!(field(&f, name), *n, "{name}");
    }
    assert_eq!(field(&f, "hellos"), 2);
    // Nothing went to the attacker: no reply to a refused datagram, hello or request.
    let mut buf = [0u8; 512];
    assert!(
        intruder.recv_from(&mut buf).is_err(),
        "the intruder got an answer"
    );

    // The robot took every command it got: tagged, this session's, in order.
    let mut taken = 0;
    robot
        .set_read_timeout(Some(Duration::from_millis(20)))
        .unwrap();
    while let Ok((n, _)) = robot.recv_from(&mut buf) {
        assert!(
            robot_side.accept(&buf[..n]).is_some(),
            "a robot command was not the session's"
        );
        taken += 1;
    }
    assert!(taken > 100, "the robot got {taken} commands");

    // The operator goes silent; the attacker keeps sending what it has (replays with
    // valid tags, forgeries): the watchdog trips all the same, and after the release the
    // attacker does not attach.
    let quiet = Instant::now();
    let mut k = 0u64;
    while quiet.elapsed() < Duration::from_millis(3500) {
        let b = &captured[(k as usize) % captured.len()];
        intruder.send_to(b, server.addr).unwrap();
        let mut forged = b.clone();
        let n = forged.len();
        forged[n - 1] ^= 0x80;
        intruder.send_to(&forged, server.addr).unwrap();
        k += 1;
        std::thread::sleep(Duration::from_millis(2));
    }
    let g = operator.stats().unwrap();
    assert!(
        field(&g, "watchdog_trips") > field(&f, "watchdog_trips"),
        "the attacker's datagrams kept the watchdog quiet"
    );
    assert_eq!(
        field(&g, "accepted"),
        valid,
        "a replayed state was taken after the release"
    );
    assert_eq!(field(&g, "drop_bad_tag") - field(&f, "drop_bad_tag"), k);
    assert!(
        intruder.recv_from(&mut buf).is_err(),
        "the intruder got an answer"
    );
    // The operator comes back (a new hello tells it where the sequence stands) and is
    // answered at once.
    let mut back = DeviceClient::connect(server.addr, auth, Duration::from_secs(20)).unwrap();
    back.socket()
        .set_read_timeout(Some(Duration::from_millis(500)))
        .unwrap();
    let (_, r, _) = exchange(&mut back, &Authenticator::new(&key()), [0.0, 0.0, -0.01]);
    assert_eq!(r.session, session);
    let _ = server.child.kill();
}

#[test]
fn a_keyless_client_gets_nothing_from_a_keyed_server() {
    let robot = UdpSocket::bind("127.0.0.1:0").unwrap();
    let server = keyed_server(&key_path(), robot.local_addr().unwrap());
    // The keyed hello works (the server is up); the keyless one is never answered.
    DeviceClient::connect(
        server.addr,
        Authenticator::new(&key()),
        Duration::from_secs(20),
    )
    .unwrap();
    let plain = DeviceClient::connect(
        server.addr,
        Authenticator::none(),
        Duration::from_millis(500),
    );
    assert!(plain.is_err(), "a keyless hello was answered");
}
