//! The sampling contract of Algorithm 1, checked by means independent of the sampler:
//! (a) every sample is on the boundary of V, judged by the inverse kinematics;
//! (b) no holes: every point of the boundary, on faces, along edges and at corners, is
//!     within w of a sample of its own surface, with probes and feasibility worked out
//!     here from the paper's limits;
//! (c) the surfaces the IK branch can never reach are reported and are truly unreachable.

use kiddo::{ImmutableKdTree, SquaredEuclidean};
use limen::arm::{ArmModel, LevelledArm, Surface};
use limen::sampling::{gap::SplitMix64, sample_boundary, JointLimitCloud};
use nalgebra::Point3;

const D: f64 = std::f64::consts::PI / 180.0;

fn arm() -> LevelledArm {
    LevelledArm::youbot()
}

/// The paper's ranges, written out here rather than taken from the model.
const RANGES_DEG: [(f64, f64); 4] = [
    (-170.0, 170.0),
    (-65.0, 90.0),
    (-150.0, 150.0),
    (-102.5, 102.5),
];

/// Whether `q` is a configuration the arm is commanded to: the IK of its position gives it
/// back (it is on the IK branch), and every paper limit holds, theta4 levelled.
fn feasible(arm: &LevelledArm, q: &[f64; 3]) -> bool {
    let theta4 = 90.0 * D - q[1] - q[2];
    let all = [q[0], q[1], q[2], theta4];
    let tol = 1e-9;
    for (t, (lo, hi)) in all.iter().zip(RANGES_DEG) {
        if *t < lo * D - tol || *t > hi * D + tol {
            return false;
        }
    }
    if q[2] < -tol {
        return false;
    }
    let p = arm.forward(q);
    let back = arm.inverse(&p).unwrap();
    // Same position by a different configuration means q is not on the branch.
    let b = back.angles.actuated();
    (0..3).all(|k| (b[k] - q[k]).abs() < 1e-6)
}

/// A face of the boundary as the test sees it: a map from two parameters (radians) to a
/// configuration, and the parameter box.
struct FaceSpec {
    surface: Surface,
    u: (f64, f64),
    v: (f64, f64),
    config: fn(f64, f64) -> [f64; 3],
    /// Lines `a_u u + a_v v = b` where other limits meet this face (for corners).
    lines: Vec<(f64, f64, f64)>,
}

fn faces() -> Vec<FaceSpec> {
    let (t1, t2, t3) = (
        (-170.0 * D, 170.0 * D),
        (-65.0 * D, 90.0 * D),
        (0.0, 150.0 * D),
    );
    let a4_sum = [192.5 * D, -12.5 * D]; // theta2 + theta3 at A4min, A4max
    let boxed = |u: (f64, f64), v: (f64, f64)| {
        vec![
            (1.0, 0.0, u.0),
            (1.0, 0.0, u.1),
            (0.0, 1.0, v.0),
            (0.0, 1.0, v.1),
        ]
    };
    let mut out = Vec::new();
    // A1 faces: theta2, theta3 free; A4 lines are theta2 + theta3 = c.
    for (surface, config) in [
        (
            Surface::A1Min,
            (|a, b| [-170.0 * D, a, b]) as fn(f64, f64) -> [f64; 3],
        ),
        (Surface::A1Max, |a, b| [170.0 * D, a, b]),
    ] {
        let mut lines = boxed(t2, t3);
        lines.extend(a4_sum.map(|c| (1.0, 1.0, c)));
        out.push(FaceSpec {
            surface,
            u: t2,
            v: t3,
            config,
            lines,
        });
    }
    // A2 faces: theta1, theta3 free; A4 lines are theta3 = c - theta2.
    for (surface, theta2, config) in [
        (
            Surface::A2Min,
            -65.0 * D,
            (|a, b| [a, -65.0 * D, b]) as fn(f64, f64) -> [f64; 3],
        ),
        (Surface::A2Max, 90.0 * D, |a, b| [a, 90.0 * D, b]),
    ] {
        let mut lines = boxed(t1, t3);
        lines.extend(a4_sum.map(|c| (0.0, 1.0, c - theta2)));
        out.push(FaceSpec {
            surface,
            u: t1,
            v: t3,
            config,
            lines,
        });
    }
    // A3max and workspace (theta3 = 150 deg, 0): theta1, theta2 free.
    for (surface, theta3, config) in [
        (
            Surface::A3Max,
            150.0 * D,
            (|a, b| [a, b, 150.0 * D]) as fn(f64, f64) -> [f64; 3],
        ),
        (Surface::Workspace, 0.0, |a, b| [a, b, 0.0]),
    ] {
        let mut lines = boxed(t1, t2);
        lines.extend(a4_sum.map(|c| (0.0, 1.0, c - theta3)));
        out.push(FaceSpec {
            surface,
            u: t1,
            v: t2,
            config,
            lines,
        });
    }
    // A4min: theta2 + theta3 = 192.5 deg; theta1, theta2 free; theta3 limits are lines in theta2.
    let mut lines = boxed(t1, t2);
    lines.extend([
        (0.0, 1.0, 192.5 * D - 0.0),
        (0.0, 1.0, 192.5 * D - 150.0 * D),
    ]);
    out.push(FaceSpec {
        surface: Surface::A4Min,
        u: t1,
        v: t2,
        config: |a, b| [a, b, 192.5 * D - b],
        lines,
    });
    out
}

