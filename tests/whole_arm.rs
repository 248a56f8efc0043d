//! Arms positioned by all of their joints (`arms/panda-7dof.toml`, `arms/ur5-6dof.toml`):
//! the kinematics against the `k` crate and finite differences, the joint-space proxy's
//! transparency against `k`'s own inverse kinematics, and its invariants under any input.

mod common;

use std::path::Path;
use std::sync::OnceLock;

use common::oracle::k_pose;
use limen::arm::{ArmFile, ChainConfiguration, Orientation, WholeArm, MAX_CHAIN_JOINTS};
use limen::haptics::{
    DeviceMapping, DevicePreset, JointSpaceParams, JointSpaceProxy, ProxyState, TickConfig,
    WholeArmTeleoperator,
};
use nalgebra::{Isometry3, Point3, Vector3};
use proptest::prelude::*;

const FILES: [&str; 2] = ["panda-7dof.toml", "ur5-6dof.toml"];

fn arms_dir() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("arms")
}

struct Loaded {
    file: &'static str,
    arm: WholeArm,
    mapping: DeviceMapping,
}

fn arms() -> &'static [Loaded] {
    static ARMS: OnceLock<Vec<Loaded>> = OnceLock::new();
    ARMS.get_or_init(|| {
        FILES
            .iter()
            .map(
                |file| match ArmFile::from_file(&arms_dir().join(file)).unwrap() {
                    ArmFile::Whole(w) => Loaded {
                        file,
                        mapping: DeviceMapping::from_defaults(&w.device).unwrap(),
                        arm: w.arm,
                    },
                    ArmFile::Positioned(_) => panic!("{file} positions with all joints"),
                },
            )
            .collect()
    })
}

/// The tick of `a` with the Omni and the file's device mapping, and its configuration.
fn teleoperator(a: &'static Loaded) -> (TickConfig, WholeArmTeleoperator<'static>) {
    let mut config = TickConfig::for_device(DevicePreset::OMNI);
    config.mapping = a.mapping.clone();
    let t = WholeArmTeleoperator::new(&a.arm, JointSpaceParams::default(), config.clone()).unwrap();
    (config, t)
}

