//! `limen arm init ROBOT.urdf --tip LINK`: a starting arm file for any URDF.

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use clap::Args;
use limen::arm::{
    column_word, ArmModel, ArmSpec, Branch, Chain, JointMotion, JointSettings, Side, UrdfArm,
};
use nalgebra::Point3;

/// Arguments of `limen arm init`.
#[derive(Args, Debug)]
pub struct InitArgs {
    /// The robot's URDF.
    urdf: PathBuf,
    /// The link the commanded point is fixed in.
    #[arg(long, value_name = "LINK")]
    tip: String,
    /// The root link, whose frame positions are given in; default: the URDF's root.
    #[arg(long, value_name = "LINK")]
    root: Option<String>,
    /// The point in the tip link's frame, metres: `X,Y,Z`.
    #[arg(
        long,
        value_name = "X,Y,Z",
        default_value = "0,0,0",
        allow_hyphen_values = true
    )]
    point: String,
    /// Where to write the arm file; default: standard output. The `urdf` path in it is
    /// relative to this file's folder.
    #[arg(long, short, value_name = "FILE")]
    output: Option<PathBuf>,
}

pub fn run(args: InitArgs) -> Result<()> {
    let text = std::fs::read_to_string(&args.urdf)
        .with_context(|| format!("cannot read {}", args.urdf.display()))?;
    let point: Vec<f64> = args
        .point
        .split(',')
        .map(|v| v.trim().parse::<f64>())
        .collect::<std::result::Result<_, _>>()
        .ok()
        .filter(|v: &Vec<f64>| v.len() == 3 && v.iter().all(|x| x.is_finite()))
        .with_context(|| {
            format!(
                "--point `{}` is not three numbers X,Y,Z (metres)",
                args.point
            )
        })?;
    let root = match &args.root {
        Some(r) => r.clone(),
        None => urdf_root(&text).context("the URDF has no root link; name one with --root")?,
    };
    let source = args.urdf.display().to_string();
    let chain = Chain::from_urdf_str(&text, &source, &root, &args.tip)?;
    let moving: Vec<&limen::arm::ChainJoint> = chain.moving().collect();
    if moving.len() < 3 {
        bail!(
            "the chain {} -> {} has {} moving joints; three are needed to position a point",
            chain.root_link,
            chain.tip_link,
            moving.len()
        );
    }
    let urdf_rel = match &args.output {
        Some(out) => relative_path(&args.urdf, out),
        None => args.urdf.display().to_string(),
    };
    let safe = |j: &limen::arm::ChainJoint| match j.motion {
        JointMotion::Revolute {
            lower_rad,
            upper_rad,
        } if !(lower_rad..=upper_rad).contains(&0.0) => 0.5 * (lower_rad + upper_rad),
        _ => 0.0,
    };
    // Try every triple in chain order; prefer one the closed form takes.
    let n = moving.len();
    let mut chosen: Option<(UrdfArm, [usize; 3])> = None;
    let mut fallback: Option<(UrdfArm, [usize; 3])> = None;
    'search: for a in 0..n {
        for b in a + 1..n {
            for c in b + 1..n {
                let triple = [a, b, c];
                for side in [Side::Min, Side::Max] {
                    let spec = spec_for(&chain, &moving, triple, &point, side, &source, &safe);
                    if let Ok(arm) = UrdfArm::new(chain.clone(), &spec) {
                        if arm.is_closed_form() {
                            // The branch side with the larger part of the elbow's range.
                            let bound = arm.limits().last().map_or(0.0, |l| l.bound_rad);
                            let r = range(moving[c]);
                            let better = if (r.1 - bound) >= (bound - r.0) {
                                Side::Min
                            } else {
                                Side::Max
                            };
                            if better == side {
                                chosen = Some((arm, triple));
                                break 'search;
                            }
                        } else if fallback.is_none() {
                            fallback = Some((arm, triple));
                        }
                    }
                }
            }
        }
    }
    let (arm, triple) = chosen.or(fallback).context(
        "no three joints of the chain position the point (they cannot span three dimensions)",
    )?;
    let mut out = String::new();
    let w = &mut out;
    writeln!(
        w,
        "# limen arm file written by `limen arm init` for {}.",
        args.urdf.display()
    )?;
    writeln!(
        w,
        "# Check every line marked CHECK before you drive a robot with it (docs/ARMS.md)."
    )?;
    writeln!(
        w,
        "name = {:?}",
        format!(
            "{} ({} -> {})",
            chain.robot, chain.root_link, chain.tip_link
        )
    )?;
    writeln!(w, "urdf = {urdf_rel:?}  # relative to this file")?;
    writeln!(
        w,
        "root = {:?}  # positions are in this link's frame",
        chain.root_link
    )?;
    writeln!(w, "tip = {:?}", chain.tip_link)?;
    writeln!(
        w,
        "point_m = [{}, {}, {}]  # CHECK: the commanded point, in the tip link's frame",
        point[0], point[1], point[2]
    )?;
    writeln!(
        w,
        "positioning = [{}]  # CHECK: the three joints that move the point",
        triple.map(|k| format!("{:?}", moving[k].name)).join(", ")
    )?;
    if arm.is_closed_form() {
        let l = arm.limits().last().expect("the workspace limit");
        writeln!(
            w,
            "\n# The IK branch: the elbow on one side of straight (closed form detected: a yaw and"
        )?;
        writeln!(
            w,
            "# two parallel pitch joints). CHECK that the side is the one the robot uses."
        )?;
        writeln!(w, "[branch]\njoint = {:?}", moving[triple[2]].name)?;
        writeln!(
            w,
            "side = {:?}  # {} {} the bound",
            l.side.name(),
            moving[triple[2]].name,
            if l.side == Side::Min { ">=" } else { "<=" }
        )?;
        writeln!(
            w,
            "bound_deg = {}  # the arm is stretched here",
            short(l.bound_rad.to_degrees())
        )?;
    } else {
        writeln!(w, "\n# No yaw and two parallel pitch joints: the IK is numerical, and there is no branch.")?;
    }
    for (k, j) in moving.iter().enumerate() {
        if triple.contains(&k) {
            continue;
        }
        writeln!(
            w,
            "\n[joints.{}]\nhold_deg = {}  # CHECK: held here (a safe value within its limits)",
            j.name,
            short(safe(j).to_degrees())
        )?;
    }
    // A device mapping over the reachable region: the box of the point over the limits.
    let (lo, hi) = reachable_box(&arm);
    let size = (hi - lo).max();
    let centre = (lo + hi) / 2.0;
    let scale = (size / 0.16).max(0.1);
    writeln!(
        w,
        "\n# The device mapping: an Omni's workspace (0.16 m wide) over the reachable box"
    )?;
    writeln!(
        w,
        "# ({:.3} .. {:.3}, {:.3} .. {:.3}, {:.3} .. {:.3}) m. CHECK the operator's view:",
        lo.x, hi.x, lo.y, hi.y, lo.z, hi.z
    )?;
    writeln!(
        w,
        "# device right -> robot -y, up -> +z, towards the operator -> -x."
    )?;
    writeln!(
        w,
        "[device]\nscale = {:.3}\noffset_m = [{:.4}, {:.4}, {:.4}]",
        scale, centre.x, centre.y, centre.z
    )?;
    writeln!(
        w,
        "robot_from_device = [[0.0, 0.0, -1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]"
    )?;
    let _ = column_word("");
    match &args.output {
        Some(p) => limen::io::write_atomically(p, |o| o.write_all(out.as_bytes()))
            .with_context(|| format!("cannot write {}", p.display()))?,
        None => print!("{out}"),
    }
    Ok(())
}

