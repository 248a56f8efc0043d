//! `limen simulate`, `limen demo` and `limen bench`: the haptic side of the tool.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use clap::Args;
use limen::arm::{feasible_configuration_near, ArmModel, LoadedArm};
use limen::haptics::accuracy::{measure, AccuracyOptions};
use limen::haptics::{Neighbourhood, Renderer, RendererChoice, Teleoperator, TickOutput};
use limen::io::{write_atomically, write_cloud, Encoding};
use limen::simulation::{
    run, scripts, session_stream, write_ticks_csv, CommandMotion, Script, SessionSummary,
};
use nalgebra::Point3;

use super::options::parse_renderer;
pub use super::options::HapticArgs;
use super::{load_arm, table::read_rows};

#[derive(Args, Debug)]
pub struct SimulateArgs {
    /// The stylus: a CSV of samples `t,x,y,z` (seconds and metres in the device frame, one
    /// per servo tick; a header row is optional), or a ROS 2 bag (FILE.mcap) with --topic.
    #[arg(long, short, value_name = "FILE")]
    input: PathBuf,
    /// The bag's stylus topic (geometry_msgs/msg/PoseStamped or PointStamped), resampled
    /// onto the servo ticks (docs/ROS.md).
    #[arg(long, value_name = "NAME")]
    topic: Option<String>,
    /// The axes of the bag's stylus: openhaptics (x right, y up, z towards the operator)
    /// or ros (REP 103 on the device's base: x towards the operator, y left, z up).
    #[arg(long, default_value = "openhaptics", value_name = "FRAME")]
    device_frame: String,
    /// CSV to write, one row per tick (columns in docs/CLI.md).
    #[arg(long, short, value_name = "FILE")]
    output: PathBuf,
    /// Also write the session as a ROS 2 bag (MCAP; topics in docs/ROS.md).
    #[arg(long, value_name = "FILE.mcap")]
    record: Option<PathBuf>,
    /// Renderer.
    /// Renderer: cloud (the paper's, constant-time table), cloud-tree, cloud-kdtree, exact.
    #[arg(long, value_parser = parse_renderer, default_value = "cloud", value_name = "NAME")]
    renderer: RendererChoice,
    #[command(flatten)]
    haptic: HapticArgs,
}

/// The stylus samples of a `t,x,y,z` CSV (device frame).
fn read_hips(path: &std::path::Path) -> Result<Vec<Point3<f64>>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let rows = read_rows(&text, &[&["t", "t_s"], &["x"], &["y"], &["z"]])?;
    if rows.is_empty() {
        bail!(
            "{}: no samples; expected rows of t,x,y,z (seconds, metres, device frame)",
            path.display()
        );
    }
    Ok(rows
        .iter()
        .map(|(_, v)| Point3::new(v[1], v[2], v[3]))
        .collect())
}

/// The stylus of `--input`: a CSV, or a bag's `--topic` resampled at `period_s`.
fn stylus_input(args: &SimulateArgs, period_s: f64) -> Result<Vec<Point3<f64>>> {
    if super::record::is_sqlite_bag(&args.input) {
        return Err(super::record::sqlite_bag(&args.input));
    }
    let folder = if args.input.is_dir() {
        super::record::bag_in_folder(&args.input)?
    } else {
        None
    };
    if let Some(bag) = folder
        .as_ref()
        .or(super::record::is_bag(&args.input).then_some(&args.input))
    {
        return super::record::stylus_from_bag(
            bag,
            args.topic.as_deref(),
            &args.device_frame,
            period_s,
        );
    }
    if args.topic.is_some() {
        bail!(
            "--topic is for a ROS 2 bag (--input FILE.mcap); {} is read as CSV",
            args.input.display()
        );
    }
    read_hips(&args.input)
}

