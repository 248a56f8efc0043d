//! Algorithm 2, the local retrieval: windows checked against brute force, the paper's tree
//! against the constant-time table, and the Cartesian kd-tree shown wrong where surfaces
//! overlap (the paper's point about its Fig. 13).

use std::collections::BTreeSet;

use limen::arm::{ArmModel, LevelledArm, Surface};
use limen::retrieval::{GlobalKdTree, LocalRetrieval, SampleTree};
use limen::sampling::{gap::SplitMix64, sample_boundary, JointLimitCloud};
use nalgebra::Point3;

const D: f64 = std::f64::consts::PI / 180.0;

/// Commands at or beyond the limits: configurations drawn from a box wider than the joint
/// ranges, and positions beyond reach.
fn commands(arm: &LevelledArm, n: usize, seed: u64) -> Vec<Point3<f64>> {
    let mut rng = SplitMix64::new(seed);
    let mut out = Vec::new();
    while out.len() < n {
        let q = [
            rng.range(-180.0 * D, 180.0 * D),
            rng.range(-80.0 * D, 105.0 * D),
            rng.range(-10.0 * D, 165.0 * D),
        ];
        let p = arm.forward(&q);
        let ik = arm.inverse(&p).unwrap();
        if !ik.is_reachable() {
            out.push(p);
        }
        if out.len() % 5 == 0 {
            // Beyond reach too.
            let dir = nalgebra::Vector3::new(
                rng.range(-1.0, 1.0),
                rng.range(-1.0, 1.0),
                rng.range(-1.0, 1.0),
            );
            out.push(Point3::new(0.024, 0.0, 0.115) + dir.normalize() * 0.4);
        }
    }
    out
}

fn brute_force(
    cloud: &JointLimitCloud,
    surface: Surface,
    centre: &Point3<f64>,
    r: f64,
) -> BTreeSet<usize> {
    (0..cloud.len())
        .filter(|&i| cloud.surfaces()[i] == surface && (cloud.position(i) - centre).norm() <= r)
        .collect()
}

#[test]
fn windows_hold_every_sample_within_the_contact_radius() {
    let arm = LevelledArm::youbot();
    let cloud = sample_boundary(&arm, 0.005).unwrap();
    let tree = SampleTree::build(&cloud);
    let mut windows = 0;
    let mut max_window = 0;
    for (k, rho) in [0.005, 0.01, 0.03].into_iter().enumerate() {
        let retrieval = LocalRetrieval::new(&arm, &cloud, rho).unwrap();
        for command in commands(&arm, 150, k as u64) {
            let local = retrieval.at_position(&command).unwrap();
            assert!(
                !local.is_free(),
                "{command} is beyond a limit but got no window"
            );
            let table: BTreeSet<usize> = local.points(&cloud).collect();
            let walked: BTreeSet<usize> = tree.points(&local).collect();
            assert_eq!(
                table, walked,
                "the tree and the table disagree at {command}"
            );
            max_window = max_window.max(table.len());
            for w in local.windows() {
                windows += 1;
                for i in brute_force(&cloud, w.surface, &w.clamped_point, rho) {
                    assert!(table.contains(&i), "sample {i} of {} is {} m from the clamped point of {command} but not in its window {:?}", w.surface, (cloud.position(i) - w.clamped_point).norm(), w.cells);
                }
            }
            // Nothing from surfaces whose limit is not reached.
            for i in &table {
                assert!(local.window(cloud.surfaces()[*i]).is_some());
            }
        }
    }
    assert!(windows > 450, "{windows}");
    assert!(max_window > 0);
}

#[test]
fn a_window_too_small_is_caught() {
    // The brute-force check above would fail for a window built for a smaller radius:
    // proof that it tests something.
    let arm = LevelledArm::youbot();
    let cloud = sample_boundary(&arm, 0.005).unwrap();
    let small = LocalRetrieval::new(&arm, &cloud, 0.002).unwrap();
    let mut missed = 0;
    for command in commands(&arm, 100, 9) {
        let local = small.at_position(&command).unwrap();
        let table: BTreeSet<usize> = local.points(&cloud).collect();
        for w in local.windows() {
            missed += brute_force(&cloud, w.surface, &w.clamped_point, 0.02)
                .iter()
                .filter(|i| !table.contains(i))
                .count();
        }
    }
    assert!(missed > 0);
}

