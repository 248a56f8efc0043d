//! `limen demo` and `limen bench` for an arm file that positions with all joints
//! (`positioning = "all"`): the joint-space proxy's sessions, the reach gained over a
//! three-joint arm file, and the tick's latency.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context, Result};
use limen::arm::{home_configuration, ArmFile, ArmModel, LoadedArm, LoadedWholeArm, WholeArm};
use limen::haptics::{
    ExactParams, ExactRenderer, JointSpaceParams, JointSpaceProxy, Renderer, TickConfig,
    WholeArmTeleoperator,
};
use limen::io::write_atomically;
use limen::simulation::{
    orientation_word, reach_along, run_whole, whole_scripts, write_whole_ticks_csv,
};
use nalgebra::{Point3, Vector3};

use super::haptics::{quantile, HapticArgs};

/// The arm file at `path`, when it positions with all joints.
pub fn whole_arm_file(path: Option<&PathBuf>) -> Result<Option<LoadedWholeArm>> {
    let Some(path) = path else {
        return Ok(None);
    };
    match ArmFile::from_file(path)
        .with_context(|| format!("cannot load the arm file {}", path.display()))?
    {
        ArmFile::Whole(w) => Ok(Some(w)),
        ArmFile::Positioned(_) => Ok(None),
    }
}

/// What `limen info` says of an arm positioned by all joints: the chain in order (the
/// order of `home_deg`, of the log's columns and of the bridge's slots), each joint's
/// range, velocity limit, home and whether it is held, and how the orientation is kept.
pub fn describe(arm: &WholeArm) -> String {
    use std::fmt::Write;
    let mut out = String::new();
    let chain = arm.chain();
    let _ = writeln!(out, "{}", arm.name());
    let _ = writeln!(
        out,
        "chain: {} -> {} of {} ({} moving joints), URDF {}",
        chain.root_link,
        chain.tip_link,
        chain.robot,
        arm.dof(),
        arm.urdf_source()
    );
    let p = arm.point_in_tip();
    let _ = writeln!(
        out,
        "commanded point: ({}, {}, {}) m in {}",
        p.x, p.y, p.z, chain.tip_link
    );
    let _ = writeln!(
        out,
        "positioning: all joints (the joint-space proxy); tool orientation {}",
        orientation_word(arm)
    );
    let _ = writeln!(
        out,
        "\njoints in chain order (home_deg, the log's q_ columns and the bridge's slots):"
    );
    let _ = writeln!(
        out,
        "{:<4} {:<28} {:>12} {:>12} {:>12} {:>11} {:>14} {:>7} {:>11}",
        "#",
        "joint",
        "min deg",
        "max deg",
        "home deg",
        "max deg/s",
        "max deg/s^2",
        "driver",
        "offset deg"
    );
    let home = arm.home();
    for (k, j) in arm.joints().iter().enumerate() {
        let deg = |v: f64| {
            if v.is_finite() {
                format!("{:.3}", v.to_degrees())
            } else {
                "none".to_string()
            }
        };
        let _ = writeln!(
            out,
            "{:<4} {:<28} {:>12} {:>12} {:>12.3} {:>11.1} {:>14.1} {:>+7.0} {:>11.3}{}",
            k,
            j.name,
            deg(j.lower_rad),
            deg(j.upper_rad),
            home[k].to_degrees(),
            j.rate.max_velocity_rad_s.to_degrees(),
            j.rate.max_acceleration_rad_s2.to_degrees(),
            j.driver_sign,
            j.driver_offset_rad.to_degrees(),
            if j.held { "  held" } else { "" }
        );
    }
    let at = arm.point_in_root(home);
    let _ = writeln!(
        out,
        "\nat home the point is at ({:.4}, {:.4}, {:.4}) m in {}",
        at.x, at.y, at.z, chain.root_link
    );
    let _ = writeln!(
        out,
        "driver: the controller's convention on the bridge, q_driver = driver * q + offset"
    );
    let _ = writeln!(
        out,
        "limits felt: each joint's ends (joint:min, joint:max), the reach (reach), the orientation tolerance (orientation), a joint's speed or acceleration (speed)"
    );
    out
}

