//! The arm file: a TOML file that names a URDF, the chain, the commanded point, the
//! three positioning joints and what every other joint does (docs/ARMS.md lists every key).
//!
//! Angles in the file are degrees, lengths metres; unknown keys are errors, so that a typo
//! is not silently ignored. Paths are relative to the arm file.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use nalgebra::Point3;
use serde::Deserialize;

use super::chain::Chain;
use super::surface::Side;
use super::urdf_arm::{ArmSpec, Branch, Coupling, JointSettings, PaperJoint, UrdfArm};
use super::whole_arm::{Orientation, WholeArm, WholeSpec};
use crate::{Error, Result};

/// The built-in youBot: its arm file and URDF, embedded so that no file is needed.
pub const YOUBOT_ARM_FILE: &str = include_str!("../../arms/youbot.toml");
/// The youBot URDF the built-in arm file names.
pub const YOUBOT_URDF: &str = include_str!("../../arms/urdf/youbot_arm.urdf");

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FileArm {
    name: String,
    urdf: String,
    root: String,
    tip: String,
    #[serde(default)]
    point_m: Option<[f64; 3]>,
    positioning: [String; 3],
    #[serde(default)]
    home_deg: Option<[f64; 3]>,
    #[serde(default)]
    branch: Option<FileBranch>,
    #[serde(default)]
    joints: BTreeMap<String, FileJoint>,
    #[serde(default)]
    couplings: Vec<FileCoupling>,
    #[serde(default)]
    device: Option<FileDevice>,
}

/// An arm file with `positioning = "all"`: every moving joint positions the point.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FileWholeArm {
    name: String,
    urdf: String,
    root: String,
    tip: String,
    #[serde(default)]
    point_m: Option<[f64; 3]>,
    positioning: String,
    #[serde(default)]
    home_deg: Option<Vec<f64>>,
    #[serde(default)]
    orientation: Option<FileOrientation>,
    #[serde(default)]
    joints: BTreeMap<String, FileJoint>,
    #[serde(default)]
    device: Option<FileDevice>,
    /// Refused with a reason (a three-joint file's).
    #[serde(default)]
    branch: Option<toml::Value>,
    /// Refused with a reason (a three-joint file's).
    #[serde(default)]
    couplings: Option<toml::Value>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FileOrientation {
    mode: String,
    #[serde(default)]
    tolerance_deg: Option<f64>,
}

