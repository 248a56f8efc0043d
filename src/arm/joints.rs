//! Joint-space values: the paper's angles, the driver's angles, and boxes of them.

/// The three actuated joint angles (theta1, theta2, theta3), paper convention, radians.
///
/// The levelling joint theta4 and the fixed A5 are derived from these by the arm model.
pub type Actuated = [f64; 3];

/// All four limited joint angles of the constrained arm, paper convention, radians:
/// zero with the arm straight up ("candle"), positive theta2 and theta3 lean outward,
/// theta4 keeps the last link level (theta2 + theta3 + theta4 = 90 degrees).
#[derive(Copy, Clone, Debug, PartialEq, Default)]
pub struct JointAngles {
    /// `[theta1, theta2, theta3, theta4]`, radians.
    pub theta_rad: [f64; 4],
}

impl JointAngles {
    /// The actuated part, `[theta1, theta2, theta3]`.
    pub fn actuated(&self) -> Actuated {
        [self.theta_rad[0], self.theta_rad[1], self.theta_rad[2]]
    }
}

/// The five joint angles in the youbot_driver / ROS convention (zero at each joint's
/// mechanical stop), radians, as the robot is commanded.
#[derive(Copy, Clone, Debug, PartialEq, Default)]
pub struct DriverAngles {
    /// `[q1, q2, q3, q4, q5]`, radians.
    pub q_rad: [f64; 5],
}

/// A closed interval `[lo, hi]` of a joint value (radians) or a length (metres).
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Interval {
    /// Lower end.
    pub lo: f64,
    /// Upper end.
    pub hi: f64,
}

impl Interval {
    /// The interval `[lo, hi]`.
    pub const fn new(lo: f64, hi: f64) -> Self {
        Interval { lo, hi }
    }

    /// The whole real line.
    pub const EVERYTHING: Interval = Interval::new(f64::NEG_INFINITY, f64::INFINITY);

    /// Whether `x` lies in the interval.
    pub fn contains(&self, x: f64) -> bool {
        self.lo <= x && x <= self.hi
    }

    /// `x` moved into the interval.
    pub fn clamp(&self, x: f64) -> f64 {
        x.max(self.lo).min(self.hi)
    }

    /// Length `hi - lo`.
    pub fn width(&self) -> f64 {
        self.hi - self.lo
    }
}

/// A box in actuated joint space: one interval per actuated joint, radians.
pub type JointBox = [Interval; 3];

/// Degrees to radians.
pub fn deg(degrees: f64) -> f64 {
    degrees.to_radians()
}
