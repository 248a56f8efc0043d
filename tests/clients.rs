//! The reference clients and the C header against a running `limen serve`.

mod common;
use common::{scratch, start_server};

use std::process::Command;

#[test]
fn the_python_client_replays_a_csv_at_1khz() {
    let dir = scratch("python");
    let server = start_server(&[]);
    let addr = server.addr.to_string();
    let input = dir.join("hip.csv");
    // The stylus rests for 1.5 s while the arm comes over from its home configuration at
    // its joints' speed (about 1.1 s; forces stay off until it is there), then pushes out
    // through the workspace limit.
    let mut csv = String::from("t,x,y,z\n");
    for k in 0..2100 {
        let push = k.max(1500) - 1500;
        csv.push_str(&format!(
            "{},0,0,{}\n",
            k as f64 * 1e-3,
            -0.07 * push as f64 / 600.0
        ));
    }
    std::fs::write(&input, csv).unwrap();
    let output = dir.join("replies.csv");
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/clients/replay.py");
    let run = Command::new("python3")
        .args([
            script,
            "--server",
            &addr,
            "--input",
            input.to_str().unwrap(),
            "--output",
            output.to_str().unwrap(),
            // Generous: a reply late on a loaded machine is still a reply.
            "--timeout-ms",
            "2000",
        ])
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let text = std::fs::read_to_string(&output).unwrap();
    let rows: Vec<&str> = text.lines().collect();
    assert_eq!(rows.len(), 2101);
    assert!(rows[0].starts_with("seq,rtt_us,force_x"));
    let header: Vec<&str> = rows[0].split(',').collect();
    let count_at = header.iter().position(|c| *c == "joint_count").unwrap();
    let answered = rows[1..]
        .iter()
        .filter(|r| r.split(',').nth(1).is_some_and(|c| !c.is_empty()))
        .count();
    // (Loopback may lose a datagram now and then; a late reply is not lost.)
    assert!(answered >= 2095, "only {answered} of 2100 answered");
    // At the end the stylus is far beyond the workspace limit: a force pushes it back (+z).
    let last: Vec<&str> = rows[2100].split(',').collect();
    assert!(last[4].parse::<f64>().unwrap() > 0.1, "{}", rows[2100]);
    assert_eq!(last[count_at], "5", "the youBot commands five joints");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The Python client with a key: its tags (the standard library's `hmac`) are limen's, and
/// it takes limen's; a keyed server refuses the same client without the key.
#[test]
fn the_python_client_talks_to_a_keyed_server() {
    let dir = scratch("python-key");
    let key = common::new_key_file(&dir);
    let server = start_server(&["--key-file", key.to_str().unwrap()]);
    let addr = server.addr.to_string();
    let input = dir.join("hip.csv");
    let csv: String = (0..400)
        .map(|k| format!("{},0,0,-0.01\n", k as f64 * 1e-3))
        .collect();
    std::fs::write(&input, csv).unwrap();
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/clients/replay.py");
    let run = |with_key: bool, output: &std::path::Path| {
        let mut c = Command::new("python3");
        c.args([
            script,
            "--server",
            &addr,
            "--input",
            input.to_str().unwrap(),
        ])
        .args(["--output", output.to_str().unwrap(), "--timeout-ms", "2000"])
        .env_remove("LIMEN_KEY");
        if with_key {
            c.args(["--key-file", key.to_str().unwrap()]);
        }
        c.output().unwrap()
    };
    let output = dir.join("replies.csv");
    let keyed = run(true, &output);
    assert!(
        keyed.status.success(),
        "{}",
        String::from_utf8_lossy(&keyed.stderr)
    );
    let text = std::fs::read_to_string(&output).unwrap();
    let answered = text
        .lines()
        .skip(1)
        .filter(|r| r.split(',').nth(1).is_some_and(|c| !c.is_empty()))
        .count();
    assert!(
        answered >= 395,
        "only {answered} of 400 answered with the key"
    );
    // Without the key the hello is never answered: the client says so and fails.
    let plain = run(false, &dir.join("plain.csv"));
    assert!(!plain.status.success());
    assert!(
        String::from_utf8_lossy(&plain.stderr).contains("no hello reply"),
        "{}",
        String::from_utf8_lossy(&plain.stderr)
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn the_rust_example_replays_a_csv_too() {
    // `cargo test` builds the examples beside the test binaries.
    let exe = std::env::current_exe().unwrap();
    let example = exe
        .parent()
        .unwrap()
        .parent()
        .unwrap()
        .join("examples")
        .join("replay");
    assert!(
        example.exists(),
        "examples/replay.rs is not built at {}: run the whole suite (cargo test builds the examples)",
        example.display()
    );
    let dir = scratch("rust");
    let server = start_server(&[]);
    let addr = server.addr.to_string();
    let input = dir.join("hip.csv");
    let csv: String = (0..300)
        .map(|k| format!("{},0.01,0,-0.02\n", k as f64 * 1e-3))
        .collect();
    std::fs::write(&input, csv).unwrap();
    let output = dir.join("replies.csv");
    let run = Command::new(&example)
        .args([&addr, input.to_str().unwrap(), output.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let text = std::fs::read_to_string(&output).unwrap();
    assert_eq!(text.lines().count(), 301);
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    assert_eq!(
        header.len(),
        21,
        "seq, rtt, force, theta, q1..q8, active, state, flags, count"
    );
    for row in text.lines().skip(1) {
        let cells: Vec<&str> = row.split(',').collect();
        assert_eq!(cells.len(), header.len(), "{row}");
        assert!(cells[20].is_empty() || cells[20] == "5", "{row}");
    }
    assert!(String::from_utf8_lossy(&run.stdout).contains("300 states sent"));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn the_c_header_matches_the_wire_format() {
    let dir = scratch("c");
    let source = dir.join("check.c");
    std::fs::write(
        &source,
        r#"
#include <stddef.h>
#include <stdio.h>
#include <string.h>
#include "limen_protocol.h"
int main(void) {
    struct limen_device_state s;
    memset(&s, 0, sizeof s);
    s.header.magic = LIMEN_MAGIC; s.header.version = LIMEN_VERSION; s.header.kind = LIMEN_DEVICE_STATE;
    s.header.seq = 7; s.t_us = 123456; s.hip[0] = 0.01; s.hip[1] = -0.02; s.hip[2] = 0.03;
    s.trailer.session = 0x0123456789abcdefull;
    const unsigned char *b = (const unsigned char *)&s;
    for (size_t i = 0; i < sizeof s; i++) printf("%02x", b[i]);
    printf("\n%zu %zu %zu %zu %zu %zu %zu %zu %zu %zu %zu %zu %zu %zu\n", sizeof(struct limen_reply), offsetof(struct limen_reply, force),
           offsetof(struct limen_reply, active), offsetof(struct limen_reply, force_scale),
           offsetof(struct limen_reply, joint_count), offsetof(struct limen_reply, trailer),
           offsetof(struct limen_robot_command, qd), offsetof(struct limen_robot_command, flags),
           offsetof(struct limen_robot_command, joint_count), offsetof(struct limen_robot_command, trailer),
           sizeof(struct limen_robot_command), sizeof(struct limen_stats_reply),
           sizeof(struct limen_hello), offsetof(struct limen_hello_reply, command_seq));
    struct limen_robot_command c;
    memset(&c, 0, sizeof c);
    c.header.magic = LIMEN_MAGIC; c.header.version = LIMEN_VERSION; c.header.kind = LIMEN_ROBOT_COMMAND;
    c.header.seq = 9; c.server_time_us = 777;
    for (int k = 0; k < 7; k++) { c.q[k] = 0.5 + k; c.qd[k] = 0.25 * (double)(0 - k); }
    c.flags = LIMEN_ROBOT_HOLD; c.joint_count = 7; c.trailer.session = 42;
    const unsigned char *r = (const unsigned char *)&c;
    for (size_t i = 0; i < sizeof c; i++) printf("%02x", r[i]);
    printf("\n");
    return 0;
}
"#,
    )
    .unwrap();
    let exe = dir.join("check");
    let include = concat!(env!("CARGO_MANIFEST_DIR"), "/include");
    let cc = Command::new("cc")
        .args([
            "-std=c11",
            "-Wall",
            "-Werror",
            "-I",
            include,
            source.to_str().unwrap(),
            "-o",
            exe.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(
        cc.status.success(),
        "{}",
        String::from_utf8_lossy(&cc.stderr)
    );
    let out = String::from_utf8(Command::new(&exe).output().unwrap().stdout).unwrap();
    let mut lines = out.lines();
    use limen::bridge::protocol::{
        encode_device_state, encode_robot_command, DeviceState, RobotCommand, FLAG_HOLD,
    };
    let hex = |bytes: &[u8]| -> String { bytes.iter().map(|b| format!("{b:02x}")).collect() };
    // Keyless: the tag is zero in both.
    let none = limen::bridge::Authenticator::none();
    let state = encode_device_state(
        &DeviceState {
            seq: 7,
            t_us: 123456,
            hip_in_device: [0.01, -0.02, 0.03],
            session: 0x0123_4567_89ab_cdef,
        },
        &none,
    );
    assert_eq!(
        lines.next().unwrap(),
        hex(&state),
        "C and Rust encode a device state alike"
    );
    // The offsets docs/protocol.md gives: reply force 28, active 148, force_scale 152,
    // joint_count 156, trailer 160; robot command qd 84, flags 148, joint_count 149,
    // trailer 152; the sizes; the hello reply's command_seq at 24.
    assert_eq!(
        lines.next().unwrap(),
        "184 28 148 152 156 160 84 148 149 152 176 204 44 24"
    );
    let command = encode_robot_command(
        &RobotCommand {
            seq: 9,
            server_time_us: 777,
            q_rad: [0.5, 1.5, 2.5, 3.5, 4.5, 5.5, 6.5, 0.0],
            qd_rad_s: [0.0, -0.25, -0.5, -0.75, -1.0, -1.25, -1.5, 0.0],
            flags: FLAG_HOLD,
            joint_count: 7,
            session: 42,
        },
        &none,
    );
    assert_eq!(
        lines.next().unwrap(),
        hex(&command),
        "C and Rust encode a robot command alike"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
