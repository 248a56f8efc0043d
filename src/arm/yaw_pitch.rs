//! The closed-form kinematics of the usual positioning structure: a base yaw joint and two
//! parallel pitch joints (the youBot, the UR5, the SO-101, the Panda with its joint 3
//! held). Both [`LevelledArm`](super::LevelledArm) and the arms loaded from a URDF
//! ([`UrdfArm`](super::UrdfArm)) compute with it.
//!
//! In the model's own frame (z along the yaw axis, angles `theta`, zero with both links
//! along +z, positive leaning outward):
//!
//! ```text
//! rho = offset + L1 sin(theta2) + L2 sin(theta2 + theta3)   distance from the yaw axis, in the pitch plane
//! x   = axis_x + rho cos(theta1) - lateral sin(theta1)
//! y   = axis_y + rho sin(theta1) + lateral cos(theta1)
//! z   = shoulder_height + L1 cos(theta2) + L2 cos(theta2 + theta3)
//! ```
//!
//! `lateral` is the point's constant distance from the pitch plane through the yaw axis
//! (the UR5's links are side by side). The inverse kinematics takes the branch
//! `theta3 >= 0` (elbow on one side; `theta3 = 0` is the arm stretched, the workspace
//! limit) and `rho >= 0` (the arm never leans behind its yaw axis).

use nalgebra::Point3;

use super::joints::{Actuated, Interval, JointBox};

/// Distance within which a target at the arm's full reach counts as exactly stretched,
/// metres. Near the stretched singularity the elbow angle is ill-conditioned (a 1e-16 m
/// rounding error moves it by 1e-8 rad), so targets this close are solved as stretched;
/// the position error that introduces is below this distance.
pub const STRETCH_SNAP_M: f64 = 1e-12;

/// Configurations whose command point is closer than this to the yaw axis are left out of
/// the IK branch: on the axis theta1 is undefined, and this close to it a rounding error
/// of the position turns into a visible error of theta1. Metres.
pub const AXIS_CLEARANCE_M: f64 = 1e-6;

/// Lengths and placement, metres, in the model's frame.
#[derive(Clone, Debug, PartialEq)]
pub struct YawPitchPitch {
    /// x of the yaw axis.
    pub axis_x_m: f64,
    /// y of the yaw axis.
    pub axis_y_m: f64,
    /// Height of the first pitch axis.
    pub shoulder_height_m: f64,
    /// Distance of the first pitch axis from the yaw axis, in the pitch plane, outward
    /// (negative for a shoulder behind the yaw axis).
    pub shoulder_offset_m: f64,
    /// The point's distance from the pitch plane through the yaw axis.
    pub lateral_m: f64,
    /// L1: first pitch axis to second.
    pub link1_m: f64,
    /// L2: second pitch axis to the point.
    pub link2_m: f64,
}

/// What the inverse kinematics found.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct PlanarSolution {
    /// Model angles; theta1 in (-pi, pi], theta2 wrapped into (-pi, pi], theta3 in [0, pi].
    pub theta: Actuated,
    /// Distance of the target from the first pitch axis, metres.
    pub shoulder_distance_m: f64,
}

/// Half the base angle that the configurations of a ball of `radius_m` span, for a ball
/// at `axis_distance_m` from the yaw axis of an arm whose pitch plane is `lateral_m` to
/// the side of it (with a margin); None when the ball reaches the axis, or the cylinder
/// of that radius round it where the base angle turns fastest. A point at distance `s`
/// from the axis and azimuth `a` has base angle `a - asin(lateral / s)`: over the ball,
/// `a` is within `asin(r / d)` of the centre's, and `s` in `[d - r, d + r]`, where
/// `asin(lateral / s)` moves most towards `d - r` (it falls and is convex in `s`).
fn half_width(axis_distance_m: f64, lateral_m: f64, radius_m: f64) -> Option<f64> {
    let (d, r, lateral) = (axis_distance_m, radius_m.max(0.0), lateral_m.abs());
    let inner = d - r;
    (inner > lateral).then(|| {
        let azimuth = (r / d).asin();
        let offset = if lateral > 0.0 {
            (lateral / inner).asin() - (lateral / d).asin()
        } else {
            0.0
        };
        azimuth + offset + 1e-9
    })
}

/// The base angles within `half` of `theta1`; every angle where the ball holds the axis
/// (`half` None) or where the interval crosses theta1 = +-pi (it would need two index
/// ranges).
fn about(theta1: f64, half: Option<f64>) -> Interval {
    let Some(half) = half else {
        return Interval::EVERYTHING;
    };
    let (lo, hi) = (theta1 - half, theta1 + half);
    if lo > -std::f64::consts::PI && hi < std::f64::consts::PI {
        Interval::new(lo, hi)
    } else {
        Interval::EVERYTHING
    }
}

impl YawPitchPitch {
    /// Full reach from the first pitch axis, L1 + L2, metres.
    pub fn reach_m(&self) -> f64 {
        self.link1_m + self.link2_m
    }

    /// Inner radius around the first pitch axis, |L1 - L2|, metres.
    pub fn inner_radius_m(&self) -> f64 {
        (self.link1_m - self.link2_m).abs()
    }

