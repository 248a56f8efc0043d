//! The nearest configuration within every limit: the last guard before a joint command
//! leaves for the robot.

use super::joints::Actuated;
use super::limit::Limit;
use super::model::ArmModel;
use super::surface::Side;

/// Limits count as holding within this slack, radians.
const TOLERANCE_RAD: f64 = 1e-12;

/// The configuration nearest to `q` (Euclidean in joint space) that satisfies every limit
/// of `arm`; `q` itself when it already does. Non-finite entries are replaced by the
/// middle of the joint's range first. Never allocates.
pub fn project_to_limits<A: ArmModel + ?Sized>(arm: &A, q: &Actuated) -> Actuated {
    let mut q = *q;
    let limits = arm.limits();
    for (k, value) in q.iter_mut().enumerate() {
        if !value.is_finite() {
            *value = middle_of_range(arm, k);
        }
    }
    if holds(arm, &q) {
        return q;
    }
    // Each limit is a half-space a.q <= b; the projection onto their intersection has one,
    // two or three active constraints. Try every combination and keep the nearest point
    // that satisfies all limits.
    let n = limits.len();
    let half = |l: &Limit| {
        let a = arm.joint_affine(l.joint);
        match l.side {
            // value >= bound  <=>  -c.q <= offset - bound
            Side::Min => (a.coefficients.map(|c| -c), a.offset_rad - l.bound_rad),
            // value <= bound  <=>  c.q <= bound - offset
            Side::Max => (a.coefficients, l.bound_rad - a.offset_rad),
        }
    };
    // Usually one limit is violated and its plane holds the answer: the projection onto
    // a half-space the polytope lies in is the nearest point when it is feasible.
    for l in limits {
        if arm.slack(l, &q) < -TOLERANCE_RAD {
            let (a, b) = half(l);
            let candidate = onto_planes(&q, &[a], &[b]);
            if holds(arm, &candidate) {
                return candidate;
            }
        }
    }
    let mut best: Option<(f64, Actuated)> = None;
    let mut consider = |candidate: Actuated| {
        if holds(arm, &candidate) {
            let d: f64 = (0..3).map(|k| (candidate[k] - q[k]).powi(2)).sum();
            if best.is_none_or(|(bd, _)| d < bd) {
                best = Some((d, candidate));
            }
        }
    };
    for i in 0..n {
        let (a, b) = half(&limits[i]);
        consider(onto_planes(&q, &[a], &[b]));
        for j in i + 1..n {
            let (c, d) = half(&limits[j]);
            consider(onto_planes(&q, &[a, c], &[b, d]));
            for third in &limits[j + 1..] {
                let (e, f) = half(third);
                consider(onto_planes(&q, &[a, c, e], &[b, d, f]));
            }
        }
    }
    best.map_or_else(|| middle(arm), |(_, c)| c)
}

/// The configuration within every limit nearest to the inverse kinematics of `position`
/// (robot frame, metres); for a non-finite position, the middle of the ranges.
pub fn feasible_configuration_near<A: ArmModel + ?Sized>(
    arm: &A,
    position: &nalgebra::Point3<f64>,
) -> Actuated {
    let q = arm
        .inverse(position)
        .map_or([f64::NAN; 3], |ik| ik.angles.actuated());
    project_to_limits(arm, &q)
}

/// A configuration to start a proxy from: arm half raised, within the limits.
pub fn home_configuration<A: ArmModel + ?Sized>(arm: &A) -> Actuated {
    project_to_limits(arm, &arm.home())
}

/// Whether `q` is finite and satisfies every limit of `arm` within `tolerance_rad`.
pub(crate) fn within_limits<A: ArmModel + ?Sized>(
    arm: &A,
    q: &Actuated,
    tolerance_rad: f64,
) -> bool {
    q.iter().all(|x| x.is_finite())
        && arm
            .limits()
            .iter()
            .all(|l| arm.slack(l, q) >= -tolerance_rad)
}

fn holds<A: ArmModel + ?Sized>(arm: &A, q: &Actuated) -> bool {
    within_limits(arm, q, TOLERANCE_RAD)
}

fn middle_of_range<A: ArmModel + ?Sized>(arm: &A, k: usize) -> f64 {
    let b = super::model::actuated_box(arm);
    0.5 * (b[k].lo + b[k].hi)
}

