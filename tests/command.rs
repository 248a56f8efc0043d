//! The joint command the robot receives: continuous, within every joint's velocity and
//! acceleration limits and within the position limits, whatever the stylus does, with both
//! renderers; a hold brakes at the acceleration limit; the operator feels the arm lag.

use std::sync::OnceLock;

use limen::arm::{feasible_configuration_near, ArmModel, LevelledArm};
use limen::haptics::{
    command_violation, CloudRenderer, CommandLimiter, DevicePreset, ExactParams, ExactRenderer,
    ProxyParams, Renderer, Teleoperator, TickConfig, TickOutput,
};
use limen::sampling::gap::SplitMix64;
use limen::sampling::{sample_boundary, JointLimitCloud};
use nalgebra::{Point3, Vector3};
use proptest::prelude::*;

const DT: f64 = 0.001;

fn arm() -> &'static LevelledArm {
    static ARM: OnceLock<LevelledArm> = OnceLock::new();
    ARM.get_or_init(LevelledArm::youbot)
}

/// Every arm that ships (the youBot is the one built in).
fn arms() -> [&'static LevelledArm; 1] {
    [arm()]
}

fn cloud(arm: &LevelledArm) -> &'static JointLimitCloud {
    static C: OnceLock<JointLimitCloud> = OnceLock::new();
    C.get_or_init(|| sample_boundary(arm, 0.005).unwrap())
}

fn config() -> TickConfig {
    TickConfig::for_device(DevicePreset::OMNI)
}

/// The guarantees between consecutive ticks, checked from the outputs alone: every joint
/// (A4 too) steps by at most its velocity limit times dt, the step changes by at most the
/// acceleration limit times dt^2, the reported velocity is the step over dt, and the
/// command is within every position limit.
#[derive(Default)]
struct Checker {
    last: Option<[f64; 4]>,
    last_step: Option<[f64; 4]>,
    worst_velocity: f64,
    worst_acceleration: f64,
}

impl Checker {
    fn check(&mut self, arm: &LevelledArm, out: &TickOutput) -> Result<(), String> {
        let theta = out.command.theta_rad;
        if !theta.iter().all(|t| t.is_finite()) {
            return Err(format!("non-finite command {theta:?}"));
        }
        let violation = command_violation(arm, &out.command);
        if violation > 1e-9 {
            return Err(format!("command beyond a limit by {violation} rad"));
        }
        if let Some(last) = self.last {
            let mut step = [0.0; 4];
            for j in 0..4 {
                step[j] = theta[j] - last[j];
                let rate = arm.rate_limit(j);
                let v = step[j].abs() / (rate.max_velocity_rad_s * DT);
                self.worst_velocity = self.worst_velocity.max(v);
                if v > 1.0 + 1e-9 {
                    return Err(format!(
                        "joint {j} stepped {} deg in one tick",
                        step[j].to_degrees()
                    ));
                }
                if (out.command_velocity_rad_s[j] * DT - step[j]).abs() > 1e-12 {
                    return Err(format!(
                        "joint {j}: reported velocity {} rad/s, step {} rad",
                        out.command_velocity_rad_s[j], step[j]
                    ));
                }
                if let Some(previous) = self.last_step {
                    let a =
                        (step[j] - previous[j]).abs() / (rate.max_acceleration_rad_s2 * DT * DT);
                    self.worst_acceleration = self.worst_acceleration.max(a);
                    if a > 1.0 + 1e-6 {
                        return Err(format!("joint {j} accelerated at {:.1}x its limit", a));
                    }
                }
            }
            self.last_step = Some(step);
        }
        self.last = Some(theta);
        Ok(())
    }
}

fn teleoperators<'a>(
    arm: &'a LevelledArm,
    cloud: &'a JointLimitCloud,
) -> [Teleoperator<'a, LevelledArm, Box<dyn Renderer + 'a>>; 2] {
    let cloud_renderer: Box<dyn Renderer + 'a> = Box::new(
        CloudRenderer::new(arm, cloud, ProxyParams::for_spacing(cloud.spacing_m())).unwrap(),
    );
    let exact: Box<dyn Renderer + 'a> = Box::new(ExactRenderer::new(arm, ExactParams::default()));
    [
        Teleoperator::new(arm, cloud_renderer, config()).unwrap(),
        Teleoperator::new(arm, exact, config()).unwrap(),
    ]
}

/// A stylus sample: mostly within the device, sometimes a metre away, sometimes garbage.
fn hip() -> impl Strategy<Value = [f64; 3]> {
    let coordinate = prop_oneof![
        8 => -0.12f64..0.12,
        2 => -1.0f64..1.0,
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(1e300),
        1 => Just(-1.7e308),
    ];
    [coordinate.clone(), coordinate.clone(), coordinate]
}