pub fn run_simulate(args: SimulateArgs) -> Result<()> {
    super::record::check_record_path(args.record.as_deref())?;
    if let Some(whole) = super::whole::whole_arm_file(args.haptic.arm.as_ref())? {
        let period = args.haptic.config_for(&whole.device)?.period_s;
        let hips = stylus_input(&args, period)?;
        return super::whole::run_simulate(
            &whole,
            &args.haptic,
            &hips,
            &args.output,
            args.record.as_deref(),
        );
    }
    let loaded = load_arm(args.haptic.arm.as_ref())?;
    let arm = &loaded.arm;
    let config = args.haptic.config(&loaded)?;
    let hips = stylus_input(&args, config.period_s)?;
    let mapping = config.mapping.clone();
    let period = config.period_s;
    let cloud = args.haptic.sample_for(arm, args.renderer)?;
    let renderer = args
        .renderer
        .build(arm, cloud.as_ref(), &args.haptic.proxy_params())?;
    let ticks = replay(Teleoperator::new(arm, renderer, config)?, &hips);
    write_atomically(&args.output, |out| {
        write_ticks_csv(out, arm, &ticks, period)
    })?;
    if let Some(record) = &args.record {
        super::record::record_positioned(
            record,
            &loaded,
            &mapping,
            cloud.as_ref(),
            &[("simulate", &ticks)],
            period,
        )?;
    }
    let mut motion = CommandMotion::default();
    for t in &ticks {
        motion.observe(arm, t, period);
    }
    let contact = ticks.iter().filter(|t| !t.active.is_empty()).count();
    let peak = ticks
        .iter()
        .map(|t| t.force_in_device_n.norm())
        .fold(0.0, f64::max);
    let invalid = ticks.iter().filter(|t| !t.input_valid).count();
    println!(
        "{} ticks ({:.3} s at {} Hz) with the {} renderer: {} in contact with a limit, peak force {:.2} N, {} invalid samples held",
        ticks.len(),
        ticks.len() as f64 * period,
        (1.0 / period).round(),
        args.renderer,
        contact,
        peak,
        invalid
    );
    println!(
        "robot command: fastest joint at {:.0}% of its velocity limit, {:.0}% of its acceleration limit, largest step {:.3} deg, arm lagged the proxy by up to {:.1} mm",
        motion.peak_velocity_ratio * 100.0,
        motion.peak_acceleration_ratio * 100.0,
        motion.peak_step_rad.to_degrees(),
        motion.peak_lag_m * 1e3
    );
    println!("wrote {}", args.output.display());
    if let Some(record) = &args.record {
        println!("wrote {}", record.display());
    }
    Ok(())
}

/// Replay `hips` with the robot starting at rest lined up with the first usable sample.
fn replay<A: ArmModel + ?Sized, R: Renderer>(
    mut teleop: Teleoperator<'_, A, R>,
    hips: &[Point3<f64>],
) -> Vec<TickOutput> {
    let mapping = teleop.config().mapping.clone();
    if let Some(first) = hips
        .iter()
        .map(|h| mapping.robot_from_device(h))
        .find(|p| p.coords.iter().all(|c| c.is_finite()))
    {
        teleop.place_robot(&feasible_configuration_near(teleop.arm(), &first));
    }
    hips.iter().map(|h| teleop.tick(h)).collect()
}

#[derive(Args, Debug)]
pub struct DemoArgs {
    /// Folder for the cloud and the tick logs (created if missing).
    #[arg(long, short, default_value = "limen-demo", value_name = "DIR")]
    out: PathBuf,
    /// With an arm file that positions with all joints: a three-joint arm file of the same
    /// arm, to report how much farther the point goes before a limit is felt.
    #[arg(long, value_name = "ARM_FILE")]
    compare: Option<PathBuf>,
    /// Also write the sessions as one ROS 2 bag (MCAP; topics in docs/ROS.md): those of the
    /// cloud renderer one after another, a second apart, each named on /limen/session.
    #[arg(long, value_name = "FILE.mcap")]
    record: Option<PathBuf>,
    #[command(flatten)]
    haptic: HapticArgs,
}