/// A file name for a session: `reach +x` -> `reach-plus-x`, `elbow_joint:max` ->
/// `elbow_joint-max`.
fn slug(name: &str) -> String {
    name.replace(" +", "-plus-")
        .replace(" -", "-minus-")
        .replace([' ', ':'], "-")
}

/// The six directions the reach is measured along.
const DIRECTIONS: [(&str, [f64; 3]); 6] = [
    ("+x", [1.0, 0.0, 0.0]),
    ("-x", [-1.0, 0.0, 0.0]),
    ("+y", [0.0, 1.0, 0.0]),
    ("-y", [0.0, -1.0, 0.0]),
    ("+z", [0.0, 0.0, 1.0]),
    ("-z", [0.0, 0.0, -1.0]),
];

/// `limen demo --arm WHOLE.toml [--compare THREE.toml]`.
pub fn run_demo(
    loaded: &LoadedWholeArm,
    haptic: &HapticArgs,
    out: &Path,
    compare: Option<&PathBuf>,
    record: Option<&Path>,
) -> Result<()> {
    let arm = &loaded.arm;
    let config = haptic.config_for(&loaded.device)?;
    let params = JointSpaceParams {
        period_s: config.period_s,
        ..JointSpaceParams::default()
    };
    // The arm to compare with, checked before anything runs or is written.
    let three = match compare {
        Some(path) => {
            let t = LoadedArm::from_file(path).with_context(|| {
                format!("cannot load the arm file {} (--compare)", path.display())
            })?;
            let (ours, theirs) = (&arm.chain().robot, &t.arm.chain().robot);
            if ours != theirs {
                bail!(
                    "--compare {}: that arm file is of the robot `{theirs}`, this one of `{ours}`; compare with a three-joint arm file of the same robot",
                    path.display()
                );
            }
            Some(t)
        }
        None => None,
    };
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    println!(
        "limen demo: feel the limits of the {}, positioned by all {} of its joints (tool orientation {}).",
        arm.name(),
        arm.joints().iter().filter(|j| !j.held).count(),
        orientation_word(arm)
    );
    println!(
        "  the proxy is a configuration of every joint: each tick, {} damped least-squares steps toward the stylus,",
        params.iterations
    );
    println!("  every joint within its range, velocity and acceleration limits; the spring to the stylus is the force ({}, {} N/m)", config.device.name, config.stiffness_n_per_m);
    println!("A simulated hand drives the tool 0.8 m along each axis (the reach) and toward each joint's limit, at 0.1 m/s.\n");
    let stem = loaded
        .path
        .as_ref()
        .and_then(|p| p.file_stem())
        .map_or("arm".to_string(), |s| s.to_string_lossy().into_owned());
    let sessions = whole_scripts(arm);
    let width = sessions
        .iter()
        .map(|s| s.name.len())
        .max()
        .unwrap_or(8)
        .max(8);
    println!(
        "{:<width$} {:>7} {:>9} {:>8} {:>9} {:>10} {:>7} {:>7}  active limits",
        "session", "ticks", "contact", "peak N", "reach mm", "orient deg", "limits", "reached"
    );
    let mut inside = true;
    let mut not_reached = Vec::new();
    let mut recorded: Vec<(String, Vec<limen::haptics::WholeTickOutput>)> = Vec::new();
    #[cfg(feature = "figures")]
    let mut plots = 0;
    for script in &sessions {
        let mut teleop = WholeArmTeleoperator::new(arm, params.clone(), config.clone())?;
        let (log, s) = run_whole(&mut teleop, script);
        if record.is_some() {
            recorded.push((script.name.clone(), log.clone()));
        }
        println!(
            "{:<width$} {:>7} {:>8.0}% {:>8.2} {:>9.1} {:>10.3} {:>7} {:>7}  {}",
            s.name,
            s.ticks,
            100.0 * s.contact_ticks as f64 / s.ticks.max(1) as f64,
            s.peak_force_n,
            s.reach_m * 1e3,
            s.worst_orientation_rad.to_degrees(),
            if s.within_limits { "yes" } else { "NO" },
            match s.limit_reached {
                Some(true) => "yes",
                Some(false) => "no",
                None => "-",
            },
            if s.active.is_empty() {
                "-".to_string()
            } else {
                s.active.join(", ")
            }
        );
        inside &= s.within_limits;
        if s.limit_reached == Some(false) {
            not_reached.push((s.name.clone(), why_not_reached(&s)));
        }
        let name = format!("{stem}-{}", slug(&s.name));
        let path = out.join(format!("ticks-{name}.csv"));
        write_atomically(&path, |w| {
            write_whole_ticks_csv(w, arm, &log, config.period_s)
        })?;
        #[cfg(feature = "figures")]
        {
            plots += whole_figures(arm, &log, out, &name, config.period_s)?;
        }
    }
    println!("contact: the share of ticks the proxy was held back; reach: how far the proxy went along the push;\norient: the commanded tool's largest angle from its held orientation; limits: every command within every joint's range, velocity and acceleration limits;\nreached: whether the limit the session is named after held the proxy back on some tick");
    if not_reached.is_empty() {
        println!("every session named after a joint limit reached it");
    } else {
        let names: Vec<&str> = not_reached.iter().map(|(n, _)| n.as_str()).collect();
        println!("not reached, so not exercised: {}", names.join(", "));
        for (name, why) in &not_reached {
            println!("  {name}: {why}");
        }
    }
    reach_table(arm, &config, three.as_ref())?;
    #[cfg(feature = "figures")]
    println!(
        "\nwrote {} session plots to {}",
        plots,
        out.join("plots").display()
    );
    println!("wrote {} tick logs to {}", sessions.len(), out.display());
    if let Some(record) = record {
        let sessions: Vec<(&str, &[limen::haptics::WholeTickOutput])> = recorded
            .iter()
            .map(|(n, l)| (n.as_str(), l.as_slice()))
            .collect();
        super::record::record_whole(record, loaded, &config.mapping, &sessions, config.period_s)?;
        println!(
            "recorded the {} sessions in {}",
            sessions.len(),
            record.display()
        );
    }
    if !inside {
        bail!("a joint command left the limits");
    }
    Ok(())
}

