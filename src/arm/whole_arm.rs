//! An arm positioned by all of its chain's joints: a 6- or 7-joint arm (a UR5, a Panda)
//! whose commanded point follows the stylus with every joint, while the tool keeps its
//! orientation (or turns freely).
//!
//! This is the kinematics the joint-space proxy
//! ([`JointSpaceProxy`](crate::haptics::JointSpaceProxy)) runs on: the pose of the tool
//! frame (the tip link moved to the commanded point) and its geometric Jacobian, for every
//! moving joint of the chain, without allocation. Limits are per joint (a box in joint
//! space): the URDF's, narrowed by the arm file; joints the arm file holds stay where it
//! holds them.

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};

use super::chain::Chain;
use super::model::RateLimit;
use super::surface::{Side, Surface, SurfaceEntry, SurfaceKind, SurfaceTable};
use super::urdf_arm::{check_hold, joint_range, joint_rate, JointSettings, MAX_CHAIN_JOINTS};
use crate::{Error, Result};

/// A configuration of every moving joint of the chain, in chain order, URDF values,
/// radians; entries past [`WholeArm::dof`] are 0.
pub type ChainConfiguration = [f64; MAX_CHAIN_JOINTS];

/// How the tool's orientation is treated while the point follows the stylus.
#[derive(Copy, Clone, Debug, PartialEq)]
pub enum Orientation {
    /// Held at its orientation at the start (the home configuration), within
    /// `tolerance_rad` (the angle of the rotation between the two).
    Held {
        /// Largest angle between the tool's orientation and the held one, radians.
        tolerance_rad: f64,
    },
    /// Free: only the point is positioned.
    Free,
}

/// One moving joint of a whole arm.
#[derive(Clone, Debug, PartialEq)]
pub struct WholeJoint {
    /// The URDF joint name.
    pub name: String,
    /// Lower limit, radians (`-inf` for a continuous joint without a range).
    pub lower_rad: f64,
    /// Upper limit, radians (`+inf` for a continuous joint without a range).
    pub upper_rad: f64,
    /// Held at its home value by the arm file (it never moves).
    pub held: bool,
    /// Velocity and acceleration limits.
    pub rate: RateLimit,
    /// The controller's convention: `driver = driver_sign * q + driver_offset_rad`.
    pub driver_sign: f64,
    /// See `driver_sign`, radians.
    pub driver_offset_rad: f64,
}

impl WholeJoint {
    /// Whether `q` is within the joint's range.
    pub fn contains(&self, q: f64) -> bool {
        q >= self.lower_rad && q <= self.upper_rad
    }
}

/// What an arm file that positions with all joints says, resolved to radians and metres.
#[derive(Clone, Debug, PartialEq)]
pub struct WholeSpec {
    /// Human-readable name.
    pub name: String,
    /// Where the URDF came from (for headers and errors).
    pub urdf_source: String,
    /// The commanded point, tip link frame, metres.
    pub point_in_tip_m: Point3<f64>,
    /// Per-joint settings (any moving joint of the chain).
    pub joints: Vec<JointSettings>,
    /// Where the arm starts, one URDF value per moving joint in chain order (a held
    /// joint's must be its hold value); default: the middle of each range (0 for a joint
    /// without one), held joints at their hold values.
    pub home_rad: Option<Vec<f64>>,
    /// How the tool's orientation is treated.
    pub orientation: Orientation,
}

/// An arm positioned by every moving joint of its chain.
#[derive(Clone, Debug)]
pub struct WholeArm {
    name: String,
    urdf_source: String,
    chain: Chain,
    point_in_tip: Point3<f64>,
    joints: Vec<WholeJoint>,
    home: ChainConfiguration,
    orientation: Orientation,
    tool_at_home: UnitQuaternion<f64>,
    surfaces: SurfaceTable,
}

