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
