//! CSV: a header row `x,y,z,surface,` and the joint columns (`q_<joint>`, and the
//! youBot's `theta1..theta4`), positions in metres, the surface by its label (`A1min`,
//! `elbow_joint:max`), angles in radians.

use std::io::Write;

use nalgebra::Point3;

use super::CloudFile;
use crate::arm::{JointAngles, Surface, SurfaceTable};
use crate::sampling::{JointLimitCloud, Sample};

/// The columns every cloud CSV starts with.
pub(super) const HEADER: &str = "x,y,z,surface,code";

pub(super) fn write(out: &mut dyn Write, cloud: &JointLimitCloud) -> std::io::Result<()> {
    writeln!(out, "{HEADER},{}", super::column_names(cloud).join(","))?;
    let table = cloud.surface_table();
    for (i, s) in cloud.iter().enumerate() {
        let p = s.position;
        write!(
            out,
            "{:?},{:?},{:?},{},{}",
            p.x,
            p.y,
            p.z,
            table.label(s.surface),
            s.surface.code()
        )?;
        for k in 0..cloud.joint_columns().len() {
            write!(out, ",{:?}", cloud.column_value(i, k))?;
        }
        writeln!(out)?;
    }
    Ok(())
}

pub(super) fn read(bytes: &[u8]) -> Result<CloudFile, String> {
    let text = std::str::from_utf8(bytes).map_err(|_| "CSV file is not UTF-8 text")?;
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty());
    let (_, header) = lines.next().ok_or("empty CSV file")?;
    let names: Vec<&str> = header.split(',').map(str::trim).collect();
    let col = |n: &str| {
        names
            .iter()
            .position(|m| *m == n)
            .ok_or_else(|| format!("CSV header has no `{n}` column (expected `{HEADER},...`)"))
    };
    let xyz = [col("x")?, col("y")?, col("z")?];
    let surface_col = col("surface")?;
    let code_col = names.iter().position(|m| *m == "code");
    let theta =
        ["theta1", "theta2", "theta3", "theta4"].map(|n| names.iter().position(|m| *m == n));
    // The `code` column says which surface; files without one name the youBot's.
    let table = SurfaceTable::youbot();
    let joints: Vec<(String, usize)> = names
        .iter()
        .enumerate()
        .filter(|(_, n)| !super::NOT_JOINT_COLUMNS.contains(n))
        .map(|(k, n)| (n.to_string(), k))
        .collect();
    let mut out = CloudFile {
        samples: Vec::new(),
        joint_columns: joints.iter().map(|(n, _)| n.clone()).collect(),
        joint_values: Vec::new(),
    };
    for (n, line) in lines {
        let cells: Vec<&str> = line.split(',').map(str::trim).collect();
        let line_no = n + 1;
        let number = |c: usize| -> Result<f64, String> {
            let cell = cells
                .get(c)
                .ok_or_else(|| format!("line {line_no}: too few columns"))?;
            cell.parse::<f64>()
                .map_err(|_| format!("line {line_no}: `{cell}` is not a number"))
        };
        let name = cells
            .get(surface_col)
            .ok_or_else(|| format!("line {line_no}: too few columns"))?;
        let by_code = code_col
            .and_then(|c| cells.get(c))
            .and_then(|c| c.parse::<u8>().ok())
            .and_then(Surface::from_code);
        let surface = by_code
            .or_else(|| table.find(name))
            .or_else(|| name.parse::<u8>().ok().and_then(Surface::from_code))
            .ok_or_else(|| {
                format!(
                    "line {line_no}: `{name}` is not a surface of {}",
                    table.code_table()
                )
            })?;
        let mut theta_rad = [0.0; 4];
        for (t, c) in theta_rad.iter_mut().zip(theta) {
            if let Some(c) = c {
                *t = number(c)?;
            }
        }
        out.samples.push(Sample {
            position: Point3::new(number(xyz[0])?, number(xyz[1])?, number(xyz[2])?),
            surface,
            angles: JointAngles { theta_rad },
        });
        for &(_, c) in &joints {
            out.joint_values.push(number(c)?);
        }
    }
    Ok(out)
}
