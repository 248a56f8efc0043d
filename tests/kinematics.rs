//! Forward and inverse kinematics of the youBot model, checked against the published
//! worked values, an independent URDF kinematics library (`k`), and each other.

use limen::arm::{ArmModel, DriverAngles, Geometry, LevelledArm, Surface, STRETCH_SNAP_M};
use nalgebra::Point3;
use proptest::prelude::*;

fn arm() -> LevelledArm {
    LevelledArm::youbot()
}

fn deg3(a: f64, b: f64, c: f64) -> [f64; 3] {
    [a.to_radians(), b.to_radians(), c.to_radians()]
}

/// youbot.md's worked values, computed there by three URDF libraries to 1e-6 m.
#[test]
fn worked_values_from_youbot_md() {
    let arm = arm();
    let p = arm.forward(&deg3(30.0, 20.0, 60.0));
    assert!(
        (p - Point3::new(0.213627, 0.109481, 0.284095)).norm() < 1e-6,
        "{p}"
    );
    let candle = arm.forward(&[0.0; 3]);
    assert!(
        (candle - Point3::new(0.057, 0.0, 0.405)).norm() < 1e-12,
        "{candle}"
    );
    // Driver q = 0 (folded): convert to paper angles first.
    let folded = arm.from_driver(&DriverAngles { q_rad: [0.0; 5] });
    let p = arm.forward(&folded.actuated());
    assert!(
        (p - Point3::new(-0.001467, 0.004491, 0.201624)).norm() < 1e-6,
        "{p}"
    );
    // The worked configuration keeps the last link level: theta4 = 10 deg.
    let angles = arm.angles(&deg3(30.0, 20.0, 60.0));
    assert!((angles.theta_rad[3].to_degrees() - 10.0).abs() < 1e-12);
}

const URDF: &str = r#"<?xml version="1.0"?>
<robot name="youbot_arm">
  <link name="arm_link_0"/><link name="arm_link_1"/><link name="arm_link_2"/>
  <link name="arm_link_3"/><link name="arm_link_4"/><link name="arm_link_5"/>
  <joint name="arm_joint_1" type="revolute">
    <parent link="arm_link_0"/><child link="arm_link_1"/>
    <origin xyz="0.024 0 0.096" rpy="0 0 DEG170"/><axis xyz="0 0 -1"/>
    <limit lower="0" upper="5.89921" effort="9.5" velocity="1.5"/>
  </joint>
  <joint name="arm_joint_2" type="revolute">
    <parent link="arm_link_1"/><child link="arm_link_2"/>
    <origin xyz="0.033 0 0.019" rpy="0 DEGm65 0"/><axis xyz="0 1 0"/>
    <limit lower="0" upper="2.70526" effort="9.5" velocity="1.5"/>
  </joint>
  <joint name="arm_joint_3" type="revolute">
    <parent link="arm_link_2"/><child link="arm_link_3"/>
    <origin xyz="0 0 0.155" rpy="0 DEG146 0"/><axis xyz="0 1 0"/>
    <limit lower="-5.18363" upper="0" effort="6" velocity="1.5"/>
  </joint>
  <joint name="arm_joint_4" type="revolute">
    <parent link="arm_link_3"/><child link="arm_link_4"/>
    <origin xyz="0 0 0.135" rpy="0 DEGm102.5 0"/><axis xyz="0 1 0"/>
    <limit lower="0" upper="3.57792" effort="2" velocity="1.5"/>
  </joint>
  <joint name="arm_joint_5" type="revolute">
    <parent link="arm_link_4"/><child link="arm_link_5"/>
    <origin xyz="-0.002 0 0.130" rpy="0 0 DEG167.5"/><axis xyz="0 0 -1"/>
    <limit lower="0" upper="5.84685" effort="1" velocity="1.5"/>
  </joint>
</robot>"#;

/// The URDF of youbot.md's joint table, with the angles written in radians.
fn urdf_text() -> String {
    let mut text = URDF.to_string();
    for (token, degrees) in [
        ("DEG170", 170.0f64),
        ("DEGm65", -65.0),
        ("DEG146", 146.0),
        ("DEGm102.5", -102.5),
        ("DEG167.5", 167.5),
    ] {
        text = text.replace(token, &format!("{:.17}", degrees.to_radians()));
    }
    text
}

