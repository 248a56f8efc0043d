//! The nearest step within a few half-spaces: how the cloud proxy moves in contact.
//!
//! In contact, each limit surface near the proxy is one half-space of steps, `a . step >=
//! b`: to first order, the steps that keep the proxy at least r1 from that surface's
//! offset points (a, the inward unit normal; b = r1 - D, D the proxy's distance from the
//! surface now). The proxy takes the step nearest to the HIP among those that satisfy
//! every one of them at once, as a god-object does with the planes it touches (Zilles and
//! Salisbury). Where two surfaces meet at a convex edge that step slides along the edge
//! and where three meet it stays in the corner, rather than answering each surface in
//! turn, which flips the proxy from one side of the edge to the other on every tick.

use nalgebra::{Matrix3, Vector3};

use super::exact::solve_lu;

/// Most half-spaces a step is held by: the surfaces within one step of the proxy.
pub(crate) const MAX_HALF_SPACES: usize = 4;

/// A violation or a residual below this is none, metres.
const SLACK_M: f64 = 1e-12;

/// The steps `normal . step >= offset`.
#[derive(Copy, Clone, Debug, PartialEq)]
pub(crate) struct HalfSpace {
    /// Unit, pointing into the allowed side.
    pub normal: Vector3<f64>,
    /// How far along `normal` the step must go at least, metres (negative: how far
    /// against it it may go).
    pub offset: f64,
}

impl HalfSpace {
    fn holds(&self, step: &Vector3<f64>) -> bool {
        self.normal.dot(step) >= self.offset - SLACK_M
    }
}

/// The step nearest to a target within some half-spaces.
#[derive(Copy, Clone, Debug, PartialEq)]
pub(crate) struct Projection {
    /// The step.
    pub step: Vector3<f64>,
    /// Which half-spaces hold it on their boundary (bit i for the i-th).
    pub active: u8,
}

impl Projection {
    /// The step split into the part that the active half-spaces fix (its component in the
    /// span of their normals) and the part that slides along all of them (on one plane,
    /// its tangential part; on two, along their line; in a corner, nothing).
    pub fn split(&self, halves: &[HalfSpace]) -> (Vector3<f64>, Vector3<f64>) {
        let mut normals = halves
            .iter()
            .enumerate()
            .filter(|(i, _)| self.active & (1 << i) != 0)
            .map(|(_, h)| h.normal);
        let slide = match (normals.next(), normals.next(), normals.next()) {
            (None, _, _) => self.step,
            (Some(a), None, _) => self.step - a * a.dot(&self.step),
            (Some(a), Some(b), None) => match a.cross(&b).try_normalize(1e-9) {
                Some(along) => along * along.dot(&self.step),
                // Parallel planes: one of them.
                None => self.step - a * a.dot(&self.step),
            },
            _ => Vector3::zeros(),
        };
        (self.step - slide, slide)
    }
}

/// The step nearest to `target` among those in every one of `halves` (at most
/// [`MAX_HALF_SPACES`]); the KKT point of `min |step - target|^2`, found by trying the
/// active sets of up to three half-spaces in order of size. If rounding leaves none
/// (nearly parallel planes), the feasible candidate nearest to the target, and failing
/// that the step onto the most violated half-space alone.
pub(crate) fn nearest_step(target: &Vector3<f64>, halves: &[HalfSpace]) -> Projection {
    let halves = &halves[..halves.len().min(MAX_HALF_SPACES)];
    if halves.iter().all(|h| h.holds(target)) {
        return Projection {
            step: *target,
            active: 0,
        };
    }
    let n = halves.len();
    let mut fallback: Option<(f64, Projection)> = None;
    for size in 1..=3.min(n) {
        for mask in 1u8..(1 << n) {
            if mask.count_ones() as usize != size {
                continue;
            }
            let Some((step, multipliers_ok)) = on_planes(target, halves, mask) else {
                continue;
            };
            if !halves.iter().all(|h| h.holds(&step)) {
                continue;
            }
            let found = Projection { step, active: mask };
            if multipliers_ok {
                return found;
            }
            let miss = (step - target).norm_squared();
            if fallback.is_none_or(|(best, _)| miss < best) {
                fallback = Some((miss, found));
            }
        }
    }
    if let Some((_, found)) = fallback {
        return found;
    }
    let (i, worst) = halves
        .iter()
        .enumerate()
        .min_by(|a, b| {
            let slack = |h: &HalfSpace| h.normal.dot(target) - h.offset;
            slack(a.1).total_cmp(&slack(b.1))
        })
        .expect("a violated half-space exists");
    Projection {
        step: target + worst.normal * (worst.offset - worst.normal.dot(target)),
        active: 1 << i,
    }
}