#[test]
fn feasible_commands_get_no_local_cloud() {
    let arm = LevelledArm::youbot();
    let cloud = sample_boundary(&arm, 0.01).unwrap();
    let retrieval = LocalRetrieval::new(&arm, &cloud, 0.01).unwrap();
    let p = arm.forward(&[10.0 * D, 20.0 * D, 40.0 * D]);
    let local = retrieval.at_position(&p).unwrap();
    assert!(local.is_free());
    assert_eq!(local.points(&cloud).count(), 0);
    assert!(LocalRetrieval::new(&arm, &cloud, f64::NAN).is_err());
    assert!(retrieval
        .at_position(&Point3::new(f64::NAN, 0.0, 0.0))
        .is_err());
}

/// Fig. 13: the surfaces overlap in Cartesian space. Find commands beyond one limit where
/// the nearest sample in Cartesian space belongs to another surface, far away in joint
/// space, and check that local retrieval returns only the right surface near the command.
#[test]
fn local_retrieval_is_right_where_the_kd_tree_is_wrong() {
    let arm = LevelledArm::youbot();
    let cloud = sample_boundary(&arm, 0.005).unwrap();
    let kd = GlobalKdTree::build(&cloud).unwrap();
    let retrieval = LocalRetrieval::new(&arm, &cloud, 0.01).unwrap();
    let mut found = 0;
    for command in commands(&arm, 3000, 21) {
        let local = retrieval.at_position(&command).unwrap();
        let (nearest, _) = kd.nearest(&command);
        let s = cloud.surfaces()[nearest];
        if local.window(s).is_some() {
            continue;
        }
        // The kd-tree's answer is on a surface whose limit is not reached; in joint space
        // it is far from the command's configuration.
        let q = local.ik.angles.theta_rad;
        let a = cloud.angles()[nearest];
        let joint_distance = (0..3).map(|k| (q[k] - a[k]).abs()).fold(0.0, f64::max);
        if joint_distance < 20.0 * D {
            continue;
        }
        found += 1;
        // The local cloud is on the reached surfaces only and near the clamped points.
        let points: Vec<usize> = local.points(&cloud).collect();
        assert!(!points.is_empty());
        for i in points {
            let w = local
                .window(cloud.surfaces()[i])
                .expect("only reached surfaces");
            let qa = cloud.angles()[i];
            let near = (0..3)
                .map(|k| (qa[k] - w.clamped[k]).abs())
                .fold(0.0, f64::max);
            assert!(
                near < 90.0 * D,
                "a retrieved point is far from the clamped configuration in joint space"
            );
        }
    }
    assert!(
        found >= 1,
        "expected overlapping surfaces to fool the kd-tree; found {found}"
    );
}

#[test]
fn around_a_configuration_holds_every_sample_within_the_radius() {
    let arm = LevelledArm::youbot();
    let cloud = sample_boundary(&arm, 0.005).unwrap();
    let retrieval = LocalRetrieval::new(&arm, &cloud, 0.01).unwrap();
    let mut rng = SplitMix64::new(12);
    let mut checked = 0;
    for _ in 0..400 {
        // Configurations inside the limits, some close to them.
        let q = [
            rng.range(-170.0 * D, 170.0 * D),
            rng.range(-65.0 * D, 90.0 * D),
            rng.range(0.0, 150.0 * D),
        ];
        let ik = arm.inverse(&arm.forward(&q)).unwrap();
        if !ik.is_reachable() {
            continue;
        }
        let q = ik.angles.actuated();
        let centre = arm.forward(&q);
        for rho in [0.004, 0.012, 0.03] {
            let local = retrieval.around(&q, rho);
            let got: BTreeSet<usize> = local.points(&cloud).collect();
            let want: BTreeSet<usize> = (0..cloud.len())
                .filter(|&i| (cloud.position(i) - centre).norm() <= rho)
                .collect();
            assert!(
                want.is_subset(&got),
                "{} samples within {rho} m of {centre} missing",
                want.difference(&got).count()
            );
            checked += want.len();
        }
    }
    assert!(checked > 1000, "{checked}");
}