    /// The two-link part: the point relative to the first pitch axis as (outward, up).
    pub fn planar(&self, theta2: f64, theta3: f64) -> (f64, f64) {
        let (s2, c2) = theta2.sin_cos();
        let (s23, c23) = (theta2 + theta3).sin_cos();
        (
            self.link1_m * s2 + self.link2_m * s23,
            self.link1_m * c2 + self.link2_m * c23,
        )
    }

    /// Distance of the point from the yaw axis within the pitch plane.
    fn rho(&self, theta: &Actuated) -> f64 {
        self.shoulder_offset_m + self.planar(theta[1], theta[2]).0
    }

    /// Distance of the point from the yaw axis, metres.
    pub fn axis_distance_m(&self, theta: &Actuated) -> f64 {
        self.rho(theta).hypot(self.lateral_m)
    }

    /// Half the base angle that the configurations of a ball of `radius_m` about the point
    /// span (with a margin; a shoulder offset sideways widens it); None when the ball
    /// reaches the yaw axis, or the cylinder of the offset's radius round it.
    pub fn base_half_width(&self, theta: &Actuated, radius_m: f64) -> Option<f64> {
        half_width(self.axis_distance_m(theta), self.lateral_m, radius_m)
    }

    /// [`base_half_width`](Self::base_half_width) for the configuration whose point is
    /// `point`: the same, from the point's own distance from the yaw axis, without the
    /// forward kinematics.
    pub fn base_half_width_at(&self, point: &Point3<f64>, radius_m: f64) -> Option<f64> {
        let (dx, dy) = (point.x - self.axis_x_m, point.y - self.axis_y_m);
        half_width((dx * dx + dy * dy).sqrt(), self.lateral_m, radius_m)
    }

    /// The point's position.
    pub fn forward(&self, theta: &Actuated) -> Point3<f64> {
        let (outward, up) = self.planar(theta[1], theta[2]);
        let rho = self.shoulder_offset_m + outward;
        let (s1, c1) = theta[0].sin_cos();
        let d = self.lateral_m;
        Point3::new(
            self.axis_x_m + rho * c1 - d * s1,
            self.axis_y_m + rho * s1 + d * c1,
            self.shoulder_height_m + up,
        )
    }

    /// The target about the yaw axis: its base angle (None on the axis, or within the
    /// lateral offset of it) and its distance from the axis within the pitch plane.
    fn about_axis(&self, p: &Point3<f64>) -> (Option<f64>, f64) {
        let (dx, dy) = (p.x - self.axis_x_m, p.y - self.axis_y_m);
        let d = self.lateral_m;
        let r_sq = dx * dx + dy * dy;
        let rho = (r_sq - d * d).max(0.0).sqrt();
        if dx == 0.0 && dy == 0.0 {
            return (None, rho);
        }
        (Some(dy.atan2(dx) - d.atan2(rho)), rho)
    }

    /// Inverse kinematics on the branch; finite input gives finite output.
    pub fn inverse(&self, p: &Point3<f64>) -> PlanarSolution {
        let (theta1, rho) = self.about_axis(p);
        let theta1 = wrap_angle(theta1.unwrap_or(0.0));
        let outward = rho - self.shoulder_offset_m;
        let up = p.z - self.shoulder_height_m;
        let d = outward.hypot(up);
        let theta3 = if self.reach_m() - d < STRETCH_SNAP_M {
            0.0
        } else {
            self.elbow_for_distance(d)
        };
        // Direction of the target from the pitch axis, from vertical, positive outward.
        let direction = if d == 0.0 { 0.0 } else { outward.atan2(up) };
        let theta2 = wrap_angle(direction - self.shoulder_angle(theta3));
        PlanarSolution {
            theta: [theta1, theta2, theta3],
            shoulder_distance_m: d.min(f64::MAX),
        }
    }

    /// The outward component of where the inverse kinematics puts the point (from the
    /// pitch axis) for a target `outward` of it and `up`: the target itself where it is
    /// reachable, else at the distance clamped to the reachable annulus, in its direction.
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

    /// Elbow angle theta3 in [0, pi] that puts the point at distance `d` from the pitch
    /// axis (clamped to the reachable annulus). Heron's form, accurate at both ends.
    pub fn elbow_for_distance(&self, d: f64) -> f64 {
        let (l1, l2) = (self.link1_m, self.link2_m);
        let outer = ((l1 + l2) - d) * ((l1 + l2) + d);
        let inner = (d - (l1 - l2)) * (d + (l1 - l2));
        let twice_area = (outer.max(0.0) * inner.max(0.0)).sqrt();
        twice_area.atan2(d * d - l1 * l1 - l2 * l2)
    }

    /// Angle at the pitch axis between link 1 and the line to the point, for elbow theta3.
    fn shoulder_angle(&self, theta3: f64) -> f64 {
        let (l1, l2) = (self.link1_m, self.link2_m);
        let (s3, c3) = theta3.sin_cos();
        (l2 * s3).atan2(l1 + l2 * c3)
    }

