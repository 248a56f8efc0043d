//! `limen view`: a local web server with a live 3D view of a running session.
//!
//! A simulation thread runs the scripted sessions closed loop at real time and publishes
//! the latest state; the page (web/, with three.js vendored in web/vendor; all embedded
//! in the binary at build time) loads the whole cloud once (`/cloud.bin`), then follows a
//! server-sent-events stream (`/events`) at screen rate. Only `std`: a thread per
//! connection, HTTP/1.1 GET only, bound to 127.0.0.1 by default.

use std::io::{BufRead, BufReader, Write};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::path::{Component, Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use clap::Args;
use limen::arm::{ArmModel, LoadedArm, Side, Surface, UrdfArm};
use limen::haptics::{
    DeviceMapping, Neighbourhood, ProxyParams, RendererChoice, Teleoperator, TickConfig, TickOutput,
};
use limen::retrieval::LocalRetrieval;
use limen::sampling::{sample_boundary, JointLimitCloud};
use limen::simulation::{scripts, ClosedLoop};

use super::load_arm;
use super::view_json::{point, range_deg, round, to_json, Frame, Meta, SurfaceMeta};

#[derive(Args, Debug)]
pub struct ViewArgs {
    /// Address to serve on; port 0 picks a free one (printed on start).
    #[arg(long, default_value = "127.0.0.1")]
    bind: String,
    /// Port.
    #[arg(long, short, default_value_t = 8080)]
    port: u16,
    /// Cloud spacing w: metres or with a unit.
    #[arg(long, value_parser = super::parse_length, default_value = "2mm", value_name = "W")]
    spacing: f64,
    /// Serve the page from this folder instead of the copy built into limen (for working
    /// on it: the repository's `web/`).
    #[arg(long, value_name = "DIR")]
    web: Option<PathBuf>,
    /// Stop after this many seconds (default: run until interrupted).
    #[arg(long, value_name = "S")]
    seconds: Option<f64>,
    /// Arm model file (TOML, as `limen info` prints); default: the built-in youBot.
    #[arg(long, value_name = "FILE")]
    arm: Option<PathBuf>,
}

/// What the page needs once: the cloud as binary, and its description; where the page's
/// files come from (none: the copy built into limen).
struct Static {
    cloud_bin: Vec<u8>,
    meta_json: String,
    web: Option<PathBuf>,
}

/// The page's files, embedded at build time: (path, bytes).
const PAGE: [(&str, &[u8]); 5] = [
    ("index.html", include_bytes!("../../web/index.html")),
    ("main.js", include_bytes!("../../web/main.js")),
    (
        "vendor/three/three.module.js",
        include_bytes!("../../web/vendor/three/three.module.js"),
    ),
    (
        "vendor/three/three.core.js",
        include_bytes!("../../web/vendor/three/three.core.js"),
    ),
    (
        "vendor/three/addons/controls/OrbitControls.js",
        include_bytes!("../../web/vendor/three/addons/controls/OrbitControls.js"),
    ),
];

pub fn run_view(args: ViewArgs) -> Result<()> {
    if let Some(web) = &args.web {
        if !web.join("index.html").is_file() {
            bail!(
                "{}: no index.html; pass the repository's web/ folder, or leave --web out for the page built into limen",
                web.display()
            );
        }
    }
    if let Some(whole) = super::whole::whole_arm_file(args.arm.as_ref())? {
        let whole: &'static limen::arm::LoadedWholeArm = Box::leak(Box::new(whole));
        return super::whole_view::run(
            whole,
            &args.bind,
            args.port,
            args.web.clone(),
            args.seconds,
        );
    }
    let loaded: &'static LoadedArm = Box::leak(Box::new(load_arm(args.arm.as_ref())?));
    let arm: &'static UrdfArm = &loaded.arm;
    let web = args.web;
    let cloud: &'static JointLimitCloud = Box::leak(Box::new(sample_boundary(arm, args.spacing)?));
    let deadline = args
        .seconds
        .map(|s| Instant::now() + Duration::from_secs_f64(s.max(0.0)));
    // The arm file's device mapping, as `demo` and `simulate` use it.
    let config = TickConfig::for_arm(limen::haptics::DevicePreset::OMNI, &loaded.device)?;
    let served = serve_page(
        arm,
        cloud,
        &config.mapping,
        &args.bind,
        args.port,
        web,
        deadline,
    )?;
    {
        let frame = Arc::clone(&served.frame);
        std::thread::Builder::new()
            .name("simulation".into())
            .spawn(move || simulate(arm, cloud, &config, &frame))?;
    }
    println!(
        "limen view: open http://{}/ in a browser ({} points, w = {} mm)",
        served.addr,
        cloud.len(),
        cloud.spacing_m() * 1e3
    );
    std::io::stdout().flush()?;
    served
        .accepting
        .join()
        .map_err(|_| anyhow::anyhow!("the view's server thread panicked"))
}

/// A page being served: where, and the slot of the latest frame its stream sends.
pub(super) struct Served {
    /// The address it listens on.
    pub addr: SocketAddr,
    /// The latest frame, as [`frame_json`] makes it.
    pub frame: Arc<Mutex<String>>,
    /// The thread taking connections; it ends at the deadline.
    pub accepting: std::thread::JoinHandle<()>,
}

/// Serve the live view of `cloud` on `bind:port` (until `deadline`, or for good) from a
/// thread of its own: the page (built in, or from `web`), the cloud and the stream of
/// whatever is put in the returned frame slot.
pub(super) fn serve_page(
    arm: &UrdfArm,
    cloud: &JointLimitCloud,
    mapping: &DeviceMapping,
    bind: &str,
    port: u16,
    web: Option<PathBuf>,
    deadline: Option<Instant>,
) -> Result<Served> {
    serve_statics(
        cloud_bin(cloud),
        meta_json(arm, cloud, mapping),
        bind,
        port,
        web,
        deadline,
    )
}

/// Serve the page with `cloud_bin` (the `/cloud.bin` of [`cloud_bin`]) and `meta_json`
/// (the `/meta.json`), as [`serve_page`].
pub(super) fn serve_statics(
    cloud_bin: Vec<u8>,
    meta_json: String,
    bind: &str,
    port: u16,
    web: Option<PathBuf>,
    deadline: Option<Instant>,
) -> Result<Served> {
    let statics = Arc::new(Static {
        cloud_bin,
        meta_json,
        web,
    });
    let frame = Arc::new(Mutex::new(String::from(NO_FRAME)));
    let listener = TcpListener::bind((bind, port))
        .with_context(|| format!("cannot listen on {bind}:{port}"))?;
    let addr: SocketAddr = listener.local_addr()?;
    listener.set_nonblocking(true)?;
    let accepting = {
        let frame = Arc::clone(&frame);
        std::thread::Builder::new()
            .name("view".into())
            .spawn(move || accept(&listener, &statics, &frame, deadline))?
    };
    Ok(Served {
        addr,
        frame,
        accepting,
    })
}

/// Turn the monitor's latest tick into the page's frame (`make` gives its JSON from the
/// tick's count and the tick) about 60 times a second, on a thread of its own, until
/// `stop`: the bridge's ticks on the page.
pub(super) fn follow_monitor(
    served: &Served,
    monitor: &'static limen::bridge::Monitor,
    stop: Arc<std::sync::atomic::AtomicBool>,
    make: impl Fn(u64, &TickOutput) -> String + Send + 'static,
) -> Result<()> {
    let frame = Arc::clone(&served.frame);
    std::thread::Builder::new()
        .name("view-frames".into())
        .spawn(move || {
            let mut shown = 0;
            while !stop.load(std::sync::atomic::Ordering::Relaxed) {
                if let Some((count, out)) = monitor.latest().filter(|(c, _)| *c != shown) {
                    let json = make(count, &out);
                    if let Ok(mut f) = frame.lock() {
                        *f = json;
                    }
                    shown = count;
                }
                std::thread::sleep(Duration::from_millis(16));
            }
        })?;
    Ok(())
}

/// Take connections until `deadline`, a thread each.
fn accept(
    listener: &TcpListener,
    statics: &Arc<Static>,
    frame: &Arc<Mutex<String>>,
    deadline: Option<Instant>,
) {
    loop {
        if deadline.is_some_and(|d| Instant::now() >= d) {
            return;
        }
        match listener.accept() {
            Ok((stream, _)) => {
                let (statics, frame) = (Arc::clone(statics), Arc::clone(frame));
                let _ = std::thread::Builder::new()
                    .name("http".into())
                    .spawn(move || {
                        let _ = serve(stream, &statics, &frame, deadline);
                    });
            }
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {
                std::thread::sleep(Duration::from_millis(10))
            }
            Err(_) => return,
        }
    }
}

/// The scripted sessions, closed loop with a simulated hand, at real time; the latest
/// state as JSON in `frame`, about 60 times a second.
fn simulate(
    arm: &'static UrdfArm,
    cloud: &'static JointLimitCloud,
    config: &TickConfig,
    frame: &Mutex<String>,
) {
    let choice = RendererChoice::Cloud(Neighbourhood::Table);
    let params = ProxyParams::for_spacing(cloud.spacing_m());
    let Ok(renderer) = choice.build(arm, Some(cloud), &params) else {
        return;
    };
    let Ok(mut teleop) = Teleoperator::new(arm, renderer, config.clone()) else {
        return;
    };
    let Ok(retrieval) = LocalRetrieval::new(arm, cloud, 0.02) else {
        return;
    };
    let sessions = scripts(arm, cloud);
    let dt = config.period_s;
    let started = Instant::now();
    let mut ticks = 0u64;
    loop {
        for script in &sessions {
            let mut closed_loop = ClosedLoop::start(&mut teleop, &script.start_in_robot);
            let steps = (script.duration_s() / dt) as usize;
            for k in 0..steps {
                let (target, _) = script.target_at(k as f64 * dt);
                let out = closed_loop.step(&mut teleop, &target);
                ticks += 1;
                if ticks % 16 == 0 {
                    let json =
                        frame_json(arm, cloud, &retrieval, config, &out, &script.name, ticks);
                    if let Ok(mut f) = frame.lock() {
                        *f = json;
                    }
                    // Real time: wait until the wall clock catches up with the ticks.
                    let due = started + Duration::from_secs_f64(ticks as f64 * dt);
                    if let Some(wait) = due.checked_duration_since(Instant::now()) {
                        std::thread::sleep(wait);
                    }
                }
            }
        }
    }
}

fn hex(s: Surface) -> String {
    let c = limen::figures::surface_colour(s);
    format!("#{:02x}{:02x}{:02x}", c.0, c.1, c.2)
}

fn meta_json(arm: &UrdfArm, cloud: &JointLimitCloud, mapping: &DeviceMapping) -> String {
    let table = cloud.surface_table();
    let surfaces = table
        .surfaces()
        .map(|s| SurfaceMeta {
            code: s.code(),
            name: table.label(s),
            colour: hex(s),
            count: cloud.count(s),
        })
        .collect();
    // Each limited joint's range, degrees, in the arm's joint values (URDF).
    let limits_deg = (0..arm.joint_count())
        .map(|j| {
            let (mut lo, mut hi) = (f64::NEG_INFINITY, f64::INFINITY);
            for l in arm.limits().iter().filter(|l| l.joint == j) {
                match l.side {
                    Side::Min => lo = lo.max(l.bound_rad),
                    Side::Max => hi = hi.min(l.bound_rad),
                }
            }
            range_deg(lo, hi)
        })
        .collect();
    to_json(&Meta {
        frame: cloud.frame(),
        spacing_m: cloud.spacing_m(),
        points: cloud.len(),
        surfaces,
        limits_deg,
        joint_names: (0..arm.joint_count()).map(|j| arm.joint_name(j)).collect(),
        device_scale: mapping.scale,
    })
}

/// `u32 n`, `n x 3 f32` positions (metres, arm frame), `n u8` surface codes; little-endian.
fn cloud_bin(cloud: &JointLimitCloud) -> Vec<u8> {
    let n = cloud.len();
    let mut out = Vec::with_capacity(4 + 13 * n);
    out.extend_from_slice(&(n as u32).to_le_bytes());
    for p in cloud.positions() {
        for c in p {
            out.extend_from_slice(&(*c as f32).to_le_bytes());
        }
    }
    out.extend(cloud.surfaces().iter().map(|s| s.code()));
    out
}

/// One frame of the stream: the tick's HIP, proxy, force, joints, active limits, the arm's
/// joint origins and the local cloud, as JSON.
pub(super) fn frame_json(
    arm: &UrdfArm,
    cloud: &JointLimitCloud,
    retrieval: &LocalRetrieval<'_, UrdfArm>,
    config: &TickConfig,
    out: &TickOutput,
    session: &str,
    ticks: u64,
) -> String {
    let proxy = out.proxy_in_robot;
    let q = out.command.actuated();
    let mut frame = Frame::of(out, config, session, ticks);
    for i in retrieval
        .around(&limen::arm::feasible_configuration_near(arm, &proxy), 0.02)
        .points(cloud)
    {
        if (cloud.position(i) - proxy).norm() <= 0.02 && frame.local.len() < 3 * 3000 {
            frame
                .local
                .extend(cloud.positions()[i].iter().map(|c| round(*c, 4)));
        }
    }
    // The arm drawn from its chain: every joint origin and the commanded point.
    frame.joints = arm
        .link_points(&q)
        .iter()
        .map(|p| point(&p.coords))
        .collect();
    let table = arm.surfaces();
    frame.active = out
        .active
        .iter()
        .map(|s| table.label(s).to_string())
        .collect();
    frame.theta_deg = (0..arm.joint_count())
        .map(|j| round(out.command.theta_rad[j].to_degrees(), 2))
        .collect();
    to_json(&frame)
}

fn serve(
    stream: TcpStream,
    statics: &Static,
    frame: &Mutex<String>,
    deadline: Option<Instant>,
) -> std::io::Result<()> {
    stream.set_nonblocking(false)?;
    stream.set_read_timeout(Some(Duration::from_secs(5)))?;
    let mut reader = BufReader::new(stream.try_clone()?);
    let mut request = String::new();
    reader.read_line(&mut request)?;
    // Skip the headers.
    let mut line = String::new();
    while reader.read_line(&mut line)? > 2 {
        line.clear();
    }
    let mut words = request.split_whitespace();
    let (method, target) = (words.next().unwrap_or(""), words.next().unwrap_or("/"));
    let mut stream = stream;
    if method != "GET" {
        return respond(
            &mut stream,
            "405 Method Not Allowed",
            "text/plain",
            b"GET only\n",
        );
    }
    let path = target.split('?').next().unwrap_or("/");
    match path {
        "/events" => events(&mut stream, frame, deadline),
        "/cloud.bin" => respond(
            &mut stream,
            "200 OK",
            "application/octet-stream",
            &statics.cloud_bin,
        ),
        "/meta.json" => respond(
            &mut stream,
            "200 OK",
            "application/json",
            statics.meta_json.as_bytes(),
        ),
        "/frame.json" => {
            let f = frame.lock().map(|f| f.clone()).unwrap_or_default();
            respond(&mut stream, "200 OK", "application/json", f.as_bytes())
        }
        _ => {
            let relative = if path == "/" {
                "index.html"
            } else {
                path.trim_start_matches('/')
            };
            let rel = Path::new(relative);
            if rel.components().any(|c| !matches!(c, Component::Normal(_))) {
                return respond(&mut stream, "400 Bad Request", "text/plain", b"bad path\n");
            }
            let body = match &statics.web {
                Some(web) => std::fs::read(web.join(rel)).ok(),
                None => PAGE
                    .iter()
                    .find(|(name, _)| Path::new(name) == rel)
                    .map(|(_, bytes)| bytes.to_vec()),
            };
            match body {
                Some(body) => respond(&mut stream, "200 OK", content_type(rel), &body),
                None => respond(&mut stream, "404 Not Found", "text/plain", b"not found\n"),
            }
        }
    }
}

fn content_type(path: &Path) -> &'static str {
    match path.extension().and_then(|e| e.to_str()) {
        Some("html") => "text/html; charset=utf-8",
        Some("js") | Some("mjs") => "text/javascript; charset=utf-8",
        Some("css") => "text/css",
        Some("json") => "application/json",
        _ => "application/octet-stream",
    }
}

