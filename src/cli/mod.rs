//! Command-line interface: argument definitions and dispatch.

mod arm_init;
#[cfg(feature = "figures")]
mod figures;
mod haptics;
mod kinematics;
mod options;
mod progress;
mod realtime;
mod record;
mod sample;
mod serve;
mod table;
#[cfg(feature = "figures")]
mod view;
#[cfg(feature = "figures")]
mod view_json;
mod whole;
#[cfg(feature = "figures")]
mod whole_view;

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand, ValueEnum};
use limen::arm::{ArmModel, LoadedArm};

/// Feel a teleoperated arm's joint limits: sample its joint-limit surfaces, retrieve the
/// part near the current command, and render it as a force on a haptic device.
///
/// Positions are metres in the arm's base frame (`arm_link_0` for the youBot); angles are
/// radians in the paper's convention unless `--degrees` / `--convention driver` say
/// otherwise.
#[derive(Parser, Debug)]
#[command(name = "limen", version, about, long_about)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Sample the joint-limit boundary and write it as a point cloud.
    ///
    /// Prints the number of samples per surface, the surfaces the IK branch can never
    /// reach and why, and the largest gap measured (how far a point of the boundary can
    /// be from the nearest sample of its surface).
    Sample(sample::SampleArgs),
    /// Forward kinematics: CSV of joint angles in, CSV of positions (x,y,z metres) out.
    Fk(kinematics::KinematicsArgs),
    /// Inverse kinematics: CSV of positions (x,y,z metres) in, CSV of joint angles out,
    /// with reachability and the violated limits.
    Ik(kinematics::KinematicsArgs),
    /// Run a recorded or scripted stylus path through the teleoperation tick.
    ///
    /// Reads device-frame stylus samples (t,x,y,z), renders the joint limits with the
    /// chosen renderer at 1 kHz, and writes every field of every tick as CSV.
    Simulate(haptics::SimulateArgs),
    /// The whole pipeline on the youBot: sample, render scripted sessions into every
    /// limit with both renderers, print what happened, write the cloud and tick logs.
    Demo(haptics::DemoArgs),
    /// Tick latency of every renderer and retrieval, side by side, in one run.
    Bench(haptics::BenchArgs),
    #[cfg(feature = "figures")]
    /// The paper's Figs. 8 to 16 (limit surfaces, workspace, union, local retrievals) as
    /// PNG and SVG.
    Figures(figures::FiguresArgs),
    #[cfg(feature = "figures")]
    /// Plots of a tick log: force, penetration and active limits against time, and the
    /// HIP and proxy paths in 3D.
    Plot(figures::PlotArgs),
    /// Serve a live 3D view of a running session on 127.0.0.1 (open it in a browser).
    #[cfg(feature = "figures")]
    View(view::ViewArgs),
    /// The haptic bridge: device driver in, force and joint command out, over UDP at 1 kHz.
    ///
    /// The protocol is specified in docs/protocol.md (C header: include/limen_protocol.h).
    Serve(serve::ServeArgs),
    /// Describe an arm: its chain, joints, limits, surfaces and kinematics.
    Info {
        /// Arm file (TOML, docs/ARMS.md); default: the built-in youBot.
        #[arg(long, value_name = "FILE")]
        arm: Option<PathBuf>,
    },
    /// Arm files: `limen arm init ROBOT.urdf --tip LINK` writes a starting one.
    #[command(subcommand)]
    Arm(ArmCommand),
    /// Keys for the bridge: `limen key new FILE` writes a new random one.
    #[command(subcommand)]
    Key(KeyCommand),
}

#[derive(Subcommand, Debug)]
enum KeyCommand {
    /// Write a new random pre-shared key (32 bytes as 64 hexadecimal digits) to FILE,
    /// readable by its owner only (mode 0600); refuses to replace an existing file. Give
    /// the same file to `limen serve --key-file` and to the device and robot drivers.
    New {
        /// Where to write it.
        file: PathBuf,
    },
}

#[derive(Subcommand, Debug)]
enum ArmCommand {
    /// Write a starting arm file for a URDF: the chain, a proposed set of positioning
    /// joints, the others held, a device mapping over the reachable region, with comments
    /// saying what to check.
    Init(arm_init::InitArgs),
}

