//! Haptic devices and the mapping between a device's frame and the robot's.
//!
//! Device frame: the convention of OpenHaptics and CHAI3D for the PHANToM Omni and the
//! Geomagic Touch: origin at the centre of the workspace, x to the operator's right, y up,
//! z towards the operator; metres. Robot frame: the arm's base frame (`arm_link_0`: x
//! forward, y left, z up); metres.

use nalgebra::{Matrix3, Point3, Vector3};

use crate::{Error, Result};

/// What a haptic device can do (CHAI3D's figures, see haptics.md).
#[derive(Clone, Debug, PartialEq)]
pub struct DevicePreset {
    /// Short name, as on the command line.
    pub name: &'static str,
    /// Largest force the device renders continuously, newtons.
    pub max_force_n: f64,
    /// Largest stable stiffness, newtons per metre.
    pub max_stiffness_n_per_m: f64,
    /// Largest damping, newton seconds per metre.
    pub max_damping_n_s_per_m: f64,
    /// Radius of the usable workspace, metres.
    pub workspace_radius_m: f64,
}

impl DevicePreset {
    /// Sensable PHANToM Omni: 3.3 N, 700 N/m, 5 N s/m, 0.10 m.
    pub const OMNI: DevicePreset = DevicePreset {
        name: "omni",
        max_force_n: 3.3,
        max_stiffness_n_per_m: 700.0,
        max_damping_n_s_per_m: 5.0,
        workspace_radius_m: 0.10,
    };

    /// Geomagic Touch: 3.3 N, 400 N/m, 4 N s/m, 0.075 m.
    pub const TOUCH: DevicePreset = DevicePreset {
        name: "touch",
        max_force_n: 3.3,
        max_stiffness_n_per_m: 400.0,
        max_damping_n_s_per_m: 4.0,
        workspace_radius_m: 0.075,
    };

    /// Every preset: the one list the command line and the docs name.
    pub const ALL: [DevicePreset; 2] = [DevicePreset::OMNI, DevicePreset::TOUCH];

    /// The preset called `name` (`omni` or `touch`).
    pub fn by_name(name: &str) -> Option<DevicePreset> {
        DevicePreset::ALL
            .into_iter()
            .find(|d| d.name.eq_ignore_ascii_case(name))
    }
}

/// `p_robot = offset + scale * rotation * p_device`: the similarity that takes the
/// stylus position into the robot's frame.
#[derive(Clone, Debug, PartialEq)]
pub struct DeviceMapping {
    /// Robot metres per device metre.
    pub scale: f64,
    /// `robot_from_device` rotation.
    pub rotation: Matrix3<f64>,
    /// Where the device origin lands, robot frame, metres.
    pub offset_in_robot_m: Vector3<f64>,
}

impl Default for DeviceMapping {
    /// The youBot's ([`DeviceDefaults::YOUBOT`](crate::arm::DeviceDefaults::YOUBOT)): an
    /// Omni's usable workspace (160 W x 120 H x 70 D mm) over the youBot's reachable region
    /// in front of its A1 axis: scale 5 (0.80 x 0.60 x 0.35 m), device right to robot -y, up
    /// to +z, towards the operator to -x (the operator stands behind the robot, looking the
    /// way it looks), device origin at (0.17, 0, 0.12) m.
    fn default() -> Self {
        DeviceMapping::from_parts(&crate::arm::DeviceDefaults::YOUBOT)
    }
}

impl DeviceMapping {
    /// The mapping an arm file proposes ([`DeviceDefaults`](crate::arm::DeviceDefaults)).
    pub fn from_defaults(d: &crate::arm::DeviceDefaults) -> Result<DeviceMapping> {
        check_scale(d.scale)?;
        Ok(DeviceMapping::from_parts(d))
    }

    /// The mapping of `d`'s numbers, unchecked.
    fn from_parts(d: &crate::arm::DeviceDefaults) -> DeviceMapping {
        let r = &d.robot_from_device;
        let o = d.offset_in_robot_m;
        DeviceMapping {
            scale: d.scale,
            rotation: Matrix3::from_fn(|i, j| r[i][j]),
            offset_in_robot_m: Vector3::new(o[0], o[1], o[2]),
        }
    }