pub fn run_demo(args: DemoArgs) -> Result<()> {
    super::record::check_record_path(args.record.as_deref())?;
    if let Some(whole) = super::whole::whole_arm_file(args.haptic.arm.as_ref())? {
        return super::whole::run_demo(
            &whole,
            &args.haptic,
            &args.out,
            args.compare.as_ref(),
            args.record.as_deref(),
        );
    }
    if args.compare.is_some() {
        bail!(
            "--compare is for an arm file that positions with all joints (positioning = \"all\")"
        );
    }
    let loaded = load_arm(args.haptic.arm.as_ref())?;
    let arm = &loaded.arm;
    let config = args.haptic.config(&loaded)?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;
    println!(
        "limen demo: feel the joint limits of the {} through a haptic device.",
        arm.name()
    );
    println!(
        "  1. sample each joint-limit surface as a point cloud (w = {} mm)",
        args.haptic.spacing * 1e3
    );
    println!("  2. fetch the part of the cloud near the arm's configuration, in joint space");
    println!(
        "  3. a proxy slides on it; the spring to the stylus is the force ({}, {} N/m)",
        config.device.name, config.stiffness_n_per_m
    );
    println!("A simulated hand pushes into every limit surface, holds, slides, crosses an edge and backs out, at 1 kHz,");
    println!("with the sampled renderer (cloud) and the exact one (no samples) for comparison.\n");
    let started = Instant::now();
    let cloud = args.haptic.sample(arm)?;
    let stem = loaded
        .path
        .as_ref()
        .and_then(|p| p.file_stem())
        .map_or("youbot".to_string(), |s| s.to_string_lossy().into_owned());
    let cloud_path = args.out.join(format!("{stem}-joint-limits.ply"));
    write_cloud(&cloud_path, &cloud, Encoding::Binary)?;
    println!(
        "sampled {} points in {:.0} ms; {}",
        cloud.len(),
        started.elapsed().as_secs_f64() * 1e3,
        cloud
            .unreachable()
            .iter()
            .map(|u| format!(
                "{} never reached by the IK",
                cloud.surface_table().label(u.surface)
            ))
            .collect::<Vec<_>>()
            .join(", ")
    );
    let sessions = scripts(arm, &cloud);
    let choices = [
        RendererChoice::Cloud(Neighbourhood::Table),
        RendererChoice::Exact,
    ];
    let mut renderers = Vec::new();
    for choice in choices {
        renderers.push(choice.build(arm, Some(&cloud), &args.haptic.proxy_params())?);
    }
    println!();
    let width = sessions
        .iter()
        .map(|s| s.name.len())
        .max()
        .unwrap_or(7)
        .max(10);
    println!(
        "{:<width$} {:<6} {:>9} {:>8} {:>9} {:>11} {:>8} {:>10} {:>7} {:>7} {:>7}",
        "session",
        "render",
        "depth mm",
        "peak N",
        "at limit",
        "cmd inside",
        "losses",
        "overshoot",
        "vel %",
        "acc %",
        "lag mm"
    );
    let mut all = Vec::new();
    let mut recorded: Vec<(&str, Vec<TickOutput>)> = Vec::new();
    #[cfg(feature = "figures")]
    let mut plots: Vec<PathBuf> = Vec::new();
    for script in &sessions {
        for (k, renderer) in renderers.iter_mut().enumerate() {
            let (log, summary) = run(
                &mut Teleoperator::new(arm, renderer, config.clone())?,
                script,
            );
            print_row(&summary, width);
            let path = args
                .out
                .join(format!("ticks-{}-{}.csv", script.name, summary.renderer));
            write_atomically(&path, |out| {
                write_ticks_csv(out, arm, &log, config.period_s)
            })?;
            #[cfg(feature = "figures")]
            plots.extend(session_figures(
                arm,
                &log,
                &args.out,
                &format!("{}-{}", script.name, summary.renderer),
                config.period_s,
            )?);
            all.push(summary);
            // The first renderer is the paper's, over the cloud.
            if k == 0 && args.record.is_some() {
                recorded.push((&script.name, log));
            }
        }
    }
    if let Some(record) = &args.record {
        let sessions: Vec<(&str, &[TickOutput])> =
            recorded.iter().map(|(n, l)| (*n, l.as_slice())).collect();
        super::record::record_positioned(
            record,
            &loaded,
            &config.mapping,
            Some(&cloud),
            &sessions,
            config.period_s,
        )?;
        println!(
            "recorded the {} sessions of the cloud renderer in {}",
            sessions.len(),
            record.display()
        );
    }
    let options = AccuracyOptions {
        probes: 200,
        paths: 10,
        ..AccuracyOptions::default()
    };
    let acc = measure(arm, &cloud, &options)?;
    println!(
        "depth: how far the stylus went beyond the felt surface (robot frame); losses: contact lost while pushing;\novershoot: peak force over the settled force while pushing in (oscillation after contact);\nvel %, acc %: the robot command's fastest joint against its velocity ({:.0} deg/s) and acceleration ({:.0} deg/s^2) limit;\nlag: how far the arm trailed the proxy's configuration",
        arm.rate_limit(0).max_velocity_rad_s.to_degrees(),
        arm.rate_limit(0).max_acceleration_rad_s2.to_degrees()
    );
    println!();
    println!(
        "sampled vs exact, {} probes away from edges: felt surface within {:.3} mm of the boundary (p95 {:.3}), force within {:.2} deg of the normal; at {} convex edges, force within {:.2} deg of the exact renderer's",
        acc.felt_surface_m.count,
        acc.felt_surface_m.max * 1e3,
        acc.felt_surface_m.p95 * 1e3,
        acc.force_angle_deg.max,
        acc.edge_force_angle_deg.count,
        acc.edge_force_angle_deg.max
    );
    println!(
        "force continuity at 50 mm/s, largest change from one tick to the next: sliding {:.3} N (exact {:.3} N), across an edge {:.3} N (exact {:.3} N)",
        acc.slide_jump_n.0, acc.slide_jump_n.1, acc.edge_jump_n.0, acc.edge_jump_n.1
    );
    let inside = all.iter().all(|s| s.worst_command_violation_rad <= 1e-9);
    println!(
        "robot command within every limit in every session: {}",
        if inside { "yes" } else { "NO" }
    );
    let followable = all.iter().all(|s| {
        s.motion.peak_velocity_ratio <= 1.0 + 1e-9 && s.motion.peak_acceleration_ratio <= 1.0 + 1e-9
    });
    println!(
        "robot command within every joint's velocity and acceleration limits in every session: {}",
        if followable { "yes" } else { "NO" }
    );
    print_not_felt(arm, &sessions, &all);
    #[cfg(feature = "figures")]
    {
        let figures = args.out.join("figures");
        std::fs::create_dir_all(&figures)?;
        let set = limen::figures::paper_figures(arm, &cloud, &figures)?;
        println!(
            "\nwrote the paper's Figs. 8 to 16 ({} files) to {} and {} session plots to {}",
            set.files.len(),
            figures.display(),
            plots.len(),
            args.out.join("plots").display()
        );
    }
    println!(
        "wrote {} and {} tick logs to {}",
        cloud_path.display(),
        all.len(),
        args.out.display()
    );
    if !inside {
        bail!("a joint command left the limits");
    }
    if !followable {
        bail!("a joint command exceeded a velocity or acceleration limit");
    }
    Ok(())
}

