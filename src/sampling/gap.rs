//! Measure the largest gap of a cloud: how far a point of the boundary can be from the
//! nearest sample of its own surface.
//!
//! Probes are drawn on every face, half uniformly over the feasible part of the face and
//! half exactly on its edges (bisection from a feasible towards an infeasible point), and
//! each is matched to the nearest sample of the same surface with a kd-tree.

use kiddo::{ImmutableKdTree, SquaredEuclidean};
use nalgebra::Point3;

use super::cloud::JointLimitCloud;
use super::sampler::{FaceSampler, Progress};
use crate::arm::{ArmModel, Surface};

/// The largest gap found on one surface.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct SurfaceGap {
    /// The surface.
    pub surface: Surface,
    /// Largest distance from a probe to the nearest sample of the surface, metres.
    pub largest_m: f64,
    /// The probe where it was found, metres.
    pub at: Point3<f64>,
    /// Number of probes on the surface.
    pub probes: usize,
}

/// Gaps of every sampled surface.
#[derive(Clone, Debug, PartialEq)]
pub struct GapReport {
    /// One entry per sampled surface.
    pub surfaces: Vec<SurfaceGap>,
}

impl GapReport {
    /// The largest gap over all surfaces, metres (0 for an empty cloud).
    pub fn largest_m(&self) -> f64 {
        self.surfaces
            .iter()
            .map(|s| s.largest_m)
            .fold(0.0, f64::max)
    }
}

/// A small deterministic generator (SplitMix64), so that measurements repeat.
#[derive(Clone, Debug)]
pub struct SplitMix64(u64);

impl SplitMix64 {
    /// A generator from `seed`.
    pub fn new(seed: u64) -> Self {
        SplitMix64(seed)
    }

    /// Next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1).
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in [lo, hi).
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }
}

/// Measure the gaps of `cloud` (sampled from `arm`) with `probes_per_face` probes per
/// surface, reproducibly from `seed`.
pub fn measure_gaps<A: ArmModel + ?Sized>(
    arm: &A,
    cloud: &JointLimitCloud,
    probes_per_face: usize,
    seed: u64,
    progress: &mut dyn FnMut(Progress),
) -> GapReport {
    let mut rng = SplitMix64::new(seed);
    let mut surfaces = Vec::new();
    let total = (cloud.faces().len() * probes_per_face) as u64;
    for (k, face) in cloud.faces().iter().enumerate() {
        let points = &cloud.positions()[face.points.clone()];
        let Ok(tree) = ImmutableKdTree::<f64, 3>::new_from_slice(points) else {
            continue;
        };
        let grid = &face.grid;
        let checker = FaceSampler::new(arm, grid.clone(), cloud.spacing_m());
        let random_params = |rng: &mut SplitMix64| {
            (
                rng.range(grid.origin_rad[0], grid.param_max(0)),
                rng.range(grid.origin_rad[1], grid.param_max(1)),
            )
        };
        // Feasible anchors to start edge probes from: the samples themselves.
        let mut gap = SurfaceGap {
            surface: face.surface(),
            largest_m: 0.0,
            at: Point3::origin(),
            probes: 0,
        };
        let mut tries = 0usize;
        while gap.probes < probes_per_face && tries < 50 * probes_per_face {
            tries += 1;
            let (u, v) = random_params(&mut rng);
            let q = grid.config(u, v);
            let probe_q = if gap.probes % 2 == 0 {
                if !checker.feasible(&q) {
                    continue;
                }
                q
            } else {
                // An edge probe: from a random sample towards a random infeasible point.
                let anchor =
                    face.points.start + (rng.next_u64() % face.points.len() as u64) as usize;
                let a = cloud.angles()[anchor];
                let (ua, va) = grid.params_of(&[a[0], a[1], a[2]]);
                if checker.feasible(&q) {
                    continue;
                }
                let at = |t: f64| grid.config(ua + t * (u - ua), va + t * (v - va));
                checker.bisect(&at, 0.0, 1.0)
            };
            let p = arm.forward(&probe_q);
            let nearest = tree
                .query(&[p.x, p.y, p.z])
                .nearest_one::<SquaredEuclidean<f64>>()
                .execute();
            let d = nearest.distance.sqrt();
            if d > gap.largest_m {
                gap.largest_m = d;
                gap.at = p;
            }
            gap.probes += 1;
            if gap.probes % 1024 == 0 {
                progress(Progress {
                    stage: super::sampler::Stage::MeasuringGaps,
                    done: (k * probes_per_face + gap.probes) as u64,
                    total,
                });
            }
        }
        surfaces.push(gap);
    }
    GapReport { surfaces }
}
