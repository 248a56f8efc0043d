//! Every tick's work is bounded: the cloud renderer reads at most a constant number of
//! points per tick, whatever the path (the demo's sessions, circles and lines that hug
//! the A1 axis and cross its wedge, random walks about it). A count, not a time.

use std::sync::OnceLock;

use limen::arm::LevelledArm;
use limen::haptics::{
    CloudRenderer, DevicePreset, Neighbourhood, ProxyParams, Renderer, Teleoperator, TickConfig,
};
use limen::sampling::{sample_boundary, JointLimitCloud};
use nalgebra::Point3;

const AXIS_X_M: f64 = 0.024;

fn arm() -> &'static LevelledArm {
    static ARM: OnceLock<LevelledArm> = OnceLock::new();
    ARM.get_or_init(LevelledArm::youbot)
}

fn cloud() -> &'static JointLimitCloud {
    static C2: OnceLock<JointLimitCloud> = OnceLock::new();
    C2.get_or_init(|| sample_boundary(arm(), 0.002).unwrap())
}

fn circle(radius_m: f64, height_m: f64, ticks: usize, turns: f64) -> Vec<Point3<f64>> {
    let n = (ticks as f64 * turns) as usize;
    (0..=n)
        .map(|k| {
            let a = std::f64::consts::TAU * k as f64 / ticks as f64;
            Point3::new(AXIS_X_M + radius_m * a.cos(), radius_m * a.sin(), height_m)
        })
        .collect()
}

fn line(a: Point3<f64>, b: Point3<f64>, ticks: usize) -> Vec<Point3<f64>> {
    (0..=ticks)
        .map(|k| a + (b - a) * (k as f64 / ticks as f64))
        .collect()
}

/// Paths in the robot frame that hug the A1 axis and cross the wedge behind it.
fn axis_paths() -> Vec<(String, Vec<Point3<f64>>)> {
    let mut out = Vec::new();
    for r in [0.002, 0.01, 0.03] {
        for z in [0.2, 0.3, 0.35, 0.4] {
            out.push((format!("circle r {r} z {z}"), circle(r, z, 1500, 2.0)));
        }
    }
    for z in [0.2, 0.3, 0.38] {
        for behind in [0.0, 0.003, 0.01] {
            let x = AXIS_X_M - behind;
            out.push((
                format!("across the wedge {behind} m behind, z {z}"),
                line(Point3::new(x, 0.08, z), Point3::new(x, -0.08, z), 800),
            ));
        }
        out.push((
            format!("along the wedge, z {z}"),
            line(
                Point3::new(AXIS_X_M + 0.08, 0.0, z),
                Point3::new(AXIS_X_M - 0.08, 0.0, z),
                800,
            ),
        ));
        out.push((
            format!("up the axis, z {z}"),
            line(
                Point3::new(AXIS_X_M + 0.001, 0.0005, 0.1),
                Point3::new(AXIS_X_M + 0.001, 0.0005, 0.5),
                2000,
            ),
        ));
    }
    out
}

/// A random walk within 30 mm of the A1 axis, 0.15 m to 0.42 m up, with jumps.
fn random_walk(seed: u64, ticks: usize) -> Vec<Point3<f64>> {
    let mut rng = limen::sampling::gap::SplitMix64::new(seed);
    let mut u = move || rng.range(-1.0, 1.0);
    let mut p = Point3::new(AXIS_X_M + 0.005, 0.0, 0.3);
    let mut v = nalgebra::Vector3::zeros();
    (0..ticks)
        .map(|_| {
            v += nalgebra::Vector3::new(u(), u(), u()) * 1e-4;
            if v.norm() > 1e-3 {
                v *= 1e-3 / v.norm();
            }
            p += v;
            if u() > 0.996 {
                p += nalgebra::Vector3::new(u(), u(), u()) * 0.01;
            }
            let radial = nalgebra::Vector2::new(p.x - AXIS_X_M, p.y);
            if radial.norm() > 0.03 {
                let r = radial * (0.03 / radial.norm());
                p.x = AXIS_X_M + r.x;
                p.y = r.y;
                v = -v;
            }
            if !(0.15..=0.42).contains(&p.z) {
                p.z = p.z.clamp(0.15, 0.42);
                v.z = -v.z;
            }
            p
        })
        .collect()
}

/// The table (the default) and the kd-tree: every tick of the demo's sessions and of the
/// paths round the A1 axis reads at most the renderer's bound, and the local buffer
/// never overflows. The tree, the paper's storage, reads its windows whole, which next to
/// the axis hold tens of thousands of points: it has no bound, and this is its count.
#[test]
fn every_tick_reads_at_most_a_bounded_number_of_points() {
    let arm = arm();
    let config = TickConfig::for_device(DevicePreset::OMNI);
    let stream = limen::simulation::session_stream(arm, cloud(), &config).unwrap();
    let mut paths = axis_paths();
    for seed in 1..=3 {
        paths.push((format!("random walk {seed}"), random_walk(seed, 6000)));
    }
    let mut worst_tree = 0;
    for hood in [
        Neighbourhood::Table,
        Neighbourhood::KdTree,
        Neighbourhood::Tree,
    ] {
        let params = ProxyParams {
            neighbourhood: hood,
            ..ProxyParams::for_spacing(0.002)
        };
        let renderer = CloudRenderer::new(arm, cloud(), params).unwrap();
        let bound = renderer.visit_bound();
        let mut t = Teleoperator::new(arm, renderer, config.clone()).unwrap();
        let check = |name: &str,
                     t: &mut Teleoperator<'_, LevelledArm, CloudRenderer<'_, LevelledArm>>,
                     hip: &Point3<f64>,
                     worst: &mut usize| {
            t.tick(hip);
            let visited = t.renderer().points_visited();
            if let Some(bound) = bound {
                assert!(
                    visited <= bound,
                    "{hood:?}, {name}: a tick read {visited} points, beyond the bound {bound}"
                );
            }
            *worst = (*worst).max(visited);
        };
        let mut worst = 0;
        for h in &stream {
            check("the demo's sessions", &mut t, h, &mut worst);
        }
        for (name, path) in &paths {
            for p in path {
                check(
                    name,
                    &mut t,
                    &config.mapping.device_from_robot(p),
                    &mut worst,
                );
            }
        }
        assert_eq!(
            t.renderer().overflows(),
            0,
            "{hood:?}: the local buffer overflowed"
        );
        eprintln!("{hood:?}: the most points a tick read: {worst}; bound {bound:?}");
        assert!(worst > 0, "{hood:?}: the count counts");
        if hood == Neighbourhood::Tree {
            assert!(bound.is_none());
            worst_tree = worst;
        }
    }
    assert!(
        worst_tree > 10_000,
        "the tree reads its windows whole: {worst_tree}"
    );
}
