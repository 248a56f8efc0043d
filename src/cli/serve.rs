//! `limen serve` and `limen bench --bridge`.

use std::net::{SocketAddr, UdpSocket};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use clap::Args;
use limen::arm::{LoadedArm, LoadedWholeArm, UrdfArm, WholeArm};
use limen::bridge::client::DeviceClient;
use limen::bridge::{run_monitored, Authenticator, BridgeConfig, Key, KEY_ENV, STATS_NAMES};
use limen::haptics::{
    JointSpaceParams, RendererChoice, Servo, Teleoperator, TickConfig, WholeArmTeleoperator,
};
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
    /// Renderer: cloud (the paper's, constant-time table) or exact; cloud-tree and
    /// cloud-kdtree are refused (not real-time: use them in simulate and bench).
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
    /// The pre-shared key (`limen key new FILE` makes one; mode 0600): every datagram,
    /// both ways, is tagged with it and every one received is checked. Without it the
    /// key comes from the environment variable LIMEN_KEY, if set.
    #[arg(long, value_name = "FILE")]
    key_file: Option<std::path::PathBuf>,
    /// Also serve the live view of this session (the page of `limen view`: the cloud, the
    /// arm at the command, the stylus, the proxy, the force, the active limits) on
    /// 127.0.0.1:PORT, from the bridge's own ticks; 0 picks a free port (printed).
    #[arg(long, value_name = "PORT")]
    view: Option<u16>,
    /// Listen on an address other than loopback without a key: anyone who can reach
    /// the port could then drive the robot. Only on a network nobody else is on.
    #[arg(long)]
    insecure_no_key: bool,
    /// Record the session as a ROS 2 bag (MCAP; topics in docs/ROS.md), stamped with the
    /// wall-clock time of each tick; written by a thread of its own, closed at shutdown.
    #[arg(long, value_name = "FILE.mcap")]
    record: Option<std::path::PathBuf>,
    #[command(flatten)]
    haptic: HapticArgs,
}

