//! Kinematic chains read from the vendored URDFs (arms/urdf): forward kinematics against
//! the `k` crate (an independent URDF kinematics library) over sweeps of each joint box,
//! and every kind of bad URDF refused with an error that names the file and the element.

use std::path::PathBuf;

mod common;

use common::oracle::k_link;
use limen::arm::{Chain, JointMotion};
use limen::sampling::gap::SplitMix64;
use nalgebra::Point3;

fn urdf(name: &str) -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/arms/urdf")).join(name)
}

/// (file, root link, tip link, moving joints on the chain)
const ARMS: [(&str, &str, &str, usize); 5] = [
    ("ur5_robot.urdf", "base_link", "tool0", 6),
    ("ur5_robot.urdf", "world", "ee_link", 6),
    ("panda.urdf", "panda_link0", "panda_hand_tcp", 7),
    ("so101.urdf", "base_link", "gripper_frame_link", 5),
    ("youbot_arm.urdf", "arm_link_0", "arm_link_5", 5),
];

#[test]
fn forward_kinematics_agrees_with_k_on_every_vendored_urdf() {
    let mut rng = SplitMix64::new(11);
    for (file, root, tip, dof) in ARMS {
        let path = urdf(file);
        let chain = Chain::from_urdf_file(&path, root, tip).unwrap();
        assert_eq!(chain.dof(), dof, "{file}");
        let robot = urdf_rs::read_file(&path).unwrap();
        let k_chain = k::Chain::<f64>::from_urdf_file(&path).unwrap();
        let mut worst = (0.0f64, 0.0f64);
        for sample in 0..400 {
            let q: Vec<f64> = chain
                .moving()
                .map(|j| match j.motion {
                    JointMotion::Revolute {
                        lower_rad,
                        upper_rad,
                    } => {
                        // Corners of the box first, then random configurations.
                        match sample {
                            0 => lower_rad,
                            1 => upper_rad,
                            _ => rng.range(lower_rad, upper_rad),
                        }
                    }
                    _ => rng.range(-std::f64::consts::TAU, std::f64::consts::TAU),
                })
                .collect();
            for (j, value) in chain.moving().zip(&q) {
                k_chain
                    .find(&j.name)
                    .unwrap()
                    .set_joint_position_unchecked(*value);
            }
            k_chain.update_transforms();
            let oracle = k_link(&k_chain, &robot, root).inverse() * k_link(&k_chain, &robot, tip);
            let ours = chain.tip_in_root(&q);
            worst.0 = worst
                .0
                .max((ours.translation.vector - oracle.translation.vector).norm());
            worst.1 = worst.1.max(ours.rotation.angle_to(&oracle.rotation));
            // A point in the tip frame, too.
            let p = Point3::new(0.01, -0.02, 0.05);
            worst.0 = worst
                .0
                .max((chain.point_in_root(&q, &p) - oracle * p).norm());
        }
        assert!(worst.0 < 1e-9, "{file} {root}->{tip}: {} m from k", worst.0);
        assert!(
            worst.1 < 1e-9,
            "{file} {root}->{tip}: {} rad from k",
            worst.1
        );
    }
}

#[test]
fn the_oracle_would_catch_a_wrong_origin() {
    let path = urdf("ur5_robot.urdf");
    let text = std::fs::read_to_string(&path).unwrap();
    // The elbow's origin moved by 0.1 mm.
    let wrong = text.replacen("0.0 -0.1197 0.425", "0.0 -0.1197 0.4251", 1);
    assert_ne!(wrong, text, "the test edits a real origin");
    let good = Chain::from_urdf_str(&text, "ur5", "base_link", "tool0").unwrap();
    let bad = Chain::from_urdf_str(&wrong, "ur5", "base_link", "tool0").unwrap();
    let q = [0.3, -1.0, 1.2, 0.4, 0.5, 0.6];
    let d =
        (good.tip_in_root(&q).translation.vector - bad.tip_in_root(&q).translation.vector).norm();
    assert!((d - 1e-4).abs() < 1e-9, "{d}");
}

