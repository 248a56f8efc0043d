//! The command limiter of an arm positioned by all of its joints: between the joint-space
//! proxy's configuration and the robot, a command the arm can follow.
//!
//! Every joint of such an arm has a range of its own (the limits are a box in joint space),
//! so each joint is limited on its own: every tick it moves at its target's speed plus
//! the speed that closes the gap to it and could still stop on it, as far as its velocity
//! and acceleration limits allow, and never faster than it could still brake to rest, at
//! its acceleration limit, before the end of its range. A target the joint can keep up
//! with is tracked without lag. So for every tick `k` and every joint:
//!
//! - **velocity**: `|q_k - q_{k-1}| <= max_velocity * dt`;
//! - **acceleration**: `|q_k - 2 q_{k-1} + q_{k-2}| <= max_acceleration * dt^2`;
//! - **position**: `q_k` within the joint's range.
//!
//! A hold ([`BoxLimiter::brake`]) brakes every joint to rest at its acceleration limit,
//! never with an instant stop. No allocation, no panic.

use crate::arm::{ChainConfiguration, WholeArm, WholeJoint, MAX_CHAIN_JOINTS};

/// The fastest a joint may move this tick toward a point `d` (>= 0) ahead and still stop
/// on it (or before it), decelerating by `a dt` per tick: moving at `u` now and slowing by
/// `a dt` a tick covers `dt ((m + 1) u - a dt m (m + 1) / 2)` with `m = floor(u / a dt)`;
/// the largest `u` for which that is at most `d`, exactly (so that braking never needs
/// more than the acceleration limit, and never passes the point).
fn stopping_speed(d: f64, a: f64, dt: f64) -> f64 {
    let d = d.max(0.0);
    let step = a * dt;
    if !d.is_finite() {
        return f64::INFINITY;
    }
    // The continuous estimate, then the exact discrete speed for its number of steps.
    let estimate = step * ((0.25 + 2.0 * d / (step * dt)).sqrt() - 0.5);
    let mut m = (estimate / step).floor().max(0.0);
    for _ in 0..4 {
        let u = (d / dt + step * m * (m + 1.0) / 2.0) / (m + 1.0);
        let steps = (u / step).floor().max(0.0);
        if steps == m {
            return u * (1.0 - 1e-12);
        }
        m = steps;
    }
    // (Not reached for finite input: the estimate is within a step of the answer.)
    estimate * (1.0 - 1e-9)
}

/// The values joint `j`, at `q_rad` moving at `v_rad_s`, may take one tick of `dt_s`
/// later: a speed within `a dt` of the present one (acceleration), within the velocity
/// limit, and never faster than the joint could still brake to rest, at its acceleration
/// limit, before the end of its range (position); in that order of precedence, so the
/// interval is never empty. A held joint stays where it is. The command limiter and the
/// joint-space proxy both step within it, so a proxy that does is followed exactly.
pub(crate) fn next_interval(j: &WholeJoint, q_rad: f64, v_rad_s: f64, dt_s: f64) -> (f64, f64) {
    if j.held {
        return (q_rad, q_rad);
    }
    let (vmax, a) = (j.rate.max_velocity_rad_s, j.rate.max_acceleration_rad_s2);
    let up = stopping_speed(j.upper_rad - q_rad, a, dt_s);
    let down = stopping_speed(q_rad - j.lower_rad, a, dt_s);
    // Clamps compose: each end of the acceleration band, clamped in turn, bounds the
    // speed exactly as clamping the wanted speed in turn would.
    let speed = |u: f64| u.clamp(-vmax, vmax).clamp(-down, up);
    let (u_lo, u_hi) = (speed(v_rad_s - a * dt_s), speed(v_rad_s + a * dt_s));
    let at = |u: f64| (q_rad + u * dt_s).clamp(j.lower_rad, j.upper_rad);
    (at(u_lo), at(u_hi))
}