/// A path: each sample held for a number of ticks, so that the command has time to move.
fn path() -> impl Strategy<Value = Vec<([f64; 3], usize)>> {
    prop::collection::vec((hip(), 1usize..80), 1..40)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(40))]

    /// Whatever the stylus does (jumps of a metre, NaN, infinities, huge values), with
    /// either renderer and for every shipped arm, the command the robot gets is one it can
    /// follow and within every limit.
    #[test]
    fn the_command_is_followable_whatever_the_input(path in path()) {
        for arm in arms() {
            for mut teleop in teleoperators(arm, cloud(arm)) {
                let mut checker = Checker::default();
                for (h, ticks) in &path {
                    for _ in 0..*ticks {
                        let out = teleop.tick(&Point3::new(h[0], h[1], h[2]));
                        checker.check(arm, &out).map_err(TestCaseError::fail)?;
                    }
                }
            }
        }
    }

    /// The limiter alone, against arbitrary feasible targets and holds: the braking
    /// invariant keeps every command within the limits.
    #[test]
    fn the_limiter_never_leaves_the_limits(
        targets in prop::collection::vec((prop::array::uniform3(-4.0f64..4.0), 1usize..300, any::<bool>()), 1..30)
    ) {
        let arm = arm();
        let mut limiter = CommandLimiter::at_rest(arm, &[0.0, 0.3, 1.0], DT);
        let mut last = limiter.q_rad();
        let mut last_v = [0.0; 3];
        for (q, ticks, hold) in &targets {
            let target = limen::arm::project_to_limits(arm, q);
            for _ in 0..*ticks {
                let step = if *hold { limiter.brake(arm) } else { limiter.step_toward(arm, &target) };
                let angles = arm.angles(&step.q_rad);
                prop_assert!(command_violation(arm, &angles) <= 1e-9, "{:?}", angles);
                for j in 0..arm.joint_count() {
                    let c = arm.joint_affine(j).coefficients;
                    let d = |x: &[f64; 3]| c[0] * x[0] + c[1] * x[1] + c[2] * x[2];
                    let rate = arm.rate_limit(j);
                    let v = (d(&step.q_rad) - d(&last)) / DT;
                    prop_assert!(v.abs() <= rate.max_velocity_rad_s * (1.0 + 1e-9));
                    prop_assert!((v - d(&last_v)).abs() <= rate.max_acceleration_rad_s2 * DT * (1.0 + 1e-6) + 1e-9);
                }
                last = step.q_rad;
                last_v = step.velocity_rad_s;
            }
        }
    }
}

/// The paths, replayed through both renderers: random walks, sweeps and 1 m jumps
/// of the stylus, and a circle round the A1 axis.
#[test]
fn adversarial_paths_give_a_followable_command() {
    let arm = arm();
    let m = config().mapping;
    let mut rng = SplitMix64::new(7);
    let mut walk = Vec::new();
    let mut p = Point3::new(0.0, 0.0, 0.0);
    for _ in 0..4000 {
        p += Vector3::new(
            rng.range(-1.0, 1.0),
            rng.range(-1.0, 1.0),
            rng.range(-1.0, 1.0),
        ) * 0.004;
        p = p.map(|c| c.clamp(-0.12, 0.12));
        walk.push(p);
    }
    let sweep: Vec<Point3<f64>> = (0..4000)
        .map(|k| {
            let s = (k as f64 / 4000.0 * std::f64::consts::TAU * 3.0).sin();
            Point3::new(0.1 * s, 0.02, -0.05 * s)
        })
        .collect();
    let jumps: Vec<Point3<f64>> = (0..4000)
        .map(|k| {
            let far = if (k / 500) % 2 == 0 { 0.5 } else { -0.5 };
            Point3::new(far, -far, far)
        })
        .collect();
    let circle: Vec<Point3<f64>> = (0..6000)
        .map(|k| {
            let a = k as f64 / 2000.0 * std::f64::consts::TAU;
            m.device_from_robot(&Point3::new(0.024 + 0.15 * a.cos(), 0.15 * a.sin(), 0.2))
        })
        .collect();
    for (name, path) in [
        ("walk", &walk),
        ("sweep", &sweep),
        ("jumps", &jumps),
        ("circle", &circle),
    ] {
        for mut teleop in teleoperators(arm, cloud(arm)) {
            let mut checker = Checker::default();
            for h in path {
                let out = teleop.tick(h);
                if let Err(e) = checker.check(arm, &out) {
                    panic!(
                        "{name}, {} renderer, tick {}: {e}",
                        teleop.renderer().name(),
                        out.tick
                    );
                }
            }
            // The limits are reached, not just respected: the jumps ask for full speed.
            if name == "jumps" {
                assert!(
                    checker.worst_velocity > 0.99,
                    "{name}: {}",
                    checker.worst_velocity
                );
                assert!(
                    checker.worst_acceleration > 0.99,
                    "{name}: {}",
                    checker.worst_acceleration
                );
            }
        }
    }
}