/// Probes on `face`: interior points, points on its edges, and its corners.
fn probes(arm: &LevelledArm, face: &FaceSpec, count: usize, rng: &mut SplitMix64) -> Vec<[f64; 3]> {
    let ok = |u: f64, v: f64| feasible(arm, &(face.config)(u, v));
    let mut inside = Vec::new();
    let mut tries = 0;
    while inside.len() < count && tries < 100 * count {
        tries += 1;
        let (u, v) = (rng.range(face.u.0, face.u.1), rng.range(face.v.0, face.v.1));
        if ok(u, v) {
            inside.push((u, v));
        }
    }
    assert!(
        !inside.is_empty(),
        "{}: no feasible point found",
        face.surface
    );
    let mut out: Vec<[f64; 3]> = inside.iter().map(|&(u, v)| (face.config)(u, v)).collect();
    let bisect = |mut a: (f64, f64), mut b: (f64, f64)| {
        for _ in 0..60 {
            let m = (0.5 * (a.0 + b.0), 0.5 * (a.1 + b.1));
            if ok(m.0, m.1) {
                a = m
            } else {
                b = m
            }
        }
        a
    };
    // Edge probes: from a feasible point towards a random point outside.
    let mut edges = 0;
    while edges < count {
        let (u, v) = (
            rng.range(face.u.0 - 0.2, face.u.1 + 0.2),
            rng.range(face.v.0 - 0.2, face.v.1 + 0.2),
        );
        if ok(u, v) {
            continue;
        }
        let a = inside[(rng.next_u64() % inside.len() as u64) as usize];
        let e = bisect(a, (u, v));
        out.push((face.config)(e.0, e.1));
        edges += 1;
    }
    // Corners: where two limit lines meet, and where a line meets the branch boundary.
    for (i, &(au, av, b)) in face.lines.iter().enumerate() {
        for &(cu, cv, d) in &face.lines[i + 1..] {
            let det = au * cv - av * cu;
            if det.abs() > 1e-12 {
                let (u, v) = ((b * cv - av * d) / det, (au * d - b * cu) / det);
                if ok(u, v) {
                    out.push((face.config)(u, v));
                }
            }
        }
        let along = |t: f64| {
            if av.abs() > au.abs() {
                let u = face.u.0 + t * (face.u.1 - face.u.0);
                (u, (b - au * u) / av)
            } else {
                let v = face.v.0 + t * (face.v.1 - face.v.0);
                ((b - av * v) / au, v)
            }
        };
        let steps = 2000;
        for k in 0..steps {
            let (p, q) = (
                along(k as f64 / steps as f64),
                along((k + 1) as f64 / steps as f64),
            );
            match (ok(p.0, p.1), ok(q.0, q.1)) {
                (true, false) => {
                    let e = bisect(p, q);
                    out.push((face.config)(e.0, e.1));
                }
                (false, true) => {
                    let e = bisect(q, p);
                    out.push((face.config)(e.0, e.1));
                }
                _ => {}
            }
        }
    }
    out
}

/// Largest distance from a probe on each face to the nearest sample of its surface.
fn largest_gaps(
    arm: &LevelledArm,
    cloud: &JointLimitCloud,
    probes_per_face: usize,
) -> Vec<(Surface, f64, Point3<f64>)> {
    let mut rng = SplitMix64::new(7);
    let mut out = Vec::new();
    for face in faces() {
        let points: Vec<[f64; 3]> = cloud
            .iter()
            .filter(|s| s.surface == face.surface)
            .map(|s| [s.position.x, s.position.y, s.position.z])
            .collect();
        assert!(!points.is_empty(), "{} has no samples", face.surface);
        let tree = ImmutableKdTree::<f64, 3>::new_from_slice(&points).unwrap();
        let mut worst = (0.0, Point3::origin());
        for q in probes(arm, &face, probes_per_face, &mut rng) {
            let p = arm.forward(&q);
            let d = tree
                .query(&[p.x, p.y, p.z])
                .nearest_one::<SquaredEuclidean<f64>>()
                .execute()
                .distance
                .sqrt();
            if d > worst.0 {
                worst = (d, p);
            }
        }
        out.push((face.surface, worst.0, worst.1));
    }
    out
}