/// The speed to move at toward a target `gap_rad` ahead that itself moves at
/// `moving_rad_s`: its own speed, plus the speed that closes the gap beyond what its motion
/// this tick accounts for and could still stop on it (decelerating by `a_rad_s2`), so that
/// a target moving at a speed the joint can keep is tracked without lag, and one that
/// stops is reached without ringing.
fn tracking_speed(gap_rad: f64, moving_rad_s: f64, a_rad_s2: f64, dt_s: f64) -> f64 {
    let gap = gap_rad - moving_rad_s * dt_s;
    moving_rad_s + gap.signum() * (gap.abs() / dt_s).min(stopping_speed(gap.abs(), a_rad_s2, dt_s))
}

/// Where the command is and how fast it moves.
#[derive(Clone, Debug, PartialEq)]
pub struct BoxLimiter {
    q: ChainConfiguration,
    v: ChainConfiguration,
    /// The last target (its motion is followed: a target moving at a speed the joint can
    /// keep is tracked without lag).
    target: ChainConfiguration,
    period_s: f64,
}

impl BoxLimiter {
    /// A command at rest at `q` (moved into the ranges), stepping every `period_s`.
    pub fn at_rest(arm: &WholeArm, q: &ChainConfiguration, period_s: f64) -> BoxLimiter {
        let q = arm.clamp(q);
        BoxLimiter {
            q,
            v: [0.0; MAX_CHAIN_JOINTS],
            target: q,
            period_s,
        }
    }

    /// Put the command at rest at `q` (moved into the ranges).
    pub fn reset(&mut self, arm: &WholeArm, q: &ChainConfiguration) {
        self.q = arm.clamp(q);
        self.v = [0.0; MAX_CHAIN_JOINTS];
        self.target = self.q;
    }

    /// Where the command is, radians.
    pub fn q_rad(&self) -> &ChainConfiguration {
        &self.q
    }

    /// How fast it moves, radians per second.
    pub fn velocity_rad_s(&self) -> &ChainConfiguration {
        &self.v
    }

    /// Whether every joint is at rest.
    pub fn at_rest_now(&self) -> bool {
        self.v.iter().all(|v| *v == 0.0)
    }

    /// One tick toward `target` (moved into the ranges first).
    pub fn step_toward(&mut self, arm: &WholeArm, target: &ChainConfiguration) {
        let target = arm.clamp(target);
        for (k, j) in arm.joints().iter().enumerate() {
            self.step_joint(k, j, Some(target[k]));
        }
    }

    /// One tick of braking to rest.
    pub fn brake(&mut self, arm: &WholeArm) {
        for (k, j) in arm.joints().iter().enumerate() {
            self.step_joint(k, j, None);
        }
        // When a target comes again, its motion is measured from where the command rests.
        self.target = self.q;
    }

