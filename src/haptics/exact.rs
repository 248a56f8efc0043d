//! The exact renderer: no samples. The proxy is a configuration in joint space that moves
//! towards the HIP by constrained Gauss-Newton steps and stops on the analytic boundary of
//! the feasible set, which is the image of the faces of a polytope in joint space.
//!
//! Each step solves `min |J dq - e|` (e = HIP - proxy) with the limits that are active
//! held as equalities (an active set: a limit is released when the step would leave it
//! inwards), caps the Cartesian step, and stops at the first limit in the way (ratio
//! test; the IK branch by bisection). When the HIP is reachable along a free straight
//! path, the proxy goes straight to it. Its proxy is the locally closest point of the
//! boundary, so it is the ground truth the sampled renderer is measured against.
//!
//! The base angle theta1 moves by at most `max_base_step_rad` per tick, so that the
//! configuration, and the command made of it, is continuous: two more half-spaces of
//! joint space hold it within that of where the tick began. Without them a proxy on the
//! A1 axis (where theta1 moves the point by nothing and the Gauss-Newton step does not
//! turn it) turned 46 degrees a tick once it came free, and a HIP passing the axis, or
//! the thin end of the wedge between the 2 mm checks, made the straight-path shortcut
//! turn theta1 by up to 340 degrees at once. A straight path whose ends are more than half
//! a turn apart in theta1 is therefore not free, a HIP further than the budget is
//! approached in joint space, and a proxy on the axis turns on the spot.

use nalgebra::{Matrix3, Point3, Vector3};

use super::base::{base_range, base_target, HALF_TURN_SLACK_RAD};
use super::renderer::{Contact, ProxyState, Renderer};
use crate::arm::{
    feasible_configuration_near, home_configuration, Actuated, ArmModel, Side, Surface, SurfaceSet,
};

/// Parameters of the exact renderer.
#[derive(Clone, Debug, PartialEq)]
pub struct ExactParams {
    /// Longest Cartesian step of one iteration, metres. Default 5 mm.
    pub max_step_m: f64,
    /// Iterations per tick at most. Default 16.
    pub max_iterations: usize,
    /// Spacing of the reachability checks along a free path, metres. Default 2 mm.
    pub free_check_m: f64,
    /// Largest change of the base angle theta1 in one tick, radians (infinity: no limit).
    /// Default 1 degree, 17 rad/s at 1 kHz: it only binds near the A1 axis.
    pub max_base_step_rad: f64,
}

impl Default for ExactParams {
    fn default() -> Self {
        ExactParams {
            max_step_m: 0.005,
            max_iterations: 16,
            free_check_m: 0.002,
            max_base_step_rad: 1f64.to_radians(),
        }
    }
}

/// Most limits an arm may have here.
const MAX_LIMITS: usize = 16;

/// The label of the base-step budget's half-spaces, which are never reported active.
const BUDGET_LABEL: Surface = Surface::A1Min;
/// The two half-spaces that hold theta1 within the tick's budget follow the limits.
const BUDGET_HALVES: usize = 2;
/// Largest joint step of one iteration, radians.
const MAX_JOINT_STEP_RAD: f64 = 0.05;
/// A limit counts as active within this slack, radians.
const ACTIVE_RAD: f64 = 1e-9;
/// Turning theta1 that moves the proxy by no more than this is turning on the spot (on the
/// A1 axis, where the branch margin holds the proxy), metres.
const ON_THE_SPOT_M: f64 = 1e-7;

