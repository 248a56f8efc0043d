//! Haptic rendering: the sampled renderer against the exact one, the surfaces it keeps to,
//! and the tick's guarantees under adversarial input.

mod common;
use common::adversarial::hip;

use std::sync::OnceLock;

use limen::arm::{ArmModel, LevelledArm, Surface};
use limen::haptics::accuracy::{measure, AccuracyOptions};
use limen::haptics::{
    command_violation, CloudRenderer, DevicePreset, ExactParams, ExactRenderer, ProxyParams,
    Renderer, Teleoperator, TickConfig,
};
use limen::sampling::{sample_boundary, JointLimitCloud};
use nalgebra::Point3;
use proptest::prelude::*;

const D: f64 = std::f64::consts::PI / 180.0;

fn arm() -> &'static LevelledArm {
    static ARM: OnceLock<LevelledArm> = OnceLock::new();
    ARM.get_or_init(LevelledArm::youbot)
}

fn cloud(w_mm: u32) -> &'static JointLimitCloud {
    static C2: OnceLock<JointLimitCloud> = OnceLock::new();
    static C5: OnceLock<JointLimitCloud> = OnceLock::new();
    let cell = if w_mm == 2 { &C2 } else { &C5 };
    cell.get_or_init(|| sample_boundary(arm(), f64::from(w_mm) * 1e-3).unwrap())
}

/// The targets at w = 2 mm: felt surface within 0.25 mm of the boundary, force within 3
/// degrees of the normal away from edges, and at convex edges within 10 degrees of the
/// exact renderer's force (friction off).
#[test]
fn sampled_renderer_meets_the_accuracy_targets_at_2mm() {
    let options = AccuracyOptions {
        probes: 120,
        paths: 24,
        ..AccuracyOptions::default()
    };
    let r = measure(arm(), cloud(2), &options).unwrap();
    assert!(r.felt_surface_m.count >= 100, "{r:?}");
    assert!(
        r.felt_surface_m.max <= 0.00025,
        "felt surface {} m from the boundary",
        r.felt_surface_m.max
    );
    assert!(
        r.force_angle_deg.max <= 3.0,
        "force {} deg off the normal",
        r.force_angle_deg.max
    );
    assert!(r.edge_force_angle_deg.count >= 20, "{r:?}");
    assert!(
        r.edge_force_angle_deg.max <= 10.0,
        "force at an edge {} deg off the exact renderer's",
        r.edge_force_angle_deg.max
    );
    // The proxy radius is 3 mm: a renderer that felt the surface one radius early would
    // show a signed error of +3 mm.
    assert!(r.felt_surface_signed_mean_m.abs() < 0.0002, "{r:?}");
}

/// Sweep the HIP from the A1max side round the back of the robot, through the 20 degree
/// wedge where theta1 wraps, to the A1min side: the proxy stays on A1max.
#[test]
fn the_wedge_behind_the_robot_does_not_snap_to_the_other_surface() {
    let arm = arm();
    let mut cloud_renderer =
        CloudRenderer::new(arm, cloud(2), ProxyParams::for_spacing(0.002)).unwrap();
    let mut exact = ExactRenderer::new(arm, ExactParams::default());
    let renderers: [&mut dyn Renderer; 2] = [&mut cloud_renderer, &mut exact];
    for r in renderers {
        // theta2 = 40, theta3 = 60 deg: 0.24 m from the A1 axis.
        let at = |theta1: f64| arm.forward(&[theta1 * D, 40.0 * D, 60.0 * D]);
        r.reset(&at(160.0));
        let mut touched = false;
        for k in 0..=4000 {
            let theta1 = 160.0 + 40.0 * k as f64 / 4000.0; // 160 -> 200 (= -160) deg
            let c = r.update(&at(theta1));
            assert!(
                !c.active.contains(Surface::A1Min),
                "{} snapped to A1min at theta1 {theta1}",
                r.name()
            );
            let t1 = c.proxy_angles.theta_rad[0];
            assert!(
                t1 <= 170.0 * D + 1e-6 && t1 > 100.0 * D,
                "{}: proxy theta1 {}",
                r.name(),
                t1 / D
            );
            touched |= c.active.contains(Surface::A1Max);
        }
        assert!(touched, "{} never felt A1max", r.name());
    }
}