/// Which sessions never had the limit they are named after active, with why, so that the
/// demo does not count them as exercised.
fn print_not_felt<A: ArmModel + ?Sized>(arm: &A, sessions: &[Script], all: &[SessionSummary]) {
    // A base joint whose range is a turn or more has its limits a turn round the base from
    // the start the inverse kinematics gives: its sessions would have to circle.
    let (lo, hi) = limen::haptics::base_range(arm);
    let whole_turn = hi - lo >= std::f64::consts::TAU - 1e-9;
    let mut missed: Vec<String> = Vec::new();
    for script in sessions {
        let renderers: Vec<&str> = all
            .iter()
            .filter(|s| s.name == script.name && !s.felt_surface)
            .map(|s| s.renderer)
            .collect();
        if renderers.is_empty() {
            continue;
        }
        let why = if whole_turn && limen::haptics::base_limit(arm, script.surface).is_some() {
            "a turn or more round the base from where the session starts"
        } else {
            "another limit or the reach held the proxy first"
        };
        missed.push(format!("{} ({}: {why})", script.name, renderers.join(", ")));
    }
    if missed.is_empty() {
        println!("every session felt the limit it is named after");
    } else {
        println!("not felt, so not exercised: {}", missed.join("; "));
    }
}

fn print_row(s: &SessionSummary, width: usize) {
    println!(
        "{:<width$} {:<6} {:>9.2} {:>8.2} {:>8.2}s {:>11} {:>8} {:>9.1}% {:>7.1} {:>7.1} {:>7.2}",
        s.name,
        s.renderer,
        s.peak_penetration_m * 1e3,
        s.peak_force_n,
        s.time_at_limit_s,
        if s.worst_command_violation_rad <= 1e-9 {
            "yes"
        } else {
            "NO"
        },
        s.contact_losses,
        s.overshoot * 100.0,
        s.motion.peak_velocity_ratio * 100.0,
        s.motion.peak_acceleration_ratio * 100.0,
        s.motion.peak_lag_m * 1e3
    );
}