fn respond(stream: &mut TcpStream, status: &str, kind: &str, body: &[u8]) -> std::io::Result<()> {
    write!(
        stream,
        "HTTP/1.1 {status}\r\nContent-Type: {kind}\r\nContent-Length: {}\r\nCache-Control: no-cache\r\nConnection: close\r\n\r\n",
        body.len()
    )?;
    stream.write_all(body)?;
    stream.flush()
}

/// The frame before the first tick: an empty object for `/frame.json`, and nothing on
/// `/events` (a page that connects while the renderer is still being built must not get
/// a frame without fields).
const NO_FRAME: &str = "{}";

/// Server-sent events: the latest frame about 60 times a second, from the first tick on,
/// until the page goes.
fn events(
    stream: &mut TcpStream,
    frame: &Mutex<String>,
    deadline: Option<Instant>,
) -> std::io::Result<()> {
    write!(
        stream,
        "HTTP/1.1 200 OK\r\nContent-Type: text/event-stream\r\nCache-Control: no-cache\r\nConnection: keep-alive\r\n\r\n"
    )?;
    let mut last = String::new();
    loop {
        if deadline.is_some_and(|d| Instant::now() >= d) {
            return Ok(());
        }
        let f = frame.lock().map(|f| f.clone()).unwrap_or_default();
        if f != last && f != NO_FRAME && !f.is_empty() {
            write!(stream, "data: {f}\n\n")?;
            stream.flush()?;
            last = f;
        }
        std::thread::sleep(Duration::from_millis(16));
    }
}