/// Push the HIP straight through the A2max surface and 35 cm beyond: the proxy stays on
/// A2max, whatever the HIP passes in Cartesian space, and both renderers end at the same
/// place (the closest point of A2max they slide to).
#[test]
fn a_hip_through_a_surface_keeps_feeling_it() {
    let arm = arm();
    // The exact renderer has no friction; compare like with like.
    let params = ProxyParams {
        friction: 0.0,
        ..ProxyParams::for_spacing(0.002)
    };
    let mut cloud_renderer = CloudRenderer::new(arm, cloud(2), params).unwrap();
    let mut exact = ExactRenderer::new(arm, ExactParams::default());
    let inside = arm.forward(&[20.0 * D, 80.0 * D, 40.0 * D]);
    let on = arm.forward(&[20.0 * D, 90.0 * D, 40.0 * D]);
    let direction = (on - inside).normalize();
    let mut ends = Vec::new();
    let renderers: [&mut dyn Renderer; 2] = [&mut cloud_renderer, &mut exact];
    for r in renderers {
        r.reset(&inside);
        let mut last = None;
        for k in 0..=3000 {
            let hip = inside + direction * (0.35 * k as f64 / 3000.0);
            let c = r.update(&hip);
            if (hip - inside).norm() > (on - inside).norm() + 0.005 {
                assert!(
                    c.active.iter().all(|s| s == Surface::A2Max),
                    "{}: {:?} at {hip}",
                    r.name(),
                    c.active
                );
                assert!(
                    c.active.contains(Surface::A2Max),
                    "{}: lost A2max at {hip}",
                    r.name()
                );
            }
            last = Some(c);
        }
        let c = last.unwrap();
        let ik = arm.inverse(&c.proxy_in_robot).unwrap();
        assert!(
            ik.violations.iter().all(|(_, v)| v < 1e-3),
            "{}: proxy left V: {:?}",
            r.name(),
            ik.violations
        );
        ends.push(c.proxy_in_robot);
    }
    // With the HIP 30 cm away, half a degree of normal moves the resting point 2.6 mm.
    assert!(
        (ends[0] - ends[1]).norm() < 0.005,
        "cloud ended at {}, exact at {}",
        ends[0],
        ends[1]
    );
}

fn config() -> TickConfig {
    TickConfig::for_device(DevicePreset::OMNI)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    /// Whatever arrives, the command is finite and within every limit, and the force is
    /// finite and within the device's maximum.
    #[test]
    fn the_tick_is_safe_whatever_the_input(seq in prop::collection::vec(hip(), 1..120), exact in any::<bool>()) {
        let arm = arm();
        let max = config().device.max_force_n;
        let check = |t: &limen::haptics::TickOutput| -> Result<(), TestCaseError> {
            prop_assert!(t.command.theta_rad.iter().all(|a| a.is_finite()));
            prop_assert!(command_violation(arm, &t.command) <= 1e-9, "command {:?}", t.command);
            prop_assert!(t.command_joints_rad.iter().all(|a| a.is_finite()));
            prop_assert!(t.force_in_device_n.iter().all(|f| f.is_finite()));
            prop_assert!(t.force_in_device_n.norm() <= max + 1e-9);
            Ok(())
        };
        if exact {
            let mut teleop = Teleoperator::new(arm, ExactRenderer::new(arm, ExactParams::default()), config()).unwrap();
            for h in &seq {
                check(&teleop.tick(&Point3::new(h[0], h[1], h[2])))?;
            }
        } else {
            let renderer = CloudRenderer::new(arm, cloud(5), ProxyParams::for_spacing(0.005)).unwrap();
            let mut teleop = Teleoperator::new(arm, renderer, config()).unwrap();
            for h in &seq {
                check(&teleop.tick(&Point3::new(h[0], h[1], h[2])))?;
            }
        }
    }
}

