//! The arm model as data: a TOML file that `limen info` prints and `--arm FILE` loads.
//!
//! Lengths are metres, angles degrees (the published ranges are in degrees), in the
//! paper's convention. Unknown keys are errors, so that a typo is not silently ignored.

use std::path::Path;

use serde::Deserialize;

use super::levelled::{Geometry, JointSpec, LevelledArm, JOINT_NAMES};
use super::model::{ArmModel, RateLimit};
use crate::{Error, Result};

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ArmFile {
    name: String,
    frame: String,
    geometry: GeometryFile,
    joints: JointsFile,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct GeometryFile {
    a1_axis_x_m: f64,
    a1_axis_y_m: f64,
    shoulder_height_m: f64,
    shoulder_offset_m: f64,
    link1_m: f64,
    link2_m: f64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(non_snake_case)]
struct JointsFile {
    A1: JointFile,
    A2: JointFile,
    A3: JointFile,
    A4: JointFile,
    A5: FixedJointFile,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct JointFile {
    min_deg: f64,
    max_deg: f64,
    driver_sign: f64,
    driver_offset_deg: f64,
    /// Default: the youBot's 90 deg/s.
    #[serde(default = "default_velocity_deg_s")]
    max_velocity_deg_s: f64,
    /// Default: the youBot's 360 deg/s^2.
    #[serde(default = "default_acceleration_deg_s2")]
    max_acceleration_deg_s2: f64,
}

fn default_velocity_deg_s() -> f64 {
    RateLimit::YOUBOT.max_velocity_rad_s.to_degrees()
}

fn default_acceleration_deg_s2() -> f64 {
    RateLimit::YOUBOT.max_acceleration_rad_s2.to_degrees()
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FixedJointFile {
    driver_deg: f64,
}

impl LevelledArm {
    /// Parse and validate an arm model from TOML text. Errors name the bad field.
    pub fn from_toml_str(text: &str) -> Result<LevelledArm> {
        let file: ArmFile = toml::from_str(text).map_err(|e| {
            let field = e
                .span()
                .map(|s| describe_span(text, s))
                .unwrap_or_else(|| "(file)".to_string());
            Error::arm(field, e.message().to_string())
        })?;
        let g = file.geometry;
        let joint = |j: &JointFile| JointSpec {
            min_rad: j.min_deg.to_radians(),
            max_rad: j.max_deg.to_radians(),
            driver_sign: j.driver_sign,
            driver_offset_rad: j.driver_offset_deg.to_radians(),
            rate: RateLimit {
                max_velocity_rad_s: j.max_velocity_deg_s.to_radians(),
                max_acceleration_rad_s2: j.max_acceleration_deg_s2.to_radians(),
            },
        };
        let js = &file.joints;
        LevelledArm::new(
            file.name,
            file.frame,
            Geometry {
                a1_axis_x_m: g.a1_axis_x_m,
                a1_axis_y_m: g.a1_axis_y_m,
                shoulder_height_m: g.shoulder_height_m,
                shoulder_offset_m: g.shoulder_offset_m,
                link1_m: g.link1_m,
                link2_m: g.link2_m,
            },
            [joint(&js.A1), joint(&js.A2), joint(&js.A3), joint(&js.A4)],
            js.A5.driver_deg.to_radians(),
        )
    }

    /// Load an arm model from a TOML file.
    pub fn from_toml_file(path: &Path) -> Result<LevelledArm> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        LevelledArm::from_toml_str(&text).map_err(|e| match e {
            Error::InvalidArm { field, problem } => {
                Error::format(path, format!("field `{field}` {problem}"))
            }
            other => other,
        })
    }

    /// The model as commented TOML that [`LevelledArm::from_toml_str`] reads back.
    pub fn to_toml(&self) -> String {
        let g = self.geometry();
        let mut out = String::new();
        out.push_str(
            "# limen arm model: a levelled offset arm (vertical A1, offset shoulder A2, elbow A3,\n\
             # levelling wrist A4, fixed A5). Load it with `--arm FILE`.\n\
             # Lengths in metres, angles in degrees, paper convention: zero with the arm straight\n\
             # up, positive theta2/theta3 lean outward, theta4 = 90 - theta2 - theta3.\n\
             # Driver convention: q = driver_sign * theta + driver_offset_deg.\n\
             # The joint command never asks a joint for more than max_velocity_deg_s and\n\
             # max_acceleration_deg_s2 (defaults 90 and 360, the youBot's).\n",
        );
        out.push_str(&format!("name = {}\n", toml_string(self.name())));
        out.push_str(&format!(
            "frame = {}  # positions are in this frame\n\n",
            toml_string(self.frame())
        ));
        out.push_str("[geometry]\n");
        for (key, value, note) in [
            ("a1_axis_x_m", g.a1_axis_x_m, "x of the vertical A1 axis"),
            ("a1_axis_y_m", g.a1_axis_y_m, "y of the vertical A1 axis"),
            (
                "shoulder_height_m",
                g.shoulder_height_m,
                "height of the A2 pivot",
            ),
            (
                "shoulder_offset_m",
                g.shoulder_offset_m,
                "A2 pivot out from the A1 axis",
            ),
            ("link1_m", g.link1_m, "L1, A2 to A3"),
            ("link2_m", g.link2_m, "L2, A3 to A4 (the commanded point)"),
        ] {
            out.push_str(&format!("{key} = {}  # {note}\n", toml_float(value)));
        }
        for (name, spec) in JOINT_NAMES.iter().zip(self.joints()) {
            out.push_str(&format!(
                "\n[joints.{name}]\nmin_deg = {}\nmax_deg = {}\ndriver_sign = {}\ndriver_offset_deg = {}\n\
                 max_velocity_deg_s = {}\nmax_acceleration_deg_s2 = {}\n",
                toml_float(spec.min_rad.to_degrees()),
                toml_float(spec.max_rad.to_degrees()),
                toml_float(spec.driver_sign),
                toml_float(spec.driver_offset_rad.to_degrees()),
                toml_float(spec.rate.max_velocity_rad_s.to_degrees()),
                toml_float(spec.rate.max_acceleration_rad_s2.to_degrees()),
            ));
        }
        out.push_str(&format!(
            "\n[joints.A5]  # fixed at paper angle 0\ndriver_deg = {}\n",
            toml_float(self.a5_driver_rad().to_degrees())
        ));
        out
    }
}

/// Shortest decimal that reads back to the same f64, always with a decimal point.
fn toml_float(x: f64) -> String {
    // Degrees converted through radians pick up rounding noise; print the value rounded
    // to 12 significant digits when that reads back within a few ulps.
    let short = format!("{x:.12}");
    let short = short.trim_end_matches('0');
    let short = if short.ends_with('.') {
        format!("{short}0")
    } else {
        short.to_string()
    };
    match short.parse::<f64>() {
        Ok(y) if (y - x).abs() <= 4.0 * f64::EPSILON * x.abs().max(1.0) => short,
        _ => format!("{x:?}"),
    }
}

fn toml_string(s: &str) -> String {
    let mut out = String::from("\"");
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

/// "line L, `text`" for an error span.
pub(crate) fn describe_span(text: &str, span: std::ops::Range<usize>) -> String {
    let start = span.start.min(text.len());
    let line = text[..start].matches('\n').count() + 1;
    let snippet = text[start..span.end.min(text.len())].trim();
    let snippet: String = snippet.chars().take(40).collect();
    format!("at line {line} (`{snippet}`)")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn youbot_round_trips_through_toml() {
        let arm = LevelledArm::youbot();
        let text = arm.to_toml();
        let back = LevelledArm::from_toml_str(&text).unwrap();
        assert_eq!(back.geometry(), arm.geometry());
        for (a, b) in back.joints().iter().zip(arm.joints()) {
            assert!((a.min_rad - b.min_rad).abs() < 1e-14);
            assert!((a.max_rad - b.max_rad).abs() < 1e-14);
            assert!((a.driver_offset_rad - b.driver_offset_rad).abs() < 1e-14);
            assert_eq!(a.driver_sign, b.driver_sign);
            assert!((a.rate.max_velocity_rad_s - b.rate.max_velocity_rad_s).abs() < 1e-14);
            assert!(
                (a.rate.max_acceleration_rad_s2 - b.rate.max_acceleration_rad_s2).abs() < 1e-12
            );
        }
        // Files written before the rate limits existed still load, with the defaults.
        let old: String = text
            .lines()
            .filter(|l| !l.starts_with("max_velocity") && !l.starts_with("max_acceleration"))
            .map(|l| format!("{l}\n"))
            .collect();
        let back = LevelledArm::from_toml_str(&old).unwrap();
        assert_eq!(back.joints()[0].rate, RateLimit::YOUBOT);
        assert_eq!(back.name(), arm.name());
    }

    #[test]
    fn bad_fields_are_named() {
        let text = LevelledArm::youbot().to_toml();
        let negative = text.replace("link1_m = 0.155", "link1_m = -0.155");
        let err = LevelledArm::from_toml_str(&negative)
            .unwrap_err()
            .to_string();
        assert!(err.contains("geometry.link1_m"), "{err}");

        let swapped = text.replacen("min_deg = -65.0", "min_deg = 95.0", 1);
        let err = LevelledArm::from_toml_str(&swapped)
            .unwrap_err()
            .to_string();
        assert!(err.contains("joints.A2.max_deg"), "{err}");

        let typo = text.replace("link2_m", "link_2_m");
        let err = LevelledArm::from_toml_str(&typo).unwrap_err().to_string();
        assert!(err.contains("link_2_m") || err.contains("link2_m"), "{err}");

        let stopped = text.replacen("max_velocity_deg_s = 90.0", "max_velocity_deg_s = 0.0", 1);
        let err = LevelledArm::from_toml_str(&stopped)
            .unwrap_err()
            .to_string();
        assert!(err.contains("joints.A1.max_velocity_deg_s"), "{err}");

        let millimetres = text.replace("link2_m = 0.135", "link2_m = 135.0");
        let err = LevelledArm::from_toml_str(&millimetres)
            .unwrap_err()
            .to_string();
        assert!(err.contains("millimetres"), "{err}");
    }
}