/// The default tolerance of a held orientation, degrees.
pub const DEFAULT_ORIENTATION_TOLERANCE_DEG: f64 = 1.0;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FileBranch {
    joint: String,
    side: String,
    bound_deg: f64,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct FileJoint {
    min_deg: Option<f64>,
    max_deg: Option<f64>,
    hold_deg: Option<f64>,
    max_velocity_deg_s: Option<f64>,
    max_acceleration_deg_s2: Option<f64>,
    driver_sign: Option<f64>,
    driver_offset_deg: Option<f64>,
    paper: Option<FilePaper>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FilePaper {
    label: String,
    sign: f64,
    zero_deg: f64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FileCoupling {
    joint: String,
    #[serde(default)]
    offset_deg: f64,
    terms: BTreeMap<String, f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FileDevice {
    scale: f64,
    offset_m: [f64; 3],
    robot_from_device: [[f64; 3]; 3],
}

/// The default device mapping an arm file gives: `p_robot = offset + scale * R p_device`.
#[derive(Clone, Debug, PartialEq)]
pub struct DeviceDefaults {
    /// Robot metres per device metre.
    pub scale: f64,
    /// Where the device origin lands, robot frame, metres.
    pub offset_in_robot_m: [f64; 3],
    /// `robot_from_device` rotation, rows.
    pub robot_from_device: [[f64; 3]; 3],
}

impl DeviceDefaults {
    /// The youBot's: an Omni's workspace over the region in front of its A1 axis (scale 5,
    /// device right to robot -y, up to +z, towards the operator to -x, origin at
    /// (0.17, 0, 0.12) m).
    pub const YOUBOT: DeviceDefaults = DeviceDefaults {
        scale: 5.0,
        offset_in_robot_m: [0.17, 0.0, 0.12],
        robot_from_device: [[0.0, 0.0, -1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
    };
}

/// An arm file, loaded: the arm and the device mapping it proposes.
#[derive(Debug)]
pub struct LoadedArm {
    /// The arm.
    pub arm: UrdfArm,
    /// Its default device mapping.
    pub device: DeviceDefaults,
    /// The arm file (None for the built-in youBot).
    pub path: Option<PathBuf>,
    /// The text of the URDF it names (what a recording carries as `/robot_description`).
    pub urdf: String,
}

impl LoadedArm {
    /// The built-in youBot (the embedded `arms/youbot.toml` and its URDF).
    pub fn youbot() -> LoadedArm {
        load_str(YOUBOT_ARM_FILE, "arms/youbot.toml", &|_| {
            Ok(("arms/urdf/youbot_arm.urdf".into(), YOUBOT_URDF.to_string()))
        })
        .expect("the built-in youBot arm file is valid")
    }

    /// An arm file's text, with the text of the URDF it names given here (whatever its
    /// `urdf` field says); `source` names the file in errors. Any text gives the arm or an
    /// error that names the problem.
    pub fn from_str_with_urdf(text: &str, source: &str, urdf: &str) -> Result<LoadedArm> {
        load_str(text, source, &|name| {
            Ok((name.to_string(), urdf.to_string()))
        })
    }

    /// Load an arm file and the URDF it names (relative to the file). An arm file that
    /// positions with all joints is an error here: [`ArmFile::from_file`] reads both kinds.
    pub fn from_file(path: &Path) -> Result<LoadedArm> {
        match ArmFile::from_file(path)? {
            ArmFile::Positioned(loaded) => Ok(loaded),
            ArmFile::Whole(_) => Err(Error::format(
                path,
                "field `positioning` is \"all\": this command takes an arm positioned by three joints (docs/ARMS.md); an arm positioned by all joints is taken by `limen demo`, `simulate`, `bench --arm`, `serve`, `view` and `info`",
            )),
        }
    }
}

/// An arm file that positions with all joints, loaded.
#[derive(Debug)]
pub struct LoadedWholeArm {
    /// The arm.
    pub arm: WholeArm,
    /// Its default device mapping.
    pub device: DeviceDefaults,
    /// The arm file.
    pub path: Option<PathBuf>,
    /// The text of the URDF it names.
    pub urdf: String,
}

/// Either kind of arm file: three positioning joints (the sampled boundary, both
/// renderers), or all of them (the joint-space proxy).
#[derive(Debug)]
#[allow(clippy::large_enum_variant)] // one per run
pub enum ArmFile {
    /// `positioning = [three joints]`.
    Positioned(LoadedArm),
    /// `positioning = "all"`.
    Whole(LoadedWholeArm),
}

impl ArmFile {
    /// Load an arm file of either kind and the URDF it names (relative to the file).
    pub fn from_file(path: &Path) -> Result<ArmFile> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        let dir = path.parent().unwrap_or(Path::new(".")).to_path_buf();
        let mut loaded = load_any(&text, &|urdf| {
            let p = dir.join(urdf);
            let text = std::fs::read_to_string(&p).map_err(|e| {
                Error::format(
                    path,
                    format!(
                        "field `urdf`: cannot read {} ({e}); the path is relative to the arm file",
                        p.display()
                    ),
                )
            })?;
            Ok((urdf.to_string(), text))
        })
        .map_err(|e| match e {
            Error::InvalidArm { field, problem } if field.starts_with("at line") => {
                Error::format(path, format!("{field}: {problem}"))
            }
            Error::InvalidArm { field, problem } => {
                Error::format(path, format!("field `{field}` {problem}"))
            }
            other => other,
        })?;
        match &mut loaded {
            ArmFile::Positioned(a) => a.path = Some(path.to_path_buf()),
            ArmFile::Whole(a) => a.path = Some(path.to_path_buf()),
        }
        Ok(loaded)
    }

    /// An arm file's text of either kind, with the text of the URDF it names given here.
    pub fn from_str_with_urdf(text: &str, urdf: &str) -> Result<ArmFile> {
        load_any(text, &|name| Ok((name.to_string(), urdf.to_string())))
    }
}

/// A TOML error as the arm file's error, with where it is.
fn toml_error(text: &str, e: toml::de::Error) -> Error {
    let field = e
        .span()
        .map(|s| super::config::describe_span(text, s))
        .unwrap_or_else(|| "(file)".to_string());
    Error::arm(field, e.message().to_string())
}

/// Parse an arm file of either kind: `positioning` a string makes it a whole arm.
fn load_any(text: &str, read_urdf: &dyn Fn(&str) -> Result<(String, String)>) -> Result<ArmFile> {
    let table: toml::Table = toml::from_str(text).map_err(|e| toml_error(text, e))?;
    if !matches!(table.get("positioning"), Some(toml::Value::String(_))) {
        if table.contains_key("orientation") {
            return Err(Error::arm(
                "orientation",
                "is for an arm positioned by all joints: write positioning = \"all\", or remove [orientation] for three positioning joints",
            ));
        }
        return load_str(text, "", read_urdf).map(ArmFile::Positioned);
    }
    let file: FileWholeArm = toml::from_str(text).map_err(|e| toml_error(text, e))?;
    if file.positioning != "all" {
        return Err(Error::arm(
            "positioning",
            format!(
                "is \"{}\"; write three joint names, or \"all\" for every moving joint",
                file.positioning
            ),
        ));
    }
    for (key, given) in [
        ("branch", file.branch.is_some()),
        ("couplings", file.couplings.is_some()),
    ] {
        if given {
            return Err(Error::arm(
                key,
                "is for an arm positioned by three joints; with positioning = \"all\" every joint is solved for each tick: remove it",
            ));
        }
    }
    let Some(orientation) = &file.orientation else {
        return Err(Error::arm(
            "orientation",
            "is missing: add an [orientation] table with mode = \"held\" (the tool keeps its orientation at home, within tolerance_deg) or mode = \"free\"",
        ));
    };
    let (urdf_name, urdf_text) = read_urdf(&file.urdf)?;
    let chain = Chain::from_urdf_str(&urdf_text, &urdf_name, &file.root, &file.tip)?;
    let orientation = match orientation.mode.as_str() {
        "held" => Orientation::Held {
            tolerance_rad: finite(
                "orientation.tolerance_deg".into(),
                orientation
                    .tolerance_deg
                    .unwrap_or(DEFAULT_ORIENTATION_TOLERANCE_DEG),
            )?
            .to_radians(),
        },
        "free" if orientation.tolerance_deg.is_none() => Orientation::Free,
        "free" => {
            return Err(Error::arm(
                "orientation.tolerance_deg",
                "is for mode = \"held\"; remove it",
            ))
        }
        other => {
            return Err(Error::arm(
                "orientation.mode",
                format!(
                "is `{other}`; write \"held\" (the tool keeps its orientation at home) or \"free\""
            ),
            ))
        }
    };
    let home_rad = match &file.home_deg {
        Some(values) => Some(
            values
                .iter()
                .map(|v| finite("home_deg".into(), *v).map(f64::to_radians))
                .collect::<Result<Vec<_>>>()?,
        ),
        None => None,
    };
    let point = file.point_m.unwrap_or([0.0; 3]);
    let spec = WholeSpec {
        name: file.name.clone(),
        urdf_source: urdf_name,
        point_in_tip_m: Point3::new(point[0], point[1], point[2]),
        joints: joint_settings(&file.joints)?,
        home_rad,
        orientation,
    };
    Ok(ArmFile::Whole(LoadedWholeArm {
        arm: WholeArm::new(chain, &spec)?,
        device: device_defaults(file.device.as_ref())?,
        path: None,
        urdf: urdf_text,
    }))
}

/// Parse an arm file's text; `read_urdf` turns its `urdf` value into (a name for it, the
/// URDF text).
fn load_str(
    text: &str,
    source: &str,
    read_urdf: &dyn Fn(&str) -> Result<(String, String)>,
) -> Result<LoadedArm> {
    let file: FileArm = toml::from_str(text).map_err(|e| toml_error(text, e))?;
    let _ = source;
    let (urdf_name, urdf_text) = read_urdf(&file.urdf)?;
    let chain = Chain::from_urdf_str(&urdf_text, &urdf_name, &file.root, &file.tip)?;
    let deg = f64::to_radians;
    let joints = joint_settings(&file.joints)?;
    let couplings = file
        .couplings
        .iter()
        .map(|c| Coupling {
            joint: c.joint.clone(),
            offset_rad: deg(c.offset_deg),
            terms: c.terms.iter().map(|(k, v)| (k.clone(), *v)).collect(),
        })
        .collect();
    let branch = match &file.branch {
        Some(b) => Some(Branch {
            joint: b.joint.clone(),
            side: match b.side.as_str() {
                "min" => Side::Min,
                "max" => Side::Max,
                other => {
                    return Err(Error::arm(
                        "branch.side",
                        format!("is `{other}`; write \"min\" (joint >= bound_deg) or \"max\" (joint <= bound_deg)"),
                    ))
                }
            },
            bound_rad: deg(finite("branch.bound_deg".into(), b.bound_deg)?),
        }),
        None => None,
    };
    let point = file.point_m.unwrap_or([0.0; 3]);
    let spec = ArmSpec {
        name: file.name.clone(),
        urdf_source: urdf_name,
        point_in_tip_m: Point3::new(point[0], point[1], point[2]),
        positioning: file.positioning.clone(),
        joints,
        couplings,
        branch,
        home_rad: file.home_deg.map(|h| h.map(deg)),
    };
    let arm = UrdfArm::new(chain, &spec)?;
    let device = device_defaults(file.device.as_ref())?;
    Ok(LoadedArm {
        arm,
        device,
        path: None,
        urdf: urdf_text,
    })
}

/// A number of the file: finite, else an error naming `field`.
fn finite(field: String, v: f64) -> Result<f64> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(Error::arm(
            field,
            format!("must be a finite number, got {v}"),
        ))
    }
}

/// The `[joints.NAME]` tables, in radians.
fn joint_settings(joints: &BTreeMap<String, FileJoint>) -> Result<Vec<JointSettings>> {
    let deg = f64::to_radians;
    let mut out = Vec::new();
    for (name, j) in joints {
        let f = |key: &str| format!("joints.{name}.{key}");
        let opt = |key: &str, v: Option<f64>| -> Result<Option<f64>> {
            v.map(|v| finite(f(key), v).map(deg)).transpose()
        };
        let paper = match &j.paper {
            Some(p) => {
                if p.sign != 1.0 && p.sign != -1.0 {
                    return Err(Error::arm(f("paper.sign"), "must be 1 or -1"));
                }
                Some(PaperJoint {
                    label: p.label.clone(),
                    sign: p.sign,
                    zero_rad: deg(finite(f("paper.zero_deg"), p.zero_deg)?),
                })
            }
            None => None,
        };
        out.push(JointSettings {
            joint: name.clone(),
            min_rad: opt("min_deg", j.min_deg)?,
            max_rad: opt("max_deg", j.max_deg)?,
            hold_rad: opt("hold_deg", j.hold_deg)?,
            max_velocity_rad_s: opt("max_velocity_deg_s", j.max_velocity_deg_s)?,
            max_acceleration_rad_s2: opt("max_acceleration_deg_s2", j.max_acceleration_deg_s2)?,
            driver_sign: j.driver_sign.unwrap_or(1.0),
            driver_offset_rad: opt("driver_offset_deg", j.driver_offset_deg)?.unwrap_or(0.0),
            paper,
        });
    }
    Ok(out)
}

/// The `[device]` table, checked (the youBot's mapping without one).
fn device_defaults(device: Option<&FileDevice>) -> Result<DeviceDefaults> {
    Ok(match device {
        Some(d) => {
            if !(d.scale.is_finite() && d.scale > 0.0) {
                return Err(Error::arm("device.scale", "must be a positive number"));
            }
            let r = nalgebra::Matrix3::from_fn(|i, j| d.robot_from_device[i][j]);
            if !((r.transpose() * r - nalgebra::Matrix3::identity()).norm() < 1e-6
                && (r.determinant() - 1.0).abs() < 1e-6)
            {
                return Err(Error::arm(
                    "device.robot_from_device",
                    "must be a rotation matrix (orthonormal rows, determinant 1)",
                ));
            }
            if !d.offset_m.iter().all(|v| v.is_finite()) {
                return Err(Error::arm("device.offset_m", "must be finite"));
            }
            DeviceDefaults {
                scale: d.scale,
                offset_in_robot_m: d.offset_m,
                robot_from_device: d.robot_from_device,
            }
        }
        None => DeviceDefaults::YOUBOT,
    })
}
