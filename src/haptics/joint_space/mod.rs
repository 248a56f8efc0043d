//! The joint-space proxy: the renderer for an arm positioned by all of its joints (a
//! [`WholeArm`]). The proxy is a configuration of every joint; each tick moves it toward
//! the stylus with damped least squares on the tool's position (and orientation, when the
//! arm file holds it), within a box per joint: the values the joint can take one tick
//! later within its range, velocity and acceleration limits (the command limiter's own
//! interval, so the robot follows the proxy exactly).
//! A joint whose step would leave the box is pinned at the box's edge and the others
//! solve for what is left (clamping, as in the saturation-in-the-null-space schemes), so
//! the configuration is always within every limit. The force is the spring from the
//! stylus to the proxy's point (the felt point, [`JointContact::felt_in_robot`]); the joint
//! command is the proxy's configuration. Where the stylus moves faster, or turns harder,
//! than the joints can follow, the lag is between the proxy and the stylus: felt.
//!
//! A proxy in motion cannot stop at once. Each tick it first brakes along its line in
//! joint space (every joint's velocity scaled by one factor, as hard as the acceleration
//! limits allow), then steps from there; a step is judged by where the proxy would come
//! to rest from it, relative to the stylus's own motion, so that it never heads for the
//! stylus faster than it could stop on it, and is taken only if the tool keeps the held
//! orientation within its tolerance both after the step and where braking from it would
//! end (which also stays within every range). So the commanded tool keeps its
//! orientation on every tick, braking included, and a hold stops the proxy on its line.
//!
//! Where a configuration within the limits reaches the stylus, the proxy converges onto
//! it within the tick's iterations and the operator feels nothing. Where none does from
//! where the proxy is, the local step stays on the boundary of what the arm can reach
//! from there: a joint pinned at a limit, the arm stretched, or the tool at the edge of
//! its orientation tolerance. Where the stylus then rests, the re-seeded search
//! ([`search`]) looks for a configuration elsewhere that reaches it, and the proxy moves
//! there in joint space within the joints' limits ([`JointSpaceProxy::transit`]), the felt
//! wall giving way along its normal as it goes. With more joints than the task needs (a
//! Panda's 7 for 6), the spare motion, projected into the null space of the task, keeps
//! the joints away from their limits.

use nalgebra::{Matrix6, Point3, UnitQuaternion, Vector3, Vector6};

use crate::arm::{ChainConfiguration, Orientation, SurfaceSet, WholeArm, MAX_CHAIN_JOINTS};
use crate::{Error, Result};

use super::box_limiter::next_interval;
use super::renderer::ProxyState;

mod search;

use search::{Search, REACHED_M};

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
    /// Iterations of the re-seeded search per tick while the stylus rests and the proxy
    /// is held back (0: no search). Default 8.
    pub search_iterations: usize,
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
            search_iterations: 8,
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
        if self.search_iterations > 64 {
            return bad("search_iterations", "must be 0 to 64 per tick");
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
    /// The joints at an end of their range ([`WholeArm::surfaces`]: joint k's lower end
    /// code `2k`, its upper end `2k + 1`).
    pub active: SurfaceSet,
    /// Whether the tool's orientation is at the edge of its tolerance.
    pub orientation_limited: bool,
    /// Whether a joint's velocity or acceleration limit held the proxy back this tick
    /// (the stylus moved faster, or turned harder, than the arm can follow).
    pub speed_limited: bool,
    /// The angle between the tool's orientation and the held one, radians (0 when free).
    pub orientation_error_rad: f64,
    /// The point the force's spring pulls the stylus toward, robot frame, metres: the
    /// proxy's point, but on the way to a configuration the re-seeded search found, a
    /// point that goes from where the proxy was held back straight to the stylus as the
    /// proxy gets there (the felt wall gives way, its force keeping its direction, while
    /// the arm swings over), and after the way ends, back onto the proxy's point over
    /// 0.1 s.
    pub felt_in_robot: Point3<f64>,
}

