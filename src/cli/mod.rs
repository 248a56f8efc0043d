//! Command-line interface: argument definitions and dispatch.

#[cfg(feature = "figures")]
mod figures;
mod haptics;
mod kinematics;
mod options;
mod progress;
mod sample;
mod serve;
mod table;
#[cfg(feature = "figures")]
mod view;

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand, ValueEnum};
use limen::arm::LevelledArm;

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
    /// Print the arm model as TOML that `--arm FILE` loads.
    Info {
        /// Arm model file (TOML, as `limen info` prints); default: the built-in youBot.
        #[arg(long, value_name = "FILE")]
        arm: Option<PathBuf>,
    },
}

/// Joint angle convention for CSV input and output.
#[derive(Copy, Clone, Debug, PartialEq, Eq, ValueEnum)]
pub enum Convention {
    /// The paper's: zero with the arm straight up, columns theta1..theta4.
    Paper,
    /// youbot_driver / ROS: zero at each joint's mechanical stop, columns q1..q5.
    Driver,
}

/// Load the arm model named on the command line, or the built-in youBot.
pub fn load_arm(path: Option<&PathBuf>) -> Result<LevelledArm> {
    match path {
        None => Ok(LevelledArm::youbot()),
        Some(p) => LevelledArm::from_toml_file(p)
            .with_context(|| format!("cannot load the arm model {}", p.display())),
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
            print!("{}", load_arm(arm.as_ref())?.to_toml());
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