#[test]
fn every_sample_is_on_the_boundary() {
    let arm = arm();
    let cloud = sample_boundary(&arm, 0.005).unwrap();
    assert!(cloud.len() > 50_000);
    let limits = arm.limits().to_vec();
    for s in cloud.iter() {
        let ik = arm.inverse(&s.position).unwrap();
        let q = ik.angles.actuated();
        assert!((arm.forward(&q) - s.position).norm() < 1e-9);
        // The stored angles are the IK's.
        for k in 0..4 {
            assert!(
                (ik.angles.theta_rad[k] - s.angles.theta_rad[k]).abs() < 1e-9,
                "{s:?} vs {:?}",
                ik.angles
            );
        }
        for l in &limits {
            let slack = arm.slack(l, &q);
            if l.surface == s.surface {
                assert!(slack.abs() < 1e-9, "{s:?}: own limit slack {slack}");
            } else {
                assert!(slack > -1e-9, "{s:?}: {} violated by {}", l.surface, -slack);
            }
        }
        assert!(ik.violations.amount(Surface::Workspace) < 1e-9);
    }
}

#[test]
fn no_holes_on_faces_edges_and_corners() {
    let arm = arm();
    let w = 0.005;
    let cloud = sample_boundary(&arm, w).unwrap();
    for (surface, gap, at) in largest_gaps(&arm, &cloud, 3000) {
        assert!(
            gap <= w,
            "{surface}: a point at {at} is {gap} m from the nearest sample (w = {w})"
        );
    }
    // The same check fails for a cloud that is too sparse for the w it is judged by.
    let sparse = sample_boundary(&arm, 2.0 * w).unwrap();
    let worst = largest_gaps(&arm, &sparse, 3000)
        .iter()
        .map(|g| g.1)
        .fold(0.0, f64::max);
    assert!(worst > w, "the coverage check cannot fail: worst {worst}");
}

#[test]
fn unreachable_surfaces_are_reported_and_truly_unreachable() {
    let arm = arm();
    let cloud = sample_boundary(&arm, 0.01).unwrap();
    let reported: Vec<Surface> = cloud.unreachable().iter().map(|u| u.surface).collect();
    assert_eq!(reported, vec![Surface::A3Min, Surface::A4Max]);
    for s in [Surface::A3Min, Surface::A4Max] {
        assert_eq!(cloud.count(s), 0);
    }
    // Brute force: no configuration on these faces that satisfies the other limits is
    // ever returned by the IK.
    let mut rng = SplitMix64::new(3);
    for _ in 0..20_000 {
        let theta1 = rng.range(-170.0 * D, 170.0 * D);
        let theta2 = rng.range(-65.0 * D, 90.0 * D);
        for q in [
            [theta1, theta2, -150.0 * D],
            [theta1, theta2, -12.5 * D - theta2],
        ] {
            assert!(!feasible(&arm, &q), "{q:?} is reachable");
            let ik = arm.inverse(&arm.forward(&q)).unwrap();
            let t = ik.angles.theta_rad;
            assert!(t[2] >= 0.0);
            let on_a4max = (t[3] - 102.5 * D).abs() < 1e-9;
            assert!(
                !(on_a4max && ik.is_reachable()),
                "IK reached A4max at {t:?}"
            );
        }
    }
    // Every other surface is reached: its samples are feasible configurations.
    for s in Surface::YOUBOT {
        if !reported.contains(&s) {
            assert!(cloud.count(s) > 100, "{s}");
        }
    }
}

/// `refine_holes` reports its progress through both of its stages, sampling then
/// measuring the gaps, each counted up to its total (a long `limen sample` shows a line
/// for each instead of falling silent while it measures).
#[test]
fn refining_reports_the_sampling_and_the_gap_measurement() {
    use limen::sampling::{refine_holes, SamplingOptions, Stage};
    let events = std::sync::Mutex::new(Vec::new());
    let (cloud, gaps, _) = refine_holes(&arm(), &SamplingOptions::new(0.01), 3000, &mut |p| {
        events.lock().unwrap().push(p)
    })
    .unwrap();
    let events = events.into_inner().unwrap();
    assert!(!cloud.is_empty() && !gaps.surfaces.is_empty());
    let first_gap = events
        .iter()
        .position(|p| p.stage == Stage::MeasuringGaps)
        .expect("the gap measurement reports its progress");
    assert!(first_gap > 0 && events[0].stage == Stage::Sampling);
    for stage in [Stage::Sampling, Stage::MeasuringGaps] {
        let of: Vec<_> = events.iter().filter(|p| p.stage == stage).collect();
        assert!(of.iter().all(|p| p.done <= p.total), "{stage:?}");
        let last = of.last().unwrap();
        assert!(
            last.done * 10 >= last.total * 9,
            "{stage:?} ends at {} of {}",
            last.done,
            last.total
        );
    }
}
