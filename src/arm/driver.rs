//! The youbot_driver joint convention, so that a command can go to the robot.
//!
//! `q = driver_sign * theta + driver_offset` per joint, with A5 held at its fixed driver
//! angle. For the youBot: q1 = 170 deg - theta1, q2 = theta2 + 65 deg,
//! q3 = theta3 - 146 deg, q4 = theta4 + 102.5 deg, q5 = 167.5 deg.

use super::joints::{DriverAngles, JointAngles};
use super::levelled::LevelledArm;

impl LevelledArm {
    /// Paper angles to driver angles (A5 at its fixed value).
    pub fn to_driver(&self, angles: &JointAngles) -> DriverAngles {
        let mut q_rad = [0.0; 5];
        for (j, spec) in self.joints().iter().enumerate() {
            q_rad[j] = spec.driver_sign * angles.theta_rad[j] + spec.driver_offset_rad;
        }
        q_rad[4] = self.a5_driver_rad();
        DriverAngles { q_rad }
    }

    /// Paper joint velocities (theta1..theta4 per second) to driver joint velocities
    /// (q1..q5 per second; A5 is fixed, so 0).
    pub fn velocity_to_driver(&self, theta_rad_s: &[f64; 4]) -> [f64; 5] {
        let mut q_rad_s = [0.0; 5];
        for (j, spec) in self.joints().iter().enumerate() {
            q_rad_s[j] = spec.driver_sign * theta_rad_s[j];
        }
        q_rad_s
    }

    /// Driver angles to paper angles (q5 is ignored: A5 is fixed in the 3-DOF model).
    pub fn from_driver(&self, driver: &DriverAngles) -> JointAngles {
        let mut theta_rad = [0.0; 4];
        for (j, spec) in self.joints().iter().enumerate() {
            theta_rad[j] = (driver.q_rad[j] - spec.driver_offset_rad) * spec.driver_sign;
        }
        JointAngles { theta_rad }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn candle_is_the_published_driver_pose() {
        // youbot.md: the candle (all paper angles zero) is q = (170, 65, -146, 102.5, 167.5) deg.
        let arm = LevelledArm::youbot();
        let candle = JointAngles::default();
        let q = arm.to_driver(&candle);
        for (got, want) in q.q_rad.iter().zip([170.0, 65.0, -146.0, 102.5, 167.5]) {
            assert!((got.to_degrees() - want).abs() < 1e-12, "{q:?}");
        }
        let back = arm.from_driver(&q);
        assert_eq!(back, candle);
    }
}
