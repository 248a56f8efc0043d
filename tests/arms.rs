//! Arms from their URDF: the built-in youBot equals the analytic LevelledArm, and the
//! closed form agrees with the chain and with numerical IK on every shipped arm.

use limen::arm::{ArmModel, LevelledArm, LoadedArm, Surface};
use limen::sampling::sample_boundary;
use nalgebra::Point3;

fn paper_to_urdf(theta: [f64; 3]) -> [f64; 3] {
    let d = f64::to_radians;
    [d(170.0) - theta[0], theta[1] + d(65.0), theta[2] - d(146.0)]
}

#[test]
fn the_built_in_youbot_is_the_levelled_arm() {
    let chain_arm = LoadedArm::youbot().arm;
    let levelled = LevelledArm::youbot();
    assert!(chain_arm.is_closed_form(), "{chain_arm:?}");
    assert_eq!(chain_arm.surfaces().len(), 9);
    for s in levelled.surfaces().surfaces() {
        assert_eq!(chain_arm.surfaces().label(s), levelled.surfaces().label(s));
    }
    let d = f64::to_radians;
    for theta in [
        [0.0, 0.0, 0.0],
        [d(30.0), d(20.0), d(60.0)],
        [d(-120.0), d(80.0), d(10.0)],
        [d(160.0), d(-50.0), d(140.0)],
    ] {
        let q = paper_to_urdf(theta);
        let a = chain_arm.forward(&q);
        let b = levelled.forward(&theta);
        assert!((a - b).norm() < 1e-12, "{theta:?}: {a} vs {b}");
        let ik = chain_arm.inverse(&b).unwrap();
        let back = ik.angles.actuated();
        assert!((chain_arm.forward(&back) - b).norm() < 1e-9);
        for k in 0..3 {
            assert!(
                (back[k] - q[k]).abs() < 1e-9,
                "{theta:?}: {back:?} vs {q:?}"
            );
        }
    }
}

#[test]
fn the_built_in_youbot_cloud_equals_the_levelled_arms() {
    let chain_arm = LoadedArm::youbot().arm;
    let levelled = LevelledArm::youbot();
    let w = 0.01;
    let a = sample_boundary(&chain_arm, w).unwrap();
    let b = sample_boundary(&levelled, w).unwrap();
    for s in Surface::YOUBOT {
        assert_eq!(a.count(s), b.count(s), "{}", levelled.surfaces().label(s));
    }
    assert_eq!(a.len(), b.len());
    // Same positions, matched per surface: every sample of one has a sample of the other
    // within 1e-9 m, both ways.
    for s in Surface::YOUBOT {
        let of = |c: &limen::sampling::JointLimitCloud| -> Vec<Point3<f64>> {
            (0..c.len())
                .filter(|&i| c.surfaces()[i] == s)
                .map(|i| c.position(i))
                .collect()
        };
        let (pa, pb) = (of(&a), of(&b));
        let farthest = |from: &[Point3<f64>], to: &[Point3<f64>]| {
            from.iter()
                .map(|p| {
                    to.iter()
                        .map(|q| (p - q).norm())
                        .fold(f64::INFINITY, f64::min)
                })
                .fold(0.0, f64::max)
        };
        let worst = farthest(&pa, &pb).max(farthest(&pb, &pa));
        assert!(worst < 1e-9, "{}: {worst}", levelled.surfaces().label(s));
    }
    let _ = Point3::<f64>::origin();
}

mod common;

use common::arm_oracle::Oracle;

const SHIPPED: [&str; 5] = [
    "ur5.toml",
    "so101.toml",
    "panda.toml",
    "ur10.toml",
    "jaco2.toml",
];

fn load(file: &str) -> limen::arm::UrdfArm {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("arms")
        .join(file);
    LoadedArm::from_file(&path).unwrap().arm
}

