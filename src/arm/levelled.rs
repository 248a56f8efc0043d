//! The levelled offset arm: a vertical base joint (A1), a shoulder (A2) offset from its
//! axis, two parallel pitch joints (A2, A3) and a levelling wrist (A4) that keeps the last
//! link horizontal. This is the 3-DOF-constrained KUKA youBot of the paper; other arms of
//! the same shape are the same model with other numbers.
//!
//! Forward kinematics, paper convention (theta = 0 is the arm straight up):
//!
//! ```text
//! rho = offset + L1 sin(theta2) + L2 sin(theta2 + theta3)      distance from the A1 axis
//! x   = axis_x + rho cos(theta1)
//! y   = axis_y + rho sin(theta1)
//! z   = shoulder_height + L1 cos(theta2) + L2 cos(theta2 + theta3)
//! theta4 = pi/2 - theta2 - theta3                               last link level
//! ```
//!
//! Inverse kinematics is the paper's, corrected for the shoulder offset: theta1 = atan2 of
//! the position about the A1 axis (so the arm never leans behind that axis), the elbow from
//! the law of cosines on the branch theta3 in [0, pi] (the paper's theta3 = pi - gamma),
//! and theta2 from the direction of the target seen from A2.

use nalgebra::Point3;

use super::joints::{Actuated, JointBox};
use super::limit::{Limit, Violations};
use super::model::{Affine, ArmModel, IkSolution, JointColumn, RateLimit};
use super::surface::{Side, Surface, SurfaceTable};
use crate::{Error, Result};

use super::yaw_pitch::YawPitchPitch;
pub use super::yaw_pitch::{AXIS_CLEARANCE_M, STRETCH_SNAP_M};

/// Lengths and placement of the arm, metres, in the frame positions are given in.
#[derive(Clone, Debug, PartialEq)]
pub struct Geometry {
    /// x of the (vertical) A1 axis.
    pub a1_axis_x_m: f64,
    /// y of the A1 axis.
    pub a1_axis_y_m: f64,
    /// Height of the A2 pivot.
    pub shoulder_height_m: f64,
    /// Horizontal distance of the A2 pivot from the A1 axis.
    pub shoulder_offset_m: f64,
    /// L1: A2 to A3.
    pub link1_m: f64,
    /// L2: A3 to A4 (the command point).
    pub link2_m: f64,
}

/// One joint's range in the paper's convention, its mapping to the driver's
/// (`q_driver = driver_sign * theta_paper + driver_offset`), and how fast it may move.
#[derive(Clone, Debug, PartialEq)]
pub struct JointSpec {
    /// Lower limit, paper convention, radians.
    pub min_rad: f64,
    /// Upper limit, paper convention, radians.
    pub max_rad: f64,
    /// +1 or -1.
    pub driver_sign: f64,
    /// Driver angle when the paper angle is zero, radians.
    pub driver_offset_rad: f64,
    /// Largest speed and acceleration the joint command may ask of this joint.
    pub rate: RateLimit,
}

/// The levelled offset arm. Build one with [`LevelledArm::youbot`] or
/// [`LevelledArm::new`]; load one from TOML with [`LevelledArm::from_toml_file`].
#[derive(Clone, Debug, PartialEq)]
pub struct LevelledArm {
    name: String,
    frame: String,
    geometry: Geometry,
    /// A1..A4 (paper ranges and driver mapping).
    joints: [JointSpec; 4],
    /// Driver angle of the fixed A5 (its paper angle is 0), radians.
    a5_driver_rad: f64,
    limits: Vec<Limit>,
    surfaces: SurfaceTable,
    columns: Vec<JointColumn>,
    command: Vec<JointColumn>,
    core: YawPitchPitch,
}

/// Joint names, in order.
pub const JOINT_NAMES: [&str; 4] = ["A1", "A2", "A3", "A4"];

impl LevelledArm {
    /// The KUKA youBot constrained to 3 DOF, with the geometry of its URDF (positions in
    /// `arm_link_0`) and the paper's joint ranges: theta1 (-170, 170), theta2 (-65, 90),
    /// theta3 (-150, 150), theta4 (-102.5, 102.5) degrees; every joint at most 90 deg/s
    /// and 360 deg/s^2 ([`RateLimit::YOUBOT`]).
    pub fn youbot() -> LevelledArm {
        let d = f64::to_radians;
        let joint = |min: f64, max: f64, sign: f64, offset: f64| JointSpec {
            min_rad: d(min),
            max_rad: d(max),
            driver_sign: sign,
            driver_offset_rad: d(offset),
            rate: RateLimit::YOUBOT,
        };
        LevelledArm::new(
            "KUKA youBot arm, 3-DOF constrained (A5 fixed, A4 levelled)",
            "arm_link_0",
            Geometry {
                a1_axis_x_m: 0.024,
                a1_axis_y_m: 0.0,
                shoulder_height_m: 0.115,
                shoulder_offset_m: 0.033,
                link1_m: 0.155,
                link2_m: 0.135,
            },
            [
                joint(-170.0, 170.0, -1.0, 170.0),
                joint(-65.0, 90.0, 1.0, 65.0),
                joint(-150.0, 150.0, 1.0, -146.0),
                joint(-102.5, 102.5, 1.0, 102.5),
            ],
            d(167.5),
        )
        .expect("the built-in youBot model is valid")
    }

