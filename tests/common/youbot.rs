//! The youBot, its 2 mm cloud (sampled once per test binary) and paths round its A1 axis,
//! shared by the tests that drive a renderer there.

use std::sync::OnceLock;

use limen::arm::LevelledArm;
use limen::sampling::{gap::SplitMix64, sample_boundary, JointLimitCloud};
use nalgebra::{Point3, Vector3};

/// The A1 axis is vertical through (0.024, 0) in `arm_link_0`.
pub const AXIS_X_M: f64 = 0.024;

/// The built-in youBot.
pub fn arm() -> &'static LevelledArm {
    static ARM: OnceLock<LevelledArm> = OnceLock::new();
    ARM.get_or_init(LevelledArm::youbot)
}

/// Its boundary sampled at 2 mm.
pub fn cloud() -> &'static JointLimitCloud {
    static C2: OnceLock<JointLimitCloud> = OnceLock::new();
    C2.get_or_init(|| sample_boundary(arm(), 0.002).unwrap())
}

/// A random walk within 30 mm of the A1 axis, from 0.15 m to 0.4 m up (robot frame, one
/// point a tick): a velocity that wanders (up to 1 m/s in the robot frame, 0.2 m/s at the
/// stylus) and, every so often, a jump of up to 10 mm.
pub fn random_walk(seed: u64, ticks: usize) -> Vec<Point3<f64>> {
    let mut rng = SplitMix64::new(seed);
    let mut p = Point3::new(AXIS_X_M + 0.005, 0.0, 0.3);
    let mut v = Vector3::zeros();
    (0..ticks)
        .map(|_| {
            v += Vector3::new(
                rng.range(-1.0, 1.0),
                rng.range(-1.0, 1.0),
                rng.range(-1.0, 1.0),
            ) * 1e-4;
            if v.norm() > 1e-3 {
                v *= 1e-3 / v.norm();
            }
            p += v;
            if rng.unit() < 0.002 {
                p += Vector3::new(
                    rng.range(-1.0, 1.0),
                    rng.range(-1.0, 1.0),
                    rng.range(-1.0, 1.0),
                ) * 0.01;
            }
            // Stay near the axis: reflect off a cylinder of 30 mm and the two heights.
            let (dx, dy) = (p.x - AXIS_X_M, p.y);
            let rho = dx.hypot(dy);
            if rho > 0.03 {
                p.x = AXIS_X_M + dx * (0.06 - rho) / rho;
                p.y = dy * (0.06 - rho) / rho;
                v = -v;
            }
            if !(0.15..=0.4).contains(&p.z) {
                p.z = p.z.clamp(0.15, 0.4);
                v.z = -v.z;
            }
            p
        })
        .collect()
}

/// `revolutions` turns round the A1 axis at `radius_m` and `height_m`, one turn in
/// `ticks_per_turn` ticks, anticlockwise seen from above for `sign` +1, starting in front.
pub fn circle(
    radius_m: f64,
    height_m: f64,
    ticks_per_turn: usize,
    revolutions: f64,
    sign: f64,
) -> Vec<Point3<f64>> {
    let ticks = (ticks_per_turn as f64 * revolutions).round() as usize;
    (0..=ticks)
        .map(|k| {
            let a = sign * std::f64::consts::TAU * k as f64 / ticks_per_turn as f64;
            Point3::new(AXIS_X_M + radius_m * a.cos(), radius_m * a.sin(), height_m)
        })
        .collect()
}

/// From `a` to `b` in `ticks` ticks.
pub fn line(a: Point3<f64>, b: Point3<f64>, ticks: usize) -> Vec<Point3<f64>> {
    (0..=ticks)
        .map(|k| a + (b - a) * (k as f64 / ticks as f64))
        .collect()
}