#[test]
fn forward_kinematics_of_every_shipped_arm_is_the_urdfs() {
    let mut rng = limen::sampling::gap::SplitMix64::new(5);
    for file in SHIPPED.iter().chain(&["youbot.toml"]) {
        let (arm, oracle) = (load(file), Oracle::new(file));
        assert!(arm.is_closed_form(), "{file}");
        let b = limen::arm::actuated_box(&arm);
        for _ in 0..300 {
            let q = [0, 1, 2].map(|k| rng.range(b[k].lo, b[k].hi));
            let (a, o) = (arm.forward(&q), oracle.position(&q));
            assert!((a - o).norm() < 1e-9, "{file} at {q:?}: {a} vs {o}");
            // Every column the files write is the joint's value.
            for ((name, value), column) in oracle.values(&q).iter().zip(arm.joint_columns()) {
                assert_eq!(column.name, format!("q_{name}"));
                assert!((column.value.eval(&q) - value).abs() < 1e-12);
            }
        }
    }
}

#[test]
fn closed_form_and_numerical_ik_agree_on_every_shipped_arm() {
    let mut rng = limen::sampling::gap::SplitMix64::new(9);
    for file in SHIPPED.iter().chain(&["youbot.toml"]) {
        let (closed, oracle) = (load(file), Oracle::new(file));
        let numerical = closed.with_numerical_ik();
        assert!(!numerical.is_closed_form());
        let b = limen::arm::actuated_box(&closed);
        let (mut tried, mut same) = (0, 0);
        while tried < 200 {
            let q = [0, 1, 2].map(|k| rng.range(b[k].lo, b[k].hi));
            if !oracle.within(&q, 0.0) || closed.branch_margin_m(&q) < 1e-3 {
                continue;
            }
            tried += 1;
            let p = oracle.position(&q);
            let c = closed.inverse(&p).unwrap().angles.actuated();
            // The closed form gives the configuration back.
            for k in 0..3 {
                let turn = (c[k] - q[k]) / std::f64::consts::TAU;
                assert!(
                    (turn - turn.round()).abs() * std::f64::consts::TAU < 1e-7,
                    "{file}: {q:?} -> {c:?}"
                );
            }
            let n = numerical.inverse(&p).unwrap().angles.actuated();
            assert!(n.iter().all(|x| x.is_finite()));
            // The chain's Jacobian (one pass, couplings included) is the closed form's.
            let (jc, jn) = (closed.jacobian(&q), numerical.jacobian(&q));
            for k in 0..3 {
                for i in 0..3 {
                    assert!(
                        (jc[k][i] - jn[k][i]).abs() < 1e-9,
                        "{file}: Jacobian at {q:?}"
                    );
                }
            }
            // Numerical IK reaches the point; on the same branch it is the same solution.
            let reached = (oracle.position(&n) - p).norm();
            if reached < 1e-9 && oracle.within(&n, 1e-9) {
                let d = (0..3)
                    .map(|k| ((n[k] - c[k]) / std::f64::consts::TAU).fract().abs())
                    .fold(0.0, f64::max);
                if !(1e-6..=1.0 - 1e-6).contains(&d) {
                    same += 1;
                }
            }
        }
        assert!(
            same >= tried * 3 / 4,
            "{file}: numerical IK agreed with the closed form {same} of {tried} times"
        );
        // Total: far, near and non-finite targets never give NaN.
        for p in [
            Point3::new(10.0, -3.0, 2.0),
            Point3::new(0.0, 0.0, 0.0),
            Point3::new(1e-9, 0.0, 0.3),
        ] {
            for arm in [&closed, &numerical] {
                let ik = arm.inverse(&p).unwrap();
                assert!(
                    ik.angles.theta_rad.iter().all(|x| x.is_finite()),
                    "{file} {p}"
                );
            }
        }
        assert!(closed.inverse(&Point3::new(f64::NAN, 0.0, 0.0)).is_err());
    }
}