#[derive(Args, Debug)]
pub struct BenchArgs {
    /// Ticks per renderer.
    #[arg(long, default_value_t = 100_000)]
    ticks: usize,
    /// Instead: every arm side by side, in one run: samples and sampling time at
    /// `--spacing`, and the tick with the cloud (table) and exact renderers, and with the
    /// IK numerical; the built-in youBot next to the analytic LevelledArm first.
    #[arg(long, num_args = 1.., value_name = "ARM_FILE")]
    arms: Vec<PathBuf>,
    /// Instead: the bridge load test, 1 kHz device packets from this process to
    /// `limen serve` in another, on loopback.
    #[arg(long)]
    bridge: bool,
    /// Length of the bridge load test, seconds.
    #[arg(long, default_value_t = 60.0, value_name = "S")]
    seconds: f64,
    #[command(flatten)]
    haptic: HapticArgs,
}

/// Latency figures of one renderer, microseconds, and the most points a tick read.
struct Latency {
    name: String,
    median: f64,
    p99: f64,
    p999: f64,
    p9999: f64,
    max: f64,
    per_second: f64,
    max_visits: usize,
}

pub fn run_bench(args: BenchArgs) -> Result<()> {
    if args.bridge {
        return super::serve::run_bridge_bench(args.seconds);
    }
    if !args.arms.is_empty() {
        return bench_arms(&args);
    }
    if let Some(whole) = super::whole::whole_arm_file(args.haptic.arm.as_ref())? {
        return super::whole::run_bench(&whole, &args.haptic, args.ticks);
    }
    let loaded = load_arm(args.haptic.arm.as_ref())?;
    let arm = &loaded.arm;
    let config = args.haptic.config(&loaded)?;
    let cloud = args.haptic.sample(arm)?;
    // The HIP stream: the demo's sessions, recorded once with the exact renderer.
    let stream = session_stream(arm, &cloud, &config)?;
    if stream.is_empty() {
        bail!("no sessions to replay");
    }
    let n = args.ticks.max(1);
    println!(
        "tick latency over {n} ticks of the demo's sessions (w = {} mm, {}); the 1 kHz loop allows 1000 us",
        cloud.spacing_m() * 1e3,
        config.device.name
    );
    let mut rows = Vec::new();
    // Baseline measured in the same run: one inverse kinematics call per tick.
    rows.push(time_ticks("baseline: IK only", n, &stream, |h| {
        let p = config.mapping.robot_from_device(h);
        std::hint::black_box(limen::arm::ArmModel::inverse(arm, &p).is_ok());
        0
    }));
    // Room for every proxy up front: a push that grew the vector inside a timed tick
    // would put the copy (up to a few hundred microseconds) into the table's worst tick.
    let (mut proxies, mut table_bound) = (Vec::with_capacity(n), None);
    for choice in RendererChoice::ALL {
        let renderer = choice.build(arm, Some(&cloud), &args.haptic.proxy_params())?;
        let mut t = Teleoperator::new(arm, renderer, config.clone())?;
        let record = choice == RendererChoice::Cloud(Neighbourhood::Table);
        if record {
            table_bound = t.renderer().visit_bound();
        }
        rows.push(time_ticks(choice.label(), n, &stream, |h| {
            let out = std::hint::black_box(t.tick(h));
            if record && proxies.len() < n {
                proxies.push((out.proxy_in_robot, out.command.theta_rad[0]));
            }
            t.renderer().points_visited()
        }));
    }
    let table = rows
        .iter()
        .find(|r| r.name == RendererChoice::Cloud(Neighbourhood::Table).label())
        .map_or(1.0, |r| r.median);
    println!(
        "\n{:<20} {:>10} {:>10} {:>10} {:>10} {:>10} {:>11} {:>10} {:>14}",
        "renderer",
        "median us",
        "p99 us",
        "p99.9 us",
        "p99.99 us",
        "max us",
        "ticks/s",
        "max points",
        "median / table"
    );
    for r in &rows {
        println!(
            "{:<20} {:>10.2} {:>10.2} {:>10.2} {:>10.2} {:>10.1} {:>11.0} {:>10} {:>14.2}",
            r.name,
            r.median,
            r.p99,
            r.p999,
            r.p9999,
            r.max,
            r.per_second,
            r.max_visits,
            r.median / table
        );
    }
    if let Some(bound) = table_bound {
        println!("(max points: the most cloud points one tick read; the table's bound is {bound})");
    }
    bench_gathers(arm, &cloud, &args.haptic.proxy_params(), &proxies)
}