/// The renderer's gather through the Cartesian cubes returns exactly the points within
/// the gather radius whose base angle is in the base joint's interval of the preimage box
/// round the query's configuration (computed here by brute force from the kd-tree's
/// answer and the whole box), which the windows read whole (the paper's tree) hold too; at points round the boundary (and, on the youBot,
/// round the A1 axis). On the UR5, whose shoulder pan turns +-360 degrees, every place
/// in front of it is on two turns: the kd-tree returns both, the table only the query's.
/// The table's index alone against brute force in double precision, where its
/// single-precision first pass must leave the decision to the exact check: radii that put
/// a point on the ball's surface or a hair inside or outside it, intervals with a point's
/// base angle at an end, open and unbounded intervals; in a dense box (hundreds of points a
/// gather, so that runs end at every lane of the four-at-a-time pass), near the origin
/// and a kilometre out, where single precision is coarsest. Every gather reads at most
/// the index's bound.
#[test]
fn the_table_s_index_is_exact_at_the_radius_and_the_interval_s_ends() {
    use limen::arm::Interval;
    use limen::retrieval::VoxelIndex;
    let arm = LevelledArm::youbot();
    let cloud = sample_boundary(&arm, 0.01).unwrap();
    let base = |k: usize| cloud.angles()[k][0];
    let radius_m = 0.02;
    // A box, the same a kilometre out, and a slab thinner than the ball (so that a run
    // ends where the next column's begins), with base angles at random; and the cloud's
    // own samples, whose columns each hold a narrow range of base angles (so that an
    // interval decides for a whole column: all in, or all out), with narrow intervals.
    for (seed, middle, half, own) in [
        (5, [0.3, 0.0, 0.2], [0.05; 3], false),
        (6, [-700.0, 650.0, 480.0], [0.05; 3], false),
        (7, [0.0, 0.3, 0.1], [0.05, 0.05, 0.004], false),
        (8, [0.0; 3], [0.0; 3], true),
    ] {
        let mut rng = SplitMix64::new(seed);
        let positions: Vec<[f64; 3]> = if own {
            cloud.positions().to_vec()
        } else {
            (0..cloud.len())
                .map(|_| [0, 1, 2].map(|a| middle[a] + rng.range(-half[a], half[a])))
                .collect()
        };
        let index = VoxelIndex::build(&cloud, &positions, radius_m);
        assert_eq!(index.len(), cloud.len());
        let d2 = |p: &[f64; 3], c: &Point3<f64>| {
            (p[0] - c.x).powi(2) + (p[1] - c.y).powi(2) + (p[2] - c.z).powi(2)
        };
        let mut rng = SplitMix64::new(seed + 100);
        let (mut kept, mut edges) = (0, 0);
        let mut places = vec![0; cloud.len() + 8];
        for trial in 0..600 {
            let c = if own {
                let p = positions[(rng.unit() * positions.len() as f64) as usize];
                p.map(|v| v + rng.range(-0.4, 0.4) * radius_m)
            } else {
                [0, 1, 2].map(|a| middle[a] + rng.range(-1.2, 1.2) * half[a])
            };
            let centre = Point3::new(c[0], c[1], c[2]);
            let hair = [-1e-9, 0.0, 1e-9][trial % 3];
            // A point within the index's radius puts the ball's surface a hair from it.
            let near: Vec<usize> = (0..cloud.len())
                .filter(|&i| d2(&positions[i], &centre) < 0.9 * radius_m * radius_m)
                .collect();
            let pick = |rng: &mut SplitMix64| near[(rng.unit() * near.len() as f64) as usize];
            let on_edge = pick(&mut rng);
            let r = d2(&positions[on_edge], &centre).sqrt() + hair;
            let b = base(pick(&mut rng)) + hair;
            let w = rng.range(0.0, if own { 0.1 } else { 1.0 });
            let within = match trial % 5 {
                0 => Interval::new(b, b + w),
                1 => Interval::new(b - w, b),
                2 => Interval::new(f64::NAN, f64::NAN),
                3 => Interval::EVERYTHING,
                _ => Interval::new(b - w, b + w),
            };
            let inside = |x: f64| {
                (within.lo.is_nan() || x >= within.lo) && (within.hi.is_nan() || x <= within.hi)
            };
            let mut got = BTreeSet::new();
            let gathered = index.gather(&within, &centre, r, &mut places);
            assert!(!gathered.overflowed);
            for &k in &places[..gathered.kept] {
                assert!(
                    got.insert(index.cloud_index(k as usize)),
                    "a point found twice"
                );
            }
            let read = gathered.read;
            // With room for fewer: the first of the same places, and the rest left out.
            if gathered.kept > 1 {
                let all = places[..gathered.kept].to_vec();
                let room = (gathered.kept / 2 + trial % 3).min(gathered.kept - 1);
                let short = index.gather(&within, &centre, r, &mut places[..room]);
                assert_eq!((short.kept, short.overflowed), (room, true));
                assert_eq!(&places[..room], &all[..room]);
            }
            let want: BTreeSet<usize> = (0..cloud.len())
                .filter(|&i| d2(&positions[i], &centre) <= r * r && inside(base(i)))
                .collect();
            assert_eq!(
                got, want,
                "seed {seed}, trial {trial}: at {centre}, radius {r}"
            );
            assert!(
                read <= index.max_read(),
                "read {read} > bound {}",
                index.max_read()
            );
            kept += got.len();
            if inside(base(on_edge)) && hair != 0.0 {
                assert_eq!(got.contains(&on_edge), hair > 0.0, "the point on the edge");
                edges += 1;
            }
        }
        // (The samples are a centimetre apart: a few within each ball.)
        let least = if own { 5 } else { 50 };
        assert!(
            kept > 600 * least,
            "seed {seed}: {kept} points in 600 gathers"
        );
        assert!(
            edges > 150,
            "seed {seed}: {edges} gathers with a point on the edge"
        );
    }
}

