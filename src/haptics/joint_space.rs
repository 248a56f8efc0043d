//! The joint-space proxy: the renderer for an arm positioned by all of its joints (a
//! [`WholeArm`]). The proxy is a configuration of every joint; each tick moves it toward
//! the stylus with damped least squares on the tool's position (and orientation, when the
//! arm file holds it), within a box per joint: its range, and its velocity limit over one
//! tick.
//! A joint whose step would leave the box is pinned at the box's edge and the others
//! solve for what is left (clamping, as in the saturation-in-the-null-space schemes), so
//! the configuration is always within every limit. The force is the spring from the
//! stylus to the proxy's point; the joint command is the proxy's configuration.
//!
//! Where a configuration within the limits reaches the stylus, the proxy converges onto
//! it within the tick's iterations and the operator feels nothing. Where none does, the
//! proxy stays on the boundary of what the arm can reach from where it is: a joint pinned
//! at a limit, the arm stretched, or the tool at the edge of its orientation tolerance.
//! With more joints than the task needs (a Panda's 7 for 6), the spare motion, projected
//! into the null space of the task, keeps the joints away from their limits.

use nalgebra::{Matrix6, Point3, UnitQuaternion, Vector6};

use crate::arm::{ChainConfiguration, Orientation, WholeArm, MAX_CHAIN_JOINTS};
use crate::{Error, Result};

use super::renderer::ProxyState;

/// The joint-space proxy's parameters.
#[derive(Clone, Debug, PartialEq)]
pub struct JointSpaceParams {
    /// Gauss-Newton iterations per tick: the fixed budget that bounds the tick's work.
    /// Default 4.
    pub iterations: usize,
    /// Damping of the least squares, metres (task units). Default 0.005.
    pub damping_m: f64,
    /// How much an orientation error counts against a position error, metres per radian.
    /// Default 1.
    pub orientation_weight_m_per_rad: f64,
    /// Pull of the spare joints toward the middle of their ranges, radians per second at
    /// a range's end. Default 0.5.
    pub centring_rad_s: f64,
    /// The proxy is `contact` once it is this far from the stylus, metres. Default 5e-5.
    pub contact_m: f64,
    /// Servo period, seconds (the box of one tick's motion). Default 0.001.
    pub period_s: f64,
}

impl Default for JointSpaceParams {
    fn default() -> Self {
        JointSpaceParams {
            iterations: 4,
            damping_m: 0.005,
            orientation_weight_m_per_rad: 1.0,
            centring_rad_s: 0.5,
            contact_m: 5e-5,
            period_s: 0.001,
        }
    }
}

impl JointSpaceParams {
    fn validate(&self) -> Result<()> {
        let bad = |name, problem: &str| {
            Err(Error::InvalidParameter {
                name,
                problem: problem.to_string(),
            })
        };
        if !(1..=64).contains(&self.iterations) {
            return bad("iterations", "must be 1 to 64 per tick");
        }
        for (name, v) in [
            ("damping_m", self.damping_m),
            (
                "orientation_weight_m_per_rad",
                self.orientation_weight_m_per_rad,
            ),
            ("contact_m", self.contact_m),
            ("period_s", self.period_s),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return bad(name, "must be a positive number");
            }
        }
        if !(self.centring_rad_s.is_finite() && self.centring_rad_s >= 0.0) {
            return bad("centring_rad_s", "must be 0 or more");
        }
        Ok(())
    }
}

/// Which limits hold the proxy back, as bits: joint k at its lower end is bit `2k`, at its
/// upper end bit `2k + 1` (k in chain order of the moving joints).
#[derive(Copy, Clone, Debug, Default, PartialEq, Eq)]
pub struct JointLimitSet(pub u32);

impl JointLimitSet {
    /// No limit.
    pub const EMPTY: JointLimitSet = JointLimitSet(0);

