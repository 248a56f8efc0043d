//! What the sampling and retrieval stages need from an arm: the contract every arm model
//! implements.
//!
//! Joint space is the three actuated joints ([`Actuated`]); every limited joint value,
//! actuated or derived (the youBot's levelling A4), is an affine function of them, so each
//! limit is a plane in joint space and each limit surface is the image of a planar face.
//! The inverse kinematics picks one branch; [`ArmModel::branch_margin_m`] says where in
//! joint space that branch lives. Sampling and retrieval use nothing else, so another
//! 3-joint arm plugs in by implementing this trait.

use nalgebra::Point3;

use super::joints::{Actuated, Interval, JointAngles, JointBox};
use super::limit::{Limit, Violations};
use super::surface::{Side, SurfaceTable};
use crate::Result;

/// A joint value as an affine function of the actuated joints:
/// `value = offset_rad + coefficients . q`.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Affine {
    /// Coefficient of each actuated joint.
    pub coefficients: [f64; 3],
    /// Constant part, radians.
    pub offset_rad: f64,
}

impl Affine {
    /// The value at `q`.
    pub fn eval(&self, q: &Actuated) -> f64 {
        self.offset_rad
            + self.coefficients[0] * q[0]
            + self.coefficients[1] * q[1]
            + self.coefficients[2] * q[2]
    }
}

/// One column of a file or a command: a named joint value as an affine function of the
/// actuated joints (`q_elbow_joint`, `theta1`, the youBot driver's `arm_joint_3`).
#[derive(Clone, Debug, PartialEq)]
pub struct JointColumn {
    /// Column name.
    pub name: String,
    /// The value, radians.
    pub value: Affine,
}

/// How fast one joint may be commanded to move: the velocity and acceleration limits of
/// ros2_control's `joint_limits` (`max_velocity`, `max_acceleration`), in radians.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct RateLimit {
    /// Largest joint speed, radians per second (positive).
    pub max_velocity_rad_s: f64,
    /// Largest joint acceleration (and deceleration), radians per second squared (positive).
    pub max_acceleration_rad_s2: f64,
}

impl RateLimit {
    /// The youBot's joints: 90 deg/s, the speed KUKA specifies for every arm joint and the
    /// `velocity` of every arm joint in its URDF (youbot_description: pi/2 rad/s); 360
    /// deg/s^2, limen's choice, since neither KUKA nor the driver publishes an acceleration:
    /// full speed in 0.25 s, and from full speed to rest within 11.25 degrees.
    pub const YOUBOT: RateLimit = RateLimit {
        max_velocity_rad_s: std::f64::consts::FRAC_PI_2,
        max_acceleration_rad_s2: 2.0 * std::f64::consts::PI,
    };
}

/// The inverse kinematics' answer for one commanded position.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct IkSolution {
    /// The angles on the model's branch, paper convention, radians; beyond a limit when
    /// the position is not feasible (positions beyond reach get the stretched arm pointing
    /// at them, positions inside the inner radius the folded arm, which violates the
    /// elbow's limit at its folded end).
    pub angles: JointAngles,
    /// Which limits those angles violate, and by how much.
    pub violations: Violations,
    /// Distance of the commanded point from the shoulder (A2) pivot, metres.
    pub shoulder_distance_m: f64,
}

impl IkSolution {
    /// Whether the position is feasible: every limit holds.
    pub fn is_reachable(&self) -> bool {
        self.violations.is_empty()
    }
}

/// A 3-joint positioning arm as the joint-limit pipeline sees it.
pub trait ArmModel: Sync {
    /// Human-readable name.
    fn name(&self) -> &str;

    /// Name of the frame positions are given in (e.g. `arm_link_0`).
    fn frame(&self) -> &str;

    /// Every limit, including the workspace limit.
    fn limits(&self) -> &[Limit];

    /// The names of the surfaces the limits are labelled with, by code.
    fn surfaces(&self) -> &SurfaceTable;

    /// Names of the limited joints (actuated, then derived), as in column headers.
    ///
    /// # Panics
    /// If `joint >= joint_count()`, as indexing a slice does: the index is the caller's.
    fn joint_name(&self, joint: usize) -> &str;

    /// The columns files carry for a configuration, in order: `q_` plus the URDF name of
    /// every moving joint of the chain (held joints included), so that any URDF library
    /// reproduces a sample's position, and the paper's `theta1..` where the arm has them.
    fn joint_columns(&self) -> &[JointColumn];