/// A hold (a bad sample, the watchdog, a shutdown) brings the moving arm to rest at the
/// acceleration limit, not with an instant stop, and it stays within the limits.
#[test]
fn a_hold_brakes_the_arm_to_rest() {
    let arm = arm();
    let m = config().mapping;
    for mut teleop in teleoperators(arm, cloud(arm)) {
        let from = Point3::new(0.25, -0.15, 0.25);
        let to = Point3::new(0.25, 0.15, 0.25);
        teleop.place_robot(&feasible_configuration_near(arm, &from));
        // Swing the stylus across: the arm runs at full speed.
        let mut checker = Checker::default();
        for _ in 0..150 {
            checker
                .check(arm, &teleop.tick(&m.device_from_robot(&to)))
                .unwrap();
        }
        let speed = |o: &TickOutput| {
            o.command_velocity_rad_s
                .iter()
                .map(|v| v.abs())
                .fold(0.0, f64::max)
        };
        let moving = teleop.tick(&m.device_from_robot(&to));
        checker.check(arm, &moving).unwrap();
        assert!(
            speed(&moving) > 0.5,
            "{}: {}",
            teleop.renderer().name(),
            speed(&moving)
        );
        // Then the stylus is lost.
        let mut ticks = 0;
        let mut last = speed(&moving);
        loop {
            let out = if ticks % 2 == 0 {
                teleop.tick(&Point3::new(f64::NAN, 0.0, 0.0))
            } else {
                teleop.hold()
            };
            checker.check(arm, &out).unwrap();
            assert_eq!(out.force_in_device_n, Vector3::zeros());
            let s = speed(&out);
            assert!(s < last || s == 0.0, "speeding up in a hold: {last} -> {s}");
            // At the acceleration limit: the fastest joint slows by a dt per tick (or stops).
            let a = arm.rate_limit(0).max_acceleration_rad_s2;
            assert!(s == 0.0 || (last - s) >= a * DT * 0.999 * s / last.max(1e-12) - 1e-12);
            last = s;
            ticks += 1;
            if s == 0.0 {
                break;
            }
            assert!(ticks < 1000, "never came to rest");
        }
        let v = speed(&moving);
        assert!(ticks > 1, "an instant stop from {v} rad/s");
        // Proportional braking of the fastest joint from v at a takes v / a.
        let a = arm.rate_limit(0).max_acceleration_rad_s2;
        assert!(
            ticks as f64 * DT <= v / a + 0.01,
            "{ticks} ticks to stop from {v} rad/s"
        );
        // At rest it stays put.
        let rest = teleop.hold().command;
        assert_eq!(teleop.hold().command, rest);
    }
}

/// The operator feels the arm lag: when the stylus outruns the arm in free space, the
/// force pulls toward where the arm is, k times the lag (in device metres); once the arm
/// has caught up the lag and the force are gone.
#[test]
fn the_operator_feels_the_arm_lag() {
    let arm = arm();
    let c = config();
    let m = c.mapping.clone();
    let mut teleop = Teleoperator::new(
        arm,
        ExactRenderer::new(arm, ExactParams::default()),
        c.clone(),
    )
    .unwrap();
    let from = Point3::new(0.25, -0.1, 0.25);
    let to = Point3::new(0.25, 0.1, 0.25);
    teleop.place_robot(&feasible_configuration_near(arm, &from));
    // Let the force gate open with the stylus on the arm.
    for _ in 0..400 {
        teleop.tick(&m.device_from_robot(&from));
    }
    let mut lagged = 0;
    for k in 0..2000 {
        let hip = m.device_from_robot(&to);
        let out = teleop.tick(&hip);
        let arm_at = arm.forward(&out.command.actuated());
        if k < 50 {
            // Free space: the proxy is at the HIP, the arm behind it.
            assert!(out.lag_m > 0.0);
            let expected = (m.device_from_robot(&arm_at) - hip) * c.stiffness_n_per_m;
            let expected = if expected.norm() > c.device.max_force_n {
                expected * (c.device.max_force_n / expected.norm())
            } else {
                expected
            } * out.force_scale;
            assert!(
                (out.force_in_device_n - expected).norm() < 1e-6,
                "tick {k}: force {} N, arm pulls {} N",
                out.force_in_device_n,
                expected
            );
            lagged += 1;
        }
        if k == 1999 {
            assert!(out.lag_m < 1e-9, "the arm never caught up: {} m", out.lag_m);
            assert!(out.force_in_device_n.norm() < 1e-6);
        }
    }
    assert_eq!(lagged, 50);
}