    /// Whether joint `k` is at its lower (`upper = false`) or upper end.
    pub fn contains(self, k: usize, upper: bool) -> bool {
        k < 16 && self.0 & (1 << (2 * k + usize::from(upper))) != 0
    }

    fn insert(&mut self, k: usize, upper: bool) {
        if k < 16 {
            self.0 |= 1 << (2 * k + usize::from(upper));
        }
    }

    /// Whether no joint is at a limit.
    pub fn is_empty(self) -> bool {
        self.0 == 0
    }

    /// The names, `joint:min` or `joint:max`, joined by `+` (empty when none).
    pub fn names(self, arm: &WholeArm) -> String {
        let mut out = Vec::new();
        for (k, j) in arm.joints().iter().enumerate() {
            for (upper, side) in [(false, "min"), (true, "max")] {
                if self.contains(k, upper) {
                    out.push(format!("{}:{side}", j.name));
                }
            }
        }
        out.join("+")
    }
}

/// The joint-space proxy's answer for one tick.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct JointContact {
    /// The proxy's point (the commanded point at the proxy's configuration), robot frame,
    /// metres.
    pub proxy_in_robot: Point3<f64>,
    /// The proxy's configuration, every moving joint in chain order, URDF values, radians;
    /// within every limit.
    pub q_rad: ChainConfiguration,
    /// Its velocity over the tick, radians per second.
    pub velocity_rad_s: ChainConfiguration,
    /// `free` while the proxy reaches the stylus, else `contact`.
    pub state: ProxyState,
    /// The joints at an end of their range.
    pub active: JointLimitSet,
    /// Whether the tool's orientation is at the edge of its tolerance.
    pub orientation_limited: bool,
    /// Whether a joint's velocity limit held the proxy back this tick (the stylus moved
    /// faster than the arm can follow).
    pub speed_limited: bool,
    /// The angle between the tool's orientation and the held one, radians (0 when free).
    pub orientation_error_rad: f64,
}

/// The renderer for a [`WholeArm`]. Never allocates after construction.
#[derive(Clone, Debug)]
pub struct JointSpaceProxy<'a> {
    arm: &'a WholeArm,
    params: JointSpaceParams,
    q: ChainConfiguration,
    velocity: ChainConfiguration,
    held: UnitQuaternion<f64>,
    /// The joints that move (not held by the arm file), in chain order.
    free: [bool; MAX_CHAIN_JOINTS],
    /// Whether a joint's speed held the proxy back during the last update.
    speed_limited: bool,
}

/// The task counts as met within this, metres (and radians times the orientation weight).
const CONVERGED_M: f64 = 1e-6;

/// The most a joint's weight near an end of its range adds (weighted least norm).
const MAX_WEIGHT: f64 = 99.0;

/// What one iteration did.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
enum Step {
    /// The proxy moved.
    Taken,
    /// Nothing left to do (the task is met, or every joint is at the edge of its box).
    Converged,
    /// No step of this damping helped.
    Refused,
}

/// A rotation's angle, radians.
fn angle_between(a: &UnitQuaternion<f64>, b: &UnitQuaternion<f64>) -> f64 {
    a.angle_to(b)
}

impl<'a> JointSpaceProxy<'a> {
    /// A proxy at the arm's home configuration, after checking `params`.
    pub fn new(arm: &'a WholeArm, params: JointSpaceParams) -> Result<Self> {
        params.validate()?;
        let mut free = [false; MAX_CHAIN_JOINTS];
        for (f, j) in free.iter_mut().zip(arm.joints()) {
            *f = !j.held;
        }
        Ok(JointSpaceProxy {
            arm,
            params,
            q: *arm.home(),
            velocity: [0.0; MAX_CHAIN_JOINTS],
            held: *arm.tool_at_home(),
            free,
            speed_limited: false,
        })
    }

