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

use super::joints::{Actuated, Interval, JointBox};
use super::limit::{Limit, Violations};
use super::model::{Affine, ArmModel, IkSolution, RateLimit};
use super::surface::{Side, Surface};
use crate::{Error, Result};

/// Distance within which a target at the arm's full reach counts as exactly stretched,
/// metres. Near the stretched singularity the elbow angle is ill-conditioned (a 1e-16 m
/// rounding error moves it by 1e-8 rad), so targets this close are solved as stretched;
/// the position error that introduces is below this distance.
pub const STRETCH_SNAP_M: f64 = 1e-12;

/// Configurations whose command point is closer than this to the A1 axis are left out of
/// the IK branch: on the axis theta1 is undefined, and this close to it a rounding error
/// of the position turns into a visible error of theta1. Metres.
pub const AXIS_CLEARANCE_M: f64 = 1e-6;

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
                    surface: Surface::of_joint(j, side).expect("four joints"),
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
            geometry,
            joints,
            a5_driver_rad,
            limits,
        })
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

    /// The two-link part: A4 relative to the A2 pivot as (outward, up), metres.
    fn planar(&self, theta2: f64, theta3: f64) -> (f64, f64) {
        let g = &self.geometry;
        let (s2, c2) = theta2.sin_cos();
        let (s23, c23) = (theta2 + theta3).sin_cos();
        (
            g.link1_m * s2 + g.link2_m * s23,
            g.link1_m * c2 + g.link2_m * c23,
        )
    }

    /// The outward component of where the inverse kinematics puts A4 (from A2) for a
    /// target `outward` of A2 and `up` from it: the target itself where it is reachable,
    /// else at the distance clamped to the reachable annulus, in the target's direction.
    fn planar_outward(&self, outward: f64, up: f64) -> f64 {
        let (reach, inner) = (self.reach_m(), self.inner_radius_m());
        let d = outward.hypot(up);
        let clamped = if reach - d < STRETCH_SNAP_M {
            reach
        } else if d < inner {
            inner
        } else {
            return outward;
        };
        if d.is_finite() && d > 0.0 {
            clamped * (outward / d)
        } else {
            clamped * outward.atan2(up).sin()
        }
    }

    /// Elbow angle theta3 in [0, pi] that puts A4 at distance `d` from A2 (clamped to the
    /// reachable annulus). Heron's form, accurate at both ends.
    fn elbow_for_distance(&self, d: f64) -> f64 {
        let (l1, l2) = (self.geometry.link1_m, self.geometry.link2_m);
        let outer = ((l1 + l2) - d) * ((l1 + l2) + d);
        let inner = (d - (l1 - l2)) * (d + (l1 - l2));
        let twice_area = (outer.max(0.0) * inner.max(0.0)).sqrt();
        twice_area.atan2(d * d - l1 * l1 - l2 * l2)
    }

    /// Angle at A2 between link 1 and the line to A4, for elbow angle theta3.
    fn shoulder_angle(&self, theta3: f64) -> f64 {
        let (l1, l2) = (self.geometry.link1_m, self.geometry.link2_m);
        let (s3, c3) = theta3.sin_cos();
        (l2 * s3).atan2(l1 + l2 * c3)
    }
}

/// The range of `sin` over an interval.
fn sin_range(x: Interval) -> Interval {
    use std::f64::consts::{FRAC_PI_2, TAU};
    if x.width().is_nan() || x.width() >= TAU {
        return Interval::new(-1.0, 1.0);
    }
    let (a, b) = (x.lo.sin(), x.hi.sin());
    let mut out = Interval::new(a.min(b), a.max(b));
    // Does the interval contain a maximum (pi/2 + 2k pi) or a minimum (-pi/2 + 2k pi)?
    let contains = |peak: f64| ((x.lo - peak) / TAU).ceil() <= ((x.hi - peak) / TAU).floor();
    if contains(FRAC_PI_2) {
        out.hi = 1.0;
    }
    if contains(-FRAC_PI_2) {
        out.lo = -1.0;
    }
    out
}

