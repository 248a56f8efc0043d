//! A reference client in Rust: replay a CSV of device positions to `limen serve` at 1 kHz
//! and record the replies (docs/protocol.md).
//!
//! `cargo run --example replay -- 127.0.0.1:7400 hip.csv replies.csv [KEY_FILE]`
//! Input: CSV `t,x,y,z` (seconds, metres, device frame), header optional. With a key
//! file (or LIMEN_KEY set), every datagram is tagged with it and every reply checked.

use std::io::Write;
use std::net::SocketAddr;
use std::time::{Duration, Instant};

use limen::bridge::client::DeviceClient;
use limen::bridge::protocol::{FLAG_WATCHDOG, JOINT_SLOTS};
use limen::bridge::{Authenticator, Key};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let (server, input, output, key_file) = match args.as_slice() {
        [_, s, i, o] => (s, i, o, None),
        [_, s, i, o, k] => (s, i, o, Some(k)),
        _ => return Err("usage: replay SERVER_ADDR INPUT.csv OUTPUT.csv [KEY_FILE]".into()),
    };
    let key = match key_file {
        Some(k) => Some(Key::load(std::path::Path::new(k))?),
        None => Key::from_env().transpose()?,
    };
    let auth = key
        .as_ref()
        .map_or_else(Authenticator::none, Authenticator::new);
    let server: SocketAddr = server.parse()?;
    let positions: Vec<[f64; 4]> = std::fs::read_to_string(input)?
        .lines()
        .filter_map(|l| {
            let v: Vec<f64> = l.split(',').filter_map(|c| c.trim().parse().ok()).collect();
            (v.len() >= 4).then(|| [v[0], v[1], v[2], v[3]])
        })
        .collect();
    // Ask limen for its session first: every state carries it.
    let mut client = DeviceClient::connect(server, auth, Duration::from_secs(5))?;
    client
        .socket()
        .set_read_timeout(Some(Duration::from_millis(5)))?;
    let mut out = std::io::BufWriter::new(std::fs::File::create(output)?);
    let q_columns: String = (1..=JOINT_SLOTS).map(|k| format!(",q{k}")).collect();
    writeln!(
        out,
        "seq,rtt_us,force_x,force_y,force_z,theta1,theta2,theta3,theta4{q_columns},active,state,flags,joint_count"
    )?;
    let start = Instant::now();
    let mut lost = 0;
    for (k, p) in positions.iter().enumerate() {
        while start.elapsed() < Duration::from_micros(1000 * k as u64) {
            std::hint::spin_loop();
        }
        let sent = Instant::now();
        let seq = client.send([p[1], p[2], p[3]], (p[0] * 1e6) as u64)?;
        let reply = loop {
            match client.recv_reply() {
                Some(r) if r.seq == seq && r.flags & FLAG_WATCHDOG == 0 => break Some(r),
                Some(_) => continue,
                None => break None,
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
