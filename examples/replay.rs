//! A reference client in Rust: replay a CSV of device positions to `limen serve` at 1 kHz
//! and record the replies (docs/protocol.md).
//!
//! `cargo run --example replay -- 127.0.0.1:7400 hip.csv replies.csv`
//! Input: CSV `t,x,y,z` (seconds, metres, device frame), header optional.

use std::io::Write;
use std::net::UdpSocket;
use std::time::{Duration, Instant};

use limen::bridge::protocol::{
    decode_reply, encode_device_state, DeviceState, FLAG_WATCHDOG, JOINT_SLOTS,
};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let [_, server, input, output] = args.as_slice() else {
        return Err("usage: replay SERVER_ADDR INPUT.csv OUTPUT.csv".into());
    };
    let positions: Vec<[f64; 4]> = std::fs::read_to_string(input)?
        .lines()
        .filter_map(|l| {
            let v: Vec<f64> = l.split(',').filter_map(|c| c.trim().parse().ok()).collect();
            (v.len() >= 4).then(|| [v[0], v[1], v[2], v[3]])
        })
        .collect();
    let socket = UdpSocket::bind("0.0.0.0:0")?;
    socket.set_read_timeout(Some(Duration::from_millis(5)))?;
    let mut out = std::io::BufWriter::new(std::fs::File::create(output)?);
    let q_columns: String = (1..=JOINT_SLOTS).map(|k| format!(",q{k}")).collect();
    writeln!(
        out,
        "seq,rtt_us,force_x,force_y,force_z,theta1,theta2,theta3,theta4{q_columns},active,state,flags,joint_count"
    )?;
    let start = Instant::now();
    let mut buf = [0u8; 512];
    let mut lost = 0;
    for (k, p) in positions.iter().enumerate() {
        while start.elapsed() < Duration::from_micros(1000 * k as u64) {
            std::hint::spin_loop();
        }
        let seq = k as u32;
        let sent = Instant::now();
        let state = DeviceState {
            seq,
            t_us: (p[0] * 1e6) as u64,
            hip_in_device: [p[1], p[2], p[3]],
        };
        socket.send_to(&encode_device_state(&state), server.as_str())?;
        let reply = loop {
            match socket.recv_from(&mut buf) {
                Ok((n, _)) => match decode_reply(&buf[..n]) {
                    Ok(r) if r.seq == seq && r.flags & FLAG_WATCHDOG == 0 => break Some(r),
                    _ => continue,
                },
                Err(_) => break None,
            }
        };
        match reply {
            Some(r) => {
                let t = r.theta_rad;
                let q: String = r.q_rad.iter().map(|q| format!(",{q}")).collect();
                writeln!(
                    out,
                    "{seq},{:.1},{},{},{},{},{},{},{}{q},{},{},{},{}",
                    sent.elapsed().as_secs_f64() * 1e6,
                    r.force_n[0],
                    r.force_n[1],
                    r.force_n[2],
                    t[0],
                    t[1],
                    t[2],
                    t[3],
                    r.active,
                    r.state,
                    r.flags,
                    r.joint_count
                )?;
            }
            None => {
                lost += 1;
                let empty = ",".repeat(12 + JOINT_SLOTS);
                writeln!(out, "{seq}{empty}")?;
            }
        }
    }
    println!(
        "{} states sent, {} replies, {lost} lost; wrote {output}",
        positions.len(),
        positions.len() - lost
    );
    Ok(())
}
