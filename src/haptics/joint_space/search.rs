//! The re-seeded search: where the proxy is held back while the stylus rests, a
//! configuration that reaches the stylus with the tool's orientation held may still exist
//! elsewhere in joint space (the local step stops where a joint is pinned, or the arm is
//! stretched, and the way on leads away from the stylus first). While the stylus rests
//! and the proxy is in contact, each tick spends a fixed number of Levenberg-Marquardt
//! iterations of inverse kinematics, within the joints' ranges (not their speeds), on one
//! seed at a time: first the proxy's own configuration, then the arm's home, then points
//! of a Halton sequence over the ranges, each alternately itself and a third of the way
//! to it from the proxy. A configuration that puts the commanded point on
//! the stylus with the orientation held is the proxy's goal; the proxy then moves to it
//! within the joints' speeds, keeping the orientation ([`JointSpaceProxy::transit`]).

use nalgebra::{Point3, Vector6};

use crate::arm::{ChainConfiguration, MAX_CHAIN_JOINTS};

use super::{pinned_step, task_vector, weighted_column, JointSpaceProxy};

/// Iterations a seed gets before the search moves to the next.
const ITERATIONS_PER_SEED: u32 = 25;

/// A goal reaches the stylus within this, metres (and radians of orientation).
pub(super) const REACHED_M: f64 = 1e-6;

/// The first primes: one Halton base per joint.
const PRIMES: [u32; MAX_CHAIN_JOINTS] = [2, 3, 5, 7, 11, 13, 17, 19];

/// The radical inverse of `i` in `base`: the `i`-th point of the van der Corput sequence,
/// in [0, 1).
fn radical_inverse(mut i: u32, base: u32) -> f64 {
    let (mut x, mut f) = (0.0, 1.0 / f64::from(base));
    while i > 0 {
        x += f * f64::from(i % base);
        i /= base;
        f /= f64::from(base);
    }
    x
}

/// The search's state: which seed it follows and how far it has come.
#[derive(Copy, Clone, Debug, PartialEq)]
pub(super) struct Search {
    /// The seed followed: 0 the proxy's configuration, 1 the home, then Halton points
    /// (odd: a third of the way to one from the proxy).
    seed: u32,
    /// The iterate.
    q: ChainConfiguration,
    /// Its damping, metres.
    damping_m: f64,
    /// Iterations spent on this seed.
    spent: u32,
    /// Whether the iterate has been seeded.
    started: bool,
}

impl Search {
    /// A search that has not started.
    pub(super) fn new() -> Search {
        Search {
            seed: 0,
            q: [0.0; MAX_CHAIN_JOINTS],
            damping_m: 1e-3,
            spent: 0,
            started: false,
        }
    }

    /// Start again from the first seed (the stylus moved: the proxy can follow it again).
    pub(super) fn restart(&mut self) {
        *self = Search::new();
    }

    /// Go on to the next seed.
    fn next_seed(&mut self) {
        self.seed = self.seed.wrapping_add(1).max(1);
        self.started = false;
    }
}

