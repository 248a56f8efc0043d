//! `limen serve` and `limen bench --bridge`.

use std::net::{SocketAddr, UdpSocket};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use clap::Args;
use limen::arm::{LoadedArm, UrdfArm};
use limen::bridge::protocol::{
    decode_reply, decode_stats_reply, encode_device_state, encode_stats_request, DeviceState,
    REPLY_LEN,
};
use limen::bridge::{run, BridgeConfig, STATS_NAMES};
use limen::haptics::{RendererChoice, Teleoperator};
use limen::sampling::JointLimitCloud;

use super::load_arm;
use super::options::{parse_renderer, HapticArgs};

#[derive(Args, Debug)]
pub struct ServeArgs {
    /// Where device drivers send (UDP); port 0 picks a free one (printed).
    #[arg(long, default_value = "127.0.0.1:7400", value_name = "ADDR")]
    bind: SocketAddr,
    /// Where joint commands go (UDP, the arm's driver convention); none: not sent.
    #[arg(long, value_name = "ADDR")]
    robot_out: Option<SocketAddr>,
    /// Renderer: cloud (the paper's, constant-time table), cloud-tree, cloud-kdtree, exact.
    #[arg(long, value_parser = parse_renderer, default_value = "cloud", value_name = "NAME")]
    renderer: RendererChoice,
    /// Watchdog: no valid device packet for this long ramps the force out and holds the robot, ms.
    #[arg(long, default_value_t = 10.0, value_name = "MS")]
    watchdog_ms: f64,
    /// Real-time practice: memory locked, the bridge's thread under SCHED_FIFO (priority
    /// 80) pinned to the last core, a 1 MiB receive buffer; what the system refuses is a
    /// warning, and the bridge runs on as a normal thread.
    #[arg(long)]
    realtime: bool,
    /// Print the statistics every this many seconds (0: only at shutdown).
    #[arg(long, default_value_t = 0.0, value_name = "S")]
    stats_every: f64,
    #[command(flatten)]
    haptic: HapticArgs,
}

pub fn run_serve(args: ServeArgs) -> Result<()> {
    if !(args.watchdog_ms.is_finite() && args.watchdog_ms > 0.0) {
        bail!(
            "--watchdog-ms must be a positive number of milliseconds, got {}",
            args.watchdog_ms
        );
    }
    let loaded: &'static LoadedArm = Box::leak(Box::new(load_arm(args.haptic.arm.as_ref())?));
    let arm: &'static UrdfArm = &loaded.arm;
    let config = args.haptic.config(loaded)?;
    let cloud: Option<&'static JointLimitCloud> = args
        .haptic
        .sample_for(arm, args.renderer)?
        .map(|c| &*Box::leak(Box::new(c)));
    let renderer = args
        .renderer
        .build(arm, cloud, &args.haptic.proxy_params())?;
    let mut teleop = Teleoperator::new(arm, renderer, config)?;
    let socket =
        UdpSocket::bind(args.bind).with_context(|| format!("cannot bind {}", args.bind))?;
    let local = socket.local_addr()?;
    let bridge = BridgeConfig {
        robot_out: args.robot_out,
        watchdog: Duration::from_secs_f64(args.watchdog_ms / 1000.0),
        ..BridgeConfig::default()
    };
    let stop = Arc::new(AtomicBool::new(false));
    {
        let stop = Arc::clone(&stop);
        ctrlc::set_handler(move || stop.store(true, Ordering::Relaxed))
            .context("cannot install the Ctrl-C handler")?;
    }
    println!(
        "limen serve: listening on udp://{local}, robot commands to {}; protocol in docs/protocol.md; Ctrl-C stops",
        args.robot_out.map_or("nowhere".to_string(), |a| format!("udp://{a}"))
    );
    println!(
        "joint command: {} slots of {} in replies and robot commands, in this order, driver convention: {}",
        limen::arm::ArmModel::command_joints(arm).len(),
        limen::bridge::JOINT_SLOTS,
        limen::arm::ArmModel::command_joints(arm)
            .iter()
            .map(|j| j.name.as_str())
            .collect::<Vec<_>>()
            .join(", ")
    );
    use std::io::Write;
    std::io::stdout().flush()?;
    if args.stats_every > 0.0 {
        let (stop, every) = (Arc::clone(&stop), args.stats_every);
        std::thread::spawn(move || {
            let probe = UdpSocket::bind("127.0.0.1:0");
            while let (false, Ok(p)) = (stop.load(Ordering::Relaxed), &probe) {
                std::thread::sleep(Duration::from_secs_f64(every));
                if let Some(f) = ask_stats(p, local) {
                    println!(
                        "stats: {}",
                        STATS_NAMES
                            .iter()
                            .zip(f)
                            .map(|(n, v)| format!("{n}={v}"))
                            .collect::<Vec<_>>()
                            .join(" ")
                    );
                }
            }
        });
    }
    // The real-time path on a thread of its own.
    let mut setup = if args.realtime {
        super::realtime::prepare_process(&socket)
    } else {
        super::realtime::Setup::default()
    };
    let (ready, thread_setup) = std::sync::mpsc::channel();
    let rt = {
        let stop = Arc::clone(&stop);
        let realtime = args.realtime;
        std::thread::Builder::new()
            .name("limen-rt".into())
            .spawn(move || {
                let setup = if realtime {
                    super::realtime::prepare_thread()
                } else {
                    super::realtime::Setup::default()
                };
                let _ = ready.send(setup);
                run(&socket, &mut teleop, &bridge, &stop)
            })?
    };
    if args.realtime {
        if let Ok(thread) = thread_setup.recv() {
            setup.merge(thread);
        }
        println!(
            "realtime: {}",
            if setup.applied.is_empty() {
                "nothing applied".to_string()
            } else {
                setup.applied.join(", ")
            }
        );
        for refused in &setup.refused {
            eprintln!("limen serve: warning: {refused}");
        }
        std::io::stdout().flush()?;
    }
    let stats = rt
        .join()
        .map_err(|_| anyhow::anyhow!("the real-time thread panicked"))??;
    println!(
        "limen serve: stopped; the device got zero force and the robot a hold. Statistics:\n{}",
        stats.report()
    );
    Ok(())
}

