//! Friction that feels smooth: sliding along a limit at constant depth and constant
//! speed, the cloud renderer's force changes by less than 0.01 N from one tick to the next
//! once sliding has started (no stick-slip sawtooth), on every face of the youBot's
//! boundary, with static friction 0.1 (the default) and 0.3.
//!
//! The path is on the true surface: the face's own parametrisation, moved out along the
//! exact normal by the depth, stepped so that the HIP moves at the same speed every tick.

mod common;
use common::youbot::{arm, cloud};

use limen::arm::{feasible_configuration_near, project_to_limits, ArmModel};
use limen::haptics::{
    outward_normal_at, CloudRenderer, DevicePreset, ProxyParams, Teleoperator, TickConfig,
};
use nalgebra::{Point3, Vector3};

/// Points of a slide along `face` from its sample `i`: one per tick, `speed_m_s` apart on
/// the surface, along the face's first free parameter (either way, whichever stays within
/// every limit for longer), at most `ticks`; each with the exact outward normal.
fn surface_path(
    face: &limen::sampling::Face,
    i: usize,
    speed_m_s: f64,
    ticks: usize,
) -> Vec<(Point3<f64>, Vector3<f64>)> {
    let arm = arm();
    let a = cloud().angles()[i];
    let (u0, v0) = face.grid.params_of(&[a[0], a[1], a[2]]);
    let walk = |sign: f64| {
        let mut out = Vec::new();
        let (mut u, step) = (u0, speed_m_s * 1e-3);
        let mut at = arm.forward(&face.grid.config(u, v0));
        while out.len() < ticks {
            // Find the next parameter `step` metres on (secant on a local linearisation).
            let q = face.grid.config(u, v0);
            if project_to_limits(arm, &q)
                .iter()
                .zip(&q)
                .any(|(a, b)| (a - b).abs() > 1e-12)
            {
                break;
            }
            let n = Vector3::from(outward_normal_at(arm, face, &q));
            if n.norm() < 0.5 {
                break;
            }
            out.push((at, n));
            let du = 1e-6 * sign;
            let rate = (arm.forward(&face.grid.config(u + du, v0)) - at).norm() / 1e-6;
            if rate < 1e-6 {
                break;
            }
            u += sign * step / rate;
            at = arm.forward(&face.grid.config(u, v0));
        }
        out
    };
    let (a, b) = (walk(1.0), walk(-1.0));
    if a.len() >= b.len() {
        a
    } else {
        b
    }
}

/// The largest tick-to-tick change of the force once sliding has started, newtons.
fn slide(path: &[(Point3<f64>, Vector3<f64>)], depth_m: f64, friction: f64) -> f64 {
    let arm = arm();
    let config = TickConfig::for_device(DevicePreset::OMNI);
    let params = ProxyParams {
        friction,
        ..ProxyParams::for_spacing(0.002)
    };
    let renderer = CloudRenderer::new(arm, cloud(), params).unwrap();
    let m = config.mapping.clone();
    let mut teleop = Teleoperator::new(arm, renderer, config).unwrap();
    let (start, n0) = path[0];
    // From inside the feasible set, at rest; then press in to the depth, hold, slide.
    let inside = start - n0 * 0.01;
    teleop.place_robot(&feasible_configuration_near(arm, &inside));
    for _ in 0..800 {
        teleop.tick(&m.device_from_robot(&inside));
    }
    for k in 0..=300 {
        let s = k as f64 / 300.0;
        let hip = inside + (start + n0 * depth_m - inside) * s;
        teleop.tick(&m.device_from_robot(&hip));
    }
    for _ in 0..200 {
        teleop.tick(&m.device_from_robot(&(start + n0 * depth_m)));
    }
    // Sliding starts within the first ticks of the motion; judge from a tenth of the way.
    let (mut last, mut worst) = (None::<Vector3<f64>>, 0.0f64);
    let settle = path.len() / 10;
    for (k, (p, n)) in path.iter().enumerate() {
        let out = teleop.tick(&m.device_from_robot(&(p + n * depth_m)));
        let f = out.force_in_device_n;
        if k > settle {
            if let Some(l) = last {
                worst = worst.max((f - l).norm());
            }
        }
        last = Some(f);
    }
    worst
}

#[test]
fn sliding_at_constant_depth_and_speed_is_smooth_on_every_face() {
    let cloud = cloud();
    let mut checked = 0;
    for face in cloud.faces() {
        // Three starts on the face: a quarter, half and three quarters through its samples.
        for f in [0.25, 0.5, 0.75] {
            let i = face.points.start + (f * face.points.len() as f64) as usize;
            let path = surface_path(face, i, 0.05, 800);
            if path.len() < 400 {
                continue; // too near the face's edge to slide 20 mm
            }
            for friction in [0.1, 0.3] {
                let worst = slide(&path, 0.008, friction);
                let label = cloud.surface_table().label(face.surface());
                assert!(
                    worst < 0.01,
                    "{label}, from sample {i}, friction {friction}: the force stepped by {worst:.4} N in one tick"
                );
                checked += 1;
            }
        }
    }
    assert!(checked >= 20, "only {checked} slides");
}