    /// An arm from its numbers, validated; the error names the offending field as it is
    /// spelled in the TOML file.
    pub fn new(
        name: impl Into<String>,
        frame: impl Into<String>,
        geometry: Geometry,
        joints: [JointSpec; 4],
        a5_driver_rad: f64,
    ) -> Result<LevelledArm> {
        let g = &geometry;
        let lengths = [
            ("geometry.shoulder_offset_m", g.shoulder_offset_m, true),
            ("geometry.link1_m", g.link1_m, false),
            ("geometry.link2_m", g.link2_m, false),
        ];
        for (field, value, zero_ok) in lengths {
            if !value.is_finite() || value < 0.0 || (!zero_ok && value == 0.0) {
                return Err(Error::arm(
                    field,
                    format!("must be a positive length in metres, got {value}"),
                ));
            }
            if value > 100.0 {
                return Err(Error::arm(
                    field,
                    format!("is {value} m; lengths are in metres, not millimetres"),
                ));
            }
        }
        for (field, value) in [
            ("geometry.a1_axis_x_m", g.a1_axis_x_m),
            ("geometry.a1_axis_y_m", g.a1_axis_y_m),
            ("geometry.shoulder_height_m", g.shoulder_height_m),
        ] {
            if !value.is_finite() {
                return Err(Error::arm(
                    field,
                    format!("must be a finite number, got {value}"),
                ));
            }
        }
        for (j, spec) in joints.iter().enumerate() {
            let name = JOINT_NAMES[j];
            let limit = std::f64::consts::PI * if j == 0 { 1.0 } else { 2.0 };
            for (key, value) in [("min_deg", spec.min_rad), ("max_deg", spec.max_rad)] {
                if !value.is_finite() || value.abs() > limit {
                    return Err(Error::arm(
                        format!("joints.{name}.{key}"),
                        format!(
                            "must be a finite angle within +-{} degrees, got {}",
                            limit.to_degrees(),
                            value.to_degrees()
                        ),
                    ));
                }
            }
            if spec.min_rad >= spec.max_rad {
                return Err(Error::arm(
                    format!("joints.{name}.max_deg"),
                    format!(
                        "must be greater than min_deg ({} <= {})",
                        spec.max_rad.to_degrees(),
                        spec.min_rad.to_degrees()
                    ),
                ));
            }
            if spec.driver_sign != 1.0 && spec.driver_sign != -1.0 {
                return Err(Error::arm(
                    format!("joints.{name}.driver_sign"),
                    format!("must be 1 or -1, got {}", spec.driver_sign),
                ));
            }
            if !spec.driver_offset_rad.is_finite() {
                return Err(Error::arm(
                    format!("joints.{name}.driver_offset_deg"),
                    "must be a finite angle",
                ));
            }
            for (key, value) in [
                ("max_velocity_deg_s", spec.rate.max_velocity_rad_s),
                ("max_acceleration_deg_s2", spec.rate.max_acceleration_rad_s2),
            ] {
                if !(value.is_finite() && value > 0.0) {
                    return Err(Error::arm(
                        format!("joints.{name}.{key}"),
                        format!(
                            "must be a positive number of degrees per second (squared), got {}",
                            value.to_degrees()
                        ),
                    ));
                }
            }
        }
        if !a5_driver_rad.is_finite() {
            return Err(Error::arm("joints.A5.driver_deg", "must be a finite angle"));
        }
        let mut limits = Vec::with_capacity(9);
        for (j, spec) in joints.iter().enumerate() {
            for (side, bound_rad) in [(Side::Min, spec.min_rad), (Side::Max, spec.max_rad)] {
                limits.push(Limit {
                    surface: Surface::YOUBOT[2 * j + usize::from(side == Side::Max)],
                    joint: j,
                    side,
                    bound_rad,
                });
            }
        }
        // The IK branch's theta3 >= 0 is the workspace limit: at theta3 = 0 the arm is
        // stretched and the target is at full reach.
        limits.push(Limit {
            surface: Surface::Workspace,
            joint: 2,
            side: Side::Min,
            bound_rad: 0.0,
        });
        Ok(LevelledArm {
            name: name.into(),
            frame: frame.into(),
            joints,
            a5_driver_rad,
            limits,
            surfaces: SurfaceTable::youbot(),
            columns: Vec::new(),
            command: Vec::new(),
            core: YawPitchPitch {
                axis_x_m: geometry.a1_axis_x_m,
                axis_y_m: geometry.a1_axis_y_m,
                shoulder_height_m: geometry.shoulder_height_m,
                shoulder_offset_m: geometry.shoulder_offset_m,
                lateral_m: 0.0,
                link1_m: geometry.link1_m,
                link2_m: geometry.link2_m,
            },
            geometry,
        }
        .with_columns())
    }