/// Start with the stylus far beyond the limits: no kick. As in CHAI3D, forces stay off
/// until they have been small for a few ticks, then ramp in; a fault closes the gate again.
#[test]
fn forces_ramp_in_instead_of_kicking() {
    let arm = arm();
    let mut teleop = Teleoperator::new(
        arm,
        ExactRenderer::new(arm, ExactParams::default()),
        config(),
    )
    .unwrap();
    let m = teleop.config().mapping.clone();
    let k = teleop.config().stiffness_n_per_m;
    let max = teleop.config().device.max_force_n;
    let per_tick_ramp = max * teleop.config().period_s / teleop.config().ramp_s;
    // 0.6 m beyond the workspace, straight out in front: the force would be at its maximum.
    let far = m.device_from_robot(&Point3::new(0.9, 0.0, 0.2));
    let near = m.device_from_robot(&arm.forward(&[0.0, 40.0 * D, 60.0 * D]));
    for _ in 0..200 {
        let t = teleop.tick(&far);
        assert_eq!(t.force_in_device_n.norm(), 0.0, "a kick on start-up");
    }
    // Coming back, resting while the arm (rate-limited) catches up, then going out again
    // slowly: forces switch on and grow smoothly.
    let path: Vec<Point3<f64>> = (0..=1000)
        .map(|i| far + (near - far) * (i as f64 / 1000.0))
        .chain((0..1000).map(|_| near))
        .chain((0..=2000).map(|i| near + (far - near) * (i as f64 / 2000.0)))
        .collect();
    let (mut last, mut peak, mut previous_hip) = (0.0f64, 0.0f64, far);
    for hip in &path {
        let t = teleop.tick(hip);
        let f = t.force_in_device_n.norm();
        let allowed = per_tick_ramp + k * (hip - previous_hip).norm() * 1.01;
        assert!(
            f - last <= allowed + 1e-9,
            "force jumped from {last} to {f}"
        );
        last = f;
        peak = peak.max(f);
        previous_hip = *hip;
    }
    assert!(
        (peak - max).abs() < 1e-9,
        "the force never reached the device maximum: {peak}"
    );
    // A bad sample (NaN, or finite but infinite once mapped: 1.7e308 times the scale)
    // gives zero force and a held command; after it the force ramps in again from zero
    // (no kick), and comes back in full within the ramp though the stylus is still
    // pressed into the limit.
    for bad in [
        Point3::new(f64::NAN, 0.0, 0.0),
        Point3::new(0.0, 1.7e308, 0.0),
    ] {
        let t = teleop.tick(&bad);
        assert_eq!(t.force_in_device_n.norm(), 0.0);
        assert!(!t.input_valid);
        let mut ticks = 0;
        let mut last = 0.0;
        loop {
            let f = teleop.tick(&far).force_in_device_n.norm();
            assert!(
                f - last <= per_tick_ramp + 1e-9,
                "a kick after a bad sample: {f} N"
            );
            last = f;
            ticks += 1;
            if (f - max).abs() < 1e-9 {
                break;
            }
            assert!(
                ticks <= 251,
                "the force did not come back within the ramp: {f} N"
            );
        }
    }
}

#[test]
fn bad_configurations_are_refused() {
    let arm = arm();
    let mut c = config();
    c.stiffness_n_per_m = 900.0;
    let err = Teleoperator::new(arm, ExactRenderer::new(arm, ExactParams::default()), c)
        .unwrap_err()
        .to_string();
    assert!(err.contains("700"), "{err}");
    let mut p = ProxyParams::for_spacing(0.005);
    p.radius_m = 0.001;
    let err = CloudRenderer::new(arm, cloud(5), p)
        .unwrap_err()
        .to_string();
    assert!(err.contains("falls through"), "{err}");
}