/// One gather (the local points round a proxy position) through each neighbourhood, at
/// the proxy positions of the table's run: mean and p99 per gather, side by side.
fn bench_gathers<A: ArmModel + ?Sized>(
    arm: &A,
    cloud: &limen::sampling::JointLimitCloud,
    params: &limen::haptics::ProxyParams,
    proxies: &[(Point3<f64>, f64)],
) -> Result<()> {
    use limen::haptics::CloudRenderer;
    // The three in turn, round after round, so that the machine's drift falls on each; the
    // table next to the kd-tree, so that the two in one round are a pair taken together.
    const ROUNDS: usize = 15;
    // Every tenth: consecutive proxies are close, and a tick gathers once per r1 of travel.
    let at: Vec<(Point3<f64>, f64)> = proxies.iter().step_by(10).copied().collect();
    if at.is_empty() {
        return Ok(());
    }
    println!(
        "\none gather, at {} proxy positions of the table's run, {ROUNDS} rounds taken in turn (the points within the gather radius)",
        at.len()
    );
    println!(
        "{:<20} {:>10} {:>10} {:>10} {:>12} {:>16}",
        "neighbourhood", "mean us", "p99 us", "max us", "mean points", "kdtree / this"
    );
    let mut hoods = Vec::new();
    for hood in [
        Neighbourhood::Table,
        Neighbourhood::KdTree,
        Neighbourhood::Tree,
    ] {
        let mut renderer = CloudRenderer::new(
            arm,
            cloud,
            limen::haptics::ProxyParams {
                neighbourhood: hood,
                ..params.clone()
            },
        )?;
        // The proxies' configurations, as the ticks had them.
        let at: Vec<_> = at
            .iter()
            .filter_map(|(p, base)| Some((*p, renderer.configuration_of(p, *base)?)))
            .collect();
        for (p, q) in at.iter().take(100) {
            renderer.gather_at(p, q);
        }
        hoods.push((hood, renderer, at, Vec::new(), 0usize, Vec::new()));
    }
    // The clock's own cost, taken off each timed gather: reading it twice costs about as
    // much as a fast gather on some machines.
    let clock_us = {
        let mut empty: Vec<f64> = (0..1000)
            .map(|_| Instant::now().elapsed().as_secs_f64() * 1e6)
            .collect();
        empty.sort_by(f64::total_cmp);
        quantile(&empty, 0.5)
    };
    for _ in 0..ROUNDS {
        for (_, renderer, at, us, points, round_us) in &mut hoods {
            // A pass to bring back its own data (the other two's ran last), the round's
            // mean from a whole pass untimed, the tail from each gather timed.
            for warming in [true, false] {
                let t = Instant::now();
                for (p, q) in at.iter() {
                    std::hint::black_box(renderer.gather_at(p, q));
                }
                if !warming {
                    round_us.push(t.elapsed().as_secs_f64() * 1e6 / at.len().max(1) as f64);
                }
            }
            for (p, q) in at.iter() {
                let t = Instant::now();
                let found = std::hint::black_box(renderer.gather_at(p, q));
                us.push((t.elapsed().as_secs_f64() * 1e6 - clock_us).max(0.0));
                *points += found;
            }
        }
    }
    let median = |mut v: Vec<f64>| {
        v.sort_by(f64::total_cmp);
        quantile(&v, 0.5)
    };
    let kd_rounds = hoods
        .iter()
        .find(|h| h.0 == Neighbourhood::KdTree)
        .map(|h| h.5.clone())
        .unwrap_or_default();
    let mut rows = Vec::new();
    for (hood, _, _, mut us, points, round_us) in hoods {
        // Paired: the kd-tree's mean over this one's, round by round.
        let faster = kd_rounds.iter().zip(&round_us).map(|(kd, this)| kd / this);
        let faster = median(faster.collect());
        us.sort_by(f64::total_cmp);
        let p99 = quantile(&us, 0.99);
        rows.push((
            hood,
            median(round_us),
            p99,
            us.last().copied().unwrap_or(0.0),
            points as f64 / us.len().max(1) as f64,
            faster,
        ));
    }
    let kd_p99 = rows
        .iter()
        .find(|r| r.0 == Neighbourhood::KdTree)
        .map_or(1.0, |r| r.2);
    for (hood, mean, p99, max, points, faster) in &rows {
        println!(
            "{:<20} {:>10.2} {:>10.2} {:>10.1} {:>12.1} {:>7.2} / {:<7.2}",
            hood.name(),
            mean,
            p99,
            max,
            points,
            faster,
            kd_p99 / p99
        );
    }
    println!("(mean: the median over the rounds of each round's mean, whole rounds untimed; p99 and max: of each gather timed, less the clock's own {:.3} us; kdtree / this: how many times faster than the kd-tree, the median over the rounds of the two means' ratio / at p99; the kd-tree's points include other surfaces' where they overlap)", clock_us);
    Ok(())
}