/// The base interval the table's gathers take, computed from the query's point
/// (`ArmModel::base_interval`), against brute force: the base angle of every point of
/// the ball round the point (by the inverse kinematics) is in it, on the query's turn;
/// and it is the preimage box's, computed from the configuration. On the youBot and on
/// the UR5 (whose shoulder is offset sideways from the pan axis), at random
/// configurations and radii up to the gather's.
#[test]
fn the_base_interval_holds_the_base_angle_of_every_point_of_the_ball() {
    let ur5 = limen::arm::LoadedArm::from_file(
        &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("arms/ur5.toml"),
    )
    .unwrap()
    .arm;
    check_base_interval(&LevelledArm::youbot(), 21);
    check_base_interval(&ur5, 22);
}

fn check_base_interval<A: ArmModel>(arm: &A, seed: u64) {
    use std::f64::consts::TAU;
    let mut rng = SplitMix64::new(seed);
    let (mut bounded, mut points) = (0, 0);
    for _ in 0..400 {
        let p = point_near_home(arm, &mut rng);
        let Ok(ik) = arm.inverse(&p) else { continue };
        let q = ik.angles.actuated();
        let at = arm.forward(&q);
        let r = rng.range(0.001, 0.05);
        let within = arm.base_interval(&q, &at, r);
        let from_box = arm.preimage_box(&q, r)[0];
        for (a, b) in [(within.lo, from_box.lo), (within.hi, from_box.hi)] {
            assert!(
                a == b || (a - b).abs() < 1e-12,
                "{}: at {at}, radius {r}: {within:?} from the point, {from_box:?} from the box",
                arm.name()
            );
        }
        if !(within.lo.is_finite() && within.hi.is_finite()) {
            continue;
        }
        bounded += 1;
        for _ in 0..50 {
            // A point of the ball's outer half, in a uniform direction: where an interval
            // too narrow shows first.
            let d = [0, 1, 2].map(|_| rng.range(-1.0, 1.0));
            let n = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
            if !(n > 1e-6 && n <= 1.0) {
                continue;
            }
            let s = r * (0.5 + 0.5 * rng.unit()) / n;
            let x = Point3::new(at.x + s * d[0], at.y + s * d[1], at.z + s * d[2]);
            let Ok(other) = arm.inverse(&x) else { continue };
            // The other point's configuration on the query's turn.
            let b = other.angles.theta_rad[0];
            let b = b + ((q[0] - b) / TAU).round() * TAU;
            assert!(
                within.contains(b),
                "{}: at {at}, radius {r}: {x} has base angle {b}, outside {within:?}",
                arm.name()
            );
            points += 1;
        }
    }
    assert!(
        bounded > 200 && points > 5000,
        "{}: {bounded} bounded intervals, {points} points",
        arm.name()
    );
}

/// A point anywhere round the arm's reach: of a configuration up to a radian from its
/// home on each joint, and up to half a turn on the base.
fn point_near_home<A: ArmModel>(arm: &A, rng: &mut SplitMix64) -> Point3<f64> {
    let home = arm.home();
    let q = [
        home[0] + rng.range(-3.0, 3.0),
        home[1] + rng.range(-1.0, 1.0),
        home[2] + rng.range(-1.0, 1.0),
    ];
    arm.forward(&q)
}

