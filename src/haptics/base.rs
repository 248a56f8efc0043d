//! The base joint (A1) as both renderers follow it: continuously, within a budget per
//! tick, and turned on the spot where the proxy stands on its axis.
//!
//! The inverse kinematics reads the base angle of a position as an atan2: defined only up
//! to a whole turn (behind the youBot it wraps from +180 to -180 degrees in the middle of
//! the infeasible wedge between A1max and A1min) and not at all on the A1 axis, next to
//! which a short move turns it a long way. A proxy's configuration read afresh from it
//! each tick can jump, so the renderers keep the proxy's base angle from tick to tick
//! instead and read new positions relative to it.

use nalgebra::{Point3, Vector3};

use super::offset::base_limit;
use crate::arm::{Actuated, ArmModel, Side, Surface};

/// A path straight through the A1 axis turns the base angle by half a turn, give or take
/// rounding; it counts as the short way round within this, radians.
pub(crate) const HALF_TURN_SLACK_RAD: f64 = 1e-6;

/// `x` wrapped into [-pi, pi].
#[inline]
pub(crate) fn wrap(x: f64) -> f64 {
    x - std::f64::consts::TAU * (x / std::f64::consts::TAU).round()
}

/// The range of the base joint, radians: its limits ([`base_limit`]), unbounded without.
pub fn base_range<A: ArmModel + ?Sized>(arm: &A) -> (f64, f64) {
    Surface::all().filter_map(|s| base_limit(arm, s)).fold(
        (f64::NEG_INFINITY, f64::INFINITY),
        |(lo, hi), l| match l.side {
            Side::Min => (lo.max(l.bound_rad), hi),
            Side::Max => (lo, hi.min(l.bound_rad)),
        },
    )
}

/// The base angle of `position` read on the turn of `reference` (the base angle of a
/// position next to it): `reference + wrap(atan2 - reference)`; `reference` itself on the
/// A1 axis, where the angle is undefined.
pub(crate) fn base_angle_near<A: ArmModel + ?Sized>(
    arm: &A,
    position: &Point3<f64>,
    reference: f64,
) -> f64 {
    arm.base_angle(position)
        .map_or(reference, |a| reference + wrap(a - reference))
}

/// The base angle a proxy at base angle `theta1` turns towards for `hip`, if it turns at
/// all: the HIP's own when it is within `range`, the limit on the proxy's side of the
/// wedge when it is not; and only when that is the short way round, as a Cartesian move
/// would go (the long way would be undone by the next move, and the proxy would rock on
/// the spot). None for a HIP on the axis.
pub(crate) fn base_target<A: ArmModel + ?Sized>(
    arm: &A,
    hip: &Point3<f64>,
    theta1: f64,
    (min, max): (f64, f64),
) -> Option<f64> {
    let a = arm.base_angle(hip)?;
    let target = if (min..=max).contains(&a) {
        a
    } else {
        (theta1 + wrap(a - theta1)).clamp(min, max)
    };
    ((target - theta1).abs() <= std::f64::consts::PI + HALF_TURN_SLACK_RAD).then_some(target)
}

/// The axis the base joint turns the arm about (the A1 axis), found from the forward
/// kinematics: the command points at theta1, theta1 + 90 and theta1 + 180 degrees lie on
/// a circle about it.
#[derive(Copy, Clone, Debug, PartialEq)]
pub(crate) struct BaseAxis {
    point: Point3<f64>,
    /// Unit; turning theta1 up turns the arm about it right-handedly.
    direction: Vector3<f64>,
}

impl BaseAxis {
    /// The base axis of `arm`; None if turning the base does not move `q`'s command point.
    pub(crate) fn of<A: ArmModel + ?Sized>(arm: &A, q: &Actuated) -> Option<BaseAxis> {
        let turned = |by: f64| arm.forward(&[q[0] + by, q[1], q[2]]);
        let (p0, p1, p2) = (
            turned(0.0),
            turned(std::f64::consts::FRAC_PI_2),
            turned(std::f64::consts::PI),
        );
        let point = nalgebra::center(&p0, &p2);
        let direction = (p0 - point).cross(&(p1 - point)).try_normalize(1e-12)?;
        Some(BaseAxis { point, direction })
    }

    /// How far `x` is from the axis, metres.
    pub(crate) fn distance(&self, x: &Point3<f64>) -> f64 {
        let w = x - self.point;
        (w - self.direction * self.direction.dot(&w)).norm()
    }

    /// `x` turned about the axis by `phi` radians (as theta1 + phi would turn it).
    pub(crate) fn turn(&self, x: &Point3<f64>, phi: f64) -> Point3<f64> {
        let k = self.direction;
        let w = x - self.point;
        let along = k * k.dot(&w);
        let across = w - along;
        let (s, c) = phi.sin_cos();
        self.point + along + across * c + k.cross(&across) * s
    }

    /// The point nearest to `x` of the half-plane (bounded by the axis) that `x`'s own
    /// half-plane turns into by `phi`: `x` turned by `phi` and moved towards the axis by
    /// the cosine, onto the axis itself when `|phi|` is a quarter turn or more.
    pub(crate) fn onto_turned_half_plane(&self, x: &Point3<f64>, phi: f64) -> Point3<f64> {
        let k = self.direction;
        let w = x - self.point;
        let along = k * k.dot(&w);
        let across = w - along;
        let (s, c) = phi.sin_cos();
        self.point + along + (across * c + k.cross(&across) * s) * c.max(0.0)
    }
}
