//! The command limiter: between the proxy's configuration and the robot, a joint command
//! the arm can follow.
//!
//! Every tick the command moves toward its target (the proxy configuration, projected onto
//! the limits) as fast as each joint's velocity and acceleration limits allow
//! ([`RateLimit`], from the arm model), and no faster; it slows down in time to stop on the
//! target. Every joint that has limits counts, derived ones too (the youBot's levelling A4
//! moves at `-(v2 + v3)`). Guarantees, for every tick `k` and every joint `j` with row
//! `c_j` (its affine coefficients in the actuated joints):
//!
//! - **velocity**: `|c_j . (q_k - q_{k-1})| <= max_velocity_j * dt`;
//! - **acceleration**: `|c_j . (q_k - 2 q_{k-1} + q_{k-2})| <= max_acceleration_j * dt^2`;
//! - **position**: `q_k` satisfies every limit of the arm.
//!
//! Why the position guarantee holds: the limits are half-spaces of joint space, so the
//! feasible set is convex, and a step toward a feasible target stays feasible. Acceleration
//! limits alone would break that (a command moving fast cannot turn at once), so the
//! limiter keeps a stronger invariant: braking from the current state, with every joint
//! slowed in proportion (the direction of motion kept) at the acceleration limit of the
//! most constrained joint, ends inside the limits. Proportional braking moves along a
//! straight segment, which is feasible when both of its ends are; each tick takes the
//! largest blend between "brake" and "head for the target" that keeps the invariant, and
//! braking always does. A hold ([`CommandLimiter::brake`]) is that braking: the arm comes
//! to rest at the acceleration limit, never with an instant stop.
//!
//! No allocation, no panic, bounded work (a fixed number of bisection steps).

use crate::arm::{project_to_limits, within_limits, Actuated, ArmModel};

/// Limits count as holding within this slack, radians.
const TOLERANCE_RAD: f64 = 1e-10;

/// Bisection steps for the blend between braking and heading for the target.
const BLEND_STEPS: usize = 24;

/// What one step of the limiter produced.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct CommandStep {
    /// The command, actuated joints, paper convention, radians.
    pub q_rad: Actuated,
    /// Its velocity, `(q_k - q_{k-1}) / dt`, radians per second.
    pub velocity_rad_s: Actuated,
    /// Whether the command is at rest (zero velocity).
    pub at_rest: bool,
}

/// The joint command's state: where it is and how fast it moves.
#[derive(Clone, Debug, PartialEq)]
pub struct CommandLimiter {
    q: Actuated,
    v: Actuated,
    period_s: f64,
}

type V3 = [f64; 3];