/// Wherever the inverse kinematics says a position is reachable, its answer reaches it
/// within every range: `fk(ik(p)) = p`, judged by `k` on the URDF. The positions are
/// drawn about every face of every shipped arm, both sides of it and up to 15 mm off, so
/// that the ends of every range are covered (the UR5's elbow folded at 180 degrees once
/// answered reachable 9 mm from where its configuration put the point).
#[test]
fn the_ik_reaches_what_it_calls_reachable_about_every_face_of_every_shipped_arm() {
    let mut rng = limen::sampling::gap::SplitMix64::new(180);
    for file in SHIPPED.iter().chain(&["youbot.toml"]) {
        let (arm, oracle) = (load(file), Oracle::new(file));
        let mut unreachable = 0;
        for (name, c, offset, bound) in oracle.faces() {
            let k = (0..3)
                .max_by(|&a, &b| c[a].abs().total_cmp(&c[b].abs()))
                .unwrap();
            let (mut reachable, mut not) = (0, 0);
            for _ in 0..400 {
                let mut q = [0, 1, 2].map(|j| {
                    let (lo, hi) = oracle.range(j);
                    rng.range(lo, hi)
                });
                let rest: f64 = (0..3).filter(|&j| j != k).map(|j| c[j] * q[j]).sum();
                q[k] = (bound + rng.range(-0.05, 0.05) - offset - rest) / c[k];
                let off = nalgebra::Vector3::new(
                    rng.range(-1.0, 1.0),
                    rng.range(-1.0, 1.0),
                    rng.range(-1.0, 1.0),
                );
                let p = oracle.position(&q) + off * 0.015 * rng.unit();
                let ik = arm.inverse(&p).unwrap();
                if !ik.is_reachable() {
                    not += 1;
                    continue;
                }
                reachable += 1;
                let a = ik.angles.actuated();
                let miss = (oracle.position(&a) - p).norm();
                assert!(
                    miss < 1e-6 && oracle.within(&a, 1e-9),
                    "{file} about {name}: {p} called reachable at {:.4?} deg, which puts the \
                     point {:.3} mm away (within the ranges: {})",
                    a.map(f64::to_degrees),
                    miss * 1e3,
                    oracle.within(&a, 1e-9)
                );
            }
            assert!(
                reachable > 20,
                "{file} about {name}: only {reachable} reachable"
            );
            unreachable += not;
        }
        // Beyond a face is unreachable unless the arm gets there another way (a +-360
        // degree base, a turn on).
        assert!(unreachable > 400, "{file}: only {unreachable} unreachable");
    }
    // The point of the report: closer to the UR5's shoulder than its folded elbow reaches.
    let ik = load("ur5.toml")
        .inverse(&Point3::new(-0.01597, 0.01569, 0.10682))
        .unwrap();
    let names: Vec<_> = ik.violations.iter().map(|(s, _)| s).collect();
    assert!(!ik.is_reachable(), "{ik:?}");
    assert_eq!(names.len(), 1, "{ik:?}");
}

/// The numerical IK's answer depends on the target alone: the same target gives the same
/// configuration, bit for bit, whatever was asked before (it once continued from the
/// thread's last solution, keyed by the arm's address, so that a new arm at a freed
/// address inherited a stale start); a caller's own start (`inverse_near`) reaches the
/// same point.
#[test]
fn the_numerical_ik_depends_on_the_target_alone() {
    let mut rng = limen::sampling::gap::SplitMix64::new(33);
    for file in SHIPPED {
        let arm = load(file).with_numerical_ik();
        let oracle = Oracle::new(file);
        let b = limen::arm::actuated_box(&arm);
        for _ in 0..20 {
            let q = [0, 1, 2].map(|k| rng.range(b[k].lo, b[k].hi));
            let p = oracle.position(&q);
            let first = arm.inverse(&p).unwrap();
            for _ in 0..10 {
                let near = p + nalgebra::Vector3::new(
                    rng.range(-0.01, 0.01),
                    rng.range(-0.01, 0.01),
                    rng.range(-0.01, 0.01),
                );
                arm.inverse(&near).unwrap();
            }
            let again = arm.inverse(&p).unwrap();
            assert_eq!(first, again, "{file} at {p}");
            let from = arm.inverse_near(&p, &q).unwrap();
            if from.is_reachable() {
                let reached = oracle.position(&from.angles.actuated());
                assert!((reached - p).norm() < 1e-9, "{file}: {reached} for {p}");
            }
        }
    }
}