/// Uniform numbers in [0, 1) from `seed` (a 64-bit linear congruential generator), the
/// same sequence on every run.
fn uniform(mut seed: u64) -> impl FnMut() -> f64 {
    move || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (seed >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// The file as plain TOML: the URDF, the root and tip links, the commanded point.
fn oracle_of(file: &str) -> (urdf_rs::Robot, k::Chain<f64>, String, String, Point3<f64>) {
    let text = std::fs::read_to_string(arms_dir().join(file)).unwrap();
    let v: toml::Value = toml::from_str(&text).unwrap();
    let s = |k: &str| v[k].as_str().unwrap().to_string();
    let urdf = arms_dir().join(s("urdf"));
    let point = v.get("point_m").map_or([0.0; 3], |p| {
        let a = p.as_array().unwrap();
        [0, 1, 2].map(|i| a[i].as_float().unwrap())
    });
    (
        urdf_rs::read_file(&urdf).unwrap(),
        k::Chain::<f64>::from_urdf_file(&urdf).unwrap(),
        s("root"),
        s("tip"),
        Point3::from(point),
    )
}

/// A configuration within the limits, from `u` in [0, 1]^n.
fn within(arm: &WholeArm, u: &[f64]) -> ChainConfiguration {
    let mut q = *arm.home();
    for (k, j) in arm.joints().iter().enumerate() {
        if !j.held {
            let (lo, hi) = (j.lower_rad.max(-4.0), j.upper_rad.min(4.0));
            q[k] = lo + u[k % u.len()] * (hi - lo);
        }
    }
    q
}

#[test]
fn tool_pose_matches_k_on_every_whole_arm() {
    for a in arms() {
        let (robot, k_chain, root, tip, point) = oracle_of(a.file);
        let mut worst: (f64, f64) = (0.0, 0.0);
        for s in 0..200 {
            let u: Vec<f64> = (0..MAX_CHAIN_JOINTS)
                .map(|k| ((s * 7 + k * 13) % 31) as f64 / 30.0)
                .collect();
            let q = within(&a.arm, &u);
            let named: Vec<(&str, f64)> = a
                .arm
                .joints()
                .iter()
                .zip(q)
                .map(|(j, v)| (j.name.as_str(), v))
                .collect();
            let tip_in_root = k_pose(&k_chain, &robot, &named, &root, &tip);
            let ours = a.arm.tool_in_root(&q);
            worst.0 = worst
                .0
                .max(((tip_in_root * point) - Point3::from(ours.translation.vector)).norm());
            worst.1 = worst.1.max(tip_in_root.rotation.angle_to(&ours.rotation));
        }
        assert!(worst.0 < 1e-9 && worst.1 < 1e-9, "{}: {worst:?}", a.file);
    }
}

#[test]
fn jacobian_matches_finite_differences() {
    for a in arms() {
        for s in 0..50 {
            let u: Vec<f64> = (0..MAX_CHAIN_JOINTS)
                .map(|k| ((s * 11 + k * 5) % 17) as f64 / 16.0)
                .collect();
            let q = within(&a.arm, &u);
            let mut jacobian = [[0.0; 6]; MAX_CHAIN_JOINTS];
            let pose = a.arm.jacobian(&q, &mut jacobian);
            assert!(
                (pose.translation.vector - a.arm.tool_in_root(&q).translation.vector).norm()
                    < 1e-12
            );
            let h = 1e-6;
            for k in 0..a.arm.dof() {
                let (mut up, mut down) = (q, q);
                up[k] += h;
                down[k] -= h;
                let (pu, pd): (Isometry3<f64>, Isometry3<f64>) =
                    (a.arm.tool_in_root(&up), a.arm.tool_in_root(&down));
                let v = (pu.translation.vector - pd.translation.vector) / (2.0 * h);
                let w = (pu.rotation * pd.rotation.inverse()).scaled_axis() / (2.0 * h);
                let c = jacobian[k];
                let dv = (v - Vector3::new(c[0], c[1], c[2])).norm();
                let dw = (w - Vector3::new(c[3], c[4], c[5])).norm();
                assert!(dv < 1e-6 && dw < 1e-6, "{} joint {k}: {dv} {dw}", a.file);
            }
        }
    }
}

/// `k`'s own inverse kinematics for the tool at `target` with the held orientation,
/// from `start`: the configuration, if it converges within the limits.
fn k_reaches(
    k_chain: &k::Chain<f64>,
    arm: &WholeArm,
    start: &ChainConfiguration,
    target: &Isometry3<f64>,
) -> Option<ChainConfiguration> {
    use k::InverseKinematicsSolver;
    let names: Vec<&str> = arm.joints().iter().map(|j| j.name.as_str()).collect();
    let tip = arm.chain().tip_link.clone();
    let end = k_chain
        .iter()
        .find(|n| n.link().as_ref().is_some_and(|l| l.name == tip))
        .or_else(|| {
            // The tip may be behind fixed joints: the last node of the serial chain.
            k_chain
                .iter()
                .find(|n| n.joint().name == names[names.len() - 1])
        })?;
    let serial = k::SerialChain::from_end(end);
    let mut positions = vec![0.0; serial.dof()];
    for (p, (j, v)) in positions.iter_mut().zip(arm.joints().iter().zip(start)) {
        let _ = j;
        *p = *v;
    }
    serial.set_joint_positions_clamped(&positions);
    let solver = k::JacobianIkSolver::new(1e-7, 1e-6, 0.5, 1000);
    let v = target.translation.vector;
    let r = target.rotation.quaternion().coords;
    let goal = k::Isometry3::from_parts(
        k::Translation3::new(v[0], v[1], v[2]),
        k::UnitQuaternion::from_quaternion(k::nalgebra::Quaternion::new(r[3], r[0], r[1], r[2])),
    );
    solver.solve(&serial, &goal).ok()?;
    let mut q = [0.0; MAX_CHAIN_JOINTS];
    for (k, v) in serial.joint_positions().iter().enumerate() {
        q[k] = *v;
    }
    arm.within_limits(&q).then_some(q)
}

/// Where a configuration within the limits reaches the stylus, the operator feels nothing:
/// along paths that `k`'s inverse kinematics reaches with the held orientation, the proxy
/// stays within 0.1 mm of the stylus and the force below 0.02 N.
#[test]
fn transparent_where_the_arm_can_follow() {
    for a in arms() {
        let (_, k_chain, ..) = oracle_of(a.file);
        let (config, mut t) = teleoperator(a);
        let home_tool = a.arm.tool_in_root(a.arm.home());
        let centre = Point3::from(home_tool.translation.vector);
        let (mut worst_gap, mut worst_force, mut checked) = (0.0f64, 0.0f64, 0);
        let mut last_k = *a.arm.home();
        // Circles of 10 cm at 0.1 m/s, tilted, round the home point; then, for the Panda,
        // 50 cm straight back over its base axis at 0.1 m/s (where a proxy whose steps
        // only halve stalls).
        let behind = if a.file.starts_with("panda") { 5000 } else { 0 };
        let ticks = 8000 + behind;
        let circle = |s: f64| {
            centre + Vector3::new(0.1 * s.sin(), 0.1 * (1.0 - s.cos()), 0.04 * (0.5 * s).sin())
        };
        for i in 0..ticks {
            let s = i as f64 * 0.001;
            let target = if i < 8000 {
                circle(s)
            } else {
                let from = circle(8.0);
                let back = (s - 8.0) / 5.0;
                let smooth = back * back * (3.0 - 2.0 * back);
                from - Vector3::new(0.5 * smooth, 0.0, 0.0)
            };
            let hip_in_device = config.mapping.device_from_robot(&target);
            let out = t.tick(&hip_in_device);
            if i % 50 == 0 {
                let goal = Isometry3::from_parts(target.coords.into(), home_tool.rotation);
                let Some(q) = k_reaches(&k_chain, &a.arm, &last_k, &goal) else {
                    panic!(
                        "{}: k does not reach {target} (the test path must be reachable)",
                        a.file
                    )
                };
                last_k = q;
                // After the start (the proxy walks from home to the stylus, and the gate
                // opens), the proxy is on the stylus.
                if i >= 1000 {
                    worst_gap = worst_gap.max((out.proxy_in_robot - target).norm());
                    worst_force = worst_force.max(out.force_in_device_n.norm());
                    assert_eq!(out.state, ProxyState::Free, "{} tick {i}", a.file);
                    checked += 1;
                }
            }
        }
        assert!(checked >= 30);
        assert!(
            worst_gap < 1e-4,
            "{}: proxy {worst_gap} m from a reachable stylus",
            a.file
        );
        assert!(
            worst_force < 0.02,
            "{}: {worst_force} N where the arm can follow",
            a.file
        );
    }
}

/// Pushing beyond the reach (outward, 10 cm past it) the proxy stops on the boundary and
/// holds: once at rest, the proxy's point does not creep while the push lasts, and it
/// stays behind the stylus; pulled back, it follows the stylus again.
#[test]
fn the_reach_is_a_solid_wall() {
    for a in arms() {
        let mut p = JointSpaceProxy::new(&a.arm, JointSpaceParams::default()).unwrap();
        let start = a.arm.point_in_root(a.arm.home());
        let out = Vector3::new(start.x, start.y, 0.0).normalize();
        let mut hip = start;
        let mut c = p.update(&hip);
        // Out at 0.1 m/s until the proxy is 10 cm behind.
        let mut guard = 0;
        while (hip - c.proxy_in_robot).norm() < 0.1 {
            hip += out * 1e-4;
            c = p.update(&hip);
            guard += 1;
            assert!(guard < 30_000, "{}: never reached the boundary", a.file);
        }
        // The proxy moves within the joints' acceleration limits: it comes to rest (within a
        // second), and then holds.
        for _ in 0..1000 {
            c = p.update(&hip);
        }
        assert!(
            c.velocity_rad_s.iter().all(|v| *v == 0.0),
            "{}: still moving",
            a.file
        );
        let wall = c.proxy_in_robot;
        for _ in 0..2000 {
            c = p.update(&hip);
        }
        let creep = (c.proxy_in_robot - wall).norm();
        assert!(creep < 1e-4, "{}: the wall gave {creep} m in 2 s", a.file);
        assert_eq!(c.state, ProxyState::Contact);
        assert!((c.proxy_in_robot - hip).dot(&out) < -0.08);
        // Back inside: the proxy follows again.
        let back = wall - out * 0.05;
        for i in 0..3000 {
            let h = wall + (back - wall) * (f64::from(i) / 1000.0).min(1.0);
            c = p.update(&h);
        }
        assert!(
            (c.proxy_in_robot - back).norm() < 1e-4,
            "{}: {}",
            a.file,
            (c.proxy_in_robot - back).norm()
        );
    }
}

/// A joint limit is felt: with the Panda's elbow (joint 4) kept bent beyond -100 degrees,
/// the distance from shoulder to wrist has a largest value, and pushing outward stops
/// with joint 4 at its limit, named as the active limit; every other joint stays within
/// its range. (Joint 1 narrowed alone is no limit: the redundant arm turns joints 3, 5
/// and 7 instead, as the centring asks.)
#[test]
fn a_joint_limit_is_felt_and_named() {
    let text = std::fs::read_to_string(arms_dir().join("panda-7dof.toml"))
        .unwrap()
        .replace(
            "[orientation]",
            "[joints.panda_joint4]\nmax_deg = -100.0\n\n[orientation]",
        );
    let urdf = std::fs::read_to_string(arms_dir().join("urdf/panda.urdf")).unwrap();
    let ArmFile::Whole(w) = ArmFile::from_str_with_urdf(&text, &urdf).unwrap() else {
        panic!()
    };
    let arm = w.arm;
    let mut p = JointSpaceProxy::new(&arm, JointSpaceParams::default()).unwrap();
    let start = arm.point_in_root(arm.home());
    let mut c = p.update(&start);
    for i in 0..6000 {
        let hip = start + Vector3::new(f64::from(i) * 1e-4, 0.0, 0.0);
        c = p.update(&hip);
    }
    let names = arm.surfaces().set_label(c.active);
    assert_eq!(names, "panda_joint4:max");
    // As docs/protocol.md numbers the bits: joint k's upper end is bit 2k + 1 (k = 3).
    assert_eq!(c.active.bits(), 1 << 7);
    assert!((c.q_rad[3] - (-100f64).to_radians()).abs() < 1e-9);
    assert_eq!(c.state, ProxyState::Contact);
    assert!(arm.within_limits(&c.q_rad));
}

/// The shipped whole arms and variants with the orientation free (the UR5, and the
/// SO-101 with its five joints to the gripper frame).
fn with_free_variants() -> Vec<(String, WholeArm)> {
    let mut out: Vec<(String, WholeArm)> = arms()
        .iter()
        .map(|a| (a.file.to_string(), a.arm.clone()))
        .collect();
    let ur5 = std::fs::read_to_string(arms_dir().join("ur5-6dof.toml"))
        .unwrap()
        .replace("mode = \"held\"\ntolerance_deg = 1.0", "mode = \"free\"");
    let so101 = "name = \"SO-101, all joints\"\nurdf = \"so101.urdf\"\nroot = \"base_link\"\ntip = \"gripper_frame_link\"\npositioning = \"all\"\n\n[orientation]\nmode = \"free\"\n";
    for (name, text, urdf) in [
        ("ur5 free", ur5.as_str(), "urdf/ur5_robot.urdf"),
        ("so101 free", so101, "urdf/so101.urdf"),
    ] {
        let urdf = std::fs::read_to_string(arms_dir().join(urdf)).unwrap();
        let ArmFile::Whole(w) = ArmFile::from_str_with_urdf(text, &urdf).unwrap() else {
            panic!("{name}")
        };
        out.push((name.to_string(), w.arm));
    }
    out
}

/// Held past the reach, nothing buzzes: with the stylus still 10 cm beyond the reach for
/// two seconds, no joint of the command nor of the proxy reverses from one tick to the
/// next (by more than 0.01 rad/s), and the proxy's point stays put; sliding out to it, the
/// proxy's point never reverses by more than 0.05 mm. (Before the steps had to bring the
/// tool nearer the task, the proxy stepped across the stretched arm's singularity and
/// back on every tick: joints at +-10 rad/s alternately.)
#[test]
fn no_chatter_at_the_reach() {
    for (name, arm) in with_free_variants() {
        let mut config = TickConfig::for_device(DevicePreset::OMNI);
        config.mapping = DeviceMapping {
            scale: 1.0,
            offset_in_robot_m: nalgebra::Vector3::zeros(),
            rotation: nalgebra::Matrix3::identity(),
        };
        let mut t = WholeArmTeleoperator::new(&arm, JointSpaceParams::default(), config).unwrap();
        let start = arm.point_in_root(arm.home());
        let out_dir = Vector3::new(start.x, start.y, 0.0).normalize();
        let mut hip = start;
        let mut log = Vec::new();
        let mut guard = 0;
        loop {
            let o = t.tick(&hip);
            log.push(o);
            if (hip - o.proxy_in_robot).norm() > 0.1 {
                break;
            }
            hip += out_dir * 5e-5;
            guard += 1;
            assert!(guard < 60_000, "{name}: never reached the boundary");
        }
        let slide = log.len();
        for _ in 0..2000 {
            log.push(t.tick(&hip));
        }
        let reversals =
            |from: usize, v: &dyn Fn(&limen::haptics::WholeTickOutput, usize) -> f64| {
                let mut n = 0;
                for w in log[from..].windows(2) {
                    for k in 0..arm.dof() {
                        let (a, b) = (v(&w[0], k), v(&w[1], k));
                        if a * b < 0.0 && a.abs() > 0.01 && b.abs() > 0.01 {
                            n += 1;
                        }
                    }
                }
                n
            };
        let hold = slide + 200;
        assert_eq!(
            reversals(hold, &|o, k| o.command_velocity_rad_s[k]),
            0,
            "{name}: the command"
        );
        let proxy_v = |k: usize| -> Vec<f64> {
            log.windows(2)
                .map(|w| (w[1].proxy_q_rad[k] - w[0].proxy_q_rad[k]) / 1e-3)
                .collect()
        };
        for k in 0..arm.dof() {
            let v = proxy_v(k);
            let flips = v[hold..]
                .windows(2)
                .filter(|w| w[0] * w[1] < 0.0 && w[0].abs() > 0.01 && w[1].abs() > 0.01)
                .count();
            assert_eq!(flips, 0, "{name}: the proxy's joint {k}");
        }
        let moved = (log[log.len() - 1].proxy_in_robot - log[hold].proxy_in_robot).norm();
        assert!(moved < 1e-4, "{name}: the wall moved {moved} m while held");
        let mut worst: f64 = 0.0;
        for w in log.windows(3) {
            let (a, b) = (
                w[1].proxy_in_robot - w[0].proxy_in_robot,
                w[2].proxy_in_robot - w[1].proxy_in_robot,
            );
            if a.dot(&b) < 0.0 {
                worst = worst.max(a.norm().min(b.norm()));
            }
        }
        assert!(worst < 5e-5, "{name}: the proxy reversed by {worst} m");
    }
}

/// The commanded tool keeps the held orientation on every tick, measured by `k` on the
/// URDF from the command's joint values, through jumps of up to 40 cm and sweeps at 1.6
/// m/s, and the command is the proxy's configuration. (The command limiter once moved
/// each joint toward the proxy at its own rate, off the configurations that hold the
/// orientation: the Panda's commanded tool turned 31 degrees with a 1 degree tolerance.)
#[test]
fn the_commanded_tool_keeps_its_orientation() {
    for a in arms() {
        let Orientation::Held { tolerance_rad } = a.arm.orientation() else {
            panic!("{} holds its orientation", a.file)
        };
        let (robot, k_chain, root, tip, point) = oracle_of(a.file);
        let names: Vec<&str> = a.arm.joints().iter().map(|j| j.name.as_str()).collect();
        let tool = |q: &ChainConfiguration| {
            let named: Vec<(&str, f64)> = names.iter().copied().zip(q.iter().copied()).collect();
            k_pose(&k_chain, &robot, &named, &root, &tip)
        };
        let held = tool(a.arm.home()).rotation;
        let (config, mut t) = teleoperator(a);
        let home = tool(a.arm.home()) * point;
        let mut uniform_28 = uniform(28);
        let mut unit = || uniform_28() - 0.5;
        let mut path = Vec::new();
        for _ in 0..12 {
            let jump = Vector3::new(unit(), unit(), unit()) * 0.8;
            path.extend(std::iter::repeat_n(home + jump, 400));
        }
        for i in 0..4000 {
            let s = f64::from(i) * 1e-3 * std::f64::consts::TAU;
            path.push(home + Vector3::new(0.25 * s.sin(), 0.2 * (0.5 * s).sin(), 0.1 * s.cos()));
        }
        let (mut worst, mut worst_lag) = (0.0f64, 0.0f64);
        for (i, target) in path.iter().enumerate() {
            let out = t.tick(&config.mapping.device_from_robot(target));
            let angle = tool(&out.command_rad).rotation.angle_to(&held);
            worst = worst.max(angle);
            assert!(
                angle <= tolerance_rad + 1e-6,
                "{} tick {i}: the commanded tool {:.3} degrees off",
                a.file,
                angle.to_degrees()
            );
            assert!((angle - out.orientation_error_rad).abs() < 1e-6);
            for k in 0..a.arm.dof() {
                worst_lag = worst_lag.max((out.command_rad[k] - out.proxy_q_rad[k]).abs());
            }
        }
        assert!(
            worst > 0.5 * tolerance_rad,
            "{}: the path never tried the tolerance",
            a.file
        );
        assert!(
            worst_lag < 1e-9,
            "{}: the command {worst_lag} rad off the proxy",
            a.file
        );
    }
}

fn any_hip() -> impl Strategy<Value = [f64; 3]> {
    let coordinate = prop_oneof![
        8 => -0.3f64..0.3,
        1 => -10.0f64..10.0,
        1 => Just(f64::NAN),
        1 => Just(1.7e308),
        1 => Just(f64::NEG_INFINITY),
    ];
    [coordinate.clone(), coordinate.clone(), coordinate]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    /// Whatever the stylus does (and the watchdog's holds between): every joint of the
    /// command within its range, velocity and acceleration limits, the tool's orientation
    /// within its tolerance, the force finite and within the device's maximum.
    #[test]
    fn every_tick_keeps_the_invariants(
        which in 0usize..2,
        path in proptest::collection::vec(any_hip(), 1..60),
        repeat in 1usize..40,
    ) {
        let a = &arms()[which];
        let (config, mut t) = teleoperator(a);
        let tolerance = match a.arm.orientation() {
            Orientation::Held { tolerance_rad } => tolerance_rad,
            Orientation::Free => f64::INFINITY,
        };
        let (mut last, mut last_v) = (*a.arm.home(), [0.0; MAX_CHAIN_JOINTS]);
        let dt = config.period_s;
        for (i, hip) in path.iter().enumerate() {
            for r in 0..repeat {
                // Now and then the watchdog holds instead.
                let out = if (i + r) % 17 == 16 { t.hold() } else { t.tick(&Point3::from(*hip)) };
                prop_assert!(a.arm.within_limits(&out.command_rad));
                for (k, j) in a.arm.joints().iter().enumerate() {
                    let v = (out.command_rad[k] - last[k]) / dt;
                    prop_assert!(v.abs() <= j.rate.max_velocity_rad_s * (1.0 + 1e-9), "{} at {v} rad/s", j.name);
                    prop_assert!(
                        (v - last_v[k]).abs() <= j.rate.max_acceleration_rad_s2 * dt * (1.0 + 1e-9) + 1e-9,
                        "{} from {} to {v} rad/s in a tick", j.name, last_v[k]
                    );
                    prop_assert!((out.command_velocity_rad_s[k] - v).abs() < 1e-6);
                }
                last = out.command_rad;
                last_v = out.command_velocity_rad_s;
                prop_assert!(out.orientation_error_rad <= tolerance + 1e-6);
                let commanded = a.arm.tool_in_root(&out.command_rad).rotation;
                prop_assert!(commanded.angle_to(a.arm.tool_at_home()) <= tolerance + 1e-6);
                prop_assert!(out.force_in_device_n.iter().all(|f| f.is_finite()));
                prop_assert!(out.force_in_device_n.norm() <= config.device.max_force_n + 1e-9);
            }
        }
    }
}

#[test]
fn bad_whole_arm_files_are_refused_with_the_field() {
    let urdf = std::fs::read_to_string(arms_dir().join("urdf/panda.urdf")).unwrap();
    let good = std::fs::read_to_string(arms_dir().join("panda-7dof.toml")).unwrap();
    for (change, expect) in [
        (
            ("positioning = \"all\"", "positioning = \"most\""),
            "positioning",
        ),
        (("mode = \"held\"", "mode = \"fixed\""), "orientation.mode"),
        (
            ("tolerance_deg = 1.0", "tolerance_deg = 0.0"),
            "orientation.tolerance_deg",
        ),
        (("45.0]  #", "45.0, 0.0]  #"), "home_deg"),
        (("-135.0", "-190.0"), "home_deg"),
        (
            ("tolerance_deg = 1.0", "tolerance_deg = 1.0\nspeed = 2"),
            "speed",
        ),
        // Five values for seven joints: the count is the problem, named as such.
        (("[0.0, -45.0, 0.0, -135.0, 0.0, 90.0, 45.0]", "[0.0, -45.0, 0.0, -135.0, 0.0]"), "has 5 values"),
        (("[orientation]\nmode = \"held\"", "[unused]\nmode = \"held\""), "unused"),
        (("[orientation]\nmode = \"held\"        # the hand keeps its orientation at home (pointing down)\ntolerance_deg = 1.0\n", ""), "add an [orientation] table"),
        (("[orientation]", "[branch]\njoint = \"panda_joint4\"\nside = \"max\"\nbound_deg = -26.0\n\n[orientation]"), "is for an arm positioned by three joints"),
        (("[orientation]", "[joints.panda_joint2]\npaper = { label = \"A2\", sign = 1.0, zero_deg = 0.0 }\n\n[orientation]"), "joints.panda_joint2.paper"),
        (("[orientation]", "[joints.panda_joint7]\nmax_deg = 10.0\nhold_deg = 45.0\n\n[orientation]"), "joints.panda_joint7.hold_deg"),
        (("positioning = \"all\"", "positioning = [\"panda_joint1\", \"panda_joint2\", \"panda_joint4\"]"), "write positioning = \"all\""),
    ] {
        let text = good.replace(change.0, change.1);
        assert_ne!(text, good, "{change:?} changed nothing");
        let err = ArmFile::from_str_with_urdf(&text, &urdf)
            .unwrap_err()
            .to_string();
        assert!(err.contains(expect), "{change:?}: {err}");
    }
    // The three-joint loader says what to use instead.
    let err = limen::arm::LoadedArm::from_file(&arms_dir().join("panda-7dof.toml"))
        .unwrap_err()
        .to_string();
    assert!(err.contains("all"), "{err}");
}

/// No wall where the arm can go: wherever the stylus comes to rest at a point that `k`'s
/// inverse kinematics reaches with the held orientation within every limit (from the home
/// or from one of a dozen seeds), the proxy gets there, free, after a jump of a metre away
/// (the arm stretched, or pinned at its limits) and back; targets drawn about the home and
/// beside the joints' limits. The joints' speeds bound how soon: each rest lasts 3 s.
/// (The local step alone stopped short on 39 of 40 such rests on the Panda and 36 of 40
/// on the UR5, up to 0.78 m away, held by a joint at its limit, the arm stretched, or the
/// tool at the edge of its orientation's tolerance.)
#[test]
fn no_wall_where_the_arm_can_go() {
    for a in arms() {
        let (_, k_chain, ..) = oracle_of(a.file);
        let mut p = JointSpaceProxy::new(&a.arm, JointSpaceParams::default()).unwrap();
        let home_tool = a.arm.tool_in_root(a.arm.home());
        let centre = Point3::from(home_tool.translation.vector);
        let mut unit = uniform(7);
        let (mut about_home, mut beside_limits, mut slowest) = (0, 0, 0usize);
        while about_home + beside_limits < 48 {
            let beside = about_home >= 24;
            let mut seeds = vec![*a.arm.home()];
            for _ in 0..11 {
                let u: Vec<f64> = (0..MAX_CHAIN_JOINTS).map(|_| unit()).collect();
                seeds.push(within(&a.arm, &u));
            }
            let target = if beside {
                // A configuration with one joint 0.5 to 3 degrees inside a limit, moved
                // by k onto the held orientation: the target is its tool point.
                let mut q = seeds[1];
                let k = (unit() * a.arm.dof() as f64) as usize % a.arm.dof();
                let j = &a.arm.joints()[k];
                let inside = (0.5 + 2.5 * unit()).to_radians();
                q[k] = if unit() < 0.5 {
                    j.lower_rad + inside
                } else {
                    j.upper_rad - inside
                };
                if !j.lower_rad.is_finite() || !j.upper_rad.is_finite() {
                    continue;
                }
                let goal = Isometry3::from_parts(
                    a.arm.point_in_root(&q).coords.into(),
                    home_tool.rotation,
                );
                let Some(reached) = k_reaches(&k_chain, &a.arm, &q, &goal) else {
                    continue;
                };
                let near = (reached[k] - j.lower_rad)
                    .abs()
                    .min((reached[k] - j.upper_rad).abs());
                if near > 5f64.to_radians() {
                    continue;
                }
                a.arm.point_in_root(&reached)
            } else {
                centre + Vector3::new(unit() - 0.5, unit() - 0.5, unit() - 0.5) * 0.7
            };
            // Reached by k from the home, as the proxy comes from there: the same
            // connected set of configurations that hold the orientation, most likely.
            let goal = Isometry3::from_parts(target.coords.into(), home_tool.rotation);
            if k_reaches(&k_chain, &a.arm, a.arm.home(), &goal).is_none() {
                continue;
            }
            if beside {
                beside_limits += 1;
            } else {
                about_home += 1;
            }
            let away = Vector3::new(unit() - 0.5, unit() - 0.5, unit() - 0.5).normalize();
            for _ in 0..500 {
                p.update(&(target + away));
            }
            let mut reached_at = None;
            let mut out = p.update(&target);
            for i in 0..6000 {
                out = p.update(&target);
                if (out.proxy_in_robot - target).norm() > 1e-4 {
                    reached_at = None;
                } else if reached_at.is_none() {
                    reached_at = Some(i);
                }
            }
            let Some(at) = reached_at else {
                panic!(
                    "{}: the proxy stops {:.1} mm short of {target} (reachable; {}), at {}",
                    a.file,
                    (out.proxy_in_robot - target).norm() * 1e3,
                    if beside {
                        "beside a limit"
                    } else {
                        "about the home"
                    },
                    a.arm.surfaces().set_label(out.active)
                )
            };
            assert_eq!(out.state, ProxyState::Free, "{} at {target}", a.file);
            slowest = slowest.max(at);
        }
        println!("{}: the slowest got there in {slowest} ms", a.file);
    }
}

/// Where the search finds a way to the resting stylus, the felt wall gives way along its
/// own normal: from the moment the search may start, the force the operator feels keeps
/// its direction (within 2 degrees) and never grows (by 0.02 N), while the arm swings
/// over to where it reaches the stylus. (The force once followed the proxy's point on its
/// way, which swings round the stylus: it turned up to 155 degrees during a rest on the
/// Panda.)
#[test]
fn the_wall_gives_way_along_its_normal() {
    for a in arms() {
        let (_, k_chain, ..) = oracle_of(a.file);
        let (config, mut t) = teleoperator(a);
        let home_tool = a.arm.tool_in_root(a.arm.home());
        let centre = Point3::from(home_tool.translation.vector);
        let mut unit = uniform(7);
        let (mut rise, mut turn, mut gave_way, mut springs) = (0.0f64, 0.0f64, 0, 0);
        let mut rests = 0;
        while rests < 24 {
            let target = centre + Vector3::new(unit() - 0.5, unit() - 0.5, unit() - 0.5) * 0.7;
            let goal = Isometry3::from_parts(target.coords.into(), home_tool.rotation);
            if k_reaches(&k_chain, &a.arm, a.arm.home(), &goal).is_none() {
                continue;
            }
            rests += 1;
            let away = Vector3::new(unit() - 0.5, unit() - 0.5, unit() - 0.5).normalize();
            for _ in 0..500 {
                t.tick(&config.mapping.device_from_robot(&(target + away)));
            }
            let hip = config.mapping.device_from_robot(&target);
            // The search may start after 50 ticks of rest.
            let mut before = Vector3::zeros();
            for i in 0..6000 {
                let out = t.tick(&hip);
                let f = out.force_in_device_n;
                // At rest the force is the spring alone, and the depth beyond what the
                // stylus feels is in the robot frame: the device's stretch times the scale.
                if i > 0
                    && out.state == ProxyState::Contact
                    && f.norm() < 0.99 * config.device.max_force_n
                    && out.force_scale == 1.0
                {
                    springs += 1;
                    let spring =
                        config.stiffness_n_per_m * out.penetration_m / config.mapping.scale;
                    assert!(
                        (f.norm() - spring).abs() < 1e-6,
                        "{}: {} N against {spring} N",
                        a.file,
                        f.norm()
                    );
                }
                if i == 50 {
                    before = f;
                    gave_way += usize::from(f.norm() > 0.5);
                } else if i > 50 {
                    rise = rise.max(f.norm() - before.norm());
                    if f.norm() > 0.05 {
                        turn = turn.max(f.angle(&before).to_degrees());
                    }
                }
            }
            let end = t.tick(&hip);
            assert!(
                end.force_in_device_n.norm() < 0.02,
                "{}: {}",
                a.file,
                end.force_in_device_n
            );
        }
        assert!(
            gave_way >= 8,
            "{}: only {gave_way} rests met a wall",
            a.file
        );
        assert!(
            springs > 1000,
            "{}: {springs} ticks of the spring alone",
            a.file
        );
        assert!(
            turn <= 2.0,
            "{}: the force turned {turn:.1} degrees during a rest",
            a.file
        );
        assert!(
            rise <= 0.02,
            "{}: the force grew by {rise:.3} N during a rest",
            a.file
        );
    }
}
