//! `limen fk` and `limen ik`.

use std::io::{Read, Write};
use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use clap::Args;
use limen::arm::{Actuated, ArmModel, JointColumn, SurfaceKind};
use nalgebra::Point3;

use super::{load_arm, table::read_rows, Convention};

/// Arguments shared by `fk` and `ik`.
#[derive(Args, Debug)]
pub struct KinematicsArgs {
    /// Arm file (TOML, docs/ARMS.md); default: the built-in youBot.
    #[arg(long, value_name = "FILE")]
    arm: Option<PathBuf>,
    /// CSV to read; `-` or absent: standard input. A header row is optional.
    #[arg(long, short, value_name = "FILE")]
    input: Option<PathBuf>,
    /// CSV to write; absent: standard output.
    #[arg(long, short, value_name = "FILE")]
    output: Option<PathBuf>,
    /// Joint angle convention of the angle columns; default: the paper's where the arm has
    /// one (the youBot), else the URDF's.
    #[arg(long, value_enum)]
    convention: Option<Convention>,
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

/// The columns of `convention` for `arm`: what `ik` writes, in order.
fn output_columns<A: ArmModel + ?Sized>(
    arm: &A,
    convention: Convention,
) -> Result<Vec<JointColumn>> {
    let columns: Vec<JointColumn> = match convention {
        Convention::Paper => arm.paper_columns().to_vec(),
        Convention::Urdf => arm.urdf_columns().to_vec(),
        Convention::Driver => arm.command_joints().to_vec(),
    };
    if columns.is_empty() {
        bail!(
            "the arm `{}` has no {convention:?} convention; use --convention urdf",
            arm.name()
        );
    }
    Ok(columns)
}

/// The three input columns of `convention`: the positioning joints' values.
fn input_columns<A: ArmModel + ?Sized>(
    arm: &A,
    convention: Convention,
) -> Result<Vec<JointColumn>> {
    let all = output_columns(arm, convention)?;
    let positioning: Vec<JointColumn> = match convention {
        Convention::Paper => all.into_iter().take(3).collect(),
        Convention::Urdf => (0..3)
            .filter_map(|k| {
                let name = format!("q_{}", limen::arm::column_word(arm.joint_name(k)));
                all.iter().find(|c| c.name == name).cloned()
            })
            .collect(),
        Convention::Driver => (0..3)
            .filter_map(|k| all.iter().find(|c| c.name == arm.joint_name(k)).cloned())
            .collect(),
    };
    if positioning.len() != 3 {
        bail!("cannot find the three positioning joints among the {convention:?} columns");
    }
    Ok(positioning)
}

/// The configuration whose three `columns` take the values `v` (radians).
fn actuated_of(columns: &[JointColumn], v: &[f64]) -> Result<Actuated> {
    limen::arm::actuated_from_columns([&columns[0], &columns[1], &columns[2]], &[v[0], v[1], v[2]])
        .context("the convention's columns do not determine the positioning joints")
}

pub fn run_fk(args: KinematicsArgs) -> Result<()> {
    let loaded = load_arm(args.arm.as_ref())?;
    let arm = &loaded.arm;
    let convention = args.convention.unwrap_or(default_convention(arm));
    let columns = input_columns(arm, convention)?;
    let aliases: Vec<Vec<String>> = columns
        .iter()
        .enumerate()
        .map(|(k, c)| {
            let mut names = vec![c.name.clone()];
            if convention == Convention::Driver {
                names.push(format!("q{}", k + 1));
            }
            names
        })
        .collect();
    let names: Vec<Vec<&str>> = aliases
        .iter()
        .map(|a| a.iter().map(String::as_str).collect())
        .collect();
    let names: Vec<&[&str]> = names.iter().map(Vec::as_slice).collect();
    let rows = read_rows(&args.read_input()?, &names)?;
    let mut out = String::from("x,y,z\n");
    for (line, v) in rows {
        if let Some(bad) = v.iter().find(|x| !x.is_finite()) {
            bail!("line {line}: angle {bad} is not finite");
        }
        let radians: Vec<f64> = v.iter().map(|x| x / args.angle_unit()).collect();
        let q = actuated_of(&columns, &radians)?;
        let p = arm.forward(&q);
        out.push_str(&format!("{:?},{:?},{:?}\n", p.x, p.y, p.z));
    }
    args.write_output(&out)
}

/// The paper's convention where the arm has one, else the URDF's.
fn default_convention<A: ArmModel + ?Sized>(arm: &A) -> Convention {
    if !arm.paper_columns().is_empty() {
        Convention::Paper
    } else {
        Convention::Urdf
    }
}

pub fn run_ik(args: KinematicsArgs) -> Result<()> {
    let loaded = load_arm(args.arm.as_ref())?;
    let arm = &loaded.arm;
    let convention = args.convention.unwrap_or(default_convention(arm));
    let columns = output_columns(arm, convention)?;
    let rows = read_rows(&args.read_input()?, &[&["x"], &["y"], &["z"]])?;
    let unit = args.angle_unit();
    let mut out = String::new();
    for c in &columns {
        out.push_str(&c.name);
        out.push(',');
    }
    out.push_str("reachable,violated\n");
    let table = arm.surfaces();
    for (line, v) in rows {
        let ik = arm
            .inverse(&Point3::new(v[0], v[1], v[2]))
            .with_context(|| format!("line {line}"))?;
        let q = ik.angles.actuated();
        for c in &columns {
            out.push_str(&format!("{:?},", c.value.eval(&q) * unit));
        }
        let violated: Vec<String> = ik
            .violations
            .iter()
            .map(|(s, amount)| {
                let singular =
                    matches!(table.entry(s).map(|e| &e.kind), Some(SurfaceKind::Singular));
                let amount = if singular { amount } else { amount * unit };
                format!("{}={amount:.6}", table.label(s))
            })
            .collect();
        out.push_str(&format!("{},{}\n", ik.is_reachable(), violated.join(";")));
    }
    args.write_output(&out)
}