impl WholeArm {
    /// The arm of `chain` as `spec` says; every error names the field and what to do.
    pub fn new(chain: Chain, spec: &WholeSpec) -> Result<WholeArm> {
        let moving: Vec<_> = chain.moving().cloned().collect();
        if moving.len() > MAX_CHAIN_JOINTS {
            return Err(Error::arm(
                "tip",
                format!(
                    "the chain has {} moving joints; limen takes at most {MAX_CHAIN_JOINTS}",
                    moving.len()
                ),
            ));
        }
        let names: Vec<&str> = moving.iter().map(|j| j.name.as_str()).collect();
        for s in &spec.joints {
            if !names.contains(&s.joint.as_str()) {
                return Err(Error::arm(
                    format!("joints.{}", s.joint),
                    format!(
                        "`{}` is not a moving joint of the chain {} -> {}; its joints are {}",
                        s.joint,
                        chain.root_link,
                        chain.tip_link,
                        names.join(", ")
                    ),
                ));
            }
            if s.paper.is_some() {
                return Err(Error::arm(
                    format!("joints.{}.paper", s.joint),
                    "is for arms positioned by three joints (their paper convention and surface labels): remove it",
                ));
            }
            if s.driver_sign.abs() != 1.0 {
                return Err(Error::arm(
                    format!("joints.{}.driver_sign", s.joint),
                    "must be 1 or -1",
                ));
            }
        }
        let point = spec.point_in_tip_m;
        if !point.coords.iter().all(|v| v.is_finite()) {
            return Err(Error::arm(
                "point_m",
                "must be three finite numbers (metres)",
            ));
        }
        if let Orientation::Held { tolerance_rad } = spec.orientation {
            if !(tolerance_rad.is_finite() && tolerance_rad > 0.0 && tolerance_rad < 0.5) {
                return Err(Error::arm(
                    "orientation.tolerance_deg",
                    "must be more than 0 and less than about 28 degrees (0.5 rad)",
                ));
            }
        }
        let mut joints = Vec::with_capacity(moving.len());
        for joint in &moving {
            let s = spec.joints.iter().find(|s| s.joint == joint.name);
            let (lower_rad, upper_rad) =
                joint_range(joint, &joint.name, s)?.unwrap_or((f64::NEG_INFINITY, f64::INFINITY));
            let hold = s.and_then(|s| s.hold_rad);
            if let Some(h) = hold {
                check_hold(joint, &joint.name, h)?;
                if !(lower_rad..=upper_rad).contains(&h) {
                    return Err(Error::arm(
                        format!("joints.{}.hold_deg", joint.name),
                        format!(
                            "{:.3} degrees is outside the joint's range here ({:.3} to {:.3} degrees, min_deg and max_deg narrowing the URDF's)",
                            h.to_degrees(),
                            lower_rad.to_degrees(),
                            upper_rad.to_degrees()
                        ),
                    ));
                }
            }
            joints.push(WholeJoint {
                name: joint.name.clone(),
                lower_rad,
                upper_rad,
                held: hold.is_some(),
                rate: joint_rate(joint, &joint.name, s)?,
                driver_sign: s.map_or(1.0, |s| s.driver_sign),
                driver_offset_rad: s.map_or(0.0, |s| s.driver_offset_rad),
            });
        }
        let free = joints.iter().filter(|j| !j.held).count();
        if free < 3 {
            return Err(Error::arm(
                "positioning",
                format!("only {free} joint(s) of the chain move; the point needs at least three"),
            ));
        }
        if let Some(values) = &spec.home_rad {
            if values.len() != joints.len() {
                return Err(Error::arm(
                    "home_deg",
                    format!(
                        "has {} values; give one per moving joint in chain order ({})",
                        values.len(),
                        names.join(", ")
                    ),
                ));
            }
        }
        let mut home = [0.0; MAX_CHAIN_JOINTS];
        for (k, (j, h)) in joints.iter().zip(home.iter_mut()).enumerate() {
            let held = spec
                .joints
                .iter()
                .find(|s| s.joint == j.name)
                .and_then(|s| s.hold_rad);
            *h = match (&spec.home_rad, held) {
                (Some(values), _) => values.get(k).copied().unwrap_or(f64::NAN),
                (None, Some(value)) => value,
                (None, None) if j.lower_rad.is_finite() && j.upper_rad.is_finite() => {
                    0.5 * (j.lower_rad + j.upper_rad)
                }
                (None, None) => 0.0,
            };
            if !(h.is_finite() && j.contains(*h)) {
                return Err(Error::arm(
                    "home_deg",
                    format!(
                        "give one value per moving joint in chain order ({}), each within its range; `{}` has {:.3} degrees, its range is {:.3} to {:.3} degrees",
                        names.join(", "),
                        j.name,
                        h.to_degrees(),
                        j.lower_rad.to_degrees(),
                        j.upper_rad.to_degrees()
                    ),
                ));
            }
            if held.is_some_and(|v| (v - *h).abs() > 1e-9) {
                return Err(Error::arm(
                    "home_deg",
                    format!(
                        "`{}` is held at {} degrees; its home value must be the same",
                        j.name,
                        held.unwrap_or(0.0).to_degrees()
                    ),
                ));
            }
        }
        let surfaces = joint_ends(&joints).ok_or_else(|| {
            Error::arm(
                "urdf",
                "two moving joints of the chain share a name; give each joint of the URDF its own",
            )
        })?;
        let mut arm = WholeArm {
            name: spec.name.clone(),
            urdf_source: spec.urdf_source.clone(),
            chain,
            point_in_tip: point,
            joints,
            home,
            orientation: spec.orientation,
            tool_at_home: UnitQuaternion::identity(),
            surfaces,
        };
        arm.tool_at_home = arm.tool_in_root(&home).rotation;
        Ok(arm)
    }