/// An arm's cloud at `--spacing` and the HIP stream of its demo sessions, and how long
/// both took, milliseconds.
fn arm_sessions<A: ArmModel + Sync + ?Sized>(
    arm: &A,
    config: &limen::haptics::TickConfig,
    args: &BenchArgs,
) -> Result<(limen::sampling::JointLimitCloud, Vec<Point3<f64>>, f64)> {
    let started = Instant::now();
    let cloud = args.haptic.sample(arm)?;
    let stream = session_stream(arm, &cloud, config)?;
    if stream.is_empty() {
        bail!("{}: no sessions to replay", arm.name());
    }
    Ok((cloud, stream, started.elapsed().as_secs_f64() * 1e3))
}

/// One arm's row of `limen bench --arms`, on `cloud` and `stream`; `sampled_ms`: None for
/// a numerical-IK twin that reuses its arm's (measured with the exact renderer only).
#[allow(clippy::too_many_arguments)]
fn bench_arm<A: ArmModel + Sync + ?Sized>(
    label: &str,
    arm: &A,
    ik: &str,
    config: &limen::haptics::TickConfig,
    args: &BenchArgs,
    cloud: &limen::sampling::JointLimitCloud,
    stream: &[Point3<f64>],
    sampled_ms: Option<f64>,
) -> Result<()> {
    let sampling = match sampled_ms {
        Some(ms) => format!("{:>9} {:>8.0}", cloud.len(), ms),
        None => format!("{:>9} {:>8}", "same", "-"),
    };
    let n = args.ticks.max(1);
    let mut cells = Vec::new();
    for choice in [
        RendererChoice::Cloud(Neighbourhood::Table),
        RendererChoice::Exact,
    ] {
        // The cloud renderer reads the base angle of every sample's offset point when it is
        // built: with the IK numerical that is minutes on a large cloud, so the twin is
        // measured with the exact renderer only.
        if sampled_ms.is_none() && choice.needs_cloud() {
            cells.push(format!("{:>7} {:>8} {:>7}", "-", "-", "-"));
            continue;
        }
        let renderer = choice.build(arm, Some(cloud), &args.haptic.proxy_params())?;
        let mut t = Teleoperator::new(arm, renderer, config.clone())?;
        let l = time_ticks(choice.label(), n, stream, |h| {
            std::hint::black_box(t.tick(h));
            t.renderer().points_visited()
        });
        cells.push(format!("{:>7.2} {:>8.2} {:>7.1}", l.median, l.p999, l.max));
    }
    println!(
        "{label:<34} {ik:<10} {sampling}   {}   {}",
        cells[0], cells[1]
    );
    Ok(())
}