/// The step nearest to `target` on the boundary planes of the half-spaces in `mask`, and
/// whether its multipliers are all non-negative (each plane pushes the step, none pulls);
/// None if the planes do not meet in a line or a point.
fn on_planes(
    target: &Vector3<f64>,
    halves: &[HalfSpace],
    mask: u8,
) -> Option<(Vector3<f64>, bool)> {
    // step = target + sum l_i a_i with a_j . step = b_j: the Gram system G l = b - A target,
    // padded to 3 x 3 with the identity.
    let mut chosen = [Vector3::zeros(); 3];
    let mut offsets = [0.0; 3];
    let mut m = 0;
    for (i, h) in halves.iter().enumerate() {
        if mask & (1 << i) != 0 {
            chosen[m] = h.normal;
            offsets[m] = h.offset;
            m += 1;
        }
    }
    let mut gram = Matrix3::identity();
    let mut rhs = Vector3::zeros();
    for i in 0..m {
        for j in 0..m {
            gram[(i, j)] = chosen[i].dot(&chosen[j]);
        }
        rhs[i] = offsets[i] - chosen[i].dot(target);
    }
    // Planes that nearly coincide or meet in no point: not this set.
    if gram.determinant().abs() < 1e-9 {
        return None;
    }
    let l = solve_lu(&gram, &rhs)?;
    let mut step = *target;
    for i in 0..m {
        step += chosen[i] * l[i];
    }
    let pushes = (0..m).all(|i| l[i] >= -SLACK_M);
    step.iter().all(|v| v.is_finite()).then_some((step, pushes))
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn half(normal: [f64; 3], offset: f64) -> HalfSpace {
        HalfSpace {
            normal: Vector3::from(normal).normalize(),
            offset,
        }
    }

    /// The nearest feasible step by brute force: a fine grid round the candidate, and
    /// the exact projections onto single planes, edges and corners are among them.
    fn brute_force(target: &Vector3<f64>, halves: &[HalfSpace]) -> f64 {
        let mut best = f64::INFINITY;
        let steps = 20;
        for i in -steps..=steps {
            for j in -steps..=steps {
                for k in -steps..=steps {
                    let s = Vector3::new(i as f64, j as f64, k as f64) * (4.0 / steps as f64);
                    if halves.iter().all(|h| h.normal.dot(&s) >= h.offset) {
                        best = best.min((s - target).norm());
                    }
                }
            }
        }
        best
    }

    #[test]
    fn a_target_inside_is_the_step() {
        let halves = [half([0.0, 0.0, 1.0], -1.0)];
        let p = nearest_step(&Vector3::new(0.3, 0.2, 0.0), &halves);
        assert_eq!(p.step, Vector3::new(0.3, 0.2, 0.0));
        assert_eq!(p.active, 0);
    }

    #[test]
    fn two_planes_of_a_convex_edge_hold_the_step_on_the_edge() {
        // The floor z >= 0 and the wall x <= 0; the target is beyond both.
        let halves = [half([0.0, 0.0, 1.0], 0.0), half([-1.0, 0.0, 0.0], 0.0)];
        let p = nearest_step(&Vector3::new(1.0, 0.5, -1.0), &halves);
        assert!(
            (p.step - Vector3::new(0.0, 0.5, 0.0)).norm() < 1e-12,
            "{p:?}"
        );
        assert_eq!(p.active, 0b11);
        let (fixed, slide) = p.split(&halves);
        assert!((slide - Vector3::new(0.0, 0.5, 0.0)).norm() < 1e-12);
        assert!(fixed.norm() < 1e-12);
    }

    #[test]
    fn a_plane_that_only_pulls_is_released() {
        // Beyond the floor only: the wall is not pressed, the step slides towards it.
        let halves = [half([0.0, 0.0, 1.0], 0.0), half([-1.0, 0.0, 0.0], 0.0)];
        let p = nearest_step(&Vector3::new(-0.5, 0.0, -1.0), &halves);
        assert!(
            (p.step - Vector3::new(-0.5, 0.0, 0.0)).norm() < 1e-12,
            "{p:?}"
        );
        assert_eq!(p.active, 0b01);
    }

    proptest! {
        /// Against brute force: feasible, and no feasible grid point is nearer the target.
        #[test]
        fn the_step_is_the_nearest_feasible_one(
            normals in proptest::collection::vec(
                (-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0, -0.5f64..0.5), 1..=4),
            target in (-2.0f64..2.0, -2.0f64..2.0, -2.0f64..2.0),
        ) {
            let halves: Vec<HalfSpace> = normals
                .iter()
                .filter(|(x, y, z, _)| x * x + y * y + z * z > 0.05)
                .map(|&(x, y, z, b)| half([x, y, z], b))
                .collect();
            prop_assume!(!halves.is_empty());
            let target = Vector3::new(target.0, target.1, target.2);
            let p = nearest_step(&target, &halves);
            // A grid point at 0.1 spacing is within 0.087 of every point of the region
            // (when the region holds one within the grid).
            let grid = brute_force(&target, &halves);
            prop_assume!(grid.is_finite());
            prop_assert!(halves.iter().all(|h| h.normal.dot(&p.step) >= h.offset - 1e-9));
            prop_assert!((p.step - target).norm() <= grid + 1e-9, "{:?} vs grid {}", p, grid);
        }
    }
}
