//! What the key costs per datagram: a device state checked (tag and decode) and a reply
//! and a robot command written (encode and tag), without a key and with one, in one run.

use std::hint::black_box;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion};
use limen::bridge::protocol::*;
use limen::bridge::{Authenticator, Key};

fn datagrams(c: &mut Criterion) {
    let key = Key::from_hex(&"6b".repeat(32)).unwrap();
    let mut g = c.benchmark_group("datagram");
    g.warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2));
    for (name, auth) in [
        ("no_key", Authenticator::none()),
        ("key", Authenticator::new(&key)),
    ] {
        let state = encode_device_state(
            &DeviceState {
                seq: 7,
                t_us: 1,
                hip_in_device: [0.01, 0.02, -0.03],
                session: 99,
            },
            &auth,
        );
        let reply = Reply {
            seq: 7,
            t_us: 1,
            server_time_us: 2,
            force_n: [0.1, 0.2, 0.3],
            theta_rad: [0.0; 4],
            q_rad: [0.5; JOINT_SLOTS],
            joint_count: 5,
            active: 1,
            state: 1,
            flags: 0,
            force_scale: 1.0,
            session: 99,
        };
        let command = RobotCommand {
            seq: 3,
            server_time_us: 2,
            q_rad: [0.5; JOINT_SLOTS],
            qd_rad_s: [0.1; JOINT_SLOTS],
            flags: 0,
            joint_count: 5,
            session: 99,
        };
        // One accepted state's work on the wire: check it, answer it, command the robot.
        g.bench_function(format!("state_in_reply_and_command_out/{name}"), |b| {
            b.iter(|| {
                let s = decode_device_state(black_box(&state), &auth).unwrap();
                // (A copy with the seq set: struct update syntax here trips a compiler
                // error, broken MIR, in rustc 1.95.)
                let mut answer = reply;
                answer.seq = s.seq;
                let r = encode_reply(&answer, &auth);
                let c = encode_robot_command(black_box(&command), &auth);
                black_box((r[REPLY_LEN - 1], c[ROBOT_COMMAND_LEN - 1]))
            })
        });
    }
    g.finish();
}

criterion_group!(benches, datagrams);
criterion_main!(benches);