/// `a x = b` by Gaussian elimination with partial pivoting, None if `a` is singular: what
/// `a.lu().solve(b)` gives, operation for operation (the same numbers: its `y + (-p) x`
/// updates are these `y - p x`), without the generic decomposition's overhead (it runs
/// several times a tick).
pub(super) fn solve_lu(a: &Matrix3<f64>, b: &Vector3<f64>) -> Option<Vector3<f64>> {
    // Rows of the decomposition: U on and above the diagonal, L's multipliers below it.
    let mut m = [
        [a[(0, 0)], a[(0, 1)], a[(0, 2)]],
        [a[(1, 0)], a[(1, 1)], a[(1, 2)]],
        [a[(2, 0)], a[(2, 1)], a[(2, 2)]],
    ];
    let mut x = [b[0], b[1], b[2]];
    // Column i: the first row of largest magnitude on or below the diagonal is the pivot
    // (the row swap applies to b as well); eliminate below it, skip a zero column.
    let mut eliminate = |m: &mut [[f64; 3]; 3], i: usize| {
        let mut piv = i;
        for r in i + 1..3 {
            if m[r][i].abs() > m[piv][i].abs() {
                piv = r;
            }
        }
        let diag = m[piv][i];
        if diag == 0.0 {
            return;
        }
        m.swap(i, piv);
        x.swap(i, piv);
        let inv_diag = 1.0 / diag;
        for r in i + 1..3 {
            m[r][i] *= inv_diag;
            for c in i + 1..3 {
                m[r][c] -= m[i][c] * m[r][i];
            }
        }
    };
    eliminate(&mut m, 0);
    eliminate(&mut m, 1);
    // Forward substitution with L (unit diagonal), then back substitution with U.
    x[1] -= x[0] * m[1][0];
    x[2] -= x[0] * m[2][0];
    x[2] -= x[1] * m[2][1];
    for i in (0..3).rev() {
        if m[i][i] == 0.0 {
            return None;
        }
        x[i] /= m[i][i];
        for r in 0..i {
            x[r] -= x[i] * m[r][i];
        }
    }
    Some(Vector3::new(x[0], x[1], x[2]))
}

/// The exact, sample-free renderer.
pub struct ExactRenderer<'a, A: ArmModel + ?Sized> {
    arm: &'a A,
    /// Each limit as `a . q <= b`, with its surface; then, at `count` and `count + 1`,
    /// the tick's budget for theta1 (never reported as a surface).
    halves: [(Surface, [f64; 3], f64); MAX_LIMITS + BUDGET_HALVES],
    count: usize,
    /// The range of theta1.
    base_range: (f64, f64),
    params: ExactParams,
    q: Actuated,
    proxy: Point3<f64>,
}

impl<'a, A: ArmModel + ?Sized> std::fmt::Debug for ExactRenderer<'a, A> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ExactRenderer")
            .field("params", &self.params)
            .field("proxy", &self.proxy)
            .finish_non_exhaustive()
    }
}

impl<'a, A: ArmModel + ?Sized> ExactRenderer<'a, A> {
    /// An exact renderer for `arm`.
    pub fn new(arm: &'a A, params: ExactParams) -> Self {
        let mut halves = [(BUDGET_LABEL, [0.0; 3], 0.0); MAX_LIMITS + BUDGET_HALVES];
        let mut count = 0;
        for l in arm.limits().iter().take(MAX_LIMITS) {
            let a = arm.joint_affine(l.joint);
            halves[count] = match l.side {
                Side::Min => (
                    l.surface,
                    a.coefficients.map(|c| -c),
                    a.offset_rad - l.bound_rad,
                ),
                Side::Max => (l.surface, a.coefficients, l.bound_rad - a.offset_rad),
            };
            count += 1;
        }
        let q = home_configuration(arm);
        ExactRenderer {
            arm,
            halves,
            count,
            base_range: base_range(arm),
            params,
            proxy: arm.forward(&q),
            q,
        }
    }

    fn slack(&self, k: usize, q: &Actuated) -> f64 {
        let (_, a, b) = &self.halves[k];
        b - (a[0] * q[0] + a[1] * q[1] + a[2] * q[2])
    }

