//! Joint limits as half-spaces of joint space, and how far a configuration violates them.

use super::surface::{Side, Surface};

/// One limit of the arm: joint `joint` (0-based; it may be a derived joint such as the
/// levelling A4) must stay on the allowed side of `bound_rad`.
///
/// The workspace limit of an arm is also expressed as a `Limit` on the joint whose value
/// is zero when the arm is stretched (theta3 for the youBot: the paper's inverse
/// kinematics never returns theta3 < 0), labelled with a singular surface (`workspace`).
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Limit {
    /// The surface this limit bounds.
    pub surface: Surface,
    /// Index of the joint (0 = A1), into [`JointAngles::theta_rad`](super::JointAngles).
    pub joint: usize,
    /// Which end of the range.
    pub side: Side,
    /// The limit value, paper convention, radians.
    pub bound_rad: f64,
}

impl Limit {
    /// Signed distance inside the limit, radians: positive when it holds, zero on the
    /// surface, negative when violated.
    pub fn slack(&self, joint_value_rad: f64) -> f64 {
        match self.side {
            Side::Min => joint_value_rad - self.bound_rad,
            Side::Max => self.bound_rad - joint_value_rad,
        }
    }
}

/// How far a configuration is beyond each limit: radians for joint limits, metres (beyond
/// the arm's reach) for the workspace limit; zero where the limit holds. A target closer to
/// the shoulder than the folded arm reaches violates the elbow's limit at its folded end
/// by its angle beyond plus the distance short over the shorter link.
///
/// A fixed array, so that computing it never allocates.
#[derive(Copy, Clone, Debug, PartialEq, Default)]
pub struct Violations {
    amount: [f64; Surface::MAX],
}

impl Violations {
    /// No limit violated.
    pub const NONE: Violations = Violations {
        amount: [0.0; Surface::MAX],
    };

    /// Record that `surface` is violated by `amount` (ignored unless positive).
    pub fn set(&mut self, surface: Surface, amount: f64) {
        self.amount[surface.index()] = if amount > 0.0 { amount } else { 0.0 };
    }

    /// How far beyond `surface` (0 when it holds).
    pub fn amount(&self, surface: Surface) -> f64 {
        self.amount[surface.index()]
    }

    /// Whether `surface` is violated.
    pub fn is_violated(&self, surface: Surface) -> bool {
        self.amount[surface.index()] > 0.0
    }

    /// Whether every limit holds.
    pub fn is_empty(&self) -> bool {
        self.amount.iter().all(|&a| a <= 0.0)
    }

    /// The violated surfaces with their amounts, in code order.
    pub fn iter(&self) -> impl Iterator<Item = (Surface, f64)> + '_ {
        Surface::all()
            .filter(|s| self.is_violated(*s))
            .map(|s| (s, self.amount(s)))
    }
}