    /// The default mapping with another scale.
    pub fn with_scale(scale: f64) -> Result<DeviceMapping> {
        check_scale(scale)?;
        Ok(DeviceMapping {
            scale,
            ..DeviceMapping::default()
        })
    }

    /// A device position in the robot frame.
    #[inline]
    pub fn robot_from_device(&self, p_in_device: &Point3<f64>) -> Point3<f64> {
        Point3::from(self.offset_in_robot_m + self.scale * (self.rotation * p_in_device.coords))
    }

    /// A robot position in the device frame.
    #[inline]
    pub fn device_from_robot(&self, p_in_robot: &Point3<f64>) -> Point3<f64> {
        Point3::from(
            self.rotation.transpose() * (p_in_robot.coords - self.offset_in_robot_m) / self.scale,
        )
    }

    /// A robot-frame direction or displacement in the device frame (no offset, no scale).
    #[inline]
    pub fn device_direction(&self, v_in_robot: &Vector3<f64>) -> Vector3<f64> {
        self.rotation.transpose() * v_in_robot
    }
}

/// A scale must be a positive number of robot metres per device metre.
fn check_scale(scale: f64) -> Result<()> {
    if !(scale.is_finite() && scale > 0.0) {
        return Err(Error::InvalidParameter {
            name: "scale",
            problem: format!(
                "must be a positive number of robot metres per device metre, got {scale}"
            ),
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An arm file's tick configuration carries its mapping, not the youBot's, and a bad
    /// scale is refused.
    #[test]
    fn a_tick_configuration_for_an_arm_file_takes_its_mapping() {
        let so101 = crate::arm::LoadedArm::from_str_with_urdf(
            include_str!("../../arms/so101.toml"),
            "so101.toml",
            include_str!("../../arms/urdf/so101.urdf"),
        )
        .unwrap();
        let c = crate::haptics::TickConfig::for_arm(DevicePreset::OMNI, &so101.device).unwrap();
        assert_eq!(
            c.mapping,
            DeviceMapping::from_defaults(&so101.device).unwrap()
        );
        assert_eq!(c.mapping.scale, so101.device.scale);
        assert_ne!(c.mapping, DeviceMapping::default());
        let mut bad = so101.device.clone();
        bad.scale = f64::NAN;
        assert!(crate::haptics::TickConfig::for_arm(DevicePreset::OMNI, &bad).is_err());
    }

    #[test]
    fn mapping_round_trips_and_covers_the_front_of_the_youbot() {
        let m = DeviceMapping::default();
        let p = Point3::new(0.03, -0.02, 0.01);
        let back = m.device_from_robot(&m.robot_from_device(&p));
        assert!((back - p).norm() < 1e-15);
        // The Omni's usable box, mapped, holds the youBot's reachable region in front of
        // its A1 axis: check a grid of feasible configurations.
        use crate::arm::{ArmModel, LevelledArm};
        let arm = LevelledArm::youbot();
        let (mut inside, mut total) = (0, 0);
        for a in (-80..=80).step_by(10) {
            for b in (-60..=90).step_by(10) {
                for c in (0..=150).step_by(10) {
                    let q = [
                        f64::from(a).to_radians(),
                        f64::from(b).to_radians(),
                        f64::from(c).to_radians(),
                    ];
                    let p = arm.forward(&q);
                    let ik = arm.inverse(&p).unwrap();
                    if !ik.is_reachable() || p.x < 0.024 {
                        continue;
                    }
                    total += 1;
                    let d = m.device_from_robot(&p);
                    if d.x.abs() <= 0.08 && d.y.abs() <= 0.06 && d.z.abs() <= 0.035 {
                        inside += 1;
                    }
                }
            }
        }
        assert!(inside as f64 >= 0.9 * total as f64, "{inside} of {total}");
        assert!(arm
            .inverse(&m.robot_from_device(&Point3::origin()))
            .unwrap()
            .is_reachable());
        // Right on the device is the robot's right (-y), up is up.
        assert!(m.device_direction(&Vector3::new(0.0, -1.0, 0.0)).x > 0.99);
        assert!(m.device_direction(&Vector3::new(0.0, 0.0, 1.0)).y > 0.99);
        assert!(DeviceMapping::with_scale(0.0).is_err());
    }
}