pub fn run_serve(args: ServeArgs) -> Result<()> {
    super::record::check_record_path(args.record.as_deref())?;
    if !(args.watchdog_ms.is_finite() && args.watchdog_ms > 0.0) {
        bail!(
            "--watchdog-ms must be a positive number of milliseconds, got {}",
            args.watchdog_ms
        );
    }
    // A usage error, before anything is sampled.
    if let Some(why) = args.renderer.why_not_real_time() {
        eprintln!(
            "limen serve: --renderer {} cannot drive a device at 1 kHz: {why}. Use --renderer cloud (the paper's cloud, read through the constant-time table) or --renderer exact; `limen simulate` and `limen bench` run every renderer.",
            args.renderer
        );
        std::process::exit(2);
    }
    let (mut teleop, joints, source) = servo_of(&args)?;
    let key = match (&args.key_file, Key::from_env()) {
        (Some(file), _) => Some(
            Key::load(file)
                .with_context(|| format!("cannot use the key file {}", file.display()))?,
        ),
        (None, Some(key)) => Some(key.with_context(|| format!("cannot use {KEY_ENV}"))?),
        (None, None) => None,
    };
    let exposed =
        !args.bind.ip().is_loopback() || args.robot_out.is_some_and(|a| !a.ip().is_loopback());
    if key.is_none() && exposed && !args.insecure_no_key {
        eprintln!(
            "limen serve: refusing to use {} without a key: anyone who can reach it could take over the device after a second of silence and drive the robot, and robot commands would go out unauthenticated. Make a key with `limen key new FILE` and give --key-file FILE (or set {KEY_ENV}) here and to the drivers; or, on a network nobody else is on, say --insecure-no-key.",
            if args.bind.ip().is_loopback() {
                format!("the robot address {}", args.robot_out.map_or(String::new(), |a| a.to_string()))
            } else {
                format!("the address {}", args.bind)
            }
        );
        std::process::exit(2);
    }
    let auth = key
        .as_ref()
        .map_or_else(Authenticator::none, Authenticator::new);
    let socket =
        UdpSocket::bind(args.bind).with_context(|| format!("cannot bind {}", args.bind))?;
    let local = socket.local_addr()?;
    let keyed = key.is_some();
    let bridge = BridgeConfig {
        robot_out: args.robot_out,
        watchdog: Duration::from_secs_f64(args.watchdog_ms / 1000.0),
        key,
        ..BridgeConfig::default()
    };
    let stop = Arc::new(AtomicBool::new(false));
    {
        let stop = Arc::clone(&stop);
        ctrlc::set_handler(move || stop.store(true, Ordering::Relaxed))
            .context("cannot install the Ctrl-C handler")?;
    }
    println!(
        "limen serve: listening on udp://{local}, robot commands to {}; protocol in docs/protocol.md; {}; Ctrl-C stops",
        args.robot_out.map_or("nowhere".to_string(), |a| format!("udp://{a}")),
        if keyed {
            "datagrams tagged with the key"
        } else {
            "no key (tags unchecked)"
        }
    );
    println!(
        "joint command: {} slots of {} in replies and robot commands, in this order, driver convention: {}",
        joints.len(),
        limen::bridge::JOINT_SLOTS,
        joints.join(", ")
    );
    use std::io::Write;
    std::io::stdout().flush()?;
    if args.stats_every > 0.0 {
        let (stop, every) = (Arc::clone(&stop), args.stats_every);
        let to = limen::bridge::client::reachable(local);
        std::thread::spawn(move || {
            let probe = DeviceClient::connect(to, auth, Duration::from_secs(2));
            while let (false, Ok(p)) = (stop.load(Ordering::Relaxed), &probe) {
                std::thread::sleep(Duration::from_secs_f64(every));
                if let Some(f) = p.stats() {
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
    // The live view (and a recording) read the bridge's ticks from the monitor; the bridge
    // never waits for them.
    let (monitor, recording): (&'static limen::bridge::Monitor, _) = match &args.record {
        Some(path) => {
            // A minute of ticks at 1 kHz ahead of the recorder before any is dropped.
            let (monitor, ticks) = limen::bridge::Monitor::recording(60_000);
            let recording = super::record::start_recording(path, source.live_arm(), ticks)?;
            (
                Box::leak(Box::new(monitor)),
                Some((recording, path.clone())),
            )
        }
        None => (Box::leak(Box::default()), None),
    };
    let view = match args.view {
        Some(port) => Some(start_view(
            source,
            &args.haptic,
            port,
            monitor,
            Arc::clone(&stop),
        )?),
        None => None,
    };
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
                run_monitored(&socket, &mut *teleop, &bridge, &stop, Some(monitor))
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
    if let Some(addr) = view {
        println!("view: open http://{addr}/ in a browser");
        std::io::stdout().flush()?;
    }
    let stats = rt
        .join()
        .map_err(|_| anyhow::anyhow!("the real-time thread panicked"))??;
    println!(
        "limen serve: stopped; the device got zero force and the robot a hold. Statistics:\n{}",
        stats.report()
    );
    if let Some((recording, path)) = recording {
        let written = recording.finish()?;
        println!(
            "recorded {written} ticks in {} ({} dropped: the recorder fell behind)",
            path.display(),
            monitor.dropped()
        );
    }
    Ok(())
}

/// What the live view of a bridge session draws: a three-joint arm with its cloud, or an
/// arm positioned by all of its joints.
#[cfg_attr(not(feature = "figures"), allow(dead_code))]
enum ViewSource {
    Three {
        arm: &'static UrdfArm,
        urdf: &'static str,
        cloud: Option<&'static JointLimitCloud>,
        config: TickConfig,
    },
    Whole {
        arm: &'static WholeArm,
        urdf: &'static str,
        config: TickConfig,
    },
}

impl ViewSource {
    /// What a recording of the session needs of the arm.
    fn live_arm(&self) -> super::record::LiveArm<'static> {
        match self {
            ViewSource::Three {
                arm,
                urdf,
                cloud,
                config,
            } => super::record::LiveArm::Positioned {
                arm,
                urdf,
                cloud: *cloud,
                mapping: Box::leak(Box::new(config.mapping.clone())),
            },
            ViewSource::Whole { arm, urdf, config } => super::record::LiveArm::Whole {
                arm,
                urdf,
                mapping: Box::leak(Box::new(config.mapping.clone())),
            },
        }
    }
}

/// The tick `limen serve` drives, the names of the command's joints (driver convention,
/// in slot order), and what its view draws: for a three-joint arm file the renderer
/// chosen, for one positioned by all joints the joint-space proxy.
fn servo_of(args: &ServeArgs) -> Result<(Box<dyn Servo + Send>, Vec<String>, ViewSource)> {
    if let Some(whole) = super::whole::whole_arm_file(args.haptic.arm.as_ref())? {
        let whole: &'static LoadedWholeArm = Box::leak(Box::new(whole));
        let config = args.haptic.config_for(&whole.device)?;
        let params = JointSpaceParams {
            period_s: config.period_s,
            ..JointSpaceParams::default()
        };
        let teleop = WholeArmTeleoperator::new(&whole.arm, params, config.clone())?;
        let names = whole.arm.joints().iter().map(|j| j.name.clone()).collect();
        let source = ViewSource::Whole {
            arm: &whole.arm,
            urdf: &whole.urdf,
            config,
        };
        return Ok((Box::new(teleop), names, source));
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
    let teleop = Teleoperator::new(arm, renderer, config.clone())?;
    let names = limen::arm::ArmModel::command_joints(arm)
        .iter()
        .map(|j| j.name.clone())
        .collect();
    let source = ViewSource::Three {
        arm,
        urdf: &loaded.urdf,
        cloud,
        config,
    };
    Ok((Box::new(teleop), names, source))
}

/// Serve the live view of the bridge's session on 127.0.0.1:`port`: the renderer's cloud
/// (or, for the exact renderer, one sampled for the view), and a thread that turns the
/// monitor's latest tick into the page's frame about 60 times a second until `stop`.
#[cfg(feature = "figures")]
fn start_view(
    source: ViewSource,
    haptic: &HapticArgs,
    port: u16,
    monitor: &'static limen::bridge::Monitor,
    stop: Arc<AtomicBool>,
) -> Result<SocketAddr> {
    let (arm, cloud, config) = match source {
        ViewSource::Three {
            arm, cloud, config, ..
        } => (arm, cloud, config),
        ViewSource::Whole { arm, config, .. } => {
            return super::whole_view::start(arm, config, port, monitor, stop)
        }
    };
    let cloud: &'static JointLimitCloud = match cloud {
        Some(c) => c,
        None => Box::leak(Box::new(limen::sampling::sample_boundary(
            arm,
            haptic.spacing,
        )?)),
    };
    let served =
        super::view::serve_page(arm, cloud, &config.mapping, "127.0.0.1", port, None, None)?;
    let retrieval = limen::retrieval::LocalRetrieval::new(arm, cloud, 0.02)?;
    super::view::follow_monitor(&served, monitor, stop, move |count, out| {
        super::view::frame_json(arm, cloud, &retrieval, &config, out, "bridge", count)
    })?;
    Ok(served.addr)
}

/// Without the `figures` feature there is no page to serve.
#[cfg(not(feature = "figures"))]
fn start_view(
    _: ViewSource,
    _: &HapticArgs,
    _: u16,
    _: &'static limen::bridge::Monitor,
    _: Arc<AtomicBool>,
) -> Result<SocketAddr> {
    bail!("--view needs limen built with the `figures` feature (on by default)")
}

/// `limen bench --bridge`: a load test from this process against `limen serve` in another,
/// without a key and then with one, in one run: what tagging and checking every datagram
/// costs.
pub fn run_bridge_bench(seconds: f64) -> Result<()> {
    let ticks = (seconds * 1000.0).round().max(1.0) as u64;
    println!("bridge load test: {ticks} device packets at 1 kHz for {seconds} s against limen serve in a separate process (loopback), without a key and then with one");
    let key = Key::generate()?;
    let rows = [
        ("no key", load_test(ticks, None)?),
        ("key", load_test(ticks, Some(&key))?),
    ];
    println!("\nround trip, device packet sent -> reply received (client side), and the server's reply latency:");
    println!(
        "{:<8} {:>10} {:>10} {:>10} {:>10} {:>9} {:>6} {:>6} | {:>11} {:>9} {:>9} {:>6}",
        "",
        "median us",
        "p99 us",
        "p99.9 us",
        "max us",
        "replies",
        "lost",
        "late",
        "srv med us",
        "srv p99",
        "srv max",
        "drops"
    );
    for (name, r) in &rows {
        println!(
            "{:<8} {:>10.1} {:>10.1} {:>10.1} {:>10.1} {:>9} {:>6} {:>6} | {:>11.1} {:>9.1} {:>9.1} {:>6}",
            name, r.median_us, r.p99_us, r.p999_us, r.max_us, r.replies, r.lost, r.late,
            r.server_median_us, r.server_p99_us, r.server_max_us, r.drops
        );
    }
    let (plain, keyed) = (&rows[0].1, &rows[1].1);
    println!(
        "(late: after the next tick. The key's cost per datagram, in the server's median reply latency: {:+.1} us, one tag checked and two written)",
        keyed.server_median_us - plain.server_median_us
    );
    Ok(())
}

/// What one load test measured.
struct LoadTest {
    median_us: f64,
    p99_us: f64,
    p999_us: f64,
    max_us: f64,
    replies: usize,
    lost: u64,
    late: u64,
    server_median_us: f64,
    server_p99_us: f64,
    server_max_us: f64,
    drops: u64,
}

fn load_test(ticks: u64, key: Option<&Key>) -> Result<LoadTest> {
    let exe = std::env::current_exe()?;
    let mut command = Command::new(exe);
    command
        .args(["serve", "--bind", "127.0.0.1:0", "--renderer", "cloud"])
        .env_remove(KEY_ENV)
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit());
    if let Some(key) = key {
        command.env(KEY_ENV, key.to_hex());
    }
    let mut server = command.spawn()?;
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
    let auth = key.map_or_else(Authenticator::none, Authenticator::new);
    let mut client = DeviceClient::connect(addr, auth, Duration::from_secs(10))
        .context("limen serve did not answer the hello")?;
    client
        .socket()
        .set_read_timeout(Some(Duration::from_millis(20)))?;
    let mut rtt_us = Vec::with_capacity(ticks as usize);
    let (mut lost, mut late) = (0u64, 0u64);
    let start = Instant::now();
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
        let seq = client.send(hip, k * 1000)?;
        loop {
            match client.recv_reply() {
                Some(r)
                    if r.seq == seq && r.flags & limen::bridge::protocol::FLAG_WATCHDOG == 0 =>
                {
                    let us = sent.elapsed().as_secs_f64() * 1e6;
                    rtt_us.push(us);
                    if us > 1000.0 {
                        late += 1;
                    }
                    break;
                }
                Some(_) => {}
                None => {
                    lost += 1;
                    break;
                }
            }
        }
    }
    let stats = client.stats();
    let _ = Command::new("kill")
        .args(["-TERM", &server.id().to_string()])
        .status();
    let _ = server.wait();
    rtt_us.sort_by(f64::total_cmp);
    let at = |q: f64| super::haptics::quantile(&rtt_us, q);
    let get = |name: &str| {
        stats.map_or(0, |f| {
            STATS_NAMES
                .iter()
                .position(|n| *n == name)
                .map_or(0, |k| f[k])
        })
    };
    let drops = STATS_NAMES
        .iter()
        .filter(|n| n.starts_with("drop_"))
        .map(|n| get(n))
        .sum();
    Ok(LoadTest {
        median_us: at(0.5),
        p99_us: at(0.99),
        p999_us: at(0.999),
        max_us: rtt_us.last().copied().unwrap_or(0.0),
        replies: rtt_us.len(),
        lost,
        late,
        server_median_us: get("latency_median_ns") as f64 / 1e3,
        server_p99_us: get("latency_p99_ns") as f64 / 1e3,
        server_max_us: get("latency_max_ns") as f64 / 1e3,
        drops,
    })
}