#[test]
fn the_sampling_contract_holds_on_every_shipped_arm() {
    let w = 0.006;
    let mut rng = limen::sampling::gap::SplitMix64::new(21);
    for file in SHIPPED {
        let (arm, oracle) = (load(file), Oracle::new(file));
        let cloud = sample_boundary(&arm, w).unwrap();
        let table = cloud.surface_table();
        // (a) Every sample is on the boundary: within every range, on its own face, where
        // the URDF puts it.
        for (i, s) in cloud.iter().enumerate().step_by(7) {
            let q = s.angles.actuated();
            assert!(
                oracle.within(&q, 1e-9),
                "{file}: sample {i} {q:?} outside the limits"
            );
            assert!(
                (oracle.position(&q) - s.position).norm() < 1e-9,
                "{file}: sample {i}"
            );
            let label = table.name(s.surface);
            let face = oracle.faces().into_iter().find(|f| f.0 == label).unwrap();
            let value = face.2 + face.1.iter().zip(&q).map(|(c, x)| c * x).sum::<f64>();
            assert!(
                (value - face.3).abs() < 1e-9,
                "{file}: sample {i} not on {label}"
            );
            // The file's columns reproduce the position from the URDF alone.
            let columns: Vec<f64> = (0..cloud.joint_columns().len())
                .map(|c| cloud.column_value(i, c))
                .collect();
            for ((name, v), c) in oracle.values(&q).iter().zip(&columns) {
                assert!((v - c).abs() < 1e-12, "{file}: column q_{name}");
            }
        }
        // (b) No holes: random feasible points of every face, and points on its edges
        // found by bisection, are within w of a sample of their surface.
        for (label, c, offset, bound) in oracle.faces() {
            let points: Vec<Point3<f64>> = cloud
                .iter()
                .filter(|s| table.name(s.surface) == label)
                .map(|s| s.position)
                .collect();
            let b = limen::arm::actuated_box(&arm);
            // The face: solve for the joint with the largest coefficient.
            let solved = (0..3)
                .max_by(|&x, &y| c[x].abs().total_cmp(&c[y].abs()))
                .unwrap();
            let on_face = |mut q: [f64; 3]| {
                let rest: f64 = (0..3).filter(|&k| k != solved).map(|k| c[k] * q[k]).sum();
                q[solved] = (bound - offset - rest) / c[solved];
                q
            };
            let ok = |q: &[f64; 3]| oracle.within(q, 1e-12) && arm.branch_margin_m(q) >= 0.0;
            let mut probes = Vec::new();
            let mut inside = Vec::new();
            for _ in 0..4000 {
                let q = on_face([0, 1, 2].map(|k| rng.range(b[k].lo, b[k].hi)));
                if ok(&q) {
                    inside.push(q);
                    probes.push(q);
                } else if let Some(a) = inside.last() {
                    // Bisect towards the infeasible point: an edge of the face.
                    let (mut f, mut n) = (*a, q);
                    for _ in 0..50 {
                        let m = on_face([0, 1, 2].map(|k| 0.5 * (f[k] + n[k])));
                        if ok(&m) {
                            f = m
                        } else {
                            n = m
                        }
                    }
                    probes.push(f);
                }
            }
            if probes.is_empty() {
                assert!(
                    points.is_empty(),
                    "{file}: {label} has samples but no feasible point"
                );
                assert!(
                    cloud
                        .unreachable()
                        .iter()
                        .any(|u| table.name(u.surface) == label),
                    "{file}: {label} neither sampled nor reported"
                );
                continue;
            }
            assert!(
                !points.is_empty(),
                "{file}: {label} is reachable but has no samples"
            );
            let mut worst: f64 = 0.0;
            for q in &probes {
                let p = oracle.position(q);
                let d = points
                    .iter()
                    .map(|s| (s - p).norm())
                    .fold(f64::INFINITY, f64::min);
                worst = worst.max(d);
            }
            assert!(
                worst <= w,
                "{file}: {label}: a boundary point is {worst} m from its nearest sample (w = {w})"
            );
        }
    }
}