/// How far the point goes from home before a limit is felt, per direction, and against
/// the three-joint arm file `compare` (its exact renderer, from its own home).
fn reach_table(arm: &WholeArm, config: &TickConfig, three: Option<&LoadedArm>) -> Result<()> {
    println!(
        "\nreach before a limit is felt, from home, the stylus moving at 0.05 m/s (mm){}",
        three.map_or(String::new(), |t| format!(", against {}", t.arm.name()))
    );
    println!(
        "{:<10} {:>12} {:>14} {:>10}",
        "direction", "all joints", "three joints", "gained"
    );
    let params = JointSpaceParams {
        period_s: config.period_s,
        ..JointSpaceParams::default()
    };
    let start = arm.point_in_root(arm.home());
    for (name, d) in DIRECTIONS {
        let d = Vector3::from(d);
        let mut proxy = JointSpaceProxy::new(arm, params.clone())?;
        let whole = reach_along(&start, &d, 1.5, |h| proxy.update(h).proxy_in_robot);
        let cells = match three {
            Some(t) => {
                let home = t.arm.forward(&home_configuration(&t.arm));
                let mut exact = ExactRenderer::new(&t.arm, ExactParams::default());
                exact.reset(&home);
                let r = reach_along(&home, &d, 1.5, |h: &Point3<f64>| {
                    exact.update(h).proxy_in_robot
                });
                format!("{:>14.1} {:>+10.1}", r * 1e3, (whole - r) * 1e3)
            }
            None => format!("{:>14} {:>10}", "-", "-"),
        };
        println!("{:<10} {:>12.1} {cells}", name, whole * 1e3);
    }
    Ok(())
}