/// `x` wrapped into (-pi, pi].
pub(crate) fn wrap_angle(x: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    let mut y = x % TAU;
    if y > PI {
        y -= TAU;
    } else if y <= -PI {
        y += TAU;
    }
    y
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

    fn joint_count(&self) -> usize {
        4
    }

    fn rate_limit(&self, joint: usize) -> RateLimit {
        self.joints.get(joint).map_or(RateLimit::YOUBOT, |j| j.rate)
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
            _ => Affine {
                coefficients: [0.0, -1.0, -1.0],
                offset_rad: std::f64::consts::FRAC_PI_2,
            },
        }
    }

    fn forward(&self, q: &Actuated) -> Point3<f64> {
        let g = &self.geometry;
        let (outward, up) = self.planar(q[1], q[2]);
        let rho = g.shoulder_offset_m + outward;
        let (s1, c1) = q[0].sin_cos();
        Point3::new(
            g.a1_axis_x_m + rho * c1,
            g.a1_axis_y_m + rho * s1,
            g.shoulder_height_m + up,
        )
    }

    fn inverse(&self, p: &Point3<f64>) -> Result<IkSolution> {
        for (what, value) in [
            ("command position x", p.x),
            ("command position y", p.y),
            ("command position z", p.z),
        ] {
            if !value.is_finite() {
                return Err(Error::NonFinite { what, value });
            }
        }
        let g = &self.geometry;
        let (dx, dy) = (p.x - g.a1_axis_x_m, p.y - g.a1_axis_y_m);
        let theta1 = if dx == 0.0 && dy == 0.0 {
            0.0
        } else {
            dy.atan2(dx)
        };
        let outward = dx.hypot(dy) - g.shoulder_offset_m;
        let up = p.z - g.shoulder_height_m;
        let d = outward.hypot(up);
        let reach = self.reach_m();
        let theta3 = if reach - d < STRETCH_SNAP_M {
            0.0
        } else {
            self.elbow_for_distance(d)
        };
        // Direction of the target from A2, measured from vertical, positive outward.
        let direction = if d == 0.0 { 0.0 } else { outward.atan2(up) };
        let theta2 = wrap_angle(direction - self.shoulder_angle(theta3));
        let q = [theta1, theta2, theta3];
        let angles = self.angles(&q);
        let mut violations = Violations::NONE;
        for limit in &self.limits {
            let amount = if limit.surface == Surface::Workspace {
                (d - reach).min(f64::MAX)
            } else {
                -limit.slack(angles.theta_rad[limit.joint])
            };
            violations.set(limit.surface, amount);
        }
        Ok(IkSolution {
            angles,
            violations,
            shoulder_distance_m: d.min(f64::MAX),
        })
    }

    fn jacobian(&self, q: &Actuated) -> [[f64; 3]; 3] {
        let g = &self.geometry;
        let (l1, l2) = (g.link1_m, g.link2_m);
        let (s1, c1) = q[0].sin_cos();
        let (s2, c2) = q[1].sin_cos();
        let (s23, c23) = (q[1] + q[2]).sin_cos();
        let rho = g.shoulder_offset_m + l1 * s2 + l2 * s23;
        let (drho2, dup2) = (l1 * c2 + l2 * c23, -l1 * s2 - l2 * s23);
        let (drho3, dup3) = (l2 * c23, -l2 * s23);
        [
            [-rho * s1, rho * c1, 0.0],
            [drho2 * c1, drho2 * s1, dup2],
            [drho3 * c1, drho3 * s1, dup3],
        ]
    }

    fn branch_margin_m(&self, q: &Actuated) -> f64 {
        // The elbow branch (theta3 >= 0) is the workspace limit, a labelled `Limit`; what
        // is left is atan2's half-plane: the arm never leans behind the A1 axis.
        let (outward, _) = self.planar(q[1], q[2]);
        self.geometry.shoulder_offset_m + outward - AXIS_CLEARANCE_M
    }

    fn base_angle(&self, p: &Point3<f64>) -> Option<f64> {
        // What `inverse` and `branch_margin_m` give, without the rest of the inverse
        // kinematics.
        if !(p.x.is_finite() && p.y.is_finite() && p.z.is_finite()) {
            return None;
        }
        let g = &self.geometry;
        let (dx, dy) = (p.x - g.a1_axis_x_m, p.y - g.a1_axis_y_m);
        let outward = dx.hypot(dy) - g.shoulder_offset_m;
        // A target outward of A2 puts A4 outward of it too: on the branch.
        let on_branch = (outward >= 0.0 && g.shoulder_offset_m >= AXIS_CLEARANCE_M)
            || g.shoulder_offset_m + self.planar_outward(outward, p.z - g.shoulder_height_m)
                - AXIS_CLEARANCE_M
                >= 0.0;
        on_branch.then(|| {
            if dx == 0.0 && dy == 0.0 {
                0.0
            } else {
                dy.atan2(dx)
            }
        })
    }

    fn speed_bound(&self, dq: &[f64; 3], within: &JointBox) -> f64 {
        let g = &self.geometry;
        let (l1, l2) = (g.link1_m, g.link2_m);
        // The A2-A4 distance is largest where theta3 is closest to zero.
        let theta3_nearest_zero = within[2].clamp(0.0);
        let d_max = (l1 * l1 + l2 * l2 + 2.0 * l1 * l2 * theta3_nearest_zero.cos())
            .max(0.0)
            .sqrt();
        // Distance from the A1 axis: offset + L1 sin(theta2) + L2 sin(theta2 + theta3),
        // bounded termwise over the box.
        let s2 = sin_range(within[1]);
        let s23 = sin_range(Interval::new(
            within[1].lo + within[2].lo,
            within[1].hi + within[2].hi,
        ));
        let rho_lo = g.shoulder_offset_m + l1 * s2.lo + l2 * s23.lo;
        let rho_hi = g.shoulder_offset_m + l1 * s2.hi + l2 * s23.hi;
        let rho_max = rho_lo
            .abs()
            .max(rho_hi.abs())
            .min(g.shoulder_offset_m + d_max);
        let (a, b) = (dq[1].abs(), dq[2].abs());
        // Two ways to sum the planar velocity: via A3 (link 1 and link 2 angular rates)
        // or via A2 and A3 directly; both are upper bounds, take the smaller.
        let planar = (l1 * a + l2 * (dq[1] + dq[2]).abs()).min(d_max * a + l2 * b);
        (rho_max * dq[0]).hypot(planar)
    }

    fn preimage_box(&self, q: &Actuated, radius_m: f64) -> JointBox {
        const MARGIN: f64 = 1e-9;
        let g = &self.geometry;
        let r = radius_m.max(0.0);
        let (outward, up) = self.planar(q[1], q[2]);
        let rho = g.shoulder_offset_m + outward;
        let theta1 = if rho > r {
            let half = (r / rho).asin() + MARGIN;
            let (lo, hi) = (q[0] - half, q[0] + half);
            // An interval that crosses theta1 = +-pi would need two index ranges; take all.
            if lo > -std::f64::consts::PI && hi < std::f64::consts::PI {
                Interval::new(lo, hi)
            } else {
                Interval::EVERYTHING
            }
        } else {
            Interval::EVERYTHING
        };
        let d = outward.hypot(up);
        let d_lo = (d - r).max(self.inner_radius_m());
        let d_hi = (d + r).min(self.reach_m());
        let theta3 = Interval::new(
            self.elbow_for_distance(d_hi) - MARGIN,
            self.elbow_for_distance(d_lo) + MARGIN,
        );
        let theta2 = if d > r {
            // Shoulder angle as a function of distance: extremes at the ends of
            // [d_lo, d_hi] and, when L1 > L2, a maximum at sqrt(L1^2 - L2^2).
            let shoulder = |dist: f64| self.shoulder_angle(self.elbow_for_distance(dist));
            let (mut s_lo, mut s_hi) = (shoulder(d_lo), shoulder(d_hi));
            if s_lo > s_hi {
                std::mem::swap(&mut s_lo, &mut s_hi);
            }
            let (l1, l2) = (g.link1_m, g.link2_m);
            if l1 > l2 {
                let d_star = (l1 * l1 - l2 * l2).sqrt();
                if d_lo < d_star && d_star < d_hi {
                    s_hi = s_hi.max(shoulder(d_star));
                }
            }
            let direction = q[1] + self.shoulder_angle(q[2]);
            let spread = (r / d).asin();
            let lo = direction - spread - s_hi - MARGIN;
            let hi = direction + spread - s_lo + MARGIN;
            if hi - lo < std::f64::consts::PI {
                Interval::new(lo, hi)
            } else {
                Interval::EVERYTHING
            }
        } else {
            Interval::EVERYTHING
        };
        [theta1, theta2, theta3]
    }
}