    /// Human-readable name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Where the URDF came from.
    pub fn urdf_source(&self) -> &str {
        &self.urdf_source
    }

    /// The chain.
    pub fn chain(&self) -> &Chain {
        &self.chain
    }

    /// The commanded point, tip link frame, metres.
    pub fn point_in_tip(&self) -> Point3<f64> {
        self.point_in_tip
    }

    /// Number of moving joints of the chain (held ones included).
    pub fn dof(&self) -> usize {
        self.joints.len()
    }

    /// The moving joints, in chain order.
    pub fn joints(&self) -> &[WholeJoint] {
        &self.joints
    }

    /// The limits, as the three-joint arms' surfaces are named: joint k's lower end is
    /// code `2k` (`joint:min`), its upper end `2k + 1` (`joint:max`), in chain order
    /// (held joints included, never active).
    pub fn surfaces(&self) -> &SurfaceTable {
        &self.surfaces
    }

    /// The limit at joint `k`'s lower (`upper = false`) or upper end.
    ///
    /// # Panics
    /// If `k >= dof()`, as indexing a slice does: the index is the caller's.
    pub fn joint_end(&self, k: usize, upper: bool) -> Surface {
        assert!(k < self.dof(), "joint {k} of {}", self.dof());
        Surface::from_code((2 * k + usize::from(upper)) as u8)
            .expect("at most MAX_CHAIN_JOINTS joints: two codes each fit Surface::MAX")
    }

    /// Where the arm starts.
    pub fn home(&self) -> &ChainConfiguration {
        &self.home
    }

    /// How the tool's orientation is treated.
    pub fn orientation(&self) -> Orientation {
        self.orientation
    }

    /// The tool's orientation at home, root frame: the one [`Orientation::Held`] keeps.
    pub fn tool_at_home(&self) -> &UnitQuaternion<f64> {
        &self.tool_at_home
    }

    /// Whether every joint of `q` is within its range (held joints at their values).
    pub fn within_limits(&self, q: &ChainConfiguration) -> bool {
        self.joints
            .iter()
            .zip(q)
            .enumerate()
            .all(|(k, (j, v))| j.contains(*v) && (!j.held || (*v - self.home[k]).abs() <= 1e-12))
    }

    /// `q` moved into every range, held joints at their values; non-finite values are
    /// replaced by home's.
    pub fn clamp(&self, q: &ChainConfiguration) -> ChainConfiguration {
        let mut out = self.home;
        for (k, j) in self.joints.iter().enumerate() {
            if !j.held && q[k].is_finite() {
                out[k] = q[k].clamp(j.lower_rad, j.upper_rad);
            }
        }
        out
    }

    /// The tool frame at `q`: the tip link's orientation, at the commanded point, root
    /// frame. No allocation.
    pub fn tool_in_root(&self, q: &ChainConfiguration) -> Isometry3<f64> {
        let tip = self.chain.tip_in_root(&q[..self.dof()]);
        Isometry3::from_parts(
            Translation3::from((tip * self.point_in_tip).coords),
            tip.rotation,
        )
    }