mod tick {
    use super::{Oracle, SHIPPED};
    use limen::arm::ArmModel;
    use limen::haptics::{
        command_violation, CloudRenderer, DeviceMapping, DevicePreset, ExactParams, ExactRenderer,
        ProxyParams, Teleoperator, TickConfig, TickOutput,
    };
    use limen::sampling::{sample_boundary, JointLimitCloud};
    use nalgebra::Point3;
    use proptest::prelude::*;
    use std::sync::OnceLock;

    type Shipped = (limen::arm::UrdfArm, JointLimitCloud, DeviceMapping);

    /// Each shipped arm, its cloud at 6 mm and its device mapping.
    fn arms() -> &'static Vec<Shipped> {
        static ARMS: OnceLock<Vec<Shipped>> = OnceLock::new();
        ARMS.get_or_init(|| {
            SHIPPED
                .iter()
                .map(|f| {
                    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
                        .join("arms")
                        .join(f);
                    let loaded = limen::arm::LoadedArm::from_file(&path).unwrap();
                    let cloud = sample_boundary(&loaded.arm, 0.006).unwrap();
                    let mapping = DeviceMapping::from_defaults(&loaded.device).unwrap();
                    (loaded.arm, cloud, mapping)
                })
                .collect()
        })
    }

    use super::common::adversarial::hip;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(24))]

        /// Whatever arrives, on every shipped arm, with both renderers: the command is
        /// finite, within every limit of every joint of the chain (held ones included, by
        /// the URDF read independently), and the force finite and within the device's
        /// maximum.
        #[test]
        fn the_tick_is_safe_on_every_shipped_arm(
            which in 0usize..SHIPPED.len(),
            seq in prop::collection::vec(hip(), 1..150),
            exact in any::<bool>(),
        ) {
            let (arm, cloud, mapping) = &arms()[which];
            let oracle = Oracle::new(SHIPPED[which]);
            let mut config = TickConfig::for_device(DevicePreset::OMNI);
            config.mapping = mapping.clone();
            let max = config.device.max_force_n;
            let check = |t: &TickOutput| -> Result<(), TestCaseError> {
                let q = t.command.actuated();
                prop_assert!(q.iter().all(|a| a.is_finite()));
                prop_assert!(command_violation(arm, &t.command) <= 1e-9, "{}: {:?}", arm.name(), t.command);
                prop_assert!(oracle.within(&q, 1e-9), "{}: {q:?} outside the URDF's limits", arm.name());
                prop_assert!(t.command_joints_rad.iter().all(|a| a.is_finite()));
                prop_assert!(t.force_in_device_n.iter().all(|f| f.is_finite()));
                prop_assert!(t.force_in_device_n.norm() <= max + 1e-9);
                // Every limited joint's velocity is its own row's, within its limit; there
                // is none beyond them (the Jaco has three: the fourth entry once carried
                // the first joint's velocity).
                for (j, w) in t.command_velocity_rad_s.iter().enumerate() {
                    if j < arm.joint_count() {
                        let c = arm.joint_affine(j).coefficients;
                        prop_assert!(c.iter().any(|&x| x != 0.0) || *w == 0.0);
                        prop_assert!(w.abs() <= arm.rate_limit(j).max_velocity_rad_s * (1.0 + 1e-9));
                    } else {
                        prop_assert_eq!(*w, 0.0, "{}: joint {} of {}", arm.name(), j, arm.joint_count());
                    }
                }
                Ok(())
            };
            if exact {
                let mut teleop = Teleoperator::new(arm, ExactRenderer::new(arm, ExactParams::default()), config).unwrap();
                for h in &seq {
                    check(&teleop.tick(&Point3::new(h[0], h[1], h[2])))?;
                }
            } else {
                let renderer = CloudRenderer::new(arm, cloud, ProxyParams::for_spacing(0.006)).unwrap();
                let mut teleop = Teleoperator::new(arm, renderer, config).unwrap();
                for h in &seq {
                    check(&teleop.tick(&Point3::new(h[0], h[1], h[2])))?;
                }
            }
        }
    }
}