    /// The closest point of the boundary to `target` that the proxy reaches from `start`
    /// (robot frame): the ground truth for measurements. Returns the point and the
    /// surfaces active there.
    pub fn project_from(
        &mut self,
        start: &Point3<f64>,
        target: &Point3<f64>,
    ) -> (Point3<f64>, SurfaceSet) {
        // Not a servo tick: the closest point however far theta1 has to turn.
        let budget = std::mem::replace(&mut self.params.max_base_step_rad, f64::INFINITY);
        self.reset(start);
        let mut contact = self.update(target);
        for _ in 0..64 {
            let before = contact.proxy_in_robot;
            contact = self.update(target);
            if (contact.proxy_in_robot - before).norm() < 1e-12 {
                break;
            }
        }
        self.params.max_base_step_rad = budget;
        (contact.proxy_in_robot, contact.active)
    }

    fn free_path_to(&self, hip: &Point3<f64>) -> Option<Actuated> {
        let ik = self.arm.inverse_near(hip, &self.q).ok()?;
        if !ik.is_reachable() {
            return None;
        }
        let length = (hip - self.proxy).norm();
        let checks = (length / self.params.free_check_m).ceil();
        if checks > 64.0 {
            return None;
        }
        for k in 1..checks as usize {
            let t = k as f64 / checks;
            let p = self.proxy + (hip - self.proxy) * t;
            if !self
                .arm
                .inverse_near(&p, &self.q)
                .is_ok_and(|ik| ik.is_reachable())
            {
                return None;
            }
        }
        Some(ik.angles.actuated())
    }

    /// The least-squares step with the limits in `active` (bit k for half k) held.
    fn step(&self, j: &Matrix3<f64>, e: &Vector3<f64>, active: u32) -> Vector3<f64> {
        // Orthonormal basis of the active normals (Gram-Schmidt), then the projector.
        let mut basis = [Vector3::zeros(); 3];
        let mut rank = 0;
        for k in 0..self.count + BUDGET_HALVES {
            if active & (1 << k) == 0 {
                continue;
            }
            let mut a = Vector3::from(self.halves[k].1);
            for b in basis.iter().take(rank) {
                a -= b * b.dot(&a);
            }
            if let Some(a) = a.try_normalize(1e-9) {
                if rank < 3 {
                    basis[rank] = a;
                    rank += 1;
                }
            }
        }
        if rank >= 3 {
            return Vector3::zeros();
        }
        let mut p = Matrix3::identity();
        for b in basis.iter().take(rank) {
            p -= b * b.transpose();
        }
        let jp = j * p;
        // Damped least squares: at the stretched singularity two columns of J are
        // parallel, and an undamped step would swing the joints along the null direction.
        let scale = (j.transpose() * j).trace().max(1e-12);
        let normal = jp.transpose() * jp + Matrix3::identity() * (1e-6 * scale);
        let rhs = jp.transpose() * e;
        match solve_lu(&normal, &rhs) {
            Some(y) => p * y,
            None => Vector3::zeros(),
        }
    }
}