    /// The robot controller's joints, in its convention (`driver = sign * q + offset` per
    /// joint): what a joint command sends, in order.
    fn command_joints(&self) -> &[JointColumn];

    /// Where the arm comes from, for file headers: the URDF, the chain and the point.
    fn provenance(&self) -> Vec<String> {
        Vec::new()
    }

    /// Whether the sampler thins its grid rows along actuated joint `actuated` counting from
    /// the joint's upper end instead of its lower end. The grid points are the same either
    /// way; the thinned rows keep every k-th point from one end. An arm whose joint runs
    /// against the convention limen first sampled it in (the youBot's A1: theta1 = 170
    /// degrees - q1) says so, and keeps the same samples. Default: the lower end.
    fn sample_from_upper_end(&self, actuated: usize) -> bool {
        let _ = actuated;
        false
    }

    /// A configuration to start from: within every limit, the arm half raised.
    fn home(&self) -> Actuated {
        super::projection::project_to_limits(self, &[0.0, 0.3, 1.0])
    }

    /// Joint `joint` (0-based, including derived joints) as an affine function of the
    /// actuated joints.
    ///
    /// # Panics
    /// If `joint >= joint_count()`.
    fn joint_affine(&self, joint: usize) -> Affine;

    /// Number of limited joints (actuated plus derived).
    fn joint_count(&self) -> usize;

    /// How fast joint `joint` (0-based, including derived joints) may move.
    ///
    /// # Panics
    /// If `joint >= joint_count()`.
    fn rate_limit(&self, joint: usize) -> RateLimit;

    /// Forward kinematics: the command point (the A4 origin for the youBot) in the base
    /// frame, metres.
    fn forward(&self, q: &Actuated) -> Point3<f64>;

    /// Inverse kinematics on the model's branch; never NaN. Fails only on non-finite input.
    /// The answer depends on `position` alone (not on earlier calls).
    fn inverse(&self, position: &Point3<f64>) -> Result<IkSolution>;

    /// [`inverse`](Self::inverse), continued from `near`, the caller's configuration for a
    /// position next to this one (a proxy's last tick): where the arm solves numerically,
    /// the answer stays on the caller's branch and costs a few Newton steps instead of a
    /// search. The closed form needs no start and ignores it; the caller owns the start, so
    /// that no call depends on another caller's.
    fn inverse_near(&self, position: &Point3<f64>, near: &Actuated) -> Result<IkSolution> {
        let _ = near;
        self.inverse(position)
    }

    /// How far inside the inverse kinematics' branch `q` is, metres: where this is
    /// negative, `inverse(forward(q))` returns a different configuration, so `q` is never
    /// commanded and its image is not on the boundary of the feasible set.
    fn branch_margin_m(&self, q: &Actuated) -> f64;

    /// The base angle theta1 of `inverse(position)` when that configuration is on the
    /// branch (`branch_margin_m >= 0`); None off it (on the A1 axis) and for non-finite
    /// input. The haptic renderers read it several times a tick; the default runs the
    /// whole inverse kinematics, an arm may read it more cheaply (the same value).
    fn base_angle(&self, position: &Point3<f64>) -> Option<f64> {
        let ik = self.inverse(position).ok()?;
        (self.branch_margin_m(&ik.angles.actuated()) >= 0.0).then_some(ik.angles.theta_rad[0])
    }

    /// An upper bound on `|d forward(q + t dq) / dt|` (metres per radian of `t`) over all
    /// `q` in `within`.
    fn speed_bound(&self, dq: &[f64; 3], within: &JointBox) -> f64;

    /// The Jacobian of [`forward`](ArmModel::forward): column `k` is d(position)/d(q_k),
    /// metres per radian.
    fn jacobian(&self, q: &Actuated) -> [[f64; 3]; 3];

    /// A box of joint space that holds every branch configuration whose command point is
    /// within `radius_m` of `forward(q)`. Intervals may be unbounded.
    fn preimage_box(&self, q: &Actuated, radius_m: f64) -> JointBox;

    /// The base joint's interval of [`preimage_box`](ArmModel::preimage_box), which is
    /// what tells apart the places that overlap in space on different turns of the base
    /// or on its far side. `point` is `forward(q)`, which the caller has at hand: an arm
    /// may compute the interval from it alone, faster (the default ignores it).
    fn base_interval(&self, q: &Actuated, point: &Point3<f64>, radius_m: f64) -> Interval {
        let _ = point;
        self.preimage_box(q, radius_m)[0]
    }