#[test]
fn the_cubes_gather_the_points_of_the_query_s_joint_space_and_nothing_else() {
    let youbot = LevelledArm::youbot();
    gather_against_brute_force(&youbot, 0.002, true, false);
    let ur5 = limen::arm::LoadedArm::from_file(
        &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("arms/ur5.toml"),
    )
    .unwrap()
    .arm;
    gather_against_brute_force(&ur5, 0.004, false, true);
}

fn gather_against_brute_force<A: ArmModel>(arm: &A, spacing: f64, round_axis: bool, turns: bool) {
    use limen::haptics::{CloudRenderer, Neighbourhood, ProxyParams};
    let cloud = sample_boundary(arm, spacing).unwrap();
    let build = |neighbourhood| {
        let params = ProxyParams {
            neighbourhood,
            ..ProxyParams::for_spacing(spacing)
        };
        CloudRenderer::new(arm, &cloud, params).unwrap()
    };
    let (mut table, mut tree, mut kd) = (
        build(Neighbourhood::Table),
        build(Neighbourhood::Tree),
        build(Neighbourhood::KdTree),
    );
    let box_radius = table.gather_radius_m() + table.params().radius_m;
    // Proxy positions: samples (where a resting proxy's centre is, the offset points
    // being a radius further out), and points round the A1 axis.
    let mut rng = SplitMix64::new(11);
    // Each with the base angle of its turn.
    let mut at: Vec<(Point3<f64>, f64)> = (0..2000)
        .map(|_| {
            let i = (rng.unit() * cloud.len() as f64) as usize;
            (cloud.position(i), cloud.angles()[i][0])
        })
        .collect();
    if round_axis {
        for k in 0..400 {
            let a = k as f64 * 0.37;
            let r = 0.001 + 0.03 * rng.unit();
            at.push((
                Point3::new(0.024 + r * a.cos(), r * a.sin(), 0.15 + 0.27 * rng.unit()),
                a.sin().atan2(a.cos()),
            ));
        }
    }
    let (mut nonempty, mut kd_more) = (0, 0);
    for (p, base) in &at {
        let Some(q) = table.configuration_of(p, *base) else {
            continue;
        };
        // Each gather's count is its list's length.
        let gathered = |r: &mut CloudRenderer<_>| {
            let n = r.gather_at(p, &q);
            let found: Vec<usize> = r.local_indices().collect();
            assert_eq!(n, found.len());
            found.into_iter().collect::<BTreeSet<usize>>()
        };
        let (sa, sb, sc) = (gathered(&mut table), gathered(&mut tree), gathered(&mut kd));
        // Brute force: the kd-tree's points (every point within the radius) whose
        // configuration is in the box.
        let brute: BTreeSet<usize> = {
            // The base joint's interval of the preimage box, from the box itself.
            let within = arm.preimage_box(&q, box_radius)[0];
            sc.iter()
                .copied()
                .filter(|&i| {
                    let base = cloud.angles()[i][0];
                    (within.lo.is_nan() || base >= within.lo)
                        && (within.hi.is_nan() || base <= within.hi)
                })
                .collect()
        };
        // The configuration is the one on the query's turn (the IK's, moved by whole turns).
        let ik = arm.inverse(p).unwrap().angles.actuated();
        let turns = (q[0] - ik[0]) / std::f64::consts::TAU;
        assert!((turns - turns.round()).abs() < 1e-9 && (q[1], q[2]) == (ik[1], ik[2]));
        assert_eq!(
            sa,
            brute,
            "{}, at {p}: the cubes and brute force differ",
            arm.name()
        );
        // The windows read whole (the tree) find the same places, up to their cells'
        // edges and the box's other joints.
        assert!(
            sb.is_empty() || !sa.is_empty(),
            "{}, at {p}: the windows found points, the cubes none",
            arm.name()
        );
        nonempty += usize::from(!sa.is_empty());
        kd_more += usize::from(sc.len() > sa.len());
    }
    // (Samples on an axis have no normal and no offset point: nothing is near them.)
    assert!(
        nonempty > at.len() / 2,
        "{}: {nonempty} gathers found points",
        arm.name()
    );
    eprintln!(
        "{}: {nonempty} of {} gathers found points; the kd-tree found more at {kd_more}",
        arm.name(),
        at.len()
    );
    if turns {
        assert!(
            kd_more > at.len() / 4,
            "{}: the kd-tree returned another turn's points at only {kd_more} places",
            arm.name()
        );
    }
}
