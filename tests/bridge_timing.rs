//! The bridge's timing promises, from another process: a finite position that is not
//! finite once mapped is refused and leaves the force able to come back; the force ramps
//! last a quarter of a second whatever the driver's rate; a stalled server drains the
//! states queued during the stall before its watchdog judges silence.

mod common;
use common::start_server;

use std::net::{SocketAddr, UdpSocket};
use std::process::Command;
use std::time::{Duration, Instant};

use limen::bridge::protocol::*;
use limen::bridge::STATS_NAMES;

/// A state for the limen at `server`, in its session.
fn state(server: SocketAddr, seq: u32, hip: [f64; 3]) -> [u8; DEVICE_STATE_LEN] {
    common::device_state(seq, hip, session(server))
}

/// The session of the limen at `server` (asked once per server).
fn session(server: SocketAddr) -> u64 {
    static SESSIONS: std::sync::Mutex<Vec<(SocketAddr, u64)>> = std::sync::Mutex::new(Vec::new());
    let mut known = SESSIONS.lock().unwrap();
    if let Some((_, s)) = known.iter().find(|(a, _)| *a == server) {
        return *s;
    }
    let s = common::ask_session(server);
    known.push((server, s));
    s
}

/// Every reply that arrives within `wait` (watchdog replies included).
fn replies(socket: &UdpSocket, wait: Duration) -> Vec<Reply> {
    let mut buf = [0u8; 512];
    let mut out = Vec::new();
    let deadline = Instant::now() + wait;
    while Instant::now() < deadline {
        if let Ok((n, _)) = socket.recv_from(&mut buf) {
            if let Ok(r) = decode_reply(&buf[..n], &limen::bridge::Authenticator::none()) {
                out.push(r);
            }
        }
    }
    out
}

/// Send `seq` and wait for its reply (up to 2 s, skipping watchdog replies).
fn exchange(socket: &UdpSocket, server: SocketAddr, seq: u32, hip: [f64; 3]) -> Option<Reply> {
    socket.send_to(&state(server, seq, hip), server).unwrap();
    let mut buf = [0u8; 512];
    let deadline = Instant::now() + Duration::from_secs(2);
    while Instant::now() < deadline {
        if let Ok((n, _)) = socket.recv_from(&mut buf) {
            if let Ok(r) = decode_reply(&buf[..n], &limen::bridge::Authenticator::none()) {
                if r.seq == seq && r.flags & FLAG_WATCHDOG == 0 {
                    return Some(r);
                }
            }
        }
    }
    None
}

fn stats(socket: &UdpSocket, server: SocketAddr) -> [u64; STATS_FIELDS] {
    let mut buf = [0u8; 512];
    socket
        .send_to(
            &encode_stats_request(7, 0, &limen::bridge::Authenticator::none()),
            server,
        )
        .unwrap();
    let deadline = Instant::now() + Duration::from_secs(2);
    while Instant::now() < deadline {
        if let Ok((n, _)) = socket.recv_from(&mut buf) {
            if let Ok(f) = decode_stats_reply(&buf[..n], &limen::bridge::Authenticator::none()) {
                return f;
            }
        }
    }
    panic!("no stats reply");
}

fn field(f: &[u64; STATS_FIELDS], name: &str) -> u64 {
    f[STATS_NAMES.iter().position(|n| *n == name).unwrap()]
}

fn device() -> UdpSocket {
    let s = UdpSocket::bind("127.0.0.1:0").unwrap();
    s.set_read_timeout(Some(Duration::from_millis(20))).unwrap();
    s
}

/// Rest until the arm has come from home and the start-up ramp is done, then press the
/// stylus into the workspace limit (z forward) until the force is full. Returns the seq.
fn press(socket: &UdpSocket, server: SocketAddr, seq: &mut u32) -> f64 {
    let mut force = 0.0;
    for k in 0..4000 {
        *seq += 1;
        let z = if k < 1500 { 0.0 } else { -0.07 };
        if let Some(r) = exchange(socket, server, *seq, [0.0, 0.0, z]) {
            force = r.force_n[2];
            if k > 1500 && r.force_scale == 1.0 && force > 1.0 {
                return force;
            }
        }
        std::thread::sleep(Duration::from_micros(700));
    }
    panic!("the stylus never felt the limit: {force} N");
}