    /// Column k is d(position)/d(theta_k).
    pub fn jacobian(&self, theta: &Actuated) -> [[f64; 3]; 3] {
        let (l1, l2) = (self.link1_m, self.link2_m);
        let (s1, c1) = theta[0].sin_cos();
        let (s2, c2) = theta[1].sin_cos();
        let (s23, c23) = (theta[1] + theta[2]).sin_cos();
        let rho = self.shoulder_offset_m + l1 * s2 + l2 * s23;
        let d = self.lateral_m;
        let (drho2, dup2) = (l1 * c2 + l2 * c23, -l1 * s2 - l2 * s23);
        let (drho3, dup3) = (l2 * c23, -l2 * s23);
        [
            [-rho * s1 - d * c1, rho * c1 - d * s1, 0.0],
            [drho2 * c1, drho2 * s1, dup2],
            [drho3 * c1, drho3 * s1, dup3],
        ]
    }

    /// How far inside the branch's half-plane `theta` is: the distance from the yaw axis
    /// within the pitch plane, less the clearance.
    pub fn branch_margin_m(&self, theta: &Actuated) -> f64 {
        self.rho(theta) - AXIS_CLEARANCE_M
    }

    /// theta1 of `inverse(p)` when that configuration is on the branch; None off it and
    /// for non-finite input.
    pub fn base_angle(&self, p: &Point3<f64>) -> Option<f64> {
        if !(p.x.is_finite() && p.y.is_finite() && p.z.is_finite()) {
            return None;
        }
        let (theta1, rho) = self.about_axis(p);
        let outward = rho - self.shoulder_offset_m;
        let offset = self.shoulder_offset_m;
        // A target outward of the pitch axis puts the point outward of it too.
        let on_branch = (outward >= 0.0 && offset >= AXIS_CLEARANCE_M)
            || offset + self.planar_outward(outward, p.z - self.shoulder_height_m)
                - AXIS_CLEARANCE_M
                >= 0.0;
        on_branch.then(|| wrap_angle(theta1.unwrap_or(0.0)))
    }

    /// An upper bound on `|d forward(theta + t dtheta) / dt|` over `theta` in `within`.
    pub fn speed_bound(&self, dtheta: &[f64; 3], within: &JointBox) -> f64 {
        let (l1, l2) = (self.link1_m, self.link2_m);
        // The pitch-axis-to-point distance is largest where theta3 is closest to zero.
        let theta3_nearest_zero = within[2].clamp(0.0);
        let d_max = (l1 * l1 + l2 * l2 + 2.0 * l1 * l2 * theta3_nearest_zero.cos())
            .max(0.0)
            .sqrt();
        // Distance from the axis: offset + L1 sin(theta2) + L2 sin(theta2 + theta3),
        // bounded termwise over the box.
        let s2 = sin_range(within[1]);
        let s23 = sin_range(Interval::new(
            within[1].lo + within[2].lo,
            within[1].hi + within[2].hi,
        ));
        let offset = self.shoulder_offset_m;
        let rho_lo = offset + l1 * s2.lo + l2 * s23.lo;
        let rho_hi = offset + l1 * s2.hi + l2 * s23.hi;
        let rho_max = rho_lo.abs().max(rho_hi.abs()).min(offset.abs() + d_max);
        let radius = rho_max.hypot(self.lateral_m);
        let (a, b) = (dtheta[1].abs(), dtheta[2].abs());
        // Two ways to sum the planar velocity: via the elbow (link 1 and link 2 angular
        // rates) or via both pitch axes directly; both are upper bounds, take the smaller.
        let planar = (l1 * a + l2 * (dtheta[1] + dtheta[2]).abs()).min(d_max * a + l2 * b);
        (radius * dtheta[0]).hypot(planar)
    }

    /// The base angle's interval of [`preimage_box`](Self::preimage_box).
    pub fn base_interval(&self, theta: &Actuated, radius_m: f64) -> Interval {
        about(theta[0], self.base_half_width(theta, radius_m))
    }

    /// [`base_interval`](Self::base_interval) for the configuration of base angle `theta1`
    /// whose point is `point`, from the point's distance from the yaw axis
    /// ([`base_half_width_at`](Self::base_half_width_at)).
    pub fn base_interval_at(&self, theta1: f64, point: &Point3<f64>, radius_m: f64) -> Interval {
        about(theta1, self.base_half_width_at(point, radius_m))
    }

    /// A box of model angles that holds every branch configuration whose point is within
    /// `radius_m` of `forward(theta)`. Intervals may be unbounded.
    pub fn preimage_box(&self, theta: &Actuated, radius_m: f64) -> JointBox {
        const MARGIN: f64 = 1e-9;
        let r = radius_m.max(0.0);
        let (outward, up) = self.planar(theta[1], theta[2]);
        let theta1 = self.base_interval(theta, r);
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
            let (l1, l2) = (self.link1_m, self.link2_m);
            if l1 > l2 {
                let d_star = (l1 * l1 - l2 * l2).sqrt();
                if d_lo < d_star && d_star < d_hi {
                    s_hi = s_hi.max(shoulder(d_star));
                }
            }
            let direction = theta[1] + self.shoulder_angle(theta[2]);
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
