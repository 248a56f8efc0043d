//! Files: the cloud as PLY, PCD or CSV, the formats PCL, Open3D and CloudCompare read,
//! written atomically and read back.
//!
//! Every format carries the position (metres, in the arm's frame), the surface label (a
//! code; each file's header carries the arm's table of names) and the arm's joint columns
//! ([`ArmModel::joint_columns`](crate::arm::ArmModel::joint_columns)): `q_` plus the URDF
//! name of every moving joint of the chain, and the youBot's `theta1..theta4` (paper
//! convention), all radians.

mod atomic;
mod csv;
mod fields;
mod pcd;
mod ply;
mod table;

use std::path::Path;

pub use atomic::write_atomically;
pub use table::CsvTable;

use crate::sampling::{JointLimitCloud, Sample};
use crate::{Error, Result};

/// A point-cloud file format.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum CloudFormat {
    /// Stanford PLY.
    Ply,
    /// PCL's PCD v0.7.
    Pcd,
    /// Comma-separated values with a header row.
    Csv,
}

/// Binary or text encoding, for the formats that have both.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Default)]
pub enum Encoding {
    /// Little-endian binary (the default: compact and exact).
    #[default]
    Binary,
    /// Text.
    Ascii,
}

impl CloudFormat {
    /// The format named by a file's extension.
    pub fn from_path(path: &Path) -> Result<CloudFormat> {
        let ext = path
            .extension()
            .map(|e| e.to_string_lossy().to_ascii_lowercase())
            .unwrap_or_default();
        match ext.as_str() {
            "ply" => Ok(CloudFormat::Ply),
            "pcd" => Ok(CloudFormat::Pcd),
            "csv" => Ok(CloudFormat::Csv),
            _ => Err(Error::format(
                path,
                format!(
                    "unknown extension `.{ext}`: name the file .ply, .pcd or .csv to choose the format"
                ),
            )),
        }
    }
}

/// Write `cloud` to `path` in the format its extension names.
pub fn write_cloud(path: &Path, cloud: &JointLimitCloud, encoding: Encoding) -> Result<()> {
    let format = CloudFormat::from_path(path)?;
    write_atomically(path, |out| match format {
        CloudFormat::Ply => ply::write(out, cloud, encoding),
        CloudFormat::Pcd => pcd::write(out, cloud, encoding),
        CloudFormat::Csv => csv::write(out, cloud),
    })
}

/// The columns of a cloud file that are not joint columns: the position, the surface's
/// label (or `label`) and its code.
const NOT_JOINT_COLUMNS: [&str; 6] = ["x", "y", "z", "surface", "label", "code"];

/// A cloud file as read: its samples, and every joint column it has (whatever the arm).
#[derive(Clone, Debug, PartialEq)]
pub struct CloudFile {
    /// The samples: position, surface and the youBot's `theta1..theta4` (paper
    /// convention; zero where the file has no such column).
    pub samples: Vec<Sample>,
    /// The names of the file's joint columns, in the file's order (every column but
    /// `x`, `y`, `z`, `surface` or `label`, and `code`): `q_<joint>`, `theta1`...
    pub joint_columns: Vec<String>,
    /// Their values, radians, one row per sample (row-major: `joint_columns.len()` per
    /// sample).
    pub joint_values: Vec<f64>,
}

/// Read the samples of a file written by [`write_cloud`] (or any PLY/PCD/CSV with the
/// same fields).
pub fn read_samples(path: &Path) -> Result<Vec<Sample>> {
    Ok(read_cloud_file(path)?.samples)
}

/// Read a file written by [`write_cloud`] (or any PLY/PCD/CSV with the same fields) with
/// all its joint columns.
pub fn read_cloud_file(path: &Path) -> Result<CloudFile> {
    let format = CloudFormat::from_path(path)?;
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    parse_cloud_file(&bytes, format, path)
}

/// [`read_samples`] on a file's bytes already in memory, in `format`; `path` names it in
/// errors. Any bytes give the samples or an error that names the problem; never a panic.
pub fn parse_samples(bytes: &[u8], format: CloudFormat, path: &Path) -> Result<Vec<Sample>> {
    Ok(parse_cloud_file(bytes, format, path)?.samples)
}

/// [`read_cloud_file`] on a file's bytes already in memory, in `format`; `path` names it
/// in errors. Never a panic.
pub fn parse_cloud_file(bytes: &[u8], format: CloudFormat, path: &Path) -> Result<CloudFile> {
    match format {
        CloudFormat::Ply => ply::read(bytes),
        CloudFormat::Pcd => pcd::read(bytes),
        CloudFormat::Csv => csv::read(bytes),
    }
    .map_err(|problem| Error::format(path, problem))
}

/// Header comment lines shared by the formats.
fn header_comments(cloud: &JointLimitCloud) -> Vec<String> {
    let mut lines = vec![
        "limen joint-limit cloud".to_string(),
        format!("arm {}", cloud.arm_name()),
    ];
    lines.extend(cloud.provenance().iter().cloned());
    lines.extend([
        format!(
            "frame {}; x y z in metres; joint columns in radians (q_ + URDF joint name)",
            cloud.frame()
        ),
        format!("spacing {} m", cloud.spacing_m()),
        format!("surface codes: {}", cloud.surface_table().code_table()),
    ]);
    lines
}

/// The joint column names of `cloud`, in order.
fn column_names(cloud: &JointLimitCloud) -> Vec<&str> {
    cloud
        .joint_columns()
        .iter()
        .map(|c| c.name.as_str())
        .collect()
}