fn middle<A: ArmModel + ?Sized>(arm: &A) -> Actuated {
    [0, 1, 2].map(|k| middle_of_range(arm, k))
}

/// The point nearest to `q` on the planes `a_i . x = b_i` (one to three of them), by the
/// normal equations of the Gram matrix; NaN where the planes are dependent.
fn onto_planes(q: &Actuated, a: &[[f64; 3]], b: &[f64]) -> Actuated {
    let dot = |x: &[f64; 3], y: &[f64; 3]| x[0] * y[0] + x[1] * y[1] + x[2] * y[2];
    let m = a.len();
    // Solve G lambda = r, G = A A^T, r = b - A q; then x = q + A^T lambda.
    let mut g = [[0.0; 3]; 3];
    let mut r = [0.0; 3];
    for i in 0..m {
        for j in 0..m {
            g[i][j] = dot(&a[i], &a[j]);
        }
        r[i] = b[i] - dot(&a[i], q);
    }
    let lambda = solve(&g, &r, m);
    let mut x = *q;
    for i in 0..m {
        for k in 0..3 {
            x[k] += a[i][k] * lambda[i];
        }
    }
    x
}

/// Solve the leading `m x m` system by Gaussian elimination with partial pivoting.
fn solve(g: &[[f64; 3]; 3], r: &[f64; 3], m: usize) -> [f64; 3] {
    let (mut g, mut r) = (*g, *r);
    for c in 0..m {
        let p = (c..m)
            .max_by(|&i, &j| g[i][c].abs().total_cmp(&g[j][c].abs()))
            .unwrap_or(c);
        if g[p][c].abs() < 1e-12 {
            return [f64::NAN; 3];
        }
        g.swap(c, p);
        r.swap(c, p);
        let pivot_row = g[c];
        for i in c + 1..m {
            let f = g[i][c] / pivot_row[c];
            for (gik, gck) in g[i][c..m].iter_mut().zip(&pivot_row[c..m]) {
                *gik -= f * gck;
            }
            r[i] -= f * r[c];
        }
    }
    let mut x = [0.0; 3];
    for c in (0..m).rev() {
        let s: f64 = (c + 1..m).map(|k| g[c][k] * x[k]).sum();
        x[c] = (r[c] - s) / g[c][c];
    }
    x
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::arm::LevelledArm;

    #[test]
    fn projection_is_the_nearest_feasible_configuration() {
        let arm = LevelledArm::youbot();
        let d = f64::to_radians;
        // Inside: unchanged.
        let q = [d(10.0), d(20.0), d(30.0)];
        assert_eq!(project_to_limits(&arm, &q), q);
        // Beyond A1 only: theta1 clamped.
        let p = project_to_limits(&arm, &[d(175.0), d(20.0), d(30.0)]);
        assert!((p[0] - d(170.0)).abs() < 1e-12 && (p[1] - d(20.0)).abs() < 1e-12);
        // Beyond A4min (theta2 + theta3 > 192.5 deg) with both in range: moved along (1, 1).
        let p = project_to_limits(&arm, &[0.0, d(80.0), d(140.0)]);
        assert!((p[1] + p[2] - d(192.5)).abs() < 1e-9);
        assert!(((p[1] - d(80.0)) - (p[2] - d(140.0))).abs() < 1e-9);
        // Brute force on a grid: nothing feasible is nearer.
        let q = [d(-200.0), d(-80.0), d(-20.0)];
        let p = project_to_limits(&arm, &q);
        let dist = |x: &Actuated| (0..3).map(|k| (x[k] - q[k]).powi(2)).sum::<f64>();
        for a in (-170..=170).step_by(10) {
            for b in (-65..=90).step_by(5) {
                for c in (0..=150).step_by(5) {
                    let x = [d(a as f64), d(b as f64), d(c as f64)];
                    if holds(&arm, &x) {
                        assert!(dist(&x) >= dist(&p) - 1e-12);
                    }
                }
            }
        }
        // Non-finite input still gives a configuration within the limits.
        let p = project_to_limits(&arm, &[f64::NAN, f64::INFINITY, 0.1]);
        assert!(holds(&arm, &p));
    }
}
