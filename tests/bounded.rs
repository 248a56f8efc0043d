//! Every tick's work is bounded: the cloud renderer reads at most a constant number of
//! points per tick, whatever the path (the demo's sessions, circles and lines that hug
//! the A1 axis and cross its wedge, random walks about it). A count, not a time.

mod common;
use common::youbot::{arm, circle, cloud, line, random_walk, AXIS_X_M};

use limen::arm::LevelledArm;
use limen::haptics::{
    CloudRenderer, DevicePreset, Neighbourhood, ProxyParams, Renderer, Teleoperator, TickConfig,
};
use nalgebra::Point3;

/// Paths in the robot frame that hug the A1 axis and cross the wedge behind it.
fn axis_paths() -> Vec<(String, Vec<Point3<f64>>)> {
    let mut out = Vec::new();
    for r in [0.002, 0.01, 0.03] {
        for z in [0.2, 0.3, 0.35, 0.4] {
            out.push((format!("circle r {r} z {z}"), circle(r, z, 1500, 2.0, 1.0)));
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
