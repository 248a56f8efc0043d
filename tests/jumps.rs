//! The cloud proxy never jumps: from one tick to the next it moves at most as far as the
//! HIP did plus 0.5 mm (robot frame), on the demo's sessions back to back (the stylus
//! jumping from one session's end to the next one's start), on circles round the A1 axis,
//! down the axis onto A2min, and on random walks by the axis with jumps of their own.
//! (Before the limit: 11.7 mm more than the HIP in one tick on the sessions, 11.2 mm on a
//! walk.)

mod common;
use common::youbot::{arm, circle, cloud, line, random_walk, AXIS_X_M};

use limen::haptics::{CloudRenderer, DevicePreset, ProxyParams, Teleoperator, TickConfig};
use nalgebra::Point3;

#[test]
fn the_proxy_moves_at_most_as_far_as_the_hip_plus_half_a_millimetre() {
    let arm = arm();
    let config = TickConfig::for_device(DevicePreset::OMNI);
    let stream = limen::simulation::session_stream(arm, cloud(), &config).unwrap();
    let mut paths: Vec<(String, Vec<Point3<f64>>)> = vec![(
        "sessions".into(),
        stream
            .iter()
            .map(|h| config.mapping.robot_from_device(h))
            .collect(),
    )];
    for z in [0.2, 0.3, 0.38] {
        paths.push((format!("circle z {z}"), circle(0.01, z, 1500, 2.0, 1.0)));
        paths.push((
            format!("down the axis onto A2min z {z}"),
            line(
                Point3::new(AXIS_X_M + 0.002, 0.001, z + 0.05),
                Point3::new(AXIS_X_M + 0.002, 0.001, z - 0.05),
                500,
            ),
        ));
    }
    for seed in 1..=3 {
        paths.push((format!("walk {seed}"), random_walk(seed, 8000)));
    }
    let mut checked = 0;
    for (name, path) in &paths {
        let r = CloudRenderer::new(arm, cloud(), ProxyParams::for_spacing(0.002)).unwrap();
        let mut t = Teleoperator::new(arm, r, config.clone()).unwrap();
        let (mut last, mut worst, mut at) = (None::<(Point3<f64>, Point3<f64>)>, 0.0f64, 0);
        for (k, p) in path.iter().enumerate() {
            let out = t.tick(&config.mapping.device_from_robot(p));
            if let Some((lp, lh)) = last {
                let excess = (out.proxy_in_robot - lp).norm() - (p - lh).norm();
                if excess > worst {
                    worst = excess;
                    at = k;
                }
            }
            last = Some((out.proxy_in_robot, *p));
        }
        assert!(
            worst <= 0.5e-3 + 1e-9,
            "{name}, tick {at}: the proxy moved {:.3} mm more than the HIP",
            worst * 1e3
        );
        checked += path.len();
    }
    assert!(checked > 50_000, "{checked} ticks");
}
