//! What PLY and PCD readers share: finding our fields among a file's columns, turning a
//! row of numbers into a sample, and reading whitespace-separated text rows.

use std::fmt::Debug;
use std::io::Write;

use nalgebra::Point3;

use crate::arm::{JointAngles, Surface};
use crate::sampling::Sample;

use super::CloudFile;

/// Which columns hold our fields.
pub(super) struct Columns {
    pub xyz: [usize; 3],
    pub surface: usize,
    pub theta: [Option<usize>; 4],
    /// Every other column (the joint columns), by name.
    pub joints: Vec<(String, usize)>,
}

impl Columns {
    pub(super) fn find(names: &[String]) -> Result<Columns, String> {
        let find = |n: &str| names.iter().position(|m| m == n);
        let need = |n: &str| find(n).ok_or_else(|| format!("no `{n}` field"));
        Ok(Columns {
            xyz: [need("x")?, need("y")?, need("z")?],
            surface: find("surface")
                .or_else(|| find("label"))
                .ok_or("no `surface` (or `label`) field")?,
            theta: ["theta1", "theta2", "theta3", "theta4"].map(find),
            joints: names
                .iter()
                .enumerate()
                .filter(|(_, n)| !super::NOT_JOINT_COLUMNS.contains(&n.as_str()))
                .map(|(k, n)| (n.clone(), k))
                .collect(),
        })
    }

    /// An empty file of these columns, with room for `count` rows.
    pub(super) fn file(&self, count: usize) -> CloudFile {
        CloudFile {
            samples: Vec::with_capacity(count),
            joint_columns: self.joints.iter().map(|(n, _)| n.clone()).collect(),
            joint_values: Vec::with_capacity(count.saturating_mul(self.joints.len())),
        }
    }

    /// Add the row `values` (point `row`) to `file`.
    pub(super) fn push(
        &self,
        file: &mut CloudFile,
        values: &[f64],
        row: usize,
    ) -> Result<(), String> {
        file.samples.push(self.sample(values, row)?);
        file.joint_values
            .extend(self.joints.iter().map(|&(_, k)| values[k]));
        Ok(())
    }

    pub(super) fn sample(&self, values: &[f64], row: usize) -> Result<Sample, String> {
        let code = values[self.surface];
        let surface = Surface::from_code(code as u8)
            .filter(|_| code.fract() == 0.0 && (0.0..=255.0).contains(&code))
            .ok_or_else(|| {
                format!(
                    "point {row}: surface code {code} is not a surface code (0 to {})",
                    Surface::MAX - 1
                )
            })?;
        let mut theta_rad = [0.0; 4];
        for (t, c) in theta_rad.iter_mut().zip(self.theta) {
            *t = c.map_or(0.0, |c| values[c]);
        }
        Ok(Sample {
            position: Point3::new(
                values[self.xyz[0]],
                values[self.xyz[1]],
                values[self.xyz[2]],
            ),
            surface,
            angles: JointAngles { theta_rad },
        })
    }
}

/// `count` rows of `width` whitespace-separated numbers from a text body.
pub(super) fn read_ascii(
    body: &[u8],
    count: usize,
    width: usize,
    columns: &Columns,
    format: &str,
) -> Result<CloudFile, String> {
    let text = std::str::from_utf8(body).map_err(|_| format!("ASCII {format} body is not text"))?;
    let mut rows = text.lines().filter(|l| !l.trim().is_empty());
    let mut values = vec![0.0; width];
    let mut out = columns.file(count.min(body.len() / 8 + 1));
    for row in 0..count {
        let line = rows
            .next()
            .ok_or_else(|| format!("truncated: {row} of {count} points"))?;
        let mut words = line.split_whitespace();
        for v in values.iter_mut() {
            let w = words
                .next()
                .ok_or_else(|| format!("point {row}: too few values"))?;
            *v = w
                .parse()
                .map_err(|_| format!("point {row}: `{w}` is not a number"))?;
        }
        columns.push(&mut out, &values, row)?;
    }
    Ok(out)
}

pub(super) fn find_subslice(haystack: &[u8], needle: &[u8]) -> Option<usize> {
    haystack.windows(needle.len()).position(|w| w == needle)
}

/// One text row `x y z code` and the joint columns, each number in its shortest exact
/// form.
pub(super) fn write_ascii_row<T: Debug>(
    out: &mut dyn Write,
    xyz: [T; 3],
    code: u8,
    columns: &[f64],
) -> std::io::Result<()> {
    let [x, y, z] = xyz;
    write!(out, "{x:?} {y:?} {z:?} {code}")?;
    for v in columns {
        write!(out, " {v:?}")?;
    }
    writeln!(out)
}