/// What `limen info` prints.
fn describe_arm(loaded: &LoadedArm) -> String {
    let arm = &loaded.arm;
    let mut out = format!(
        "{}\narm file: {}\n",
        arm.name(),
        loaded
            .path
            .as_ref()
            .map_or("built in (arms/youbot.toml)".to_string(), |p| p
                .display()
                .to_string()),
    );
    out.push_str(&format!(
        "inverse kinematics: {}\n",
        if arm.is_closed_form() {
            "closed form (yaw and two parallel pitch joints)"
        } else {
            "numerical (damped Newton on the chain)"
        }
    ));
    for p in arm.provenance() {
        out.push_str(&format!("{p}\n"));
    }
    out.push_str("positioning joints:");
    for k in 0..3 {
        out.push_str(&format!(" {}", arm.joint_name(k)));
    }
    out.push_str("\nsurfaces:\n");
    let table = arm.surfaces();
    for l in arm.limits() {
        out.push_str(&format!(
            "  {:>2} {:<22} {:<28} bound {:.4} deg\n",
            l.surface.code(),
            table.label(l.surface),
            table.name(l.surface),
            l.bound_rad.to_degrees()
        ));
    }
    let home = arm.home();
    let axes = arm
        .chain()
        .axes_in_root(&arm.chain_configuration(&home)[..arm.chain().dof()]);
    out.push_str(&format!(
        "joints (URDF values at home; axes in {} at home):\n  {:<22} {:>10} {:>26} {:>10} {:>12}  role\n",
        arm.chain().root_link,
        "joint",
        "home deg",
        "axis at home",
        "max deg/s",
        "max deg/s^2"
    ));
    let limited: Vec<&str> = (0..arm.joint_count()).map(|j| arm.joint_name(j)).collect();
    for ((name, column), axis) in arm
        .moving_joint_names()
        .iter()
        .zip(arm.joint_columns())
        .zip(&axes)
    {
        let c = column.value.coefficients;
        let role = if c == [0.0; 3] {
            "held".to_string()
        } else if c.iter().filter(|x| **x != 0.0).count() == 1 && column.value.offset_rad == 0.0 {
            "positioning".to_string()
        } else {
            let terms: Vec<String> = (0..3)
                .filter(|&k| c[k] != 0.0)
                .map(|k| format!("{:+} {}", c[k], arm.joint_name(k)))
                .collect();
            format!(
                "coupled: {:.4} deg {}",
                column.value.offset_rad.to_degrees(),
                terms.join(" ")
            )
        };
        let (velocity, acceleration) = limited.iter().position(|l| l == name).map_or(
            ("-".to_string(), "-".to_string()),
            |j| {
                let r = arm.rate_limit(j);
                (
                    format!("{:.1}", r.max_velocity_rad_s.to_degrees()),
                    format!("{:.1}", r.max_acceleration_rad_s2.to_degrees()),
                )
            },
        );
        // Rounding's negative zeros (-1e-17) print as 0.
        let clean = |v: f64| if v.abs() < 5e-5 { 0.0 } else { v };
        let axis = format!(
            "({:+.4}, {:+.4}, {:+.4})",
            clean(axis.x),
            clean(axis.y),
            clean(axis.z)
        );
        out.push_str(&format!(
            "  {name:<22} {:>10.4} {axis:>26} {velocity:>10} {acceleration:>12}  {role}\n",
            column.value.eval(&home).to_degrees()
        ));
    }
    let d = &loaded.device;
    out.push_str(&format!(
        "device mapping: scale {}, device origin at {:?} m, robot_from_device {:?}\n",
        d.scale, d.offset_in_robot_m, d.robot_from_device
    ));
    out.push_str("columns:");
    for c in arm.joint_columns() {
        out.push_str(&format!(" {}", c.name));
    }
    out.push('\n');
    out
}

/// Joint angle convention for CSV input and output.
#[derive(Copy, Clone, Debug, PartialEq, Eq, ValueEnum)]
pub enum Convention {
    /// The paper's (the youBot's): zero with the arm straight up, columns theta1..theta4.
    Paper,
    /// The URDF's joint values, columns `q_` + joint name.
    Urdf,
    /// The robot controller's (the arm file's driver_sign and driver_offset_deg), columns
    /// named by URDF joint; for the youBot the youbot_driver's, zero at each mechanical stop.
    Driver,
}

/// Load the arm file named on the command line, or the built-in youBot.
pub fn load_arm(path: Option<&PathBuf>) -> Result<LoadedArm> {
    match path {
        None => Ok(LoadedArm::youbot()),
        Some(p) => LoadedArm::from_file(p)
            .with_context(|| format!("cannot load the arm file {}", p.display())),
    }
}

/// Run a parsed command line.
pub fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Sample(args) => sample::run(args),
        Command::Fk(args) => kinematics::run_fk(args),
        Command::Ik(args) => kinematics::run_ik(args),
        Command::Simulate(args) => haptics::run_simulate(args),
        Command::Serve(args) => serve::run_serve(args),
        Command::Demo(args) => haptics::run_demo(args),
        Command::Bench(args) => haptics::run_bench(args),
        #[cfg(feature = "figures")]
        Command::Figures(args) => figures::run_figures(args),
        #[cfg(feature = "figures")]
        Command::Plot(args) => figures::run_plot(args),
        #[cfg(feature = "figures")]
        Command::View(args) => view::run_view(args),
        Command::Info { arm } => {
            if let Some(whole) = whole::whole_arm_file(arm.as_ref())? {
                print!("{}", whole::describe(&whole.arm));
                return Ok(());
            }
            print!("{}", describe_arm(&load_arm(arm.as_ref())?));
            Ok(())
        }
        Command::Arm(ArmCommand::Init(args)) => arm_init::run(args),
        Command::Key(KeyCommand::New { file }) => {
            limen::bridge::Key::write_new(&file)?;
            println!(
                "limen key: wrote a new key to {} (mode 0600); give it to `limen serve --key-file {}` and to the drivers, or set {}=<its contents>",
                file.display(),
                file.display(),
                limen::bridge::KEY_ENV
            );
            Ok(())
        }
    }
}

/// Parse a length: `0.002`, `0.002m`, `2mm`, `0.2cm` (bare numbers are metres).
pub fn parse_length(text: &str) -> std::result::Result<f64, String> {
    let t = text.trim().to_ascii_lowercase();
    let (number, scale) = if let Some(n) = t.strip_suffix("mm") {
        (n, 1e-3)
    } else if let Some(n) = t.strip_suffix("cm") {
        (n, 1e-2)
    } else if let Some(n) = t.strip_suffix('m') {
        (n, 1.0)
    } else {
        (t.as_str(), 1.0)
    };
    let value: f64 = number.trim().parse().map_err(|_| {
        format!("`{text}` is not a length; write metres (0.002) or with a unit (2mm)")
    })?;
    Ok(value * scale)
}