    /// The arm.
    pub fn arm(&self) -> &'a WholeArm {
        self.arm
    }

    /// The parameters.
    pub fn params(&self) -> &JointSpaceParams {
        &self.params
    }

    /// The proxy's configuration.
    pub fn configuration(&self) -> &ChainConfiguration {
        &self.q
    }

    /// Put the proxy at rest at `q` (moved into the limits; held joints at their values).
    /// The held orientation stays the arm's home orientation.
    pub fn place(&mut self, q: &ChainConfiguration) {
        self.q = self.arm.clamp(q);
        self.velocity = [0.0; MAX_CHAIN_JOINTS];
        self.speed_limited = false;
    }

    /// The box of joint values one tick can reach from the present configuration: the
    /// range, and the velocity limit over one period. (No acceleration limit: the proxy
    /// stops where the stylus stops; the hand's own mass bounds how fast that changes.)
    fn tick_box(&self) -> ([f64; MAX_CHAIN_JOINTS], [f64; MAX_CHAIN_JOINTS]) {
        let dt = self.params.period_s;
        let (mut lo, mut hi) = (self.q, self.q);
        for (k, j) in self.arm.joints().iter().enumerate() {
            if self.free[k] {
                let reach = j.rate.max_velocity_rad_s * dt;
                lo[k] = (self.q[k] - reach).max(j.lower_rad);
                hi[k] = (self.q[k] + reach).min(j.upper_rad);
            }
        }
        (lo, hi)
    }

    /// Move the proxy toward `hip_in_robot` for one tick. A non-finite HIP leaves it where
    /// it is. Never allocates.
    pub fn update(&mut self, hip_in_robot: &Point3<f64>) -> JointContact {
        let start = self.q;
        self.speed_limited = false;
        if hip_in_robot.coords.iter().all(|c| c.is_finite()) {
            let (lo, hi) = self.tick_box();
            for iteration in 0..self.params.iterations {
                // A step that does not help is tried again more damped (nearer the
                // gradient, which helps wherever the error can still fall): ten and a
                // hundred times, as Levenberg-Marquardt raises its damping.
                let centre = iteration == 0;
                let step = [1.0, 10.0, 100.0]
                    .iter()
                    .map(|m| {
                        self.iterate(hip_in_robot, &lo, &hi, centre, m * self.params.damping_m)
                    })
                    .find(|s| *s != Step::Refused)
                    .unwrap_or(Step::Refused);
                if step != Step::Taken {
                    break;
                }
            }
        }
        let dt = self.params.period_s;
        for ((v, q), q0) in self.velocity.iter_mut().zip(&self.q).zip(&start) {
            *v = (q - q0) / dt;
        }
        self.contact(hip_in_robot)
    }

    /// The answer for the present configuration, with the stylus at `hip_in_robot`.
    pub(crate) fn contact(&self, hip_in_robot: &Point3<f64>) -> JointContact {
        let tool = self.arm.tool_in_root(&self.q);
        let proxy = Point3::from(tool.translation.vector);
        let mut active = JointLimitSet::EMPTY;
        for (k, j) in self.arm.joints().iter().enumerate() {
            if !self.free[k] {
                continue;
            }
            if self.q[k] <= j.lower_rad {
                active.insert(k, false);
            }
            if self.q[k] >= j.upper_rad {
                active.insert(k, true);
            }
        }
        let (orientation_error_rad, tolerance) = match self.arm.orientation() {
            Orientation::Held { tolerance_rad } => {
                (angle_between(&tool.rotation, &self.held), tolerance_rad)
            }
            Orientation::Free => (0.0, f64::INFINITY),
        };
        let gap = (hip_in_robot - proxy).norm();
        JointContact {
            proxy_in_robot: proxy,
            q_rad: self.q,
            velocity_rad_s: self.velocity,
            state: if gap > self.params.contact_m {
                ProxyState::Contact
            } else {
                ProxyState::Free
            },
            active,
            orientation_limited: orientation_error_rad >= 0.9 * tolerance,
            speed_limited: self.speed_limited,
            orientation_error_rad,
        }
    }

    /// One damped least-squares step toward `hip`, within `[lo, hi]`, with damping
    /// `damping_m`.
    fn iterate(
        &mut self,
        hip: &Point3<f64>,
        lo: &[f64; MAX_CHAIN_JOINTS],
        hi: &[f64; MAX_CHAIN_JOINTS],
        centre: bool,
        damping_m: f64,
    ) -> Step {
        let n = self.arm.dof();
        let mut jacobian = [[0.0; 6]; MAX_CHAIN_JOINTS];
        let tool = self.arm.jacobian(&self.q, &mut jacobian);
        let (held, w) = match self.arm.orientation() {
            Orientation::Held { tolerance_rad } => (
                Some(tolerance_rad),
                self.params.orientation_weight_m_per_rad,
            ),
            Orientation::Free => (None, 0.0),
        };
        // The task, in metres: position error, and weighted orientation error (the
        // rotation vector that takes the tool's orientation to the held one).
        let e_p = hip - Point3::from(tool.translation.vector);
        let e_w = if held.is_some() {
            (self.held * tool.rotation.inverse()).scaled_axis()
        } else {
            nalgebra::Vector3::zeros()
        };
        if e_p.norm() < 1e-9 && e_w.norm() < 1e-9 {
            return Step::Converged;
        }
        // A step of at most 5 cm: the linearisation holds.
        let e_p = e_p * (0.05 / e_p.norm()).min(1.0);
        let mut e = Vector6::new(e_p.x, e_p.y, e_p.z, w * e_w.x, w * e_w.y, w * e_w.z);
        let column = |k: usize| {
            let c = jacobian[k];
            Vector6::new(c[0], c[1], c[2], w * c[3], w * c[4], w * c[5])
        };
        // Weighted least norm (after Chan and Dubey): a joint weighs 1 + |dH/dq|, with H
        // the joint-limit criterion range^2 / 4 (upper - q) (q - lower), so that it moves
        // less as it nears an end of its range and the others take over smoothly, rather
        // than all at once when it is pinned there. (Weighting only the joints moving
        // toward an end, as Chan and Dubey do, switched the weights with the motion's sign
        // from tick to tick: a period-2 jitter in the null space.)
        let mut inv_w = [1.0; MAX_CHAIN_JOINTS];
        for (k, j) in self.arm.joints().iter().enumerate() {
            let (l, u, q) = (j.lower_rad, j.upper_rad, self.q[k]);
            if !(l.is_finite() && u.is_finite()) {
                continue;
            }
            let g = (u - l).powi(2) * (2.0 * q - u - l) / (4.0 * (u - q).powi(2) * (q - l).powi(2));
            // At most a hundred times: a joint the task needs still reaches its end in
            // a finite time, and is pinned there (the limit felt and named).
            inv_w[k] = if g.is_finite() {
                1.0 / (1.0 + g.abs().min(MAX_WEIGHT))
            } else {
                1.0 / (1.0 + MAX_WEIGHT)
            };
        }
        let mut moving = self.free;
        let mut step = [0.0; MAX_CHAIN_JOINTS];
        // The spare motion toward the middle of the ranges (first iteration of a tick).
        let mut centring = [0.0; MAX_CHAIN_JOINTS];
        if centre && self.params.centring_rad_s > 0.0 {
            for (k, j) in self.arm.joints().iter().enumerate() {
                let half = 0.5 * (j.upper_rad - j.lower_rad);
                if moving[k] && half.is_finite() && half > 0.0 {
                    let mid = 0.5 * (j.upper_rad + j.lower_rad);
                    centring[k] =
                        -self.params.centring_rad_s * self.params.period_s * (self.q[k] - mid)
                            / half;
                }
            }
        }
        let lambda2 = damping_m * damping_m;
        // Solve with the moving joints; pin the one that leaves its box most, repeat.
        for _ in 0..=n {
            let mut a = Matrix6::identity() * lambda2;
            let mut count = 0;
            for k in (0..n).filter(|&k| moving[k]) {
                let c = column(k);
                a += c * c.transpose() * inv_w[k];
                count += 1;
            }
            if count == 0 {
                break;
            }
            let Some(chol) = a.cholesky() else {
                break;
            };
            let y = chol.solve(&e);
            // The centring, less what the task sees of it (its projection into the task's
            // null space, damped as the task is).
            let mut jz = Vector6::zeros();
            for k in (0..n).filter(|&k| moving[k]) {
                jz += column(k) * centring[k];
            }
            let yz = chol.solve(&jz);
            let mut worst: Option<(usize, f64, f64)> = None;
            for k in (0..n).filter(|&k| moving[k]) {
                let c = column(k);
                let d = inv_w[k] * (c.dot(&y) - c.dot(&yz)) + centring[k];
                step[k] = d;
                let target = self.q[k] + d;
                let over = if target > hi[k] {
                    Some((target - hi[k], hi[k]))
                } else if target < lo[k] {
                    Some((lo[k] - target, lo[k]))
                } else {
                    None
                };
                if let Some((by, bound)) = over {
                    if worst.is_none_or(|(_, b, _)| by > b) {
                        worst = Some((k, by, bound));
                    }
                }
            }
            let Some((k, _, bound)) = worst else {
                break;
            };
            // Pin joint k at its bound; the others take what is left of the task.
            step[k] = bound - self.q[k];
            e -= column(k) * step[k];
            moving[k] = false;
            centring[k] = 0.0;
        }
        let mut next = self.q;
        for k in 0..n {
            if self.free[k] {
                next[k] = (self.q[k] + step[k]).clamp(lo[k], hi[k]);
            }
        }
        // A step is taken only if it brings the tool nearer the task (or keeps it within a
        // micrometre of it: the spare joints' drift), and the orientation never leaves its
        // tolerance (nor grows while beyond it); else it is halved, up to four times. At
        // the boundary no step helps, and the proxy stays where it is instead of stepping
        // across a singularity and back on every tick.
        let merit = |e_p: &nalgebra::Vector3<f64>, e_w: &nalgebra::Vector3<f64>| {
            e_p.norm_squared() + w * w * e_w.norm_squared()
        };
        let before = merit(&(hip - Point3::from(tool.translation.vector)), &e_w);
        let angle_before = angle_between(&tool.rotation, &self.held);
        let allowed = held.map_or(f64::INFINITY, |t| t.max(angle_before));
        let mut accepted = false;
        for _ in 0..5 {
            let at = self.arm.tool_in_root(&next);
            let e_w_next = if held.is_some() {
                (self.held * at.rotation.inverse()).scaled_axis()
            } else {
                nalgebra::Vector3::zeros()
            };
            let after = merit(&(hip - Point3::from(at.translation.vector)), &e_w_next);
            let orientation_ok =
                held.is_none() || angle_between(&at.rotation, &self.held) <= allowed;
            if orientation_ok && (after <= before || after <= CONVERGED_M * CONVERGED_M) {
                accepted = true;
                break;
            }
            for (v, q) in next.iter_mut().zip(&self.q) {
                *v = 0.5 * (*v + q);
            }
        }
        if !accepted {
            return Step::Refused;
        }
        // A joint that ends the step at the edge of the tick's box set by its speed (not
        // by its range) held the proxy back: `speed`.
        for (k, j) in self.arm.joints().iter().enumerate() {
            if self.free[k]
                && ((next[k] == hi[k] && hi[k] < j.upper_rad)
                    || (next[k] == lo[k] && lo[k] > j.lower_rad))
            {
                self.speed_limited = true;
            }
        }
        let moved = (0..n).any(|k| next[k] != self.q[k]);
        self.q = next;
        if moved {
            Step::Taken
        } else {
            Step::Converged
        }
    }
}