    /// All limited joint angles at `q`.
    fn angles(&self, q: &Actuated) -> JointAngles {
        let mut theta_rad = [0.0; 4];
        for (j, t) in theta_rad.iter_mut().enumerate().take(self.joint_count()) {
            *t = self.joint_affine(j).eval(q);
        }
        JointAngles { theta_rad }
    }

    /// The URDF's columns (`q_<joint>`, every moving joint): the first part of
    /// [`joint_columns`](ArmModel::joint_columns).
    fn urdf_columns(&self) -> &[JointColumn] {
        let c = self.joint_columns();
        &c[..paper_start(c)]
    }

    /// The paper's columns (`theta1..`, one per limited joint) where the arm has that
    /// convention, as the youBot does, else none: the rest of
    /// [`joint_columns`](ArmModel::joint_columns).
    fn paper_columns(&self) -> &[JointColumn] {
        let c = self.joint_columns();
        &c[paper_start(c)..]
    }

    /// The limited joints as the paper measures them ([`paper_columns`](ArmModel::paper_columns))
    /// where the arm has that convention; [`angles`](ArmModel::angles) otherwise.
    fn paper_angles(&self, q: &Actuated) -> JointAngles {
        let paper = self.paper_columns();
        if paper.is_empty() || paper.len() != self.joint_count() {
            return self.angles(q);
        }
        let mut theta_rad = [0.0; 4];
        for (t, c) in theta_rad.iter_mut().zip(paper) {
            *t = c.value.eval(q);
        }
        JointAngles { theta_rad }
    }

    /// Slack of `limit` at `q`: positive inside, zero on the surface, negative beyond.
    fn slack(&self, limit: &Limit, q: &Actuated) -> f64 {
        limit.slack(self.joint_affine(limit.joint).eval(q))
    }
}

/// Where the paper's `theta` columns start among an arm's joint columns.
fn paper_start(columns: &[JointColumn]) -> usize {
    columns
        .iter()
        .position(|c| c.name.starts_with("theta"))
        .unwrap_or(columns.len())
}

/// The configuration at which three columns take `values` (radians); None when the
/// columns do not determine it (their rows are dependent).
pub fn actuated_from_columns(columns: [&JointColumn; 3], values: &[f64; 3]) -> Option<Actuated> {
    let m = nalgebra::Matrix3::from_fn(|i, j| columns[i].value.coefficients[j]);
    let b = nalgebra::Vector3::from_fn(|i, _| values[i] - columns[i].value.offset_rad);
    let q = m.lu().solve(&b)?;
    q.iter().all(|x| x.is_finite()).then(|| [q[0], q[1], q[2]])
}

/// The inverse kinematics' input check: every coordinate of `p` finite, else the error
/// that names it.
pub(crate) fn finite_position(p: &Point3<f64>) -> Result<()> {
    for (what, value) in [
        ("command position x", p.x),
        ("command position y", p.y),
        ("command position z", p.z),
    ] {
        if !value.is_finite() {
            return Err(crate::Error::NonFinite { what, value });
        }
    }
    Ok(())
}

/// The box of actuated joint values allowed by the limits on single actuated joints; a
/// joint without limits (continuous) spans one turn, `[-pi, pi]`, and one with a limit on
/// one side only spans a turn from it. Ranges may exceed a turn (a UR5's +-360 degrees).
pub fn actuated_box<A: ArmModel + ?Sized>(arm: &A) -> JointBox {
    let pi = std::f64::consts::PI;
    let mut b = [Interval::EVERYTHING; 3];
    for limit in arm.limits() {
        let a = arm.joint_affine(limit.joint);
        let unit = (0..3).find(|&k| {
            a.offset_rad == 0.0
                && a.coefficients[k] == 1.0
                && (0..3).all(|m| m == k || a.coefficients[m] == 0.0)
        });
        if let Some(k) = unit {
            match limit.side {
                Side::Min => b[k].lo = b[k].lo.max(limit.bound_rad),
                Side::Max => b[k].hi = b[k].hi.min(limit.bound_rad),
            }
        }
    }
    for r in &mut b {
        match (r.lo.is_finite(), r.hi.is_finite()) {
            (false, false) => *r = Interval::new(-pi, pi),
            (true, false) => r.hi = r.lo + 2.0 * pi,
            (false, true) => r.lo = r.hi - 2.0 * pi,
            (true, true) => {}
        }
    }
    b
}
