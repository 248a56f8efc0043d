//! `limen serve --realtime`: every part of the real-time setup is either applied (the
//! third line of its output says so) or refused with a warning that says how to allow
//! it; either way the bridge serves. Run once as it is and once where the system refuses
//! real-time priorities and locked memory (no capabilities, `prlimit --rtprio=0
//! --memlock=64K`, as the unprivileged user when run as root).

mod common;
use common::start_server_under;

use std::io::{BufRead, Read};
use std::net::UdpSocket;
use std::time::{Duration, Instant};

use limen::bridge::protocol::*;

const PARTS: [(&str, &str); 4] = [
    ("memory locked", "mlockall"),
    ("receive buffer", "receive buffer"),
    ("SCHED_FIFO priority", "SCHED_FIFO"),
    ("pinned to core", "pinning"),
];

/// Serve one state, stop the server, and return its third line and its standard error.
fn serve_once(wrapper: &[&str]) -> (String, String) {
    let mut server = start_server_under(wrapper, &["--realtime"], true);
    let mut lines = String::new();
    for _ in 0..2 {
        server.out.read_line(&mut lines).unwrap();
    }
    let third = lines.lines().nth(1).unwrap_or_default().to_string();
    let device = UdpSocket::bind("127.0.0.1:0").unwrap();
    device
        .set_read_timeout(Some(Duration::from_millis(100)))
        .unwrap();
    let state = common::device_state(1, [0.0; 3], server.session);
    let mut buf = [0u8; 512];
    let deadline = Instant::now() + Duration::from_secs(5);
    let mut answered = false;
    while !answered && Instant::now() < deadline {
        device.send_to(&state, server.addr).unwrap();
        if let Ok((n, _)) = device.recv_from(&mut buf) {
            answered = decode_reply(&buf[..n], &limen::bridge::Authenticator::none())
                .is_ok_and(|r| r.seq == 1);
        }
    }
    assert!(answered, "the bridge did not answer");
    server.stop();
    let mut err = String::new();
    server.err.take().unwrap().read_to_string(&mut err).unwrap();
    (third, err)
}

/// Each part is applied or refused, never both, never neither; returns the refused ones.
fn check(third: &str, err: &str) -> Vec<&'static str> {
    assert!(third.starts_with("realtime: "), "the third line: {third:?}");
    let mut refused = Vec::new();
    for (applied, warning) in PARTS {
        let done = third.contains(applied);
        let warned = err
            .lines()
            .any(|l| l.starts_with("limen serve: warning: ") && l.contains(warning));
        assert!(
            done != warned,
            "{applied}: applied {done}, warned {warned}\n{third}\n{err}"
        );
        if warned {
            refused.push(warning);
        }
    }
    refused
}

#[test]
fn realtime_parts_are_applied_or_refused_with_a_way_to_allow_them() {
    let (third, err) = serve_once(&[]);
    check(&third, &err);
    // Where the system refuses: without capabilities and with no real-time priority or
    // locked memory allowed.
    let root = std::process::Command::new("id")
        .arg("-u")
        .output()
        .map(|o| String::from_utf8_lossy(&o.stdout).trim() == "0")
        .unwrap();
    let mut wrapper = Vec::new();
    if root {
        wrapper.extend([
            "setpriv",
            "--reuid=65534",
            "--regid=65534",
            "--clear-groups",
            "--inh-caps=-all",
            "--bounding-set=-all",
        ]);
    }
    wrapper.extend(["prlimit", "--rtprio=0", "--memlock=65536"]);
    let (third, err) = serve_once(&wrapper);
    let refused = check(&third, &err);
    assert!(
        refused.contains(&"mlockall") && refused.contains(&"SCHED_FIFO"),
        "refused: {refused:?}\n{err}"
    );
    for line in err.lines().filter(|l| l.contains("warning")) {
        assert!(
            line.contains("ulimit") || line.contains("CAP_") || line.contains("any core"),
            "a warning that does not say what to do: {line}"
        );
    }
}