/// The way to a goal the re-seeded search found.
#[derive(Copy, Clone, Debug, PartialEq)]
struct Transit {
    /// The goal.
    goal: ChainConfiguration,
    /// The proxy's distance to it when the way began (the largest of the joints'),
    /// radians.
    first_rad: f64,
    /// The nearest the proxy has come to it since, radians.
    closest_rad: f64,
    /// The nearest it had come when it last came nearer by [`NEARER_RAD`], radians.
    nearest_rad: f64,
    /// Ticks since it last came nearer.
    since_nearer: u32,
    /// What the operator felt when the way began, robot frame, metres.
    wall_in_robot: Point3<f64>,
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
    /// The stylus at the last update (its motion is followed without lag where the
    /// joints can keep up).
    last_hip: Option<Point3<f64>>,
    /// The configuration at the start of the present update.
    tick_start: ChainConfiguration,
    /// The stylus's motion over the last tick in joint space (the least squares of its
    /// displacement), radians a tick.
    follow: ChainConfiguration,
    /// Where the stylus rests, and for how many ticks it has (within [`REST_M`]).
    rest: Option<(Point3<f64>, u32)>,
    /// The re-seeded search for a configuration that reaches the resting stylus.
    searching: Search,
    /// The way to the configuration the search found, while the proxy is on it.
    goal: Option<Transit>,
    /// The felt point less the proxy's point, robot frame, metres
    /// ([`JointContact::felt_in_robot`]).
    felt_offset: Vector3<f64>,
}

/// After the way to a goal ends, the felt point settles back onto the proxy's point with
/// this time constant, seconds.
const FELT_SETTLE_S: f64 = 0.1;

/// The stylus rests while it stays within this of where it came to rest, metres.
const REST_M: f64 = 1e-3;

/// The search starts once the stylus has rested this many ticks with the proxy held back.
const REST_TICKS: u32 = 50;

/// On the way to a goal, the tool turns back toward the held orientation over this,
/// seconds.
const CORRECTION_S: f64 = 0.2;

/// The proxy gives a goal up when it has come no nearer to it (by [`NEARER_RAD`]) for
/// this many ticks: the way that keeps the orientation leads elsewhere.
const TRANSIT_TICKS: u32 = 200;

/// Nearer to the goal by this counts as progress, radians.
const NEARER_RAD: f64 = 1e-3;

/// The task counts as met within this, metres (and radians times the orientation weight).
const CONVERGED_M: f64 = 1e-6;

/// A joint this near an edge of what its speed allows this tick is at it, radians (a
/// coast into the box, scaled as one, lands on an edge to rounding).
const EDGE_RAD: f64 = 1e-12;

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

/// The task as one vector, metres: the position error, at most 5 cm (where the
/// linearisation holds), and the orientation error times its weight.
fn task_vector(e_p: &nalgebra::Vector3<f64>, e_w: &nalgebra::Vector3<f64>, w: f64) -> Vector6<f64> {
    let e_p = e_p * (0.05 / e_p.norm()).min(1.0);
    Vector6::new(e_p.x, e_p.y, e_p.z, w * e_w.x, w * e_w.y, w * e_w.z)
}

/// Joint `k`'s column of the geometric Jacobian as the task sees it, metres: the point's
/// velocity, and the tool's angular velocity times the orientation weight `w`.
fn weighted_column(c: &[f64; 6], w: f64) -> Vector6<f64> {
    Vector6::new(c[0], c[1], c[2], w * c[3], w * c[4], w * c[5])
}

