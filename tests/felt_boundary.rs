//! The felt surface is the true boundary, on every shipped three-joint arm (the youBot's
//! file included) and with every renderer: the stylus pushed a few millimetres beyond a
//! face of the boundary, at base angles of both signs, and the proxy's rest measured
//! against the face as an independent
//! reading of the arm computes it (the arm file as plain TOML, the URDF by urdf-rs, forward
//! kinematics by `k`; `tests/common/arm_oracle.rs`), searched by brute force. Nothing here
//! uses limen's model to say where the boundary is.

mod common;

use std::sync::OnceLock;

use common::arm_oracle::Oracle;
use limen::arm::LoadedArm;
use limen::haptics::{ProxyParams, ProxyState, Renderer, RendererChoice};
use limen::sampling::{gap::SplitMix64, sample_boundary, JointLimitCloud};
use nalgebra::{Point3, Vector3};

/// The spacing of the clouds, metres: the 2 mm.
const SPACING_M: f64 = 0.002;
/// The UR10's spacing, metres: at 2 mm its cloud has 11 million samples, more than a test
/// should hold (issue 31 is the renderer's memory per sample).
const UR10_SPACING_M: f64 = 0.004;
/// How far beyond the face the stylus is pushed, metres.
const PUSH_M: f64 = 0.006;
/// How close the proxy rests to the face, metres.
const FELT_WITHIN_M: f64 = 0.25e-3;
/// Every point pushed into stays this far (radians) from the face's edges.
const MARGIN_RAD: f64 = 0.06;

struct Shipped {
    file: &'static str,
    /// The cloud's spacing, metres.
    spacing_m: f64,
    arm: limen::arm::UrdfArm,
    cloud: JointLimitCloud,
    oracle: Oracle,
}

