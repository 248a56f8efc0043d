//! No buzz at edges: the cloud proxy goes round every convex edge of the youBot's
//! boundary, and slides along it, without period-2 motion. A tick-to-tick motion that
//! reverses the last one by more than 0.05 mm (the proxy) or 0.01 N (the force) fails.
//!
//! Every pair of surfaces that meets away from the A1 axis (where all base angles meet,
//! covered by tests/jumps.rs and tests/wedge.rs), at several points of each edge: round the
//! edge 3 mm and 8 mm beyond the surfaces, and 20 mm along it, at 50 mm/s and 1 kHz, with
//! the default friction, through the whole tick (mapping, lag, damping, ramps).
//! (Before the proxy took its steps within the half-spaces of every surface at once: 148
//! reversals on one crossing of the A1min/workspace edge, up to 24 on others.)

mod common;
use common::youbot::{arm, cloud};

use std::collections::BTreeSet;

use limen::arm::ArmModel;
use limen::haptics::accuracy::edge_points;
use limen::haptics::{CloudRenderer, DevicePreset, ProxyParams, Teleoperator, TickConfig};
use nalgebra::{Point3, Vector3};

/// Ticks at which the motion from one tick to the next reverses the last one by more
/// than `threshold` (the last one also longer than it).
fn reversals(xs: &[Vector3<f64>], threshold: f64) -> Vec<usize> {
    xs.windows(3)
        .enumerate()
        .filter(|(_, w)| {
            let (d1, d2) = (w[1] - w[0], w[2] - w[1]);
            let l1 = d1.norm();
            l1 > threshold && -d2.dot(&(d1 / l1)) > threshold
        })
        .map(|(k, _)| k + 1)
        .collect()
}

#[test]
fn the_reversal_count_sees_a_buzz() {
    // A proxy flipping 1.3 mm between two spots while it slides, and one that does not.
    let buzz: Vec<Vector3<f64>> = (0..20)
        .map(|k| Vector3::new(k as f64 * 5e-5, 0.0, if k % 2 == 0 { 0.0 } else { 1.3e-3 }))
        .collect();
    let slide: Vec<Vector3<f64>> = (0..20)
        .map(|k| Vector3::new(k as f64 * 5e-5, 0.0, 0.0))
        .collect();
    assert_eq!(reversals(&buzz, 0.05e-3).len(), 18);
    assert!(reversals(&slide, 0.05e-3).is_empty());
}

#[test]
fn the_cloud_proxy_goes_round_every_convex_edge_without_buzzing() {
    let (arm, cloud) = (arm(), cloud());
    let config = TickConfig::for_device(DevicePreset::OMNI);
    let edges = edge_points(arm, cloud, 4, 0.010, 7);
    let pairs: BTreeSet<_> = edges
        .iter()
        .map(|e| {
            let (a, b) = (e.surfaces.0.code(), e.surfaces.1.code());
            (a.min(b), a.max(b))
        })
        .collect();
    // The youBot's boundary away from the axis: each A1 wall meets A2min, A2max, A3max,
    // A4min and the workspace; A2min meets A3max; A2max and A3max meet A4min.
    assert!(
        pairs.len() >= 12,
        "only {} pairs of surfaces meet: {pairs:?}",
        pairs.len()
    );
    let mut renderer = CloudRenderer::new(arm, cloud, ProxyParams::for_spacing(0.002)).unwrap();
    let mut paths = 0;
    let mut failures = Vec::new();
    for e in &edges {
        let (na, nb) = e.normals_in_robot;
        let start = e.point_in_robot - (na + nb).normalize() * 0.012;
        let step = 0.05e-3;
        for (name, path) in [
            ("round 3 mm", e.round_path(0.003, step)),
            ("round 8 mm", e.round_path(0.008, step)),
            ("along 3 mm", e.along_path(0.003, step)),
        ] {
            let mut t = Teleoperator::new(arm, &mut renderer, config.clone()).unwrap();
            t.place_robot(&arm.inverse(&start).unwrap().angles.actuated());
            // Approach the path's start slowly, with the force gate open and ramped in.
            for k in 0..=300 {
                let p: Point3<f64> = start + (path[0] - start) * (k as f64 / 300.0);
                t.tick(&config.mapping.device_from_robot(&p));
            }
            let (mut proxies, mut forces) = (Vec::new(), Vec::new());
            let mut pressed = 0.0f64;
            for p in &path {
                let out = t.tick(&config.mapping.device_from_robot(p));
                proxies.push(out.proxy_in_robot.coords);
                forces.push(out.force_in_device_n);
                pressed = pressed.max(out.force_in_device_n.norm());
            }
            assert!(
                pressed > 0.1,
                "{name} at {:?}: never pressed ({pressed} N)",
                e.surfaces
            );
            let (moved, pushed) = (reversals(&proxies, 0.05e-3), reversals(&forces, 0.01));
            if !moved.is_empty() || !pushed.is_empty() {
                failures.push(format!(
                    "{}/{} at {:.4?}, {name}: proxy reverses at ticks {moved:?}, force at {pushed:?}",
                    cloud.surface_table().label(e.surfaces.0),
                    cloud.surface_table().label(e.surfaces.1),
                    e.point_in_robot.coords.as_slice()
                ));
            }
            paths += 1;
        }
    }
    assert!(paths >= 100, "{paths} paths");
    assert!(
        failures.is_empty(),
        "{} of {paths} paths buzz:\n{}",
        failures.len(),
        failures.join("\n")
    );
}