    /// The paper's theta1..theta4 and the driver's arm_joint_1..5 as columns.
    fn with_columns(mut self) -> LevelledArm {
        let theta: Vec<JointColumn> = (0..4)
            .map(|j| JointColumn {
                name: format!("theta{}", j + 1),
                value: self.joint_affine(j),
            })
            .collect();
        let mut command: Vec<JointColumn> = theta
            .iter()
            .zip(&self.joints)
            .enumerate()
            .map(|(j, (t, spec))| JointColumn {
                name: format!("arm_joint_{}", j + 1),
                value: Affine {
                    coefficients: t.value.coefficients.map(|c| spec.driver_sign * c),
                    offset_rad: spec.driver_sign * t.value.offset_rad + spec.driver_offset_rad,
                },
            })
            .collect();
        command.push(JointColumn {
            name: "arm_joint_5".into(),
            value: Affine {
                coefficients: [0.0; 3],
                offset_rad: self.a5_driver_rad,
            },
        });
        self.columns = command
            .iter()
            .map(|c| JointColumn {
                name: format!("q_{}", c.name),
                value: c.value,
            })
            .chain(theta)
            .collect();
        self.command = command;
        self
    }

    /// The arm's lengths and placement.
    pub fn geometry(&self) -> &Geometry {
        &self.geometry
    }

    /// A1..A4: ranges and driver mapping.
    pub fn joints(&self) -> &[JointSpec; 4] {
        &self.joints
    }

    /// Driver angle of the fixed A5, radians.
    pub fn a5_driver_rad(&self) -> f64 {
        self.a5_driver_rad
    }

    /// Full reach from the A2 pivot, L1 + L2, metres.
    pub fn reach_m(&self) -> f64 {
        self.geometry.link1_m + self.geometry.link2_m
    }

    /// Inner radius around the A2 pivot, |L1 - L2|, metres.
    pub fn inner_radius_m(&self) -> f64 {
        (self.geometry.link1_m - self.geometry.link2_m).abs()
    }
}

impl ArmModel for LevelledArm {
    fn name(&self) -> &str {
        &self.name
    }

    fn frame(&self) -> &str {
        &self.frame
    }

    fn limits(&self) -> &[Limit] {
        &self.limits
    }

    fn surfaces(&self) -> &SurfaceTable {
        &self.surfaces
    }

    fn joint_columns(&self) -> &[JointColumn] {
        &self.columns
    }

    fn command_joints(&self) -> &[JointColumn] {
        &self.command
    }

    fn joint_name(&self, joint: usize) -> &str {
        JOINT_NAMES[joint]
    }

    fn joint_count(&self) -> usize {
        4
    }

    fn rate_limit(&self, joint: usize) -> RateLimit {
        self.joints[joint].rate
    }

    fn joint_affine(&self, joint: usize) -> Affine {
        match joint {
            0..=2 => {
                let mut coefficients = [0.0; 3];
                coefficients[joint] = 1.0;
                Affine {
                    coefficients,
                    offset_rad: 0.0,
                }
            }
            3 => Affine {
                coefficients: [0.0, -1.0, -1.0],
                offset_rad: std::f64::consts::FRAC_PI_2,
            },
            _ => panic!("the levelled arm has 4 limited joints, not joint {joint}"),
        }
    }

    fn forward(&self, q: &Actuated) -> Point3<f64> {
        self.core.forward(q)
    }

    fn inverse(&self, p: &Point3<f64>) -> Result<IkSolution> {
        super::model::finite_position(p)?;
        let solution = self.core.inverse(p);
        let d = solution.shoulder_distance_m;
        let angles = self.angles(&solution.theta);
        let mut violations = Violations::NONE;
        for limit in &self.limits {
            let amount = if limit.surface == Surface::Workspace {
                (d - self.reach_m()).min(f64::MAX)
            } else {
                -limit.slack(angles.theta_rad[limit.joint])
            };
            violations.set(limit.surface, amount);
        }
        Ok(IkSolution {
            angles,
            violations,
            shoulder_distance_m: d,
        })
    }

    fn jacobian(&self, q: &Actuated) -> [[f64; 3]; 3] {
        self.core.jacobian(q)
    }

    fn branch_margin_m(&self, q: &Actuated) -> f64 {
        // The elbow branch (theta3 >= 0) is the workspace limit, a labelled `Limit`; what
        // is left is atan2's half-plane: the arm never leans behind the A1 axis.
        self.core.branch_margin_m(q)
    }

    fn base_angle(&self, p: &Point3<f64>) -> Option<f64> {
        self.core.base_angle(p)
    }

    fn speed_bound(&self, dq: &[f64; 3], within: &JointBox) -> f64 {
        self.core.speed_bound(dq, within)
    }

    fn preimage_box(&self, q: &Actuated, radius_m: f64) -> JointBox {
        self.core.preimage_box(q, radius_m)
    }

    fn base_interval(
        &self,
        q: &Actuated,
        point: &Point3<f64>,
        radius_m: f64,
    ) -> crate::arm::Interval {
        self.core.base_interval_at(q[0], point, radius_m)
    }
}