fn shipped(file: &'static str) -> &'static Shipped {
    static ARMS: OnceLock<Vec<Shipped>> = OnceLock::new();
    let all = ARMS.get_or_init(|| {
        [
            ("ur5.toml", SPACING_M),
            ("so101.toml", SPACING_M),
            ("panda.toml", SPACING_M),
            ("jaco2.toml", SPACING_M),
            ("ur10.toml", UR10_SPACING_M),
            ("youbot.toml", SPACING_M),
        ]
        .iter()
        .map(|&(file, spacing_m)| {
            let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("arms")
                .join(file);
            let arm = LoadedArm::from_file(&path).unwrap().arm;
            let cloud = sample_boundary(&arm, spacing_m).unwrap();
            Shipped {
                file,
                spacing_m,
                arm,
                cloud,
                oracle: Oracle::new(file),
            }
        })
        .collect()
    });
    all.iter().find(|s| s.file == file).unwrap()
}

/// The distance from `x` to the reachable set (the IK's branch: in front of the base
/// axis, [`Oracle::in_front`]), metres, by the oracle alone: the least
/// distance Levenberg-Marquardt finds from many seeds (`seed` and random configurations
/// within the ranges), with every joint's range and the elbow's branch as stiff penalties.
fn distance_to_reachable(oracle: &Oracle, x: &Point3<f64>, seed: [f64; 3]) -> f64 {
    const STIFF_M_PER_RAD: f64 = 30.0;
    let residual = |q: &[f64; 3]| {
        let mut r = (oracle.position(q) - x)
            .iter()
            .copied()
            .collect::<Vec<f64>>();
        for (_, c, o, (lo, hi)) in &oracle.joints {
            let v = o + c[0] * q[0] + c[1] * q[1] + c[2] * q[2];
            r.push(STIFF_M_PER_RAD * ((lo - v).max(0.0) + (v - hi).max(0.0)));
        }
        let elbow = q[2] - oracle.branch.1;
        let wrong = if oracle.branch.0 { -elbow } else { elbow };
        r.push(STIFF_M_PER_RAD * wrong.max(0.0));
        r
    };
    let cost = |r: &[f64]| r.iter().map(|v| v * v).sum::<f64>();
    let mut rng = SplitMix64::new(7);
    let mut best = f64::INFINITY;
    for start in 0..48 {
        let mut q = if start == 0 {
            seed
        } else {
            [0, 1, 2].map(|j| {
                let (lo, hi) = oracle.range(j);
                lo + rng.unit() * (hi - lo)
            })
        };
        let mut r = residual(&q);
        let mut lambda = 1e-3;
        for _ in 0..200 {
            let h = 1e-7;
            let columns = [0, 1, 2].map(|j| {
                let mut qh = q;
                qh[j] += h;
                residual(&qh)
                    .iter()
                    .zip(&r)
                    .map(|(a, b)| (a - b) / h)
                    .collect::<Vec<_>>()
            });
            let jac = nalgebra::DMatrix::from_fn(r.len(), 3, |i, j| columns[j][i]);
            let rv = nalgebra::DVector::from_column_slice(&r);
            let jtj = jac.transpose() * &jac;
            let g = jac.transpose() * rv;
            let step = (jtj.clone()
                + nalgebra::DMatrix::identity(3, 3) * lambda * (1.0 + jtj.trace()))
            .lu()
            .solve(&(-g));
            let Some(step) = step else { break };
            let trial = [q[0] + step[0], q[1] + step[1], q[2] + step[2]];
            let rt = residual(&trial);
            if cost(&rt) < cost(&r) {
                (q, r) = (trial, rt);
                lambda = (lambda / 3.0).max(1e-9);
                if step.norm() < 1e-12 {
                    break;
                }
            } else {
                lambda *= 4.0;
                if lambda > 1e6 {
                    break;
                }
            }
        }
        if oracle.within(&q, 1e-4) && oracle.in_front(&q) {
            best = best.min((oracle.position(&q) - x).norm());
        }
    }
    best
}

/// A point of `face` (its joint combination `c . q + offset` at `bound`) away from its
/// edges: positioning values drawn in their ranges, the face's joint solved for.
fn point_on_face(
    oracle: &Oracle,
    (c, offset, bound): ([f64; 3], f64, f64),
    rng: &mut SplitMix64,
    base_sign: f64,
) -> Option<[f64; 3]> {
    let k = (0..3).max_by(|&a, &b| c[a].abs().total_cmp(&c[b].abs()))?;
    for _ in 0..20_000 {
        let mut q = [0.0; 3];
        for (j, v) in q.iter_mut().enumerate() {
            let (lo, hi) = oracle.range(j);
            *v = lo + rng.unit() * (hi - lo);
        }
        q[0] = base_sign * q[0].abs();
        let rest: f64 = (0..3).filter(|&j| j != k).map(|j| c[j] * q[j]).sum();
        q[k] = (bound - offset - rest) / c[k];
        if !q[k].is_finite() {
            continue;
        }
        // Away from every other face: each joint's value and the elbow's branch at least
        // the margin inside, the face's own joint on its bound.
        let inside = oracle.joints.iter().all(|(_, cj, o, (lo, hi))| {
            let v = o + cj[0] * q[0] + cj[1] * q[1] + cj[2] * q[2];
            if *cj == c && *o == offset {
                return true;
            }
            v >= lo + MARGIN_RAD && v <= hi - MARGIN_RAD
        });
        let elbow = q[2] - oracle.branch.1;
        let on_branch = if oracle.branch.0 { elbow } else { -elbow };
        let is_workspace = c == [0.0, 0.0, 1.0] && offset == 0.0 && bound == oracle.branch.1;
        if inside && (is_workspace || on_branch >= MARGIN_RAD) && q[0].abs() >= MARGIN_RAD {
            // Away from the base axis too (where the base angle is undefined), and in front
            // of it: limen's reachable set is the IK's branch (docs/BOUNDARY.md).
            let p = oracle.position(&q);
            if p.x.hypot(p.y) > axis_clearance_m(oracle, c, offset, bound) && oracle.in_front(&q) {
                return Some(q);
            }
        }
    }
    None
}

/// Whether the face is the elbow folded a half turn from straight (a singular face, like
/// the workspace: the elbow moves the point along it).
fn is_folded(oracle: &Oracle, c: [f64; 3], offset: f64, bound: f64) -> bool {
    c == [0.0, 0.0, 1.0]
        && offset == 0.0
        && ((bound - oracle.branch.1).abs() - std::f64::consts::PI).abs() < 1e-9
}

/// How far from the base axis a pushed point must be: 5 cm, where the base angle is well
/// defined; 15 mm on the folded elbow's face, which lies within 4 cm of it on the UR5.
fn axis_clearance_m(oracle: &Oracle, c: [f64; 3], offset: f64, bound: f64) -> f64 {
    if is_folded(oracle, c, offset, bound) {
        0.015
    } else {
        0.05
    }
}

/// The face's two tangent directions in joint space at `q` (c . dq = 0).
fn tangents(c: [f64; 3]) -> [[f64; 3]; 2] {
    let k = (0..3)
        .max_by(|&a, &b| c[a].abs().total_cmp(&c[b].abs()))
        .unwrap();
    let others: Vec<usize> = (0..3).filter(|&j| j != k).collect();
    [0, 1].map(|n| {
        let mut t = [0.0; 3];
        t[others[n]] = 1.0;
        t[k] = -c[others[n]] / c[k];
        t
    })
}

/// The nearest point to `x` of the face through `q` (moving along its tangents), by a
/// brute-force search on grids of shrinking step: its distance, metres.
fn distance_to_face(oracle: &Oracle, c: [f64; 3], q: [f64; 3], x: &Point3<f64>) -> f64 {
    let t = tangents(c);
    let at = |a: f64, b: f64| {
        let q = [0, 1, 2].map(|j| q[j] + a * t[0][j] + b * t[1][j]);
        oracle.position(&q)
    };
    let (mut a0, mut b0, mut best) = (0.0, 0.0, (at(0.0, 0.0) - x).norm());
    let mut step = 0.004;
    for _ in 0..5 {
        let (ca, cb) = (a0, b0);
        for i in -10..=10 {
            for j in -10..=10 {
                let (a, b) = (ca + f64::from(i) * step, cb + f64::from(j) * step);
                let d = (at(a, b) - x).norm();
                if d < best {
                    (a0, b0, best) = (a, b, d);
                }
            }
        }
        step /= 8.0;
    }
    best
}

/// Push the stylus `PUSH_M` beyond the face at `q` along its normal (outward: the way
/// the face's joint leaves its bound) and let it rest; every renderer's proxy must rest
/// on the face within `FELT_WITHIN_M`, in contact.
fn push_into(
    s: &Shipped,
    renderers: &mut [(RendererChoice, Box<dyn Renderer + Send + '_>)],
    face: &(String, [f64; 3], f64, f64),
    q: [f64; 3],
) -> Option<Vec<String>> {
    let (name, c, offset, bound) = face;
    let o = &s.oracle;
    let p = o.position(&q);
    let t = tangents(*c);
    let h = 1e-6;
    let along = |d: [f64; 3]| {
        let q2 = [0, 1, 2].map(|j| q[j] + h * d[j]);
        (o.position(&q2) - p) / h
    };
    let mut n: Vector3<f64> = along(t[0]).cross(&along(t[1])).normalize();
    // Outward: the side the face's joint combination crosses its bound to. For the
    // workspace face (the elbow straight), the side away from the bent arm; for the elbow
    // folded a half turn from straight, the side away from the less folded arm (both are
    // singular: the elbow moves the point along them).
    let upper = o
        .joints
        .iter()
        .any(|(_, cj, oj, (_, hi))| cj == c && oj == offset && hi == bound);
    let is_workspace = name == "workspace";
    let is_folded = is_folded(o, *c, *offset, *bound);
    let sign = if is_workspace || is_folded {
        let inward = if o.branch.0 { 0.2 } else { -0.2 };
        let bend = if is_folded { -inward } else { inward };
        let inner = o.position(&[q[0], q[1], q[2] + bend]);
        (p - inner).dot(&n).signum()
    } else {
        let norm2: f64 = c.iter().map(|v| v * v).sum();
        let out = [0, 1, 2].map(|j| c[j] / norm2 * if upper { 1.0 } else { -1.0 });
        along(out).dot(&n).signum()
    };
    n *= sign;
    let hip = p + n * PUSH_M;
    let start = p - n * 0.01;
    // Only where this face is the boundary: the stylus's start reachable, and no
    // reachable point nearer the pushed stylus than the push (else another part of the
    // arm's reach lies in front of the face, and the proxy rightly rests elsewhere).
    let nearest_m = distance_to_reachable(o, &hip, q);
    if distance_to_reachable(o, &start, q) > 1e-6 || nearest_m < PUSH_M - 0.2e-3 {
        return None;
    }
    let mut failures = Vec::new();
    for (choice, r) in renderers.iter_mut() {
        r.reset(&start);
        // Toward the face at 0.1 m/s, then rest there.
        let approach_ticks = ((hip - start).norm() / 0.1 * 1000.0).ceil();
        let ticks = 600 + approach_ticks as usize;
        let mut last = None;
        for i in 0..ticks {
            let f = (i as f64 / approach_ticks).min(1.0);
            let target = start + (hip - start) * f;
            last = Some(r.update(&target));
        }
        let contact = last.unwrap();
        let x = contact.proxy_in_robot;
        let felt = distance_to_face(o, *c, q, &x);
        let off_point = (x - p).norm();
        let from_stylus = (x - hip).norm();
        if contact.state == ProxyState::Free
            || felt > FELT_WITHIN_M
            || off_point > 1e-3
            || from_stylus > nearest_m + FELT_WITHIN_M
        {
            failures.push(format!(
                "{} {name} at q = {:.2?} deg with {}: {}, {:.3} mm from the face, {:.3} mm from the point pushed at, {:.3} mm from the stylus (the reachable set's nearest {:.3} mm); start {:.5?} stylus {:.5?} proxy {:.5?}",
                s.file,
                q.map(f64::to_degrees),
                choice.name(),
                contact.state.name(),
                felt * 1e3,
                off_point * 1e3,
                from_stylus * 1e3,
                nearest_m * 1e3,
                start.coords.as_slice(),
                hip.coords.as_slice(),
                x.coords.as_slice()
            ));
        }
    }
    Some(failures)
}

/// Push at every face of `file` that bounds the reachable set; `must_push` names the faces
/// that do (so that a change of the point selection cannot quietly skip one).
fn every_face_is_felt(file: &'static str, must_push: &[&str]) {
    let s = shipped(file);
    let params = ProxyParams::for_spacing(s.spacing_m);
    let mut renderers: Vec<_> = RendererChoice::ALL
        .iter()
        .map(|&choice| {
            (
                choice,
                choice.build(&s.arm, Some(&s.cloud), &params).unwrap(),
            )
        })
        .collect();
    let mut rng = SplitMix64::new(28);
    let mut failures = Vec::new();
    let mut pushed = 0;
    let mut faces_pushed = std::collections::BTreeSet::new();
    for face in s.oracle.faces() {
        let (_, c, offset, bound) = face.clone();
        for base_sign in [-1.0, 1.0] {
            for _ in 0..2 {
                let q = point_on_face(&s.oracle, (c, offset, bound), &mut rng, base_sign);
                if let Some(found) = q.and_then(|q| push_into(s, &mut renderers, &face, q)) {
                    pushed += 1;
                    faces_pushed.insert(face.0.clone());
                    failures.extend(found);
                }
            }
        }
    }
    assert!(pushed >= 8, "{file}: only {pushed} points to push at");
    for face in must_push {
        assert!(
            faces_pushed.contains(*face),
            "{file}: no point of {face} pushed at (pushed at {faces_pushed:?})"
        );
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// The UR5's shoulder pan turns +-360 degrees: each face lies in space twice. Both
/// signs of the pan are felt on every face (the cloud renderer once passed through the
/// workspace limit at every positive pan: the thinning kept one turn's points only). The
/// elbow's limit at 180 degrees is the folded arm, a sphere of 33 mm about the shoulder:
/// every renderer once let the proxy through it, since the inverse kinematics called the
/// points inside reachable.
#[test]
fn every_face_of_the_ur5_is_felt_at_both_signs_of_the_pan() {
    every_face_is_felt(
        "ur5.toml",
        &["workspace", "shoulder_lift_joint:max", "elbow_joint:max"],
    );
}

#[test]
fn every_face_of_the_so101_is_felt() {
    every_face_is_felt(
        "so101.toml",
        &[
            "elbow_flex:max",
            "shoulder_lift:max",
            "shoulder_lift:min",
            "shoulder_pan:max",
            "shoulder_pan:min",
            "workspace",
            "wrist_flex:min",
        ],
    );
}

#[test]
fn every_face_of_the_jaco2_is_felt() {
    every_face_is_felt(
        "jaco2.toml",
        &["j2s6s200_joint_2:max", "j2s6s200_joint_3:min", "workspace"],
    );
}

#[test]
fn every_face_of_the_ur10_is_felt_at_both_signs_of_the_pan() {
    every_face_is_felt(
        "ur10.toml",
        &["workspace", "shoulder_lift_joint:max", "elbow_joint:max"],
    );
}

/// The paper's own arm, from its arm file: every face by every renderer, as the other
/// arms' (the youBot's exactness is also checked against the analytic `LevelledArm`).
#[test]
fn every_face_of_the_youbot_is_felt() {
    every_face_is_felt(
        "youbot.toml",
        &[
            "arm_joint_1:max",
            "arm_joint_2:max",
            "arm_joint_3:max",
            "arm_joint_4:min",
            "workspace",
        ],
    );
}

#[test]
fn every_face_of_the_panda_is_felt() {
    every_face_is_felt(
        "panda.toml",
        &[
            "panda_joint1:max",
            "panda_joint1:min",
            "panda_joint2:max",
            "panda_joint4:min",
            "panda_joint6:max",
            "workspace",
        ],
    );
}

/// Where a joint's range is a whole turn or more (the UR5's +-360 degree pan) its two ends
/// lie in the same place, the two sides of one thin wall: no edge to push into along a
/// bisector. The accuracy measure (what `limen demo` prints) finds none there, and its
/// figures are finite and within what the device can push. (It once took the pan's two
/// ends for a convex edge and printed a force jump of 119 N across it, against the
/// device's 3.3 N, and a force angle of NaN degrees.)
#[test]
fn the_ur5_s_accuracy_measure_finds_only_real_edges() {
    use limen::haptics::accuracy::{edge_points, measure, AccuracyOptions};
    let s = shipped("ur5.toml");
    for e in edge_points(&s.arm, &s.cloud, 4, 0.010, 1) {
        let (na, nb) = e.normals_in_robot;
        assert!(
            na.dot(&nb) > -(10f64.to_radians().cos()),
            "{:?} at {} are the two sides of one wall",
            e.surfaces,
            e.point_in_robot
        );
    }
    let options = AccuracyOptions {
        probes: 60,
        paths: 10,
        ..AccuracyOptions::default()
    };
    let report = measure(&s.arm, &s.cloud, &options).unwrap();
    let (cloud_n, exact_n) = report.edge_jump_n;
    for (what, v) in [
        ("edge jump, cloud", cloud_n),
        ("edge jump, exact", exact_n),
        ("slide jump, cloud", report.slide_jump_n.0),
        ("force angle at edges", report.edge_force_angle_deg.max),
        ("force angle off edges", report.force_angle_deg.max),
    ] {
        assert!(v.is_finite(), "{what}: {v}");
    }
    assert!(
        cloud_n < 1.0 && exact_n < 1.0,
        "a force jump of {cloud_n} / {exact_n} N across an edge"
    );
}

/// What `limen demo` prints of its accuracy is finite and within what the device can push
/// on every shipped three-joint arm (NaN and forces above the maximum are bugs, not
/// output).
#[test]
fn the_accuracy_summary_is_finite_and_within_the_device_on_every_arm() {
    use limen::haptics::accuracy::{measure, AccuracyOptions};
    let max_n = limen::haptics::DevicePreset::OMNI.max_force_n;
    let options = AccuracyOptions {
        probes: 40,
        paths: 6,
        ..AccuracyOptions::default()
    };
    for file in ["so101.toml", "panda.toml", "jaco2.toml", "ur10.toml"] {
        let s = shipped(file);
        let report = measure(&s.arm, &s.cloud, &options).unwrap();
        assert!(report.felt_surface_m.count > 0, "{file}: no probes");
        for (what, v) in [
            ("felt surface", report.felt_surface_m.max),
            ("force angle off edges", report.force_angle_deg.max),
            ("force angle at edges", report.edge_force_angle_deg.max),
        ] {
            assert!(v.is_finite(), "{file}: {what} {v}");
        }
        for (what, v) in [
            ("edge jump, cloud", report.edge_jump_n.0),
            ("edge jump, exact", report.edge_jump_n.1),
            ("slide jump, cloud", report.slide_jump_n.0),
            ("slide jump, exact", report.slide_jump_n.1),
        ] {
            assert!(v.is_finite() && v <= max_n, "{file}: {what} {v} N");
        }
    }
}

/// A base range of exactly a turn (+-180 degrees) or of two (the UR5's +-360) has its two
/// limits meet on one half-plane: every point there is reachable, but not by going on
/// round. A stylus that circles the base past the seam meets a wall there, with every
/// renderer (the cloud renderer once let the proxy follow at 0.02 N while the command
/// stuck at the limit).
#[test]
fn the_seam_of_a_whole_turn_base_range_is_felt() {
    use std::f64::consts::PI;
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("arms");
    let text = std::fs::read_to_string(dir.join("ur5.toml")).unwrap();
    let urdf = std::fs::read_to_string(dir.join("urdf/ur5_robot.urdf")).unwrap();
    let narrowed =
        format!("{text}\n[joints.shoulder_pan_joint]\nmin_deg = -180.0\nmax_deg = 180.0\n");
    let half_turn = LoadedArm::from_str_with_urdf(&narrowed, "ur5 +-180", &urdf)
        .unwrap()
        .arm;
    let oracle = Oracle::new("ur5.toml");
    let half_cloud = sample_boundary(&half_turn, SPACING_M).unwrap();
    let s = shipped("ur5.toml");
    let params = ProxyParams::for_spacing(SPACING_M);
    let mut failures = Vec::new();
    for (label, arm, cloud, seam) in [
        ("pan +-180", &half_turn, &half_cloud, PI),
        ("pan +-360", &s.arm, &s.cloud, 2.0 * PI),
    ] {
        for choice in RendererChoice::ALL {
            let mut r = choice.build(arm, Some(cloud), &params).unwrap();
            let at = |pan: f64| oracle.position(&[pan, -60f64.to_radians(), 90f64.to_radians()]);
            // Round the base from home's side to 30 degrees past the seam, 0.4 m/s at most.
            let (from, to) = (if seam > PI { 0.0 } else { 2.0 }, seam + 0.5);
            let steps = ((to - from) * 0.5 / 0.4 * 1000.0) as usize;
            r.reset(&at(from));
            let mut last = None;
            for i in 0..steps + 600 {
                let f = (i as f64 / steps as f64).min(1.0);
                last = Some(r.update(&at(from + (to - from) * f)));
            }
            let c = last.unwrap();
            // The seam is planar: the lift and the elbow move the point in one plane.
            let (lift, elbow) = (-60f64.to_radians(), 90f64.to_radians());
            let p0 = oracle.position(&[seam, lift, elbow]);
            let n = (oracle.position(&[seam, lift + 0.1, elbow]) - p0)
                .cross(&(oracle.position(&[seam, lift, elbow + 0.1]) - p0))
                .normalize();
            let felt = n.dot(&(c.proxy_in_robot - p0)).abs();
            // The force pushes back round the way the stylus came.
            let back = (oracle.position(&[seam - 1e-3, lift, elbow]) - p0).normalize();
            let off_normal = c.normal_in_robot.dot(&back).clamp(-1.0, 1.0).acos();
            if c.state == ProxyState::Free || felt > FELT_WITHIN_M || off_normal > 3f64.to_radians()
            {
                failures.push(format!(
                    "{label} with {}: {} {:.3} mm from the seam, force {:.2} deg off its normal, proxy {:.4?}",
                    choice.name(),
                    c.state.name(),
                    felt * 1e3,
                    off_normal.to_degrees(),
                    c.proxy_in_robot.coords.as_slice()
                ));
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