/// `limen bench --arms`: every arm side by side.
fn bench_arms(args: &BenchArgs) -> Result<()> {
    println!(
        "every arm, w = {} mm, {} ticks of each arm's own demo sessions per renderer; microseconds",
        args.haptic.spacing * 1e3,
        args.ticks
    );
    println!(
        "(sample ms includes recording the sessions' HIP stream; a numerical-IK twin reuses its arm's cloud and stream)"
    );
    println!(
        "\n{:<34} {:<10} {:>9} {:>8}   {:^24}   {:^24}",
        "arm", "IK", "samples", "ms", "cloud: median p99.9 max", "exact: median p99.9 max"
    );
    let builtin = LoadedArm::youbot();
    let config = args.haptic.config(&builtin)?;
    let analytic = limen::arm::LevelledArm::youbot();
    let (cloud, stream, ms) = arm_sessions(&analytic, &config, args)?;
    let label = "youBot, analytic (LevelledArm)";
    bench_arm(
        label,
        &analytic,
        "closed",
        &config,
        args,
        &cloud,
        &stream,
        Some(ms),
    )?;
    let (cloud, stream, ms) = arm_sessions(&builtin.arm, &config, args)?;
    let label = "youBot, built in (URDF)";
    bench_arm(
        label,
        &builtin.arm,
        "closed",
        &config,
        args,
        &cloud,
        &stream,
        Some(ms),
    )?;
    let mut whole = Vec::new();
    for path in &args.arms {
        if let Some(w) = super::whole::whole_arm_file(Some(path))? {
            whole.push((path, w));
            continue;
        }
        let loaded = LoadedArm::from_file(path)
            .with_context(|| format!("cannot load the arm file {}", path.display()))?;
        let config = args.haptic.config(&loaded)?;
        let name = path
            .file_stem()
            .map_or(String::new(), |s| s.to_string_lossy().into_owned());
        let arm = &loaded.arm;
        let ik = if arm.is_closed_form() {
            "closed"
        } else {
            "numerical"
        };
        let (cloud, stream, ms) = arm_sessions(arm, &config, args)?;
        bench_arm(&name, arm, ik, &config, args, &cloud, &stream, Some(ms))?;
        if arm.is_closed_form() {
            let numerical = arm.with_numerical_ik();
            let label = format!("{name}, IK numerical");
            bench_arm(
                &label,
                &numerical,
                "numerical",
                &config,
                args,
                &cloud,
                &stream,
                None,
            )?;
        }
    }
    if !whole.is_empty() {
        println!("\narms positioned by all joints (the joint-space proxy, no cloud):");
        for (path, w) in &whole {
            println!();
            println!("{}", path.display());
            super::whole::run_bench(w, &args.haptic, args.ticks)?;
        }
    }
    Ok(())
}

fn time_ticks(
    name: &str,
    n: usize,
    stream: &[Point3<f64>],
    mut tick: impl FnMut(&Point3<f64>) -> usize,
) -> Latency {
    let mut us = Vec::with_capacity(n);
    let mut max_visits = 0;
    // Warm up on the first hundred samples.
    for h in stream.iter().take(100) {
        tick(h);
    }
    let started = Instant::now();
    for k in 0..n {
        let h = &stream[k % stream.len()];
        let t = Instant::now();
        let visits = tick(h);
        us.push(t.elapsed().as_secs_f64() * 1e6);
        max_visits = max_visits.max(visits);
    }
    let total = started.elapsed().as_secs_f64();
    us.sort_by(f64::total_cmp);
    let at = |q: f64| quantile(&us, q);
    Latency {
        name: name.to_string(),
        median: at(0.5),
        p99: at(0.99),
        p999: at(0.999),
        p9999: at(0.9999),
        max: us[n - 1],
        per_second: n as f64 / total,
        max_visits,
    }
}

/// The nearest-rank `q` quantile of `sorted` (ascending; 0 when empty).
pub(super) fn quantile(sorted: &[f64], q: f64) -> f64 {
    let n = sorted.len();
    if n == 0 {
        return 0.0;
    }
    sorted[((q * n as f64).ceil() as usize).clamp(1, n) - 1]
}

/// Force and path plots of one session, into `out/plots`.
#[cfg(feature = "figures")]
fn session_figures<A: ArmModel + ?Sized>(
    arm: &A,
    log: &[TickOutput],
    out: &std::path::Path,
    stem: &str,
    period_s: f64,
) -> Result<Vec<PathBuf>> {
    use limen::figures::{session_plots, TickRow};
    let dir = out.join("plots");
    std::fs::create_dir_all(&dir)?;
    let table = arm.surfaces();
    let rows: Vec<TickRow> = log
        .iter()
        .map(|t| TickRow {
            t_s: t.tick as f64 * period_s,
            force_n: t.force_in_device_n.norm(),
            penetration_m: t.penetration_m,
            active: t
                .active
                .iter()
                .map(|s| table.label(s).to_string())
                .collect(),
            hip_in_robot: [t.hip_in_robot.x, t.hip_in_robot.y, t.hip_in_robot.z],
            proxy_in_robot: [t.proxy_in_robot.x, t.proxy_in_robot.y, t.proxy_in_robot.z],
        })
        .collect();
    Ok(session_plots(&rows, &dir, stem)?)
}