/// A URDF exported from CAD has axes parallel only to about 1e-5: the structure is still
/// found, and the inverse kinematics stays exact (Newton on the true chain).
#[test]
fn nearly_parallel_axes_keep_the_closed_form_exact() {
    let dir = common::scratch("cad-axes");
    std::fs::create_dir_all(dir.join("urdf")).unwrap();
    let arms = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("arms");
    let urdf = std::fs::read_to_string(arms.join("urdf/youbot_arm.urdf")).unwrap();
    // arm_joint_3's axis tilted by 2e-5 rad.
    let tilted = urdf.replacen(
        "<origin xyz=\"0 0 0.155\" rpy=\"0 2.54818070791172113 0\"/><axis xyz=\"0 1 0\"/>",
        "<origin xyz=\"0 0 0.155\" rpy=\"0 2.54818070791172113 0\"/><axis xyz=\"0.00002 1 0\"/>",
        1,
    );
    assert_ne!(tilted, urdf, "the test's edit did not apply");
    std::fs::write(dir.join("urdf/youbot_arm.urdf"), tilted).unwrap();
    std::fs::copy(arms.join("youbot.toml"), dir.join("youbot.toml")).unwrap();
    let arm = LoadedArm::from_file(&dir.join("youbot.toml")).unwrap().arm;
    assert!(arm.is_closed_form());
    let d = f64::to_radians;
    let mut worst: f64 = 0.0;
    for theta in [
        [30.0, 20.0, 60.0],
        [-100.0, 70.0, 20.0],
        [150.0, -40.0, 120.0],
    ] {
        let q = paper_to_urdf(theta.map(d));
        let p = arm.forward(&q);
        let back = arm.inverse(&p).unwrap().angles.actuated();
        worst = worst.max((arm.forward(&back) - p).norm());
        for k in 0..3 {
            assert!(
                (back[k] - q[k]).abs() < 1e-7,
                "{theta:?}: {back:?} vs {q:?}"
            );
        }
    }
    assert!(worst < 1e-12, "the polished IK misses by {worst} m");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Bad arm files are refused with the file, the field and what to do; nothing panics.
#[test]
fn bad_arm_files_name_the_file_the_field_and_what_to_do() {
    let dir = common::scratch("bad-arms");
    std::fs::create_dir_all(dir.join("urdf")).unwrap();
    let arms = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("arms");
    let so101 = std::fs::read_to_string(arms.join("so101.toml")).unwrap();
    let urdf = std::fs::read_to_string(arms.join("urdf/so101.urdf")).unwrap();
    std::fs::write(dir.join("urdf/so101.urdf"), &urdf).unwrap();
    let cases: Vec<(String, &[&str])> = vec![
        // A positioning joint that is not on the chain.
        (so101.replace("\"elbow_flex\"]", "\"elbow\"]"), &["positioning", "`elbow`", "shoulder_pan"]),
        // A tip that is no link of the URDF.
        (so101.replace("tip = \"wrist_link\"", "tip = \"hand\""), &["hand", "`tip`", "wrist_link"]),
        // A home outside a coupled joint's range, and one past the straight arm.
        (so101.replace("positioning = [", "home_deg = [0.0, 60.0, 60.0]\npositioning = ["), &["home_deg", "`wrist_flex` at -120.000 degrees", "-95.000 to 95.000"]),
        (so101.replace("positioning = [", "home_deg = [0.0, 0.0, -80.0]\npositioning = ["), &["home_deg", "`elbow_flex` at -80.000", "straight arm", "branch.side"]),
        // A tip that is not below the root.
        (so101.replace("root = \"base_link\"", "root = \"wrist_link\"").replace("tip = \"wrist_link\"", "tip = \"base_link\""), &["not below the root link"]),
        // Three parallel pitch joints: the point moves in a plane.
        (
            so101
                .replace("positioning = [\"shoulder_pan\", \"shoulder_lift\", \"elbow_flex\"]", "positioning = [\"shoulder_lift\", \"elbow_flex\", \"wrist_flex\"]\n[joints.shoulder_pan]\nhold_deg = 0.0")
                .replace("joint = \"wrist_flex\"\noffset_deg = 0.0\nterms = { shoulder_lift = -1.0, elbow_flex = -1.0 }", "joint = \"wrist_flex_unused\"\nterms = {}")
                .replace("[[couplings]]\njoint = \"wrist_flex_unused\"\nterms = {}", "")
                .replace("[branch]\njoint = \"elbow_flex\"", "[branch]\njoint = \"wrist_flex\""),
            &["positioning", "fewer than three dimensions"],
        ),
        // A range narrowed to nothing, and one widened.
        (format!("{so101}\n[joints.elbow_flex]\nmin_deg = 50.0\nmax_deg = 40.0\n"), &["joints.elbow_flex.max_deg", "empty"]),
        (format!("{so101}\n[joints.elbow_flex]\nmax_deg = 170.0\n"), &["joints.elbow_flex.max_deg", "may only narrow"]),
        // A branch bound that is not the straight arm.
        (so101.replace("bound_deg = -73.824758767", "bound_deg = -60.0"), &["branch.bound_deg", "-73.82"]),
        // A joint nobody said what to do with.
        (so101.replace("[[couplings]]\njoint = \"wrist_flex\"", "[[couplings_]]\njoint = \"wrist_flex\""), &["couplings_"]),
        (so101.replace("\n[[couplings]]\njoint = \"wrist_flex\"\noffset_deg = 0.0\nterms = { shoulder_lift = -1.0, elbow_flex = -1.0 }\n", "\n"), &["joints.wrist_flex", "hold_deg"]),
        // A held value outside the URDF's range.
        (format!("{}\n[joints.wrist_flex]\nhold_deg = 120.0\n", so101.replace("\n[[couplings]]\njoint = \"wrist_flex\"\noffset_deg = 0.0\nterms = { shoulder_lift = -1.0, elbow_flex = -1.0 }\n", "\n")), &["joints.wrist_flex.hold_deg", "outside"]),
        // A URDF that is not there.
        (so101.replace("urdf = \"urdf/so101.urdf\"", "urdf = \"urdf/missing.urdf\""), &["urdf", "missing.urdf", "relative to the arm file"]),
    ];
    for (k, (text, expected)) in cases.iter().enumerate() {
        let path = dir.join(format!("bad-{k}.toml"));
        std::fs::write(&path, text).unwrap();
        let err = LoadedArm::from_file(&path)
            .expect_err("a bad arm file was accepted")
            .to_string();
        assert!(
            err.contains(&format!("bad-{k}.toml")) || err.contains("so101.urdf"),
            "case {k}: {err}"
        );
        for e in *expected {
            assert!(err.contains(e), "case {k}: {err:?} should say {e:?}");
        }
    }
    // A closed loop in the URDF.
    let looped = urdf.replacen(
        "</robot>",
        "<joint name=\"loop\" type=\"fixed\"><parent link=\"base_link\"/><child link=\"lower_arm_link\"/></joint></robot>",
        1,
    );
    std::fs::write(dir.join("urdf/so101.urdf"), looped).unwrap();
    std::fs::write(dir.join("loop.toml"), &so101).unwrap();
    let err = LoadedArm::from_file(&dir.join("loop.toml"))
        .unwrap_err()
        .to_string();
    assert!(err.contains("closed loop"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `limen info`'s axes (what a coupling is reasoned about in): every moving joint's axis
/// in the root frame, at home and at random configurations of every shipped three-joint
/// arm file, against `k`'s: the joint's world frame turning its own URDF axis, in the
/// root link's frame.
#[test]
fn joint_axes_in_the_root_frame_are_k_s() {
    let mut rng = limen::sampling::gap::SplitMix64::new(11);
    for file in SHIPPED.iter().chain(&["youbot.toml"]) {
        let (arm, oracle) = (load(file), Oracle::new(file));
        let b = limen::arm::actuated_box(&arm);
        let names = arm.moving_joint_names().to_vec();
        for trial in 0..20 {
            let q = if trial == 0 {
                arm.home()
            } else {
                [0, 1, 2].map(|k| {
                    let (lo, hi) = (b[k].lo.max(-3.0), b[k].hi.min(3.0));
                    lo + rng.unit() * (hi - lo)
                })
            };
            let values = arm.chain_configuration(&q);
            let ours = arm.chain().axes_in_root(&values[..names.len()]);
            assert_eq!(ours.len(), names.len(), "{file}");
            for (name, v) in names.iter().zip(&values) {
                oracle
                    .k
                    .find(name)
                    .unwrap()
                    .set_joint_position_unchecked(*v);
            }
            oracle.k.update_transforms();
            let root = common::oracle::k_link(&oracle.k, &oracle.robot, &oracle.root);
            for (name, axis) in names.iter().zip(&ours) {
                let node = oracle.k.find(name).unwrap();
                let world = node.world_transform().unwrap();
                let k::JointType::Rotational { axis: a } = node.joint().joint_type else {
                    panic!("{file}: {name} is not rotational in k")
                };
                let turned = world.rotation * a.into_inner();
                let theirs = root.rotation.inverse()
                    * nalgebra::Vector3::new(turned[0], turned[1], turned[2]);
                assert!(
                    (axis - theirs).norm() < 1e-9,
                    "{file} {name} at {q:?}: {axis} against k's {theirs}"
                );
            }
        }
    }
}

/// Every tick says where the proxy and the command are over every moving joint of the
/// chain (held and coupled joints included), in URDF values that `k` puts where limen
/// does: the proxy's configuration at the proxy's point, the command's at the arm's point
/// at the command (the proxy's less the lag). On every shipped three-joint file, with the
/// stylus pushed a metre out past the workspace limit and back.
#[test]
fn a_tick_gives_every_joint_of_proxy_and_command_where_k_puts_them() {
    use limen::haptics::{DevicePreset, ExactParams, ExactRenderer, Teleoperator, TickConfig};
    for file in SHIPPED.iter().chain(&["youbot.toml"]) {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("arms")
            .join(file);
        let loaded = LoadedArm::from_file(&path).unwrap();
        let (arm, oracle) = (&loaded.arm, Oracle::new(file));
        let config = TickConfig::for_arm(DevicePreset::OMNI, &loaded.device).unwrap();
        let renderer = ExactRenderer::new(arm, ExactParams::default());
        let mut t = Teleoperator::new(arm, renderer, config.clone()).unwrap();
        let home = arm.forward(&arm.home());
        let at_k = |q: &[f64]| {
            let named: Vec<(&str, f64)> = oracle
                .joints
                .iter()
                .map(|(n, ..)| n.as_str())
                .zip(q.iter().copied())
                .collect();
            common::oracle::k_pose(&oracle.k, &oracle.robot, &named, &oracle.root, &oracle.tip)
                * oracle.point
        };
        let m = oracle.joints.len();
        let (mut contact, mut lagging) = (0, 0);
        for i in 0..4000 {
            let s = f64::from(i) / 2000.0;
            let out_m = if s <= 1.0 { s } else { 2.0 - s };
            let hip = home + nalgebra::Vector3::new(out_m, 0.3 * out_m, 0.0);
            let out = t.tick(&config.mapping.device_from_robot(&hip));
            let proxy = at_k(&out.proxy_q_rad[..m]);
            let command = at_k(&out.command_rad[..m]);
            assert!(
                (proxy - out.proxy_in_robot).norm() < 1e-6,
                "{file} tick {i}: the proxy's joints put it at {proxy}, not {}",
                out.proxy_in_robot
            );
            assert!(
                ((command - proxy).norm() - out.lag_m).abs() < 1e-9,
                "{file} tick {i}"
            );
            for ((_, value), q) in oracle
                .values(&out.command.actuated())
                .iter()
                .zip(&out.command_rad)
            {
                assert!((value - q).abs() < 1e-12, "{file} tick {i}");
            }
            assert!(out.command_rad[m..].iter().all(|q| *q == 0.0));
            // The command limiter held the command back exactly where it lags.
            assert!(out.speed_limited || out.lag_m == 0.0, "{file} tick {i}");
            assert!(!out.speed_limited || out.lag_m > 0.0, "{file} tick {i}");
            assert_eq!(out.orientation_error_rad, 0.0);
            contact += usize::from(!out.active.is_empty());
            lagging += usize::from(out.speed_limited);
        }
        assert!(
            contact > 500 && lagging > 10,
            "{file}: {contact} in contact, {lagging} lagging"
        );
    }
}