/// y = 1.7e308 is finite, and infinite once the mapping scales it: the state is refused
/// (counted as non-finite, no reply), and the force pressing into the limit stays.
#[test]
fn a_huge_coordinate_is_refused_and_the_force_stays() {
    // A long watchdog: the test's own pauses (the stats requests) must not trip it.
    let server = start_server(&["--watchdog-ms", "500"]);
    let socket = device();
    let mut seq = 100;
    let before = press(&socket, server.addr, &mut seq);
    let dropped = field(&stats(&socket, server.addr), "drop_non_finite");
    seq += 1;
    socket
        .send_to(&state(server.addr, seq, [0.0, 1.7e308, -0.07]), server.addr)
        .unwrap();
    let answered = replies(&socket, Duration::from_millis(5));
    assert!(
        answered.iter().all(|r| r.seq != seq),
        "a reply to the refused state"
    );
    assert_eq!(
        field(&stats(&socket, server.addr), "drop_non_finite"),
        dropped + 1
    );
    seq += 1;
    let after = exchange(&socket, server.addr, seq, [0.0, 0.0, -0.07]).unwrap();
    assert!(
        after.force_scale == 1.0 && (after.force_n[2] - before).abs() < 0.1,
        "the force came back: {} N (scale {}), was {before} N",
        after.force_n[2],
        after.force_scale
    );
}

/// The resume ramp after the watchdog lasts 0.25 s of the server's clock, whether the
/// driver sends at 500 Hz or at 2 kHz (so about 125 or 500 states, not 250 either way).
#[test]
fn the_resume_ramp_is_timed_in_seconds() {
    let server = start_server(&[]);
    let socket = device();
    let mut seq = 1;
    press(&socket, server.addr, &mut seq);
    let mut states_in_ramp = Vec::new();
    for period_us in [2000u64, 500] {
        // Silence trips the watchdog; then states at the given rate.
        std::thread::sleep(Duration::from_millis(60));
        let _ = replies(&socket, Duration::from_millis(5));
        let (mut first, mut full, mut count) = (None, None, 0);
        let start = Instant::now();
        for k in 0..2000u64 {
            while start.elapsed() < Duration::from_micros(k * period_us) {
                std::hint::spin_loop();
            }
            seq += 1;
            let Some(r) = exchange(&socket, server.addr, seq, [0.0, 0.0, -0.07]) else {
                continue;
            };
            if r.force_scale > 0.0 && first.is_none() {
                first = Some(r.server_time_us);
            }
            if r.force_scale < 1.0 {
                count += 1;
            } else {
                full = Some(r.server_time_us);
                break;
            }
        }
        let (first, full) = (first.unwrap(), full.expect("the ramp ended"));
        let ramp_s = (full - first) as f64 * 1e-6;
        assert!(
            (0.24..0.40).contains(&ramp_s),
            "at one state every {period_us} us the ramp took {ramp_s} s"
        );
        states_in_ramp.push(count);
    }
    assert!(
        states_in_ramp[0] < 200 && states_in_ramp[1] > 350,
        "states during the ramp at 500 Hz and 2 kHz: {states_in_ramp:?}"
    );
}

/// The server stopped (SIGSTOP) for 40 ms while the driver goes on sending: when it
/// resumes, it reads the states queued during the stall and its clock does not replay the
/// missed ticks, so the watchdog does not trip. (A stall of the real-time thread alone,
/// with clock ticks queued in between the states, cannot be made from outside; there the
/// loop reads the whole queue before it judges silence, by the same code path.)
#[test]
fn a_stalled_server_drains_its_queue_before_the_watchdog_judges() {
    let server = start_server(&[]);
    let socket = device();
    let mut seq = 1;
    press(&socket, server.addr, &mut seq);
    let before = stats(&socket, server.addr);
    let pid = server.child.id().to_string();
    let signal = |name: &str| {
        assert!(Command::new("kill")
            .args([name, &pid])
            .status()
            .unwrap()
            .success())
    };
    signal("-STOP");
    let start = Instant::now();
    let mut sent = 0;
    while start.elapsed() < Duration::from_millis(40) {
        seq += 1;
        socket
            .send_to(&state(server.addr, seq, [0.0, 0.0, -0.07]), server.addr)
            .unwrap();
        sent += 1;
        std::thread::sleep(Duration::from_micros(900));
    }
    signal("-CONT");
    // Go on at 1 kHz for a while.
    for _ in 0..200 {
        seq += 1;
        let _ = exchange(&socket, server.addr, seq, [0.0, 0.0, -0.07]);
        std::thread::sleep(Duration::from_micros(700));
    }
    let after = stats(&socket, server.addr);
    assert_eq!(
        field(&after, "watchdog_trips"),
        field(&before, "watchdog_trips"),
        "the watchdog tripped though {sent} states were queued"
    );
    assert!(
        field(&after, "accepted") >= field(&before, "accepted") + sent,
        "the queued states were all read"
    );
}