    /// The commanded point at `q`, root frame, metres.
    pub fn point_in_root(&self, q: &ChainConfiguration) -> Point3<f64> {
        self.chain
            .point_in_root(&q[..self.dof()], &self.point_in_tip)
    }

    /// The tool frame at `q` and the geometric Jacobian: for each moving joint k,
    /// `jacobian[k] = [v; w]`, the commanded point's velocity (metres per radian) and the
    /// tool's angular velocity (radians per radian) per unit speed of joint k, root frame.
    /// Columns past [`dof`](Self::dof) are zero. No allocation.
    pub fn jacobian(
        &self,
        q: &ChainConfiguration,
        jacobian: &mut [[f64; 6]; MAX_CHAIN_JOINTS],
    ) -> Isometry3<f64> {
        let mut t = Isometry3::identity();
        let mut axes = [(Vector3::zeros(), Point3::origin()); MAX_CHAIN_JOINTS];
        let mut k = 0;
        for j in &self.chain.joints {
            if j.moves() {
                // The axis turns with the joint frame, before the joint's own motion.
                let frame = t * j.origin;
                axes[k] = (
                    frame.rotation * j.axis.into_inner(),
                    frame * Point3::origin(),
                );
                t = frame * UnitQuaternion::from_axis_angle(&j.axis, q[k]);
                k += 1;
            } else {
                t *= j.origin;
            }
        }
        let point = t * self.point_in_tip;
        for (column, (a, (axis, at))) in jacobian.iter_mut().zip(axes).enumerate() {
            if column >= k {
                *a = [0.0; 6];
                continue;
            }
            let v = axis.cross(&(point - at));
            *a = [v.x, v.y, v.z, axis.x, axis.y, axis.z];
        }
        Isometry3::from_parts(Translation3::from(point.coords), t.rotation)
    }

    /// The origin of every link frame of the chain at `q` and the commanded point last,
    /// root frame (what the live view draws).
    pub fn link_points(&self, q: &ChainConfiguration) -> Vec<Point3<f64>> {
        self.chain.link_points(&q[..self.dof()], &self.point_in_tip)
    }

    /// `q` in the controller's convention (`driver_sign * q + driver_offset_rad` per joint).
    pub fn driver_values(&self, q: &ChainConfiguration) -> ChainConfiguration {
        let mut out = [0.0; MAX_CHAIN_JOINTS];
        for (k, j) in self.joints.iter().enumerate() {
            out[k] = j.driver_sign * q[k] + j.driver_offset_rad;
        }
        out
    }

    /// Joint velocities `v` in the controller's convention (`driver_sign * v`).
    pub fn driver_rates(&self, v: &ChainConfiguration) -> ChainConfiguration {
        let mut out = [0.0; MAX_CHAIN_JOINTS];
        for (k, j) in self.joints.iter().enumerate() {
            out[k] = j.driver_sign * v[k];
        }
        out
    }

    /// URDF values from values in the controller's convention (the inverse of
    /// [`driver_values`](Self::driver_values)).
    pub fn from_driver_values(&self, driver: &ChainConfiguration) -> ChainConfiguration {
        let mut out = [0.0; MAX_CHAIN_JOINTS];
        for (k, j) in self.joints.iter().enumerate() {
            out[k] = (driver[k] - j.driver_offset_rad) / j.driver_sign;
        }
        out
    }
}

/// The surface table of `joints`' ends: joint k's lower end code `2k`, its upper end
/// `2k + 1`, named `joint:min` and `joint:max`; None where two joints share a name.
fn joint_ends(joints: &[WholeJoint]) -> Option<SurfaceTable> {
    let entries = joints
        .iter()
        .flat_map(|j| {
            [Side::Min, Side::Max].map(|side| SurfaceEntry {
                name: format!("{}:{}", j.name, side.name()),
                label: format!("{}:{}", j.name, side.name()),
                kind: SurfaceKind::Joint {
                    joint: j.name.clone(),
                    side,
                },
            })
        })
        .collect();
    SurfaceTable::new(entries)
}