/// A number rounded to 9 decimals, without trailing zeros (`-0` as `0`).
fn short(x: f64) -> String {
    let s = format!("{x:.9}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" {
        "0".into()
    } else {
        s.to_string()
    }
}

fn range(j: &limen::arm::ChainJoint) -> (f64, f64) {
    match j.motion {
        JointMotion::Revolute {
            lower_rad,
            upper_rad,
        } => (lower_rad, upper_rad),
        _ => (-std::f64::consts::PI, std::f64::consts::PI),
    }
}

fn spec_for(
    chain: &Chain,
    moving: &[&limen::arm::ChainJoint],
    triple: [usize; 3],
    point: &[f64],
    side: Side,
    source: &str,
    safe: &dyn Fn(&limen::arm::ChainJoint) -> f64,
) -> ArmSpec {
    ArmSpec {
        name: chain.robot.clone(),
        urdf_source: source.to_string(),
        point_in_tip_m: Point3::new(point[0], point[1], point[2]),
        positioning: triple.map(|k| moving[k].name.clone()),
        joints: moving
            .iter()
            .enumerate()
            .filter(|(k, _)| !triple.contains(k))
            .map(|(_, j)| JointSettings {
                joint: j.name.clone(),
                hold_rad: Some(safe(j)),
                driver_sign: 1.0,
                ..JointSettings::default()
            })
            .collect(),
        couplings: Vec::new(),
        branch: Some(Branch {
            joint: moving[triple[2]].name.clone(),
            side,
            bound_rad: f64::NAN,
        }),
        home_rad: None,
    }
}

/// The box of the point over a grid of the positioning joints' ranges, within the limits.
fn reachable_box(arm: &UrdfArm) -> (nalgebra::Vector3<f64>, nalgebra::Vector3<f64>) {
    let b = limen::arm::actuated_box(arm);
    let mut lo = nalgebra::Vector3::repeat(f64::INFINITY);
    let mut hi = -lo;
    let n = 12;
    for i in 0..=n {
        for j in 0..=n {
            for k in 0..=n {
                let f = |r: limen::arm::Interval, t: usize| r.lo + r.width() * t as f64 / n as f64;
                let q = [f(b[0], i), f(b[1], j), f(b[2], k)];
                if arm.limits().iter().all(|l| arm.slack(l, &q) >= 0.0) {
                    let p = arm.forward(&q).coords;
                    lo = lo.inf(&p);
                    hi = hi.sup(&p);
                }
            }
        }
    }
    if !lo.x.is_finite() {
        return (
            nalgebra::Vector3::repeat(-0.5),
            nalgebra::Vector3::repeat(0.5),
        );
    }
    (lo, hi)
}

/// The root link: the one no joint has as its child.
fn urdf_root(text: &str) -> Option<String> {
    let robot = urdf_rs::read_from_string(text).ok()?;
    robot
        .links
        .iter()
        .find(|l| !robot.joints.iter().any(|j| j.child.link == l.name))
        .map(|l| l.name.clone())
}

/// `urdf` as seen from the folder of `out`.
fn relative_path(urdf: &std::path::Path, out: &std::path::Path) -> String {
    let abs = |p: &std::path::Path| std::fs::canonicalize(p).unwrap_or_else(|_| p.to_path_buf());
    let urdf = abs(urdf);
    let dir = out
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .map_or_else(|| abs(std::path::Path::new(".")), abs);
    let (a, b): (Vec<_>, Vec<_>) = (urdf.components().collect(), dir.components().collect());
    let common = a.iter().zip(&b).take_while(|(x, y)| x == y).count();
    let mut rel = PathBuf::new();
    for _ in common..b.len() {
        rel.push("..");
    }
    for c in &a[common..] {
        rel.push(c);
    }
    rel.display().to_string()
}