/// Replies that answer no state: while the watchdog holds, one a millisecond or so, each
/// with the last accepted state's seq and t_us, flag bit 0 set and bit 1 clear, state 3,
/// the force fading; after a second of silence (the robot at rest) nothing more comes.
#[test]
fn watchdog_replies_repeat_the_last_state_then_stop() {
    let server = start_server(&[]);
    let socket = device();
    let mut seq = 1;
    press(&socket, server.addr, &mut seq);
    let last_t_us = u64::from(seq) * 1000;
    // Counted, not timed: replies until the fade is over (generous deadline).
    let mut held = Vec::new();
    let mut buf = [0u8; 512];
    let deadline = Instant::now() + Duration::from_secs(20);
    let faded = |held: &[Reply]| {
        let w: Vec<&Reply> = held
            .iter()
            .filter(|r| r.flags & FLAG_WATCHDOG != 0)
            .collect();
        w.len() >= 50 && w.last().is_some_and(|r| r.force_n[2] == 0.0)
    };
    while !faded(&held) && Instant::now() < deadline {
        if let Ok((n, _)) = socket.recv_from(&mut buf) {
            if let Ok(r) = decode_reply(&buf[..n], &limen::bridge::Authenticator::none()) {
                held.push(r);
            }
        }
    }
    let watchdog: Vec<&Reply> = held
        .iter()
        .filter(|r| r.flags & FLAG_WATCHDOG != 0)
        .collect();
    assert!(
        faded(&held),
        "{} watchdog replies, the fade not over",
        watchdog.len()
    );
    for r in &watchdog {
        assert_eq!(
            (r.seq, r.t_us),
            (seq, last_t_us),
            "a watchdog reply's seq and t_us"
        );
        assert_eq!(r.flags & FLAG_RAMPING, 0, "bit 1 set during the fade");
        assert_eq!(r.state, 3);
    }
    let forces: Vec<f64> = watchdog.iter().map(|r| r.force_n[2].abs()).collect();
    assert!(
        forces.windows(2).all(|w| w[1] <= w[0] + 1e-12),
        "the fade only falls"
    );
    // Released after a second of silence: then nothing at all. Wait for the replies to
    // stop (half a second without one, within a generous deadline), then listen on.
    let deadline = Instant::now() + Duration::from_secs(30);
    let mut quiet_since = Instant::now();
    while quiet_since.elapsed() < Duration::from_millis(500) {
        assert!(
            Instant::now() < deadline,
            "the watchdog replies never stopped"
        );
        if socket.recv_from(&mut buf).is_ok() {
            quiet_since = Instant::now();
        }
    }
    let after = replies(&socket, Duration::from_millis(500));
    assert!(
        after.is_empty(),
        "{} replies after the release",
        after.len()
    );
}

/// `packets` counts every datagram, stats requests too (a request is counted in its own
/// reply); a datagram with several faults goes to the counter of the first check in
/// docs/protocol.md's order.
#[test]
fn counters_count_what_the_protocol_says() {
    let server = start_server(&["--watchdog-ms", "500"]);
    let socket = device();
    let intruder = device();
    let mut seq = 10;
    seq += 1;
    exchange(&socket, server.addr, seq, [0.0, 0.0, 0.0]).expect("attached");
    let a = stats(&socket, server.addr);
    let b = stats(&socket, server.addr);
    assert_eq!(field(&b, "packets"), field(&a, "packets") + 1);
    let before = stats(&socket, server.addr);
    let send = |from: &UdpSocket, bytes: &[u8]| from.send_to(bytes, server.addr).unwrap();
    // Short and a wrong magic: short.
    send(&socket, b"XXXX");
    // Wrong version and an unknown kind: the version.
    let mut b = state(server.addr, seq + 1, [0.0; 3]);
    b[4] = 2;
    b[5] = 9;
    send(&socket, &b);
    // An unknown kind and the wrong length: the kind.
    let mut b = state(server.addr, seq + 1, [0.0; 3]).to_vec();
    b[5] = 9;
    b.push(0);
    send(&socket, &b);
    // NaN from another sender: non-finite.
    send(
        &intruder,
        &state(server.addr, seq + 1, [f64::NAN, 0.0, 0.0]),
    );
    // NaN with the last seq: non-finite, not duplicate.
    send(&socket, &state(server.addr, seq, [0.0, f64::NAN, 0.0]));
    // Good from another sender with an old seq: other sender, not out of order.
    send(&intruder, &state(server.addr, seq - 5, [0.0; 3]));
    std::thread::sleep(Duration::from_millis(50));
    let after = stats(&socket, server.addr);
    let delta = |name: &str| field(&after, name) - field(&before, name);
    assert_eq!(delta("drop_short"), 1);
    assert_eq!(delta("drop_bad_magic"), 0);
    assert_eq!(delta("drop_bad_version"), 1);
    assert_eq!(delta("drop_bad_kind"), 1);
    assert_eq!(delta("drop_long"), 0);
    assert_eq!(delta("drop_non_finite"), 2);
    assert_eq!(delta("drop_duplicate"), 0);
    assert_eq!(delta("drop_other_sender"), 1);
    assert_eq!(delta("drop_out_of_order"), 0);
    assert_eq!(delta("accepted"), 0);
    // Six datagrams and this request.
    assert_eq!(delta("packets"), 7);
}