/// Force and path plots of one session, into `out/plots`; the number of files.
#[cfg(feature = "figures")]
fn whole_figures(
    arm: &WholeArm,
    log: &[limen::haptics::WholeTickOutput],
    out: &Path,
    stem: &str,
    period_s: f64,
) -> Result<usize> {
    use limen::figures::{session_plots, TickRow};
    use limen::simulation::active_label;
    let dir = out.join("plots");
    std::fs::create_dir_all(&dir)?;
    let rows: Vec<TickRow> = log
        .iter()
        .map(|t| TickRow {
            t_s: t.tick as f64 * period_s,
            force_n: t.force_in_device_n.norm(),
            penetration_m: t.penetration_m,
            active: active_label(arm, t)
                .split('+')
                .filter(|s| *s != "-")
                .map(str::to_string)
                .collect(),
            hip_in_robot: [t.hip_in_robot.x, t.hip_in_robot.y, t.hip_in_robot.z],
            proxy_in_robot: [t.proxy_in_robot.x, t.proxy_in_robot.y, t.proxy_in_robot.z],
        })
        .collect();
    Ok(session_plots(&rows, &dir, stem)?.len())
}

/// `limen simulate --arm WHOLE.toml`: `hips` (device frame, one per tick) through the
/// whole-arm tick from the robot at rest at home, the tick log to `output`.
pub fn run_simulate(
    loaded: &LoadedWholeArm,
    haptic: &HapticArgs,
    hips: &[Point3<f64>],
    output: &Path,
    record: Option<&Path>,
) -> Result<()> {
    let arm = &loaded.arm;
    let config = haptic.config_for(&loaded.device)?;
    let params = JointSpaceParams {
        period_s: config.period_s,
        ..JointSpaceParams::default()
    };
    let mut teleop = WholeArmTeleoperator::new(arm, params, config.clone())?;
    let ticks: Vec<_> = hips.iter().map(|h| teleop.tick(h)).collect();
    write_atomically(output, |w| {
        write_whole_ticks_csv(w, arm, &ticks, config.period_s)
    })?;
    if let Some(record) = record {
        super::record::record_whole(
            record,
            loaded,
            &config.mapping,
            &[("simulate", &ticks)],
            config.period_s,
        )?;
    }
    let contact = ticks
        .iter()
        .filter(|t| t.state != limen::haptics::ProxyState::Free)
        .count();
    let peak = ticks
        .iter()
        .map(|t| t.force_in_device_n.norm())
        .fold(0.0, f64::max);
    let invalid = ticks.iter().filter(|t| !t.input_valid).count();
    let inside = ticks.iter().all(|t| arm.within_limits(&t.command_rad));
    println!(
        "{} ticks ({:.3} s at {} Hz) with the joint-space proxy on all {} joints: {} held back by a limit, peak force {:.2} N, {} invalid samples held; every command within every joint's range: {}",
        ticks.len(),
        ticks.len() as f64 * config.period_s,
        (1.0 / config.period_s).round(),
        arm.dof(),
        contact,
        peak,
        invalid,
        if inside { "yes" } else { "NO" }
    );
    println!("wrote {}", output.display());
    if let Some(record) = record {
        println!("wrote {}", record.display());
    }
    Ok(())
}

/// Why a session aimed at a joint limit never felt it, from what held the proxy back.
fn why_not_reached(s: &limen::simulation::WholeSummary) -> String {
    let others: Vec<&str> = s
        .active
        .iter()
        .map(String::as_str)
        .filter(|a| *a != s.name && *a != "speed")
        .collect();
    if s.contact_ticks == 0 {
        "never held back: the other joints took the motion over".to_string()
    } else if others.is_empty() {
        "held back only by the joints' speeds; the other joints took the rest over".to_string()
    } else {
        format!(
            "held back by {} and never by its own limit",
            others.join(", ")
        )
    }
}