impl<'a, A: ArmModel + ?Sized> Renderer for ExactRenderer<'a, A> {
    fn name(&self) -> &'static str {
        "exact"
    }

    fn reset(&mut self, proxy_in_robot: &Point3<f64>) {
        self.q = feasible_configuration_near(self.arm, proxy_in_robot);
        self.proxy = self.arm.forward(&self.q);
    }

    fn update(&mut self, hip_in_robot: &Point3<f64>) -> Contact {
        let hip = if hip_in_robot.coords.iter().all(|c| c.is_finite()) {
            *hip_in_robot
        } else {
            self.proxy
        };
        let mut blocked_by_branch = false;
        // This tick's budget for theta1, as two half-spaces after the limits.
        let (theta1, budget) = (self.q[0], self.params.max_base_step_rad);
        self.halves[self.count] = (BUDGET_LABEL, [1.0, 0.0, 0.0], theta1 + budget);
        self.halves[self.count + 1] = (BUDGET_LABEL, [-1.0, 0.0, 0.0], budget - theta1);
        let halves = self.count + BUDGET_HALVES;
        // A straight path that stays in the feasible set turns theta1 the short way round,
        // by less than half a turn; one whose ends are further apart than that in theta1
        // went across the wedge, where it is thinner than the checks' spacing (or through
        // the axis), and is not free.
        let free = self
            .free_path_to(&hip)
            .filter(|q| (q[0] - theta1).abs() <= std::f64::consts::PI + HALF_TURN_SLACK_RAD);
        if let Some(q) = free.filter(|q| (q[0] - theta1).abs() <= budget) {
            self.q = q;
        } else if let Some(q) = free {
            // The HIP is reachable along a straight line, but its configuration is further
            // than the budget in theta1: the HIP has passed the A1 axis, where a short move
            // turns theta1 a long way. Go towards it in joint space instead, where the
            // straight path stays within the limits (they are half-spaces) and turns
            // theta1 through its range, never across the wedge; only the branch margin
            // (the axis) can be in the way.
            let from = self.q;
            let at = |s: f64| [0, 1, 2].map(|k| from[k] + s * (q[k] - from[k]));
            let (mut lo, mut hi) = (0.0, budget / (q[0] - theta1).abs());
            if self.arm.branch_margin_m(&at(hi)) < 0.0 {
                for _ in 0..40 {
                    let mid = 0.5 * (lo + hi);
                    if self.arm.branch_margin_m(&at(mid)) >= 0.0 {
                        lo = mid;
                    } else {
                        hi = mid;
                    }
                }
                hi = lo;
            }
            self.q = at(hi);
        } else {
            for _ in 0..self.params.max_iterations {
                let p = self.arm.forward(&self.q);
                let e = hip - p;
                if e.norm() < 1e-10 {
                    break;
                }
                let jc = self.arm.jacobian(&self.q);
                let j = Matrix3::from_columns(&[
                    Vector3::from(jc[0]),
                    Vector3::from(jc[1]),
                    Vector3::from(jc[2]),
                ]);
                let mut active = 0u32;
                for k in 0..halves {
                    if self.slack(k, &self.q) <= ACTIVE_RAD {
                        active |= 1 << k;
                    }
                }
                let mut dq = self.step(&j, &e, active);
                // Release limits the step would leave inwards, one at a time.
                for _ in 0..halves {
                    let mut released = false;
                    for k in 0..halves {
                        if active & (1 << k) == 0 {
                            continue;
                        }
                        let trial = self.step(&j, &e, active & !(1 << k));
                        let a = Vector3::from(self.halves[k].1);
                        if a.dot(&trial) < -1e-15 {
                            active &= !(1 << k);
                            dq = trial;
                            released = true;
                            break;
                        }
                    }
                    if !released {
                        break;
                    }
                }
                let cartesian = (j * dq).norm();
                if cartesian > self.params.max_step_m {
                    dq *= self.params.max_step_m / cartesian;
                }
                let joint = dq.amax();
                if joint > MAX_JOINT_STEP_RAD {
                    dq *= MAX_JOINT_STEP_RAD / joint;
                }
                // Ratio test against the inactive limits.
                let mut t = 1.0f64;
                for k in 0..halves {
                    if active & (1 << k) != 0 {
                        continue;
                    }
                    let a = self.halves[k].1;
                    let rate = a[0] * dq[0] + a[1] * dq[1] + a[2] * dq[2];
                    if rate > 0.0 {
                        t = t.min(self.slack(k, &self.q).max(0.0) / rate);
                    }
                }
                let at =
                    |t: f64, q: &Actuated| [q[0] + t * dq[0], q[1] + t * dq[1], q[2] + t * dq[2]];
                if self.arm.branch_margin_m(&at(t, &self.q)) < 0.0 {
                    blocked_by_branch = true;
                    let (mut lo, mut hi) = (0.0, t);
                    for _ in 0..40 {
                        let mid = 0.5 * (lo + hi);
                        if self.arm.branch_margin_m(&at(mid, &self.q)) >= 0.0 {
                            lo = mid;
                        } else {
                            hi = mid;
                        }
                    }
                    t = lo;
                }
                let next = at(t, &self.q);
                let moved = (t * dq).norm();
                self.q = next;
                if moved < 1e-13 {
                    break;
                }
            }
        }
        self.proxy = self.arm.forward(&self.q);
        // On the axis theta1 moves the proxy by nothing, so the steps above never turn it
        // (its column of the Jacobian vanishes) and a proxy held there by the branch margin
        // would stay facing the way it came while the HIP goes round. Turn it on the spot
        // towards the HIP's base angle, the short way, within the budget.
        if let Some(target) = base_target(self.arm, &hip, self.q[0], self.base_range) {
            let mut turned = self.q;
            turned[0] = target.clamp(theta1 - budget, theta1 + budget);
            if turned != self.q {
                let there = self.arm.forward(&turned);
                if (there - self.proxy).norm() <= ON_THE_SPOT_M {
                    self.q = turned;
                    self.proxy = there;
                }
            }
        }
        let mut active = SurfaceSet::EMPTY;
        for k in 0..self.count {
            if self.slack(k, &self.q) <= ACTIVE_RAD {
                active.insert(self.halves[k].0);
            }
        }
        let gap = self.proxy - hip;
        let touching = !active.is_empty() || blocked_by_branch;
        let state = if touching {
            ProxyState::Contact
        } else {
            ProxyState::Free
        };
        let normal = if touching {
            gap.try_normalize(1e-12).unwrap_or_else(Vector3::zeros)
        } else {
            Vector3::zeros()
        };
        Contact {
            proxy_in_robot: self.proxy,
            proxy_angles: self.arm.angles(&self.q),
            state,
            normal_in_robot: normal,
            active,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// `solve_lu` against nalgebra's decomposition, bit for bit (any NaN for a NaN).
    fn agrees(a: Matrix3<f64>, b: Vector3<f64>) -> std::result::Result<(), String> {
        let (ours, theirs) = (solve_lu(&a, &b), a.lu().solve(&b));
        let same = match (ours, theirs) {
            (Some(x), Some(y)) => x
                .iter()
                .zip(y.iter())
                .all(|(p, q)| p.to_bits() == q.to_bits() || (p.is_nan() && q.is_nan())),
            (None, None) => true,
            _ => false,
        };
        if same {
            Ok(())
        } else {
            Err(format!("{a} {b}: {ours:?} vs {theirs:?}"))
        }
    }

    proptest! {
        #[test]
        fn solve_lu_is_nalgebras_lu(
            entries in proptest::array::uniform9(-10.0f64..10.0),
            rhs in proptest::array::uniform3(-10.0f64..10.0),
            zeros in 0u16..512,
        ) {
            // Some entries zero, for the pivoting and the singular cases.
            let mut entries = entries;
            for (k, e) in entries.iter_mut().enumerate() {
                if zeros & (1 << k) != 0 {
                    *e = 0.0;
                }
            }
            let a = Matrix3::from_column_slice(&entries);
            let b = Vector3::from(rhs);
            prop_assert!(agrees(a, b).is_ok(), "{}", agrees(a, b).unwrap_err());
            // Symmetric and damped, as the renderer's normal equations are.
            let n = a.transpose() * a + Matrix3::identity() * 1e-6;
            prop_assert!(agrees(n, b).is_ok(), "{}", agrees(n, b).unwrap_err());
        }
    }

    #[test]
    fn solve_lu_handles_ties_and_non_finite_entries() {
        let b = Vector3::new(1.0, -2.0, 3.0);
        for a in [
            Matrix3::new(1.0, 2.0, 3.0, -1.0, 5.0, 6.0, 1.0, 8.0, 10.0),
            Matrix3::new(0.0, 2.0, 3.0, 0.0, 5.0, 6.0, 0.0, 8.0, 10.0),
            Matrix3::new(2.0, 1.0, 1.0, -2.0, 3.0, 1.0, 2.0, 1.0, 4.0),
            Matrix3::zeros(),
            Matrix3::new(f64::NAN, 1.0, 0.0, 1.0, 2.0, 0.0, 0.0, 0.0, 1.0),
            Matrix3::new(f64::INFINITY, 1.0, 0.0, 1.0, 2.0, 0.0, 0.0, 0.0, 1.0),
        ] {
            agrees(a, b).unwrap();
        }
    }
}