impl JointSpaceProxy<'_> {
    /// The seed numbered `seed`, within the ranges (held joints at their values).
    fn seed_configuration(&self, seed: u32) -> ChainConfiguration {
        match seed {
            0 => self.q,
            1 => *self.arm.home(),
            i => {
                // Odd seeds a third of the way from the proxy toward a Halton point (a
                // way out near where it is), even seeds the Halton point itself.
                let toward = if i % 2 == 1 { 1.0 / 3.0 } else { 1.0 };
                let mut q = *self.arm.home();
                for (k, j) in self.arm.joints().iter().enumerate() {
                    if self.free[k] {
                        // A joint of more than a turn is seeded over one turn about the
                        // middle of its range.
                        let mid = 0.5 * (j.lower_rad + j.upper_rad);
                        let mid = if mid.is_finite() { mid } else { 0.0 };
                        let half = (0.5 * (j.upper_rad - j.lower_rad)).min(std::f64::consts::PI);
                        let u = radical_inverse(i / 2, PRIMES[k]);
                        let point = mid + (2.0 * u - 1.0) * half;
                        q[k] = (self.q[k] + toward * (point - self.q[k]))
                            .clamp(j.lower_rad, j.upper_rad);
                    }
                }
                q
            }
        }
    }

    /// The task error of `q` toward `hip` as one vector (position capped, orientation
    /// weighted), and its squared norm uncapped.
    fn search_error(&self, q: &ChainConfiguration, hip: &Point3<f64>) -> (Vector6<f64>, f64) {
        let w = self.orientation_weight();
        let tool = self.arm.tool_in_root(q);
        let (e_p, e_w) = self.task_error(&tool, hip);
        (
            task_vector(&e_p, &e_w, w),
            e_p.norm_squared() + w * w * e_w.norm_squared(),
        )
    }

    /// Spend `iterations` of the search toward `hip`; a configuration within every range
    /// that reaches it with the orientation held, if one was found. Never allocates.
    pub(super) fn search(
        &mut self,
        hip: &Point3<f64>,
        iterations: u32,
    ) -> Option<ChainConfiguration> {
        let (lo, hi) = self.ranges();
        let inv_w = [1.0; MAX_CHAIN_JOINTS];
        let no_centring = [0.0; MAX_CHAIN_JOINTS];
        let w = self.orientation_weight();
        for _ in 0..iterations {
            let mut search = self.searching;
            if !search.started {
                search.q = self.seed_configuration(search.seed);
                search.damping_m = 1e-3;
                search.spent = 0;
                search.started = true;
            }
            let (e, merit) = self.search_error(&search.q, hip);
            if merit.sqrt() < REACHED_M {
                let found = search.q;
                search.next_seed();
                self.searching = search;
                return Some(found);
            }
            let mut jacobian = [[0.0; 6]; MAX_CHAIN_JOINTS];
            self.arm.jacobian(&search.q, &mut jacobian);
            let column = |k: usize| weighted_column(&jacobian[k], w);
            // Levenberg-Marquardt: a step that does not lower the error is tried again
            // more damped; one that does loosens the damping.
            let mut improved = false;
            for _ in 0..3 {
                let step = pinned_step(
                    &column,
                    &inv_w,
                    self.free,
                    e,
                    search.damping_m,
                    &search.q,
                    &lo,
                    &hi,
                    no_centring,
                );
                let mut next = search.q;
                for k in 0..self.arm.dof() {
                    if self.free[k] {
                        next[k] = (search.q[k] + step[k]).clamp(lo[k], hi[k]);
                    }
                }
                if self.search_error(&next, hip).1 < merit {
                    search.q = next;
                    search.damping_m = (search.damping_m * 0.5).max(1e-6);
                    improved = true;
                    break;
                }
                search.damping_m *= 10.0;
            }
            search.spent += 1;
            if !improved || search.spent >= ITERATIONS_PER_SEED {
                search.next_seed();
            }
            self.searching = search;
        }
        None
    }

    /// Every joint's range (held joints where they are).
    fn ranges(&self) -> ([f64; MAX_CHAIN_JOINTS], [f64; MAX_CHAIN_JOINTS]) {
        let (mut lo, mut hi) = (self.q, self.q);
        for (k, j) in self.arm.joints().iter().enumerate() {
            if self.free[k] {
                (lo[k], hi[k]) = (j.lower_rad, j.upper_rad);
            }
        }
        (lo, hi)
    }
}

#[cfg(test)]
mod tests {
    use super::radical_inverse;

    #[test]
    fn the_van_der_corput_sequence_in_base_2_and_3() {
        let two: Vec<f64> = (0..5).map(|i| radical_inverse(i, 2)).collect();
        assert_eq!(two, [0.0, 0.5, 0.25, 0.75, 0.125]);
        let three: Vec<f64> = (1..4).map(|i| radical_inverse(i, 3)).collect();
        for (a, b) in three.iter().zip([1.0 / 3.0, 2.0 / 3.0, 1.0 / 9.0]) {
            assert!((a - b).abs() < 1e-15);
        }
    }
}