fn dot(a: &V3, b: &V3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn axpy(x: &V3, s: f64, y: &V3) -> V3 {
    [x[0] + s * y[0], x[1] + s * y[1], x[2] + s * y[2]]
}

fn sub(a: &V3, b: &V3) -> V3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn norm(a: &V3) -> f64 {
    dot(a, a).sqrt()
}

impl CommandLimiter {
    /// A command at rest at `q` (moved onto the limits of `arm` if it is beyond them),
    /// stepping every `period_s` seconds.
    pub fn at_rest<A: ArmModel + ?Sized>(arm: &A, q: &Actuated, period_s: f64) -> CommandLimiter {
        CommandLimiter {
            q: project_to_limits(arm, q),
            v: [0.0; 3],
            period_s,
        }
    }

    /// Where the command is, radians.
    pub fn q_rad(&self) -> Actuated {
        self.q
    }

    /// How fast it moves, radians per second.
    pub fn velocity_rad_s(&self) -> Actuated {
        self.v
    }

    /// Put the command at rest at `q` (the robot's measured configuration, for instance;
    /// moved onto the limits if it is beyond them).
    pub fn reset<A: ArmModel + ?Sized>(&mut self, arm: &A, q: &Actuated) {
        self.q = project_to_limits(arm, q);
        self.v = [0.0; 3];
    }

    fn output(&self) -> CommandStep {
        CommandStep {
            q_rad: self.q,
            velocity_rad_s: self.v,
            at_rest: self.v == [0.0; 3],
        }
    }

    /// The largest `s` with `|c_j . (s d)| <= bound_j` for every joint, where `bound` is
    /// the velocity (`accel = false`) or acceleration limit; infinite when `d` moves no joint.
    fn scale_for<A: ArmModel + ?Sized>(arm: &A, d: &V3, accel: bool) -> f64 {
        let mut s = f64::INFINITY;
        for j in 0..arm.joint_count() {
            let rate = arm.rate_limit(j);
            let bound = if accel {
                rate.max_acceleration_rad_s2
            } else {
                rate.max_velocity_rad_s
            };
            let c = arm.joint_affine(j).coefficients;
            let along = dot(&c, d).abs();
            if along > 0.0 {
                s = s.min(bound / along);
            }
        }
        s
    }

    /// The velocity after one tick of proportional braking from `v`: every joint slowed by
    /// the same fraction, the most constrained at its acceleration limit.
    fn braked<A: ArmModel + ?Sized>(&self, arm: &A, v: &V3) -> V3 {
        // The fraction of the speed one tick's acceleration takes off.
        let f = Self::scale_for(arm, v, true) * self.period_s;
        let keep = (1.0 - f).max(0.0);
        if keep.is_finite() {
            v.map(|x| x * keep)
        } else {
            [0.0; 3]
        }
    }

    /// Where proportional braking from `q` moving at `v` comes to rest.
    fn rest_point<A: ArmModel + ?Sized>(&self, arm: &A, q: &V3, v: &V3) -> V3 {
        // Each tick the speed drops by the fraction f of its starting value.
        let f = Self::scale_for(arm, v, true) * self.period_s;
        if !(f.is_finite() && f > 0.0) {
            return *q;
        }
        // Sum over ticks i = 1..n of (1 - i f), n = floor(1 / f), times v dt; for very
        // slow motion its upper bound 1 / 2f (the sum is at most that for every n).
        let whole = 1.0 / f;
        let ticks = if whole > 1e6 {
            0.5 * whole
        } else {
            let n = whole.floor();
            n - f * n * (n + 1.0) / 2.0
        };
        axpy(q, ticks.max(0.0) * self.period_s, v)
    }

    /// Whether moving at `v` for one tick from the current command, and braking after
    /// that, stays within the limits.
    fn safe<A: ArmModel + ?Sized>(&self, arm: &A, v: &V3) -> bool {
        let next = axpy(&self.q, self.period_s, v);
        within_limits(arm, &next, TOLERANCE_RAD)
            && within_limits(arm, &self.rest_point(arm, &next, v), TOLERANCE_RAD)
    }

    /// The velocity that heads for `target` as fast as the limits allow and can still stop
    /// on it.
    fn toward<A: ArmModel + ?Sized>(&self, arm: &A, target: &V3) -> V3 {
        let dt = self.period_s;
        let e = sub(target, &self.q);
        let d = norm(&e);
        if !(d.is_finite() && d > 0.0) {
            return [0.0; 3];
        }
        let u = e.map(|x| x / d);
        let speed_max = Self::scale_for(arm, &u, false);
        // Deceleration along u, and the speed from which braking (starting next tick, at
        // that rate per tick) covers what is left: s dt + dt (s^2 / 2 delta - s / 2) = d.
        let delta = Self::scale_for(arm, &u, true) * dt;
        let braking = delta * ((0.25 + 2.0 * d / (delta * dt)).sqrt() - 0.5);
        let speed = speed_max.min(braking).min(d / dt);
        if speed.is_finite() {
            u.map(|x| x * speed)
        } else {
            [0.0; 3]
        }
    }

    /// One tick toward `target` (within the limits: the proxy configuration after
    /// [`project_to_limits`](crate::arm::project_to_limits)).
    pub fn step_toward<A: ArmModel + ?Sized>(&mut self, arm: &A, target: &Actuated) -> CommandStep {
        let dt = self.period_s;
        let wanted = self.toward(arm, target);
        // As close to the wanted velocity as one tick's acceleration allows.
        let change = sub(&wanted, &self.v);
        let reach = (Self::scale_for(arm, &change, true) * dt).min(1.0);
        let heading = axpy(&self.v, reach, &change);
        let braking = self.braked(arm, &self.v);
        // Both candidates are within the velocity and acceleration limits, and so is every
        // blend of them (the limits are convex); take the largest blend that is safe.
        let blend = |mu: f64| axpy(&braking, mu, &sub(&heading, &braking));
        let v = if self.safe(arm, &heading) {
            heading
        } else {
            let (mut lo, mut hi) = (0.0, 1.0);
            for _ in 0..BLEND_STEPS {
                let mid = 0.5 * (lo + hi);
                if self.safe(arm, &blend(mid)) {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            blend(lo)
        };
        self.advance(v)
    }

    /// One tick of braking: the hold. The command comes to rest at the acceleration limit
    /// and stays there.
    pub fn brake<A: ArmModel + ?Sized>(&mut self, arm: &A) -> CommandStep {
        let v = self.braked(arm, &self.v);
        self.advance(v)
    }

    fn advance(&mut self, v: V3) -> CommandStep {
        let next = axpy(&self.q, self.period_s, &v);
        if next.iter().all(|x| x.is_finite()) {
            self.q = next;
            self.v = v;
        } else {
            self.v = [0.0; 3];
        }
        self.output()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::arm::{LevelledArm, RateLimit};

    const DT: f64 = 0.001;

    /// One joint from rest to rest over a distance: the time-optimal profile is a
    /// trapezoid (or a triangle), time D / v + v / a when D >= v^2 / a.
    #[test]
    fn a_long_move_takes_the_trapezoid_time() {
        let arm = LevelledArm::youbot();
        let RateLimit {
            max_velocity_rad_s: v,
            max_acceleration_rad_s2: a,
        } = RateLimit::YOUBOT;
        let start = [0.0, 0.3, 1.0];
        let distance = 1.5; // radians of theta1
        let target = [distance, 0.3, 1.0];
        let mut limiter = CommandLimiter::at_rest(&arm, &start, DT);
        let mut ticks = 0;
        while limiter.q_rad() != target || limiter.velocity_rad_s() != [0.0; 3] {
            limiter.step_toward(&arm, &target);
            ticks += 1;
            assert!(ticks < 100_000, "never arrived: {:?}", limiter);
        }
        let optimal = distance / v + v / a;
        let taken = ticks as f64 * DT;
        assert!(
            taken >= optimal - 2.0 * DT && taken <= optimal * 1.02 + 0.01,
            "took {taken} s, time-optimal {optimal} s"
        );
    }

    /// From full speed a hold stops within v^2 / 2a (plus a tick) in v / a seconds.
    #[test]
    fn a_hold_stops_at_the_acceleration_limit() {
        let arm = LevelledArm::youbot();
        let v = RateLimit::YOUBOT.max_velocity_rad_s;
        let a = RateLimit::YOUBOT.max_acceleration_rad_s2;
        let mut limiter = CommandLimiter::at_rest(&arm, &[-1.5, 0.3, 1.0], DT);
        // Reach full speed toward a far target.
        for _ in 0..1000 {
            limiter.step_toward(&arm, &[1.5, 0.3, 1.0]);
        }
        assert!((limiter.velocity_rad_s()[0] - v).abs() < 1e-9);
        let from = limiter.q_rad()[0];
        let mut ticks = 0;
        let mut last_v = v;
        while !limiter.brake(&arm).at_rest {
            let now = limiter.velocity_rad_s()[0];
            assert!(last_v - now <= a * DT * (1.0 + 1e-9), "{last_v} -> {now}");
            last_v = now;
            ticks += 1;
            assert!(ticks < 10_000);
        }
        let travelled = limiter.q_rad()[0] - from;
        assert!(
            (ticks as f64 * DT - v / a).abs() <= 2.0 * DT,
            "{ticks} ticks"
        );
        assert!(
            (travelled - v * v / (2.0 * a)).abs() <= v * DT,
            "{travelled} rad"
        );
        // And it stays at rest.
        let rest = limiter.q_rad();
        for _ in 0..10 {
            assert_eq!(limiter.brake(&arm).q_rad, rest);
        }
    }

    /// A command coming at a limit at full speed while its target swings to the limit's
    /// far side never crosses it: the braking invariant.
    #[test]
    fn a_swinging_target_never_takes_the_command_beyond_a_limit() {
        let arm = LevelledArm::youbot();
        let d = f64::to_radians;
        let mut limiter = CommandLimiter::at_rest(&arm, &[d(100.0), 0.3, 1.0], DT);
        let mut worst: f64 = 0.0;
        for k in 0..5000 {
            // Targets alternate between just inside A1max and far on the other side.
            let target = if (k / 150) % 2 == 0 {
                [d(170.0), 0.3, 1.0]
            } else {
                [d(-30.0), d(89.0), d(140.0)]
            };
            let out = limiter.step_toward(&arm, &target);
            for l in arm.limits() {
                worst = worst.max(-arm.slack(l, &out.q_rad));
            }
        }
        assert!(worst <= 1e-9, "beyond a limit by {worst} rad");
    }
}