fn ask_stats(
    socket: &UdpSocket,
    server: SocketAddr,
) -> Option<[u64; limen::bridge::protocol::STATS_FIELDS]> {
    socket
        .set_read_timeout(Some(Duration::from_millis(200)))
        .ok()?;
    socket.send_to(&encode_stats_request(1), server).ok()?;
    let mut buf = [0u8; 512];
    let (n, _) = socket.recv_from(&mut buf).ok()?;
    decode_stats_reply(&buf[..n]).ok()
}

/// `limen bench --bridge`: a load test from this process against `limen serve` in another.
pub fn run_bridge_bench(seconds: f64) -> Result<()> {
    let exe = std::env::current_exe()?;
    let mut server = Command::new(exe)
        .args(["serve", "--bind", "127.0.0.1:0", "--renderer", "cloud"])
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()?;
    let mut out = std::io::BufReader::new(server.stdout.take().context("no stdout")?);
    let mut line = String::new();
    use std::io::BufRead;
    out.read_line(&mut line)?;
    let addr: SocketAddr = line
        .split("udp://")
        .nth(1)
        .and_then(|s| s.split(',').next())
        .and_then(|s| s.parse().ok())
        .with_context(|| format!("limen serve did not say where it listens: {line}"))?;
    let socket = UdpSocket::bind("127.0.0.1:0")?;
    socket.set_read_timeout(Some(Duration::from_millis(20)))?;
    let ticks = (seconds * 1000.0).round().max(1.0) as u64;
    let mut rtt_us = Vec::with_capacity(ticks as usize);
    let (mut lost, mut late) = (0u64, 0u64);
    let start = Instant::now();
    let mut buf = [0u8; 512];
    println!("bridge load test: {ticks} device packets at 1 kHz for {seconds} s against limen serve at {addr} (separate process, loopback)");
    for k in 0..ticks {
        let due = start + Duration::from_micros(1000 * k);
        while Instant::now() < due {
            std::hint::spin_loop();
        }
        let t = k as f64 * 1e-3;
        // Push in and out of the workspace limit ahead of the robot, and sideways.
        let hip = [
            0.02 * (0.7 * t).sin(),
            0.01 * (1.3 * t).cos(),
            -0.03 - 0.03 * (0.5 * t).sin(),
        ];
        let sent = Instant::now();
        socket.send_to(
            &encode_device_state(&DeviceState {
                seq: k as u32,
                t_us: k * 1000,
                hip_in_device: hip,
            }),
            addr,
        )?;
        loop {
            match socket.recv_from(&mut buf) {
                Ok((n, _)) if n == REPLY_LEN => {
                    if let Ok(r) = decode_reply(&buf[..n]) {
                        if r.seq == k as u32
                            && r.flags & limen::bridge::protocol::FLAG_WATCHDOG == 0
                        {
                            let us = sent.elapsed().as_secs_f64() * 1e6;
                            rtt_us.push(us);
                            if us > 1000.0 {
                                late += 1;
                            }
                            break;
                        }
                    }
                }
                Ok(_) => {}
                Err(_) => {
                    lost += 1;
                    break;
                }
            }
        }
    }
    let stats = ask_stats(&socket, addr);
    let _ = Command::new("kill")
        .args(["-TERM", &server.id().to_string()])
        .status();
    let _ = server.wait();
    rtt_us.sort_by(f64::total_cmp);
    let at = |q: f64| super::haptics::quantile(&rtt_us, q);
    println!("\nround trip, device packet sent -> reply received (client side):");
    println!(
        "  median {:.1} us, p99 {:.1} us, p99.9 {:.1} us, max {:.1} us",
        at(0.5),
        at(0.99),
        at(0.999),
        rtt_us.last().copied().unwrap_or(0.0)
    );
    println!(
        "  replies {} of {ticks}, lost {lost}, late (after the next tick) {late} = {:.3} %",
        rtt_us.len(),
        100.0 * late as f64 / ticks as f64
    );
    if let Some(f) = stats {
        let get = |name: &str| {
            STATS_NAMES
                .iter()
                .position(|n| *n == name)
                .map_or(0, |k| f[k])
        };
        println!(
            "server side: reply latency median {:.1} us, p99 {:.1} us, max {:.1} us; late ticks {}; drops {}",
            get("latency_median_ns") as f64 / 1e3,
            get("latency_p99_ns") as f64 / 1e3,
            get("latency_max_ns") as f64 / 1e3,
            get("late_ticks"),
            (4..13).map(|k| f[k]).sum::<u64>()
        );
    }
    Ok(())
}
