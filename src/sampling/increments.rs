//! Sampling increments from the Cartesian spacing w.
//!
//! The paper gives phi1 = phi2 = 2 asin(w / 2(L1 + L2)) and phi3 = 2 asin(w / 2 L2): the
//! angle through which a point at the largest distance from the joint's axis moves by a
//! chord of w. The same rule, with the distance taken from the arm model's
//! [`speed_bound`](crate::arm::ArmModel::speed_bound) over the face being sampled, refines
//! it where the paper's lever is too short (theta1 also carries the shoulder offset) and
//! covers faces on which two joints move together (the levelling A4).

use crate::arm::{ArmModel, JointBox};

/// The joint increment (radians) that moves the command point by at most `spacing_m`
/// when the joints move along `direction` anywhere in `within`.
pub fn increment_for<A: ArmModel + ?Sized>(
    arm: &A,
    direction: &[f64; 3],
    within: &JointBox,
    spacing_m: f64,
) -> f64 {
    chord_angle(spacing_m, arm.speed_bound(direction, within))
}

/// The angle whose chord at radius `lever_m` is `spacing_m`: `2 asin(w / 2R)`.
pub fn chord_angle(spacing_m: f64, lever_m: f64) -> f64 {
    if lever_m <= 0.0 {
        return std::f64::consts::PI;
    }
    2.0 * (spacing_m / (2.0 * lever_m)).min(1.0).asin()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::arm::{Interval, LevelledArm};

    #[test]
    fn reproduces_the_papers_increments_for_theta2_and_theta3() {
        let arm = LevelledArm::youbot();
        let w = 0.001;
        let full: JointBox = [
            Interval::new(-3.0, 3.0),
            Interval::new(-1.2, 1.6),
            Interval::new(0.0, 2.6),
        ];
        let phi2 = increment_for(&arm, &[0.0, 1.0, 0.0], &full, w);
        let phi3 = increment_for(&arm, &[0.0, 0.0, 1.0], &full, w);
        let paper_phi2 = 2.0 * (w / (2.0 * (0.155 + 0.135))).asin();
        let paper_phi3 = 2.0 * (w / (2.0 * 0.135)).asin();
        assert!((phi2 - paper_phi2).abs() < 1e-15);
        assert!((phi3 - paper_phi3).abs() < 1e-15);
        // theta1 is refined for the 0.033 m shoulder offset.
        let phi1 = increment_for(&arm, &[1.0, 0.0, 0.0], &full, w);
        let refined = 2.0 * (w / (2.0 * (0.033 + 0.155 + 0.135))).asin();
        assert!((phi1 - refined).abs() < 1e-15);
        assert!(phi1 < paper_phi2);
    }
}