/// The exit statuses docs/protocol.md gives: 1 for an address that cannot be bound (with
/// the address on standard error), 2 for a bad option, and 2 for an address beyond
/// loopback without a key.
#[test]
fn exit_statuses_are_as_documented() {
    let run = |args: &[&str]| {
        Command::new(env!("CARGO_BIN_EXE_limen"))
            .arg("serve")
            .args(args)
            .output()
            .unwrap()
    };
    let unbindable = run(&["--bind", "192.0.2.1:7400", "--insecure-no-key"]);
    assert_eq!(unbindable.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&unbindable.stderr).contains("cannot bind 192.0.2.1:7400"));
    assert_eq!(run(&["--no-such-option"]).status.code(), Some(2));
    // Another address than loopback, or robot commands sent beyond it, without a key:
    // refused before anything is bound, saying why and what to do.
    for args in [
        &["--bind", "0.0.0.0:0"][..],
        &["--robot-out", "192.0.2.1:7401"][..],
    ] {
        let exposed = run(args);
        assert_eq!(exposed.status.code(), Some(2), "{args:?}");
        let why = String::from_utf8_lossy(&exposed.stderr);
        assert!(
            why.contains("without a key")
                && why.contains("limen key new")
                && why.contains("--insecure-no-key"),
            "{why}"
        );
    }
    // A renderer that cannot drive a device at 1 kHz: refused before anything is loaded
    // or sampled (an arm file that does not exist is not even read), naming the renderer,
    // why, and what to use instead.
    for (name, why) in [("cloud-tree", "no bound"), ("cloud-kdtree", "allocates")] {
        let refused = run(&[
            "--bind",
            "127.0.0.1:0",
            "--renderer",
            name,
            "--arm",
            "no-such-arm-file.toml",
        ]);
        assert_eq!(refused.status.code(), Some(2), "{name}");
        let said = String::from_utf8_lossy(&refused.stderr);
        assert!(
            said.contains(name) && said.contains(why) && said.contains("--renderer cloud"),
            "{said}"
        );
    }
}

/// On IPv6 loopback too: the bridge's own clock reaches its socket, so the watchdog trips
/// when the device falls silent and SIGTERM stops it at once (a clock of the other family
/// left both waiting for a datagram that never came).
#[test]
fn an_ipv6_bridge_keeps_its_watchdog_and_stops_on_sigterm() {
    use std::io::BufRead;
    /// Killed when dropped, so that a failing test leaves no server behind.
    struct Killed(std::process::Child);
    impl Drop for Killed {
        fn drop(&mut self) {
            let _ = self.0.kill();
            let _ = self.0.wait();
        }
    }
    let mut guard = Killed(
        Command::new(env!("CARGO_BIN_EXE_limen"))
            .args(["serve", "--bind", "[::1]:0", "--renderer", "exact"])
            .env_remove(limen::bridge::KEY_ENV)
            .stdout(std::process::Stdio::piped())
            .spawn()
            .unwrap(),
    );
    let child = &mut guard.0;
    let mut out = std::io::BufReader::new(child.stdout.take().unwrap());
    let mut line = String::new();
    out.read_line(&mut line).unwrap();
    let addr: SocketAddr = line
        .split("udp://")
        .nth(1)
        .and_then(|s| s.split(',').next())
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| panic!("no address in {line:?}"));
    let mut client = limen::bridge::client::DeviceClient::connect(
        addr,
        limen::bridge::Authenticator::none(),
        Duration::from_secs(20),
    )
    .unwrap();
    client
        .socket()
        .set_read_timeout(Some(Duration::from_millis(500)))
        .unwrap();
    let seq = client.send([0.0; 3], 1).unwrap();
    let answered = std::iter::from_fn(|| client.recv_reply()).any(|r| r.seq == seq);
    assert!(answered, "no reply over IPv6");
    // Silence: watchdog replies come (up to 2 s of waiting for the first).
    let deadline = Instant::now() + Duration::from_secs(2);
    let mut held = false;
    while !held && Instant::now() < deadline {
        held = client
            .recv_reply()
            .is_some_and(|r| r.flags & FLAG_WATCHDOG != 0);
    }
    assert!(held, "the watchdog never tripped on IPv6");
    assert!(Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap()
        .success());
    // Stops within a generous 10 s without another datagram.
    let deadline = Instant::now() + Duration::from_secs(10);
    let status = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break status;
        }
        assert!(
            Instant::now() < deadline,
            "SIGTERM did not stop an IPv6 bridge"
        );
        std::thread::sleep(Duration::from_millis(20));
    };
    assert!(status.success());
}