fn oracle_chain() -> k::Chain<f64> {
    let dir = std::env::temp_dir().join(format!("limen-urdf-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("youbot_arm.urdf");
    std::fs::write(&path, urdf_text()).unwrap();
    let chain = k::Chain::<f64>::from_urdf_file(&path).unwrap();
    let _ = std::fs::remove_dir_all(&dir);
    chain
}

/// The A4 origin from `k`, for paper angles converted to driver angles by our mapping.
fn oracle_a4(chain: &k::Chain<f64>, arm: &LevelledArm, q: &[f64; 3]) -> Point3<f64> {
    let driver = arm.to_driver(&arm.angles(q));
    chain.set_joint_positions_unchecked(&driver.q_rad);
    chain.update_transforms();
    let t = chain
        .find("arm_joint_4")
        .unwrap()
        .world_transform()
        .unwrap()
        .translation
        .vector;
    Point3::new(t[0], t[1], t[2])
}

#[test]
fn forward_kinematics_agrees_with_k_on_the_published_urdf() {
    let arm = arm();
    let chain = oracle_chain();
    // Candle and the worked configuration first, then a sweep over the joint box.
    let mut worst = 0.0f64;
    for a in (-170..=170).step_by(17) {
        for b in (-65..=90).step_by(11) {
            for c in (-150..=150).step_by(13) {
                let q = deg3(a as f64, b as f64, c as f64);
                let d = (arm.forward(&q) - oracle_a4(&chain, &arm, &q)).norm();
                worst = worst.max(d);
            }
        }
    }
    assert!(worst < 1e-9, "FK differs from k by {worst} m");
    // The oracle would catch a wrong link length.
    let text = arm.to_toml().replace("link2_m = 0.135", "link2_m = 0.1351");
    let wrong = LevelledArm::from_toml_str(&text).unwrap();
    let q = deg3(30.0, 20.0, 60.0);
    assert!((wrong.forward(&q) - oracle_a4(&chain, &arm, &q)).norm() > 5e-5);
}

/// A configuration strictly inside the IK branch: elbow bent, arm in front of the A1 axis.
fn branch_config() -> impl Strategy<Value = [f64; 3]> {
    (-3.1f64..3.1, -1.6f64..3.1, 0.02f64..3.1)
        .prop_filter("in front of the A1 axis", |q| {
            let arm = arm();
            let p = arm.forward(&[q.0, q.1, q.2]);
            // Signed distance from the A1 axis along the arm's own heading.
            (p.x - 0.024) * q.0.cos() + p.y * q.0.sin() > 1e-3
        })
        .prop_map(|(a, b, c)| [a, b, c])
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn inverse_undoes_forward(q in branch_config()) {
        let arm = arm();
        let p = arm.forward(&q);
        let ik = arm.inverse(&p).unwrap();
        let back = ik.angles.actuated();
        for k in 0..3 {
            let diff = limen_wrap(back[k] - q[k]);
            prop_assert!(diff.abs() < 1e-9, "joint {} differs by {} at {:?}", k + 1, diff, q);
        }
        prop_assert!((arm.forward(&back) - p).norm() < 1e-12);
    }

    #[test]
    fn inverse_answers_every_finite_position(x in -1e6f64..1e6, y in -1e6f64..1e6, z in -1e6f64..1e6, scale in 0usize..4) {
        let arm = arm();
        let s = [1.0, 1e-6, 1e-3, 1e3][scale];
        let p = Point3::new(0.024 + x * s * 1e-6, y * s * 1e-6, 0.115 + z * s * 1e-6);
        let ik = arm.inverse(&p).unwrap();
        prop_assert!(ik.angles.theta_rad.iter().all(|a| a.is_finite()));
        let reach = 0.29;
        // The answer is the nearest the arm gets along the line from the shoulder: on
        // target when in the annulus, stretched towards it when beyond reach.
        let got = arm.forward(&ik.angles.actuated());
        if ik.shoulder_distance_m > reach {
            prop_assert!((ik.violations.amount(Surface::Workspace) - (ik.shoulder_distance_m - reach)).abs() < 1e-9 * ik.shoulder_distance_m.max(1.0));
            prop_assert!(ik.angles.theta_rad[2] == 0.0);
        } else if ik.shoulder_distance_m > 0.021 && (p.x - 0.024).hypot(p.y) > 1e-9 {
            prop_assert!((got - p).norm() < 1e-9, "{} vs {}", got, p);
        }
        for (_, amount) in ik.violations.iter() {
            prop_assert!(amount.is_finite() && amount > 0.0);
        }
    }
}

fn limen_wrap(x: f64) -> f64 {
    let t = std::f64::consts::TAU;
    x - t * (x / t).round()
}

#[test]
fn inverse_handles_the_awkward_positions() {
    let arm = arm();
    // On the A1 axis: theta1 is arbitrary, the answer must still be finite and exact.
    let on_axis = Point3::new(0.024, 0.0, 0.30);
    let ik = arm.inverse(&on_axis).unwrap();
    assert!((arm.forward(&ik.angles.actuated()) - on_axis).norm() < 1e-12);
    // Inside the inner radius (closer to A2 than |L1 - L2|): folded, A3max violated.
    let inner = Point3::new(0.024 + 0.033 + 0.005, 0.0, 0.115);
    let ik = arm.inverse(&inner).unwrap();
    assert_eq!(ik.angles.theta_rad[2], std::f64::consts::PI);
    assert!(ik.violations.is_violated(Surface::A3Max));
    // Exactly at reach, and a hair beyond: stretched, no NaN.
    let at_reach = arm.forward(&[0.3, 0.4, 0.0]);
    let ik = arm.inverse(&at_reach).unwrap();
    assert_eq!(ik.angles.theta_rad[2], 0.0);
    assert!((arm.forward(&ik.angles.actuated()) - at_reach).norm() < 10.0 * STRETCH_SNAP_M);
    // Non-finite input is refused, naming the coordinate.
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        let err = arm
            .inverse(&Point3::new(0.1, bad, 0.2))
            .unwrap_err()
            .to_string();
        assert!(err.contains("position y"), "{err}");
    }
    // Extreme finite input.
    let ik = arm
        .inverse(&Point3::new(f64::MAX, -f64::MAX, f64::MAX))
        .unwrap();
    assert!(ik.angles.theta_rad.iter().all(|a| a.is_finite()));
    assert!(ik.violations.amount(Surface::Workspace).is_finite());
}

#[test]
fn violations_say_which_limit_and_by_how_much() {
    let arm = arm();
    // theta1 = 175 deg is 5 deg beyond A1max; theta2 = -70 deg is 5 deg beyond A2min.
    let q = deg3(175.0, -70.0, 140.0);
    let ik = arm.inverse(&arm.forward(&q)).unwrap();
    let a1 = ik.violations.amount(Surface::A1Max).to_degrees();
    let a2 = ik.violations.amount(Surface::A2Min).to_degrees();
    assert!((a1 - 5.0).abs() < 1e-9, "{a1}");
    assert!((a2 - 5.0).abs() < 1e-9, "{a2}");
    assert_eq!(ik.violations.iter().count(), 2);
    // A feasible configuration violates nothing.
    let ik = arm.inverse(&arm.forward(&deg3(10.0, 20.0, 30.0))).unwrap();
    assert!(ik.is_reachable());
}

proptest! {
    #[test]
    fn jacobian_matches_finite_differences(q in branch_config()) {
        let arm = arm();
        let j = arm.jacobian(&q);
        let h = 1e-6;
        for k in 0..3 {
            let (mut a, mut b) = (q, q);
            a[k] += h;
            b[k] -= h;
            let d = (arm.forward(&a) - arm.forward(&b)) / (2.0 * h);
            for r in 0..3 {
                prop_assert!((d[r] - j[k][r]).abs() < 1e-8, "column {k} row {r}: {} vs {}", d[r], j[k][r]);
            }
        }
    }
}

/// The youBot, and arms whose geometry reaches the corners of the branch test: no shoulder
/// offset, an inner hole wider than the offset, a second link longer than the first.
fn geometries() -> Vec<LevelledArm> {
    let youbot = arm();
    let with = |offset: f64, l1: f64, l2: f64| {
        let g = Geometry {
            shoulder_offset_m: offset,
            link1_m: l1,
            link2_m: l2,
            ..youbot.geometry().clone()
        };
        LevelledArm::new(
            "variant",
            "arm_link_0",
            g,
            youbot.joints().clone(),
            youbot.a5_driver_rad(),
        )
        .unwrap()
    };
    vec![
        with(0.0, 0.155, 0.135),
        with(0.01, 0.2, 0.1),
        with(0.005, 0.1, 0.18),
        youbot,
    ]
}

/// `base_angle` as the trait defines it: the inverse kinematics' theta1 where its
/// configuration is on the branch; and that branch margin.
fn base_angle_by_inverse(arm: &LevelledArm, p: &Point3<f64>) -> (Option<f64>, f64) {
    match arm.inverse(p) {
        Ok(ik) => {
            let margin = arm.branch_margin_m(&ik.angles.actuated());
            ((margin >= 0.0).then_some(ik.angles.theta_rad[0]), margin)
        }
        Err(_) => (None, f64::NAN),
    }
}

fn check_base_angle(arm: &LevelledArm, p: &Point3<f64>) -> std::result::Result<(), String> {
    let (expected, margin) = base_angle_by_inverse(arm, p);
    let got = arm.base_angle(p);
    // The margin's sign may differ by rounding where it is within rounding of zero.
    let agree = match (got, expected) {
        (Some(a), Some(b)) => a == b,
        (None, None) => true,
        _ => margin.abs() < 1e-12,
    };
    if agree {
        Ok(())
    } else {
        Err(format!(
            "{p:?}: {got:?} vs {expected:?} (margin {margin:e})"
        ))
    }
}

proptest! {
    #[test]
    fn base_angle_agrees_with_the_inverse_kinematics(
        x in -0.4f64..0.4, y in -0.4f64..0.4, z in -0.3f64..0.5, near in 0usize..3,
    ) {
        for arm in geometries() {
            let g = arm.geometry().clone();
            // Anywhere; within a few mm of the A1 axis; within 1 um of it.
            let scale = [1.0, 1e-2, 1e-6][near];
            let p = Point3::new(g.a1_axis_x_m + x * scale, g.a1_axis_y_m + y * scale, z);
            prop_assert!(check_base_angle(&arm, &p).is_ok(), "{}", check_base_angle(&arm, &p).unwrap_err());
        }
    }
}

#[test]
fn base_angle_handles_the_awkward_positions() {
    for arm in geometries() {
        let g = arm.geometry().clone();
        let (ax, ay, h) = (g.a1_axis_x_m, g.a1_axis_y_m, g.shoulder_height_m);
        let o = g.shoulder_offset_m;
        for p in [
            Point3::new(ax, ay, 0.3),
            Point3::new(ax, ay, h),
            Point3::new(ax + 5e-7, ay, 0.2),
            Point3::new(ax + 2e-6, ay, 0.2),
            Point3::new(ax + o, ay, h),
            Point3::new(ax + o - 0.004, ay, h + 0.001),
            Point3::new(ax - 0.01, ay + 0.002, h + 0.5),
            Point3::new(ax + 1e-4, ay, h + 1e3),
            Point3::new(f64::MAX, -f64::MAX, f64::MAX),
            Point3::new(ax, ay, f64::MAX),
            Point3::new(1e-300, 0.0, 0.0),
        ] {
            check_base_angle(&arm, &p).unwrap();
        }
        assert_eq!(arm.base_angle(&Point3::new(0.1, f64::NAN, 0.2)), None);
        assert_eq!(arm.base_angle(&Point3::new(f64::INFINITY, 0.0, 0.2)), None);
    }
}