/// `limen bench --arm WHOLE.toml`: the tick's latency over the demo's sessions, with one
/// evaluation of the kinematics (pose and Jacobian) per tick as the baseline in the same
/// run.
pub fn run_bench(loaded: &LoadedWholeArm, haptic: &HapticArgs, ticks: usize) -> Result<()> {
    let arm = &loaded.arm;
    let config = haptic.config_for(&loaded.device)?;
    let params = JointSpaceParams {
        period_s: config.period_s,
        ..JointSpaceParams::default()
    };
    // The stylus stream: the demo's sessions, recorded once closed loop.
    let mut stream = Vec::new();
    for script in whole_scripts(arm) {
        let mut teleop = WholeArmTeleoperator::new(arm, params.clone(), config.clone())?;
        let (log, _) = run_whole(&mut teleop, &script);
        stream.extend(log.iter().map(|t| t.hip_in_device));
    }
    if stream.is_empty() {
        bail!("no sessions to replay");
    }
    let n = ticks.max(1);
    println!(
        "{}: {} joints, {} iterations per tick and {} of the search while the stylus rests held back; tick latency over {n} ticks of the demo's sessions ({}); the 1 kHz loop allows 1000 us",
        arm.name(),
        arm.dof(),
        params.iterations,
        params.search_iterations,
        config.device.name
    );
    println!(
        "\n{:<34} {:>10} {:>10} {:>10} {:>10} {:>11} {:>16}",
        "", "median us", "p99 us", "p99.9 us", "max us", "ticks/s", "median / baseline"
    );
    let mut jacobian = [[0.0; 6]; limen::arm::MAX_CHAIN_JOINTS];
    let q = *arm.home();
    let baseline = time(n, &stream, |h| {
        let p = config.mapping.robot_from_device(h);
        let mut q = q;
        q[0] += p.x * 1e-9; // depend on the input
        std::hint::black_box(arm.jacobian(&q, &mut jacobian));
    });
    let mut rows = vec![("baseline: pose and Jacobian once".to_string(), baseline)];
    // The default budget, then others for comparison, and the search for a way to a
    // resting stylus off: the worst tick of each, measured.
    let budgets = [
        (params.iterations, params.search_iterations),
        (1, params.search_iterations),
        (2, params.search_iterations),
        (8, params.search_iterations),
        (16, params.search_iterations),
        (params.iterations, 0),
        (params.iterations, 64),
    ];
    for (iterations, search_iterations) in budgets {
        let label = if search_iterations != params.search_iterations {
            format!("  with {search_iterations} search iterations")
        } else if iterations == params.iterations {
            "tick: joint-space proxy".to_string()
        } else {
            format!("  with {iterations} iterations")
        };
        let p = JointSpaceParams {
            iterations,
            search_iterations,
            ..params.clone()
        };
        let mut teleop = WholeArmTeleoperator::new(arm, p, config.clone())?;
        rows.push((
            label,
            time(n, &stream, |h| {
                std::hint::black_box(teleop.tick(h));
            }),
        ));
    }
    for (name, l) in &rows {
        println!(
            "{:<34} {:>10.2} {:>10.2} {:>10.2} {:>10.1} {:>11.0} {:>16.2}",
            name,
            l[0],
            l[1],
            l[2],
            l[3],
            l[4],
            l[0] / rows[0].1[0].max(1e-9)
        );
    }
    Ok(())
}

/// Median, p99, p99.9 and max of `n` calls on `stream`, microseconds, and calls per second.
fn time(n: usize, stream: &[Point3<f64>], mut f: impl FnMut(&Point3<f64>)) -> [f64; 5] {
    for h in stream.iter().take(100) {
        f(h);
    }
    let mut us = Vec::with_capacity(n);
    let started = Instant::now();
    for k in 0..n {
        let t = Instant::now();
        f(&stream[k % stream.len()]);
        us.push(t.elapsed().as_secs_f64() * 1e6);
    }
    let total = started.elapsed().as_secs_f64();
    us.sort_by(f64::total_cmp);
    [
        quantile(&us, 0.5),
        quantile(&us, 0.99),
        quantile(&us, 0.999),
        us[n - 1],
        n as f64 / total,
    ]
}