#[test]
fn limits_and_velocities_come_from_the_urdf() {
    let chain = Chain::from_urdf_file(&urdf("ur5_robot.urdf"), "base_link", "tool0").unwrap();
    let pan = &chain.joints[0];
    assert_eq!(pan.name, "shoulder_pan_joint");
    // The UR5's joints turn two full turns: more than 360 degrees of range.
    match pan.motion {
        JointMotion::Revolute {
            lower_rad,
            upper_rad,
        } => assert!(upper_rad - lower_rad > std::f64::consts::TAU),
        other => panic!("{other:?}"),
    }
    assert!(pan.max_velocity_rad_s.is_some());
    let youbot =
        Chain::from_urdf_file(&urdf("youbot_arm.urdf"), "arm_link_0", "arm_link_5").unwrap();
    for j in youbot.moving() {
        assert_eq!(j.max_velocity_rad_s, Some(std::f64::consts::FRAC_PI_2));
    }
}

/// Every kind of bad input gets an error naming the file, the element and what to do.
#[test]
fn bad_urdfs_are_refused_with_the_element_named() {
    let text = std::fs::read_to_string(urdf("youbot_arm.urdf")).unwrap();
    let cases: Vec<(String, &str, &str, &[&str])> = vec![
        (text.clone(), "arm_link_0", "gripper", &["<link name=\"gripper\">", "arm_link_5"]),
        (text.clone(), "no_such_root", "arm_link_5", &["no_such_root", "not in the URDF"]),
        // A tip that is not below the root.
        (text.clone(), "arm_link_3", "arm_link_1", &["not below the root link"]),
        (
            text.replacen("lower=\"0\" upper=\"2.7052603405912108\"", "lower=\"2.8\" upper=\"2.7052603405912108\"", 1),
            "arm_link_0",
            "arm_link_5",
            &["<joint name=\"arm_joint_2\">", "swap"],
        ),
        (
            text.replacen("xyz=\"0 0 0.155\"", "xyz=\"0 NaN 0.155\"", 1),
            "arm_link_0",
            "arm_link_5",
            &["<joint name=\"arm_joint_3\">", "non-finite"],
        ),
        (
            text.replacen("<axis xyz=\"0 1 0\"/>", "<axis xyz=\"0 0 0\"/>", 1),
            "arm_link_0",
            "arm_link_5",
            &["<joint name=\"arm_joint_2\">", "not a direction"],
        ),
        (
            text.replacen("type=\"revolute\"", "type=\"prismatic\"", 1),
            "arm_link_0",
            "arm_link_5",
            &["<joint name=\"arm_joint_1\">", "Prismatic"],
        ),
        // A second parent for arm_link_3: a closed loop.
        (
            text.replacen(
                "</robot>",
                "<joint name=\"loop\" type=\"fixed\"><parent link=\"arm_link_0\"/><child link=\"arm_link_3\"/></joint></robot>",
                1,
            ),
            "arm_link_0",
            "arm_link_5",
            &["closed loop", "arm_link_3"],
        ),
        ("<robot name=\"x\"><link name=".to_string(), "a", "b", &["<robot>", "is not a URDF"]),
    ];
    for (text, root, tip, expected) in cases {
        let err = Chain::from_urdf_str(&text, "arm.urdf", root, tip)
            .expect_err("a bad URDF was accepted")
            .to_string();
        assert!(err.starts_with("arm.urdf: "), "{err}");
        for e in expected {
            assert!(err.contains(e), "{err:?} should say {e:?}");
        }
    }
    // A missing file names the file.
    let err = Chain::from_urdf_file(&urdf("missing.urdf"), "a", "b")
        .unwrap_err()
        .to_string();
    assert!(err.contains("missing.urdf"), "{err}");
}

/// The vendored youBot URDF and the built-in model are the same arm: the A4 origin from
/// the chain (driver angles) equals `LevelledArm::forward` (paper angles) over the box.
#[test]
fn the_youbot_urdf_is_the_built_in_youbot() {
    use limen::arm::{ArmModel, LevelledArm};
    let arm = LevelledArm::youbot();
    let chain =
        Chain::from_urdf_file(&urdf("youbot_arm.urdf"), "arm_link_0", "arm_link_4").unwrap();
    let mut worst = 0.0f64;
    for a in (-170..=170).step_by(20) {
        for b in (-65..=90).step_by(15) {
            for c in (-150..=150).step_by(15) {
                let q = [a, b, c].map(|x| f64::from(x).to_radians());
                let driver = arm.to_driver(&arm.angles(&q));
                let at = chain.point_in_root(&driver.q_rad, &Point3::origin());
                worst = worst.max((at - arm.forward(&q)).norm());
            }
        }
    }
    assert!(worst < 1e-12, "{worst} m apart");
}