    fn step_joint(&mut self, k: usize, j: &WholeJoint, target: Option<f64>) {
        let dt = self.period_s;
        let a = j.rate.max_acceleration_rad_s2;
        let (q, v) = (self.q[k], self.v[k]);
        if j.held {
            self.v[k] = 0.0;
            return;
        }
        // Toward the target ([`tracking_speed`]), or to rest.
        let wanted = match target {
            Some(t) => {
                let moving = (t - self.target[k]) / dt;
                self.target[k] = t;
                tracking_speed(t - q, moving, a, dt)
            }
            None => 0.0,
        };
        let (lo, hi) = next_interval(j, q, v, dt);
        let next = (q + wanted * dt).clamp(lo, hi);
        self.v[k] = (next - q) / dt;
        self.q[k] = next;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::arm::ArmFile;

    fn panda() -> WholeArm {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("arms");
        match ArmFile::from_file(&dir.join("panda-7dof.toml")).unwrap() {
            ArmFile::Whole(w) => w.arm,
            ArmFile::Positioned(_) => panic!("panda-7dof.toml positions with all joints"),
        }
    }

    /// A step of the target: joint 1 reaches it in the minimum time the analytic
    /// bang-bang profile gives (accelerate, then brake, at the limit; the velocity limit
    /// not reached), without overshoot, at rest.
    #[test]
    fn a_step_is_reached_in_minimum_time_without_overshoot() {
        let arm = panda();
        let dt = 0.001;
        let mut l = BoxLimiter::at_rest(&arm, arm.home(), dt);
        let mut target = *arm.home();
        let d = 0.3;
        target[0] += d;
        let a = arm.joints()[0].rate.max_acceleration_rad_s2;
        let v = arm.joints()[0].rate.max_velocity_rad_s;
        assert!(
            (a * d).sqrt() < v,
            "the velocity limit is not reached on this step"
        );
        let minimum = 2.0 * (d / a).sqrt();
        let mut ticks = 0;
        let mut peak: f64 = 0.0;
        while ticks < 10_000 {
            l.step_toward(&arm, &target);
            ticks += 1;
            peak = peak.max(l.q_rad()[0] - arm.home()[0]);
            if (l.q_rad()[0] - target[0]).abs() < 1e-12 && l.at_rest_now() {
                break;
            }
        }
        let took = ticks as f64 * dt;
        assert!(
            took >= minimum - 2.0 * dt && took <= minimum + 10.0 * dt,
            "took {took} s, minimum {minimum} s"
        );
        assert!(peak <= d + 1e-12, "overshot by {}", peak - d);
        // And the exact discrete braking law: from any distance, braking at the limit from
        // the speed it allows covers no more than that distance.
        for d in [1e-7, 3e-5, 0.001, 0.0123, 0.5, 2.0] {
            let step = a * dt;
            let mut u = stopping_speed(d, a, dt);
            let mut covered = 0.0;
            while u > 0.0 {
                covered += u * dt;
                u -= step;
            }
            assert!(covered <= d * (1.0 + 1e-9), "{covered} > {d}");
            assert!(
                covered >= d - step * dt * 2.0,
                "{covered} well short of {d}"
            );
        }
    }

    /// A joint past the first four moving is motion too: the command is not at rest
    /// (the bridge's shutdown brakes until every joint is).
    #[test]
    fn every_joint_counts_for_rest() {
        let arm = panda();
        let mut l = BoxLimiter::at_rest(&arm, arm.home(), 0.001);
        let mut target = *arm.home();
        target[6] += 0.5;
        l.step_toward(&arm, &target);
        assert!(l.velocity_rad_s()[..4].iter().all(|v| *v == 0.0));
        assert!(!l.at_rest_now());
        while !l.at_rest_now() {
            l.brake(&arm);
        }
        assert!(l.velocity_rad_s().iter().all(|v| *v == 0.0));
    }

    /// Braking from full speed toward the end of a range stops within it, at the
    /// acceleration limit, never with an instant stop.
    #[test]
    fn braking_stops_within_the_range() {
        let arm = panda();
        let dt = 0.001;
        let j = &arm.joints()[3];
        let mut l = BoxLimiter::at_rest(&arm, arm.home(), dt);
        let mut target = *arm.home();
        target[3] = j.upper_rad + 1.0; // beyond: moved onto the end
        let mut last_v = 0.0;
        for _ in 0..5000 {
            l.step_toward(&arm, &target);
            let v = l.velocity_rad_s()[3];
            assert!((v - last_v).abs() <= j.rate.max_acceleration_rad_s2 * dt * (1.0 + 1e-9));
            assert!(l.q_rad()[3] <= j.upper_rad);
            last_v = v;
        }
        assert!((l.q_rad()[3] - j.upper_rad).abs() < 1e-9 && l.at_rest_now());
        // Moving, then held: it brakes, one acceleration step at a time.
        l.reset(&arm, arm.home());
        let mut target = *arm.home();
        target[3] -= 1.0;
        for _ in 0..300 {
            l.step_toward(&arm, &target);
        }
        let moving = l.velocity_rad_s()[3];
        assert!(moving.abs() > 1.0);
        let mut ticks = 0;
        while !l.at_rest_now() {
            let before = l.velocity_rad_s()[3];
            l.brake(&arm);
            assert!(
                (l.velocity_rad_s()[3] - before).abs()
                    <= j.rate.max_acceleration_rad_s2 * dt * (1.0 + 1e-9)
            );
            ticks += 1;
            assert!(ticks < 10_000);
        }
        let expected = moving.abs() / (j.rate.max_acceleration_rad_s2 * dt);
        assert!(
            (ticks as f64 - expected).abs() <= 2.0,
            "{ticks} ticks, {expected} expected"
        );
    }
}
