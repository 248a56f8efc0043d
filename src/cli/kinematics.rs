//! `limen fk` and `limen ik`.

use std::io::{Read, Write};
use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use clap::Args;
use limen::arm::{ArmModel, DriverAngles, JointAngles, LevelledArm, Surface};
use nalgebra::Point3;

use super::{load_arm, table::read_rows, Convention};

/// Arguments shared by `fk` and `ik`.
#[derive(Args, Debug)]
pub struct KinematicsArgs {
    /// Arm model file (TOML, as `limen info` prints); default: the built-in youBot.
    #[arg(long, value_name = "FILE")]
    arm: Option<PathBuf>,
    /// CSV to read; `-` or absent: standard input. A header row is optional.
    #[arg(long, short, value_name = "FILE")]
    input: Option<PathBuf>,
    /// CSV to write; absent: standard output.
    #[arg(long, short, value_name = "FILE")]
    output: Option<PathBuf>,
    /// Joint angle convention of the angle columns.
    #[arg(long, value_enum, default_value_t = Convention::Paper)]
    convention: Convention,
    /// Angles in degrees instead of radians.
    #[arg(long)]
    degrees: bool,
}

impl KinematicsArgs {
    fn read_input(&self) -> Result<String> {
        let mut text = String::new();
        match &self.input {
            Some(p) if p.as_os_str() != "-" => {
                text = std::fs::read_to_string(p)
                    .with_context(|| format!("cannot read {}", p.display()))?;
            }
            _ => {
                std::io::stdin()
                    .read_to_string(&mut text)
                    .context("cannot read standard input")?;
            }
        }
        Ok(text)
    }

    fn write_output(&self, text: &str) -> Result<()> {
        match &self.output {
            Some(p) => limen::io::write_atomically(p, |out| out.write_all(text.as_bytes()))
                .with_context(|| format!("cannot write {}", p.display())),
            None => {
                let mut out = std::io::stdout().lock();
                out.write_all(text.as_bytes())?;
                out.flush()?;
                Ok(())
            }
        }
    }

    fn angle_unit(&self) -> f64 {
        if self.degrees {
            1f64.to_degrees()
        } else {
            1.0
        }
    }
}

/// Paper angles of an input row of three angles in the chosen convention and unit.
fn paper_angles(arm: &LevelledArm, args: &KinematicsArgs, v: &[f64]) -> JointAngles {
    let to_rad = |x: f64| x / args.angle_unit();
    let actuated = [to_rad(v[0]), to_rad(v[1]), to_rad(v[2])];
    match args.convention {
        Convention::Paper => arm.angles(&actuated),
        Convention::Driver => {
            // Only q1..q3 are free; q4 follows from levelling and q5 is fixed.
            let mut q_rad = [0.0; 5];
            q_rad[..3].copy_from_slice(&actuated);
            let partial = arm.from_driver(&DriverAngles { q_rad });
            arm.angles(&partial.actuated())
        }
    }
}

pub fn run_fk(args: KinematicsArgs) -> Result<()> {
    let arm = load_arm(args.arm.as_ref())?;
    let names: [&[&str]; 3] = match args.convention {
        Convention::Paper => [&["theta1"], &["theta2"], &["theta3"]],
        Convention::Driver => [&["q1"], &["q2"], &["q3"]],
    };
    let rows = read_rows(&args.read_input()?, &names)?;
    let mut out = String::from("x,y,z\n");
    for (line, v) in rows {
        if let Some(bad) = v.iter().find(|x| !x.is_finite()) {
            bail!("line {line}: angle {bad} is not finite");
        }
        let angles = paper_angles(&arm, &args, &v);
        let p = arm.forward(&angles.actuated());
        out.push_str(&format!("{:?},{:?},{:?}\n", p.x, p.y, p.z));
    }
    args.write_output(&out)
}

pub fn run_ik(args: KinematicsArgs) -> Result<()> {
    let arm = load_arm(args.arm.as_ref())?;
    let rows = read_rows(&args.read_input()?, &[&["x"], &["y"], &["z"]])?;
    let unit = args.angle_unit();
    let mut out = String::from(match args.convention {
        Convention::Paper => "theta1,theta2,theta3,theta4,reachable,violated\n",
        Convention::Driver => "q1,q2,q3,q4,q5,reachable,violated\n",
    });
    for (line, v) in rows {
        let ik = arm
            .inverse(&Point3::new(v[0], v[1], v[2]))
            .with_context(|| format!("line {line}"))?;
        let angles: Vec<f64> = match args.convention {
            Convention::Paper => ik.angles.theta_rad.to_vec(),
            Convention::Driver => arm.to_driver(&ik.angles).q_rad.to_vec(),
        };
        for a in &angles {
            out.push_str(&format!("{:?},", a * unit));
        }
        let violated: Vec<String> = ik
            .violations
            .iter()
            .map(|(s, amount)| {
                let amount = if s == Surface::Workspace {
                    amount
                } else {
                    amount * unit
                };
                format!("{s}={amount:.6}")
            })
            .collect();
        out.push_str(&format!("{},{}\n", ik.is_reachable(), violated.join(";")));
    }
    args.write_output(&out)
}