/// One damped least-squares step of the joints in `moving` for the task `e` (metres),
/// the columns of the task's Jacobian given by `column`, each joint weighted by `inv_w`
/// (weighted least norm), with `centring` (radians) as spare motion in the task's null
/// space; every joint kept within `[lo, hi]` from `q`: the joint that would leave its
/// interval most is pinned at its edge and the others solve for what is left, in turn
/// (clamping, as in the saturation-in-the-null-space schemes). Damping `damping_m`.
/// Never allocates.
#[allow(clippy::too_many_arguments)]
pub(super) fn pinned_step(
    column: &impl Fn(usize) -> Vector6<f64>,
    inv_w: &[f64; MAX_CHAIN_JOINTS],
    mut moving: [bool; MAX_CHAIN_JOINTS],
    mut e: Vector6<f64>,
    damping_m: f64,
    q: &ChainConfiguration,
    lo: &[f64; MAX_CHAIN_JOINTS],
    hi: &[f64; MAX_CHAIN_JOINTS],
    mut centring: [f64; MAX_CHAIN_JOINTS],
) -> [f64; MAX_CHAIN_JOINTS] {
    let n = MAX_CHAIN_JOINTS;
    let mut step = [0.0; MAX_CHAIN_JOINTS];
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
            let target = q[k] + d;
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
        step[k] = bound - q[k];
        e -= column(k) * step[k];
        moving[k] = false;
        centring[k] = 0.0;
    }
    step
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
            last_hip: None,
            tick_start: *arm.home(),
            follow: [0.0; MAX_CHAIN_JOINTS],
            rest: None,
            searching: Search::new(),
            goal: None,
            felt_offset: Vector3::zeros(),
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
        self.last_hip = None;
        self.forget_rest();
        self.felt_offset = Vector3::zeros();
    }

    /// Forget where the stylus rested, the search and its goal.
    fn forget_rest(&mut self) {
        self.rest = None;
        self.searching.restart();
        self.goal = None;
    }

    /// The proxy's velocity, radians per second (the last update's motion).
    pub fn velocity_rad_s(&self) -> &ChainConfiguration {
        &self.velocity
    }

    /// The box of joint values one tick can reach from the present configuration and
    /// velocity, within every joint's range, velocity and acceleration limits (held
    /// joints where they are).
    fn tick_box(&self) -> ([f64; MAX_CHAIN_JOINTS], [f64; MAX_CHAIN_JOINTS]) {
        let dt = self.params.period_s;
        let (mut lo, mut hi) = (self.q, self.q);
        for (k, j) in self.arm.joints().iter().enumerate() {
            if self.free[k] {
                (lo[k], hi[k]) = next_interval(j, self.q[k], self.velocity[k], dt);
            }
        }
        (lo, hi)
    }

    /// Move into the box `[lo, hi]` along the present velocity, as little as the box
    /// allows: the velocity scaled by the least factor in [0, 1] that lands every joint in
    /// its box (each joint clamped where no one factor does). Every joint then moves
    /// within its limits; the joint-space direction is kept, so a coasting tool keeps its
    /// orientation to second order in the tick's motion.
    fn coast_into(&mut self, lo: &[f64; MAX_CHAIN_JOINTS], hi: &[f64; MAX_CHAIN_JOINTS]) {
        let dt = self.params.period_s;
        let (mut s_lo, mut s_hi) = (0.0f64, 1.0f64);
        for k in 0..self.arm.dof() {
            let d = self.velocity[k] * dt;
            let (a, b) = (lo[k] - self.q[k], hi[k] - self.q[k]);
            if d == 0.0 {
                if a > 0.0 || b < 0.0 {
                    s_lo = f64::INFINITY;
                }
                continue;
            }
            let (x, y) = if d > 0.0 {
                (a / d, b / d)
            } else {
                (b / d, a / d)
            };
            s_lo = s_lo.max(x);
            s_hi = s_hi.min(y);
        }
        let scale = if s_lo <= s_hi { s_lo } else { f64::NAN };
        for k in 0..self.arm.dof() {
            let by = if scale.is_finite() {
                scale * self.velocity[k] * dt
            } else {
                0.0
            };
            self.q[k] = (self.q[k] + by).clamp(lo[k], hi[k]);
        }
    }

    /// One tick of braking: the proxy coasts to rest at the acceleration limits (its
    /// joint-space direction kept), wherever the stylus is.
    pub fn brake(&mut self) {
        let start = self.q;
        let (lo, hi) = self.tick_box();
        self.coast_into(&lo, &hi);
        self.finish_tick(&start);
        self.speed_limited = false;
        self.last_hip = None;
        self.forget_rest();
        self.settle_felt();
    }

    /// One tick of the felt point settling back onto the proxy's point.
    fn settle_felt(&mut self) {
        self.felt_offset *= (-self.params.period_s / FELT_SETTLE_S).exp();
        if self.felt_offset.norm() < 1e-12 {
            self.felt_offset = Vector3::zeros();
        }
    }

    /// Move the proxy toward `hip_in_robot` for one tick. A non-finite HIP brakes it
    /// ([`brake`](Self::brake)). Never allocates.
    pub fn update(&mut self, hip_in_robot: &Point3<f64>) -> JointContact {
        if !hip_in_robot.coords.iter().all(|c| c.is_finite()) {
            self.brake();
            return self.contact(hip_in_robot);
        }
        let start = self.q;
        self.tick_start = start;
        self.speed_limited = false;
        let (rate_lo, rate_hi) = self.tick_box();
        // The stylus's motion in joint space: a proxy that keeps pace with it is judged by
        // where it would end up relative to it, not by where it is.
        self.follow = match self.last_hip {
            Some(last) => self.follow_of(&(hip_in_robot - last)),
            None => [0.0; MAX_CHAIN_JOINTS],
        };
        self.note_rest(hip_in_robot);
        // On the way to a goal the search found, the proxy goes on toward it while the
        // stylus rests.
        if let Some(mut way) = self.goal {
            if way.since_nearer < TRANSIT_TICKS && self.transit(&way.goal, &rate_lo, &rate_hi) {
                let far = self.distance_to(&way.goal);
                way.closest_rad = way.closest_rad.min(far);
                if far < way.nearest_rad - NEARER_RAD {
                    (way.nearest_rad, way.since_nearer) = (far, 0);
                } else {
                    way.since_nearer += 1;
                }
                // The felt point: from the wall straight to the stylus, by the share of
                // the way gone.
                let left = if way.first_rad > 0.0 {
                    (way.closest_rad / way.first_rad).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                let felt = hip_in_robot + (way.wall_in_robot - hip_in_robot) * left;
                self.felt_offset = felt - self.arm.point_in_root(&self.q);
                self.goal = Some(way);
                self.speed_limited = true;
                self.last_hip = Some(*hip_in_robot);
                self.finish_tick(&start);
                return self.contact(hip_in_robot);
            }
            self.goal = None;
            self.q = start;
        }
        // A proxy in motion that cannot stop this tick coasts first (braking along its
        // line as hard as the limits allow); the steps go from there.
        self.coast_into(&rate_lo, &rate_hi);
        for iteration in 0..self.params.iterations {
            // A step that does not help is tried again more damped (nearer the
            // gradient, which helps wherever the error can still fall): ten and a
            // hundred times, as Levenberg-Marquardt raises its damping.
            let centre = iteration == 0;
            let step = [1.0, 10.0, 100.0]
                .iter()
                .map(|m| {
                    self.iterate(
                        hip_in_robot,
                        &rate_lo,
                        &rate_hi,
                        centre,
                        m * self.params.damping_m,
                    )
                })
                .find(|s| *s != Step::Refused)
                .unwrap_or(Step::Refused);
            if step != Step::Taken {
                break;
            }
        }
        // A joint that ends the tick at the edge of what its velocity and acceleration
        // allow (not its range) held the proxy back: `speed`.
        for (k, j) in self.arm.joints().iter().enumerate() {
            if self.free[k]
                && ((self.q[k] >= rate_hi[k] - EDGE_RAD && rate_hi[k] < j.upper_rad)
                    || (self.q[k] <= rate_lo[k] + EDGE_RAD && rate_lo[k] > j.lower_rad))
            {
                self.speed_limited = true;
            }
        }
        self.last_hip = Some(*hip_in_robot);
        self.finish_tick(&start);
        self.settle_felt();
        // Held back while the stylus rests: the search looks for a way there.
        let rested = self.rest.is_some_and(|(_, ticks)| ticks >= REST_TICKS);
        if rested
            && self.params.search_iterations > 0
            && (hip_in_robot - self.arm.point_in_root(&self.q)).norm() > self.params.contact_m
        {
            let budget = self.params.search_iterations as u32;
            if let Some(goal) = self.search(hip_in_robot, budget) {
                let first_rad = self.distance_to(&goal);
                self.goal = Some(Transit {
                    goal,
                    first_rad,
                    closest_rad: first_rad,
                    nearest_rad: first_rad,
                    since_nearer: 0,
                    wall_in_robot: self.arm.point_in_root(&self.q) + self.felt_offset,
                });
            }
        }
        self.contact(hip_in_robot)
    }

    /// Count the ticks the stylus has rested at `hip` (within [`REST_M`] of where it came
    /// to rest); a stylus that moves on restarts the count, the search and its goal.
    fn note_rest(&mut self, hip: &Point3<f64>) {
        match self.rest {
            Some((at, ticks)) if (hip - at).norm() <= REST_M => {
                self.rest = Some((at, ticks.saturating_add(1)));
            }
            _ => {
                self.forget_rest();
                self.rest = Some((*hip, 0));
            }
        }
    }

    /// One tick toward `goal` (a configuration within every range that reaches the
    /// stylus), within the tick's box `[lo, hi]`: along the straight line in joint space,
    /// as fast as every joint can still stop at its goal, made tangent to the held
    /// orientation and turned back toward it. A step that would turn the tool beyond its
    /// tolerance (there, or where a hold would bring it to rest) is tried again slower,
    /// down to braking. Whether the proxy is still on its way: false once it is there, or
    /// where no speed keeps the orientation, and the proxy is left where it was.
    fn transit(
        &mut self,
        goal: &ChainConfiguration,
        lo: &[f64; MAX_CHAIN_JOINTS],
        hi: &[f64; MAX_CHAIN_JOINTS],
    ) -> bool {
        if self.distance_to(goal) < REACHED_M {
            return false;
        }
        let allowed = match self.arm.orientation() {
            Orientation::Held { tolerance_rad } => {
                tolerance_rad.max(self.orientation_error_at(&self.q))
            }
            Orientation::Free => f64::INFINITY,
        };
        // Slower down to braking (0): the last is taken even where a hold from it would
        // not stop within every range, as the local step takes its braking.
        for slower in [1.0, 0.5, 0.25, 0.1, 0.0] {
            let next = self.transit_step(goal, lo, hi, slower);
            let (rest, within) = self.stop_from(&next, &[0.0; MAX_CHAIN_JOINTS]);
            // (The angle is 0 with the orientation free, within an infinite allowance.)
            let keeps = (within || slower == 0.0)
                && self.orientation_error_at(&next) <= allowed
                && self.orientation_error_at(&rest) <= allowed;
            if keeps {
                self.q = next;
                return true;
            }
        }
        false
    }

    /// The proxy's distance to `q`: the largest of the moving joints', radians.
    fn distance_to(&self, q: &ChainConfiguration) -> f64 {
        (0..self.arm.dof())
            .filter(|&k| self.free[k])
            .map(|k| (q[k] - self.q[k]).abs())
            .fold(0.0f64, f64::max)
    }

    /// The transit's step toward `goal` within `[lo, hi]`, at `slower` times the speed
    /// every joint could still stop from at its goal (nine tenths of its limits, the rest
    /// room for the orientation's correction).
    fn transit_step(
        &self,
        goal: &ChainConfiguration,
        lo: &[f64; MAX_CHAIN_JOINTS],
        hi: &[f64; MAX_CHAIN_JOINTS],
        slower: f64,
    ) -> ChainConfiguration {
        let dt = self.params.period_s;
        let n = self.arm.dof();
        // The line's rate (per second, of the way left): the slowest joint's, never past
        // the goal.
        let mut rate = 1.0 / dt;
        for (k, j) in self.arm.joints().iter().enumerate() {
            let d = (goal[k] - self.q[k]).abs();
            if self.free[k] && d > 0.0 {
                let speed = (0.9 * j.rate.max_velocity_rad_s)
                    .min((2.0 * 0.9 * j.rate.max_acceleration_rad_s2 * d).sqrt());
                rate = rate.min(slower * speed / d);
            }
        }
        let mut next = self.q;
        for k in 0..n {
            if self.free[k] {
                let mid = 0.5 * (lo[k] + hi[k]);
                let (a, b) = (mid + 0.9 * (lo[k] - mid), mid + 0.9 * (hi[k] - mid));
                next[k] = (self.q[k] + rate * dt * (goal[k] - self.q[k])).clamp(a, b);
            }
        }
        // The step made tangent to the held orientation, and turned back toward it: the
        // least change of the step that the tool's angular motion requires (the
        // orientation alone; the position is left free).
        let w = self.orientation_weight();
        if w > 0.0 {
            let mut jacobian = [[0.0; 6]; MAX_CHAIN_JOINTS];
            let tool = self.arm.jacobian(&self.q, &mut jacobian);
            let (_, e_w) = self.task_error(&tool, &Point3::from(tool.translation.vector));
            let column = |k: usize| {
                let c = &jacobian[k];
                Vector6::new(0.0, 0.0, 0.0, w * c[3], w * c[4], w * c[5])
            };
            // Turned back over CORRECTION_S: a hold, braking along the tick's motion,
            // carries the turn on for a while and must not carry it beyond the held
            // orientation.
            let e_w = e_w * (dt / CORRECTION_S).min(1.0);
            let mut e = Vector6::new(0.0, 0.0, 0.0, w * e_w.x, w * e_w.y, w * e_w.z);
            for k in (0..n).filter(|&k| self.free[k]) {
                e -= column(k) * (next[k] - self.q[k]);
            }
            let step = pinned_step(
                &column,
                &[1.0; MAX_CHAIN_JOINTS],
                self.free,
                e,
                1e-4,
                &next,
                lo,
                hi,
                [0.0; MAX_CHAIN_JOINTS],
            );
            for k in 0..n {
                if self.free[k] {
                    next[k] = (next[k] + step[k]).clamp(lo[k], hi[k]);
                }
            }
        }
        next
    }

    /// Where the proxy would come to rest from `next` (reached this tick), relative to a
    /// motion of `follow_rad` a tick, braking along its line at the acceleration limits
    /// (every joint slowing in proportion, the most limited at its limit); and whether
    /// every joint stays within its range on the way (with a tick's travel to spare).
    /// With no motion followed it is where a hold brings the proxy to rest.
    fn stop_from(
        &self,
        next: &ChainConfiguration,
        follow_rad: &ChainConfiguration,
    ) -> (ChainConfiguration, bool) {
        let dt = self.params.period_s;
        let mut time_s = 0.0f64;
        for (k, j) in self.arm.joints().iter().enumerate() {
            if self.free[k] {
                let v = (next[k] - self.tick_start[k] - follow_rad[k]) / dt;
                time_s = time_s.max(v.abs() / j.rate.max_acceleration_rad_s2);
            }
        }
        let (mut stop, mut within) = (*next, true);
        for (k, j) in self.arm.joints().iter().enumerate() {
            if self.free[k] {
                let travel = next[k] - self.tick_start[k] - follow_rad[k];
                stop[k] = next[k] + 0.5 * travel / dt * time_s;
                let spare = travel.abs();
                within &= stop[k] >= j.lower_rad + spare && stop[k] <= j.upper_rad - spare
                    || (stop[k] - next[k]).abs() <= spare;
            }
        }
        (stop, within)
    }

    /// The velocity over the tick that started at `start`.
    fn finish_tick(&mut self, start: &ChainConfiguration) {
        let dt = self.params.period_s;
        for ((v, q), q0) in self.velocity.iter_mut().zip(&self.q).zip(start) {
            *v = (q - q0) / dt;
        }
    }

    /// The angle between the tool's orientation at `q` and the held one, radians (0 when
    /// the orientation is free).
    pub fn orientation_error_at(&self, q: &ChainConfiguration) -> f64 {
        match self.arm.orientation() {
            Orientation::Held { .. } => {
                angle_between(&self.arm.tool_in_root(q).rotation, &self.held)
            }
            Orientation::Free => 0.0,
        }
    }

    /// The answer for the present configuration, with the stylus at `hip_in_robot`.
    pub(crate) fn contact(&self, hip_in_robot: &Point3<f64>) -> JointContact {
        let tool = self.arm.tool_in_root(&self.q);
        let proxy = Point3::from(tool.translation.vector);
        let mut active = SurfaceSet::EMPTY;
        for (k, j) in self.arm.joints().iter().enumerate() {
            if !self.free[k] {
                continue;
            }
            if self.q[k] <= j.lower_rad {
                active.insert(self.arm.joint_end(k, false));
            }
            if self.q[k] >= j.upper_rad {
                active.insert(self.arm.joint_end(k, true));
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
            felt_in_robot: proxy + self.felt_offset,
        }
    }

    /// Every joint's inverse weight in the least norm: weighted least norm (after Chan and
    /// Dubey), a joint weighs 1 + |dH/dq|, with H the joint-limit criterion
    /// range^2 / 4 (upper - q) (q - lower), so that it moves less as it nears an end of its
    /// range and the others take over smoothly, rather than all at once when it is pinned
    /// there. (Weighting only the joints moving toward an end, as Chan and Dubey do,
    /// switched the weights with the motion's sign from tick to tick: a period-2 jitter in
    /// the null space.)
    fn inverse_weights(&self) -> [f64; MAX_CHAIN_JOINTS] {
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
        inv_w
    }

    /// The spare motion toward the middle of the ranges over one tick, radians.
    fn centring(&self) -> [f64; MAX_CHAIN_JOINTS] {
        let mut centring = [0.0; MAX_CHAIN_JOINTS];
        if self.params.centring_rad_s > 0.0 {
            for (k, j) in self.arm.joints().iter().enumerate() {
                let half = 0.5 * (j.upper_rad - j.lower_rad);
                if self.free[k] && half.is_finite() && half > 0.0 {
                    let mid = 0.5 * (j.upper_rad + j.lower_rad);
                    centring[k] =
                        -self.params.centring_rad_s * self.params.period_s * (self.q[k] - mid)
                            / half;
                }
            }
        }
        centring
    }

    /// How much an orientation error counts against a position error, metres per radian:
    /// the parameter's weight with the orientation held, 0 when it is free.
    fn orientation_weight(&self) -> f64 {
        match self.arm.orientation() {
            Orientation::Held { .. } => self.params.orientation_weight_m_per_rad,
            Orientation::Free => 0.0,
        }
    }

    /// The task error toward `hip` from the tool at `tool`: the position error, metres,
    /// and the orientation error (the rotation vector that takes the tool's orientation to
    /// the held one; 0 when the orientation is free), radians.
    fn task_error(
        &self,
        tool: &nalgebra::Isometry3<f64>,
        hip: &Point3<f64>,
    ) -> (nalgebra::Vector3<f64>, nalgebra::Vector3<f64>) {
        let e_p = hip - Point3::from(tool.translation.vector);
        match self.arm.orientation() {
            Orientation::Held { .. } => (e_p, (self.held * tool.rotation.inverse()).scaled_axis()),
            Orientation::Free => (e_p, nalgebra::Vector3::zeros()),
        }
    }

    /// How far the stylus's motion since the last update, `moved_m` (robot frame), moves
    /// every joint, radians: the damped least squares of the position alone (the held
    /// orientation does not move); zero where it cannot be solved.
    fn follow_of(&self, moved_m: &nalgebra::Vector3<f64>) -> ChainConfiguration {
        let n = self.arm.dof();
        let mut jacobian = [[0.0; 6]; MAX_CHAIN_JOINTS];
        self.arm.jacobian(&self.q, &mut jacobian);
        let w = self.orientation_weight();
        let column = |k: usize| weighted_column(&jacobian[k], w);
        let inv_w = self.inverse_weights();
        let mut a = Matrix6::identity() * self.params.damping_m.powi(2);
        for k in (0..n).filter(|&k| self.free[k]) {
            let c = column(k);
            a += c * c.transpose() * inv_w[k];
        }
        let mut follow = [0.0; MAX_CHAIN_JOINTS];
        if let Some(chol) = a.cholesky() {
            let y = chol.solve(&Vector6::new(
                moved_m.x, moved_m.y, moved_m.z, 0.0, 0.0, 0.0,
            ));
            for k in (0..n).filter(|&k| self.free[k]) {
                follow[k] = inv_w[k] * column(k).dot(&y);
            }
        }
        follow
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
        let held = match self.arm.orientation() {
            Orientation::Held { tolerance_rad } => Some(tolerance_rad),
            Orientation::Free => None,
        };
        let w = self.orientation_weight();
        let (e_p, e_w) = self.task_error(&tool, hip);
        if e_p.norm() < 1e-9 && e_w.norm() < 1e-9 {
            return Step::Converged;
        }
        let e = task_vector(&e_p, &e_w, w);
        let column = |k: usize| weighted_column(&jacobian[k], w);
        let inv_w = self.inverse_weights();
        // The spare motion toward the middle of the ranges (first iteration of a tick).
        let centring = if centre {
            self.centring()
        } else {
            [0.0; MAX_CHAIN_JOINTS]
        };
        let step = pinned_step(
            &column, &inv_w, self.free, e, damping_m, &self.q, lo, hi, centring,
        );
        let mut next = self.q;
        for k in 0..n {
            if self.free[k] {
                next[k] = (self.q[k] + step[k]).clamp(lo[k], hi[k]);
            }
        }
        // A step is judged by where the proxy would come to rest from it (braking along
        // its line, relative to the stylus's motion): taken only if that is nearer the
        // task (or within a micrometre of it: the spare joints' drift), so that a proxy
        // never heads for the stylus faster than it can stop on it; and only if the tool
        // keeps its orientation within the tolerance (nor turns further beyond it) both
        // there and where a hold would bring it to rest, and that rest is within every
        // range. Else it is halved toward where the proxy is, up to four times. At the
        // boundary no step helps, and the proxy stays where it is instead of stepping
        // across a singularity and back on every tick.
        let still = [0.0; MAX_CHAIN_JOINTS];
        let judge = |q: &ChainConfiguration| {
            let (coming, _) = self.stop_from(q, &self.follow);
            let at = self.arm.tool_in_root(&coming);
            let (e_p, e_w) = self.task_error(&at, hip);
            let merit = e_p.norm_squared() + w * w * e_w.norm_squared();
            let (rest, within) = self.stop_from(q, &still);
            let angle = |q: &ChainConfiguration| {
                held.map_or(0.0, |_| {
                    angle_between(&self.arm.tool_in_root(q).rotation, &self.held)
                })
            };
            (merit, angle(q).max(angle(&rest)), within)
        };
        let (before, angle_before, within_before) = judge(&self.q);
        let allowed = held.map_or(f64::INFINITY, |t| t.max(angle_before));
        let mut accepted = false;
        for _ in 0..5 {
            let (after, angle_after, within_after) = judge(&next);
            if angle_after <= allowed
                && (within_after || !within_before)
                && (after <= before || after <= CONVERGED_M * CONVERGED_M)
            {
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
        let moved = (0..n).any(|k| next[k] != self.q[k]);
        self.q = next;
        if moved {
            Step::Taken
        } else {
            Step::Converged
        }
    }
}
