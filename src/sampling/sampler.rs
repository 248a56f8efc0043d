//! Algorithm 1: sample every joint-limit surface and the workspace limit.
//!
//! For each limit, the face `limit joint = bound` is gridded over its two free joints at
//! the increments of [`increments`](super::increments); a grid point is kept when every
//! other limit holds and it is on the IK branch. A clipped grid leaves up to one cell
//! uncovered along the face's edges, which a proxy of radius w could slip through, so
//! the edges are sampled too: every edge with another limit plane is walked at the
//! spacing with its corners found exactly, and where the branch boundary clips the grid
//! the crossing on each grid line is found by bisection.

use nalgebra::Point3;

use super::cloud::{Face, JointLimitCloud, Unreachable};
use super::face::FaceGrid;
use super::increments::chord_angle;
use crate::arm::{actuated_box, Actuated, Affine, ArmModel, Interval, JointBox, Limit, Surface};
use crate::{Error, Result};

/// A limit counts as holding when its slack is at least `-SLACK_TOLERANCE_RAD`.
pub const SLACK_TOLERANCE_RAD: f64 = 1e-12;

/// Memory per sample while sampling (positions, angles, label and build scratch), bytes.
const BYTES_PER_SAMPLE: u64 = 112;

/// Which part of the work a [`Progress`] counts.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum Stage {
    /// Sampling the surfaces: grid points.
    Sampling,
    /// Measuring the cloud's gaps ([`measure_gaps`](super::gap::measure_gaps)): probes.
    MeasuringGaps,
}

impl Stage {
    /// `sampling` or `measuring gaps`, for a progress line.
    pub fn name(self) -> &'static str {
        match self {
            Stage::Sampling => "sampling",
            Stage::MeasuringGaps => "measuring gaps",
        }
    }
}

/// Where the work has got to, for progress bars.
#[derive(Copy, Clone, Debug)]
pub struct Progress {
    /// What is being counted.
    pub stage: Stage,
    /// Grid points (or probes) done.
    pub done: u64,
    /// Grid points (or probes) in all.
    pub total: u64,
}

/// How to sample.
#[derive(Clone, Debug)]
pub struct SamplingOptions {
    /// Cartesian spacing w, metres.
    pub spacing_m: f64,
    /// Refuse to sample when the cloud would need more than this many bytes. `None`: the
    /// memory the operating system reports available (8 GiB where it reports none).
    pub memory_budget_bytes: Option<u64>,
    /// A finer spacing for the grid of some surfaces, metres, by surface index (`None`:
    /// `spacing_m`); the cloud's spacing stays `spacing_m`. [`refine_holes`] sets it where
    /// a face's samples leave a hole wider than w.
    pub face_spacing_m: [Option<f64>; Surface::MAX],
}

impl SamplingOptions {
    /// Sample at spacing `spacing_m` with the default memory budget.
    pub fn new(spacing_m: f64) -> Self {
        SamplingOptions {
            spacing_m,
            memory_budget_bytes: None,
            face_spacing_m: [None; Surface::MAX],
        }
    }
}

/// Sample the boundary of the feasible command set of `arm` at spacing `spacing_m`.
///
/// # Examples
/// ```
/// use limen::{arm::LevelledArm, arm::Surface, sampling::sample_boundary};
/// let arm = LevelledArm::youbot();
/// let cloud = sample_boundary(&arm, 0.01).unwrap();
/// assert!(cloud.count(Surface::A1Max) > 0);
/// // The paper's IK branch never reaches A3min or A4max (see docs/ARCHITECTURE.md).
/// assert_eq!(cloud.count(Surface::A3Min), 0);
/// ```
pub fn sample_boundary<A: ArmModel + ?Sized>(arm: &A, spacing_m: f64) -> Result<JointLimitCloud> {
    sample_boundary_with(arm, &SamplingOptions::new(spacing_m), &mut |_| {})
}

/// [`sample_boundary`] with options and a progress callback.
pub fn sample_boundary_with<A: ArmModel + ?Sized>(
    arm: &A,
    options: &SamplingOptions,
    progress: &mut (dyn FnMut(Progress) + Send),
) -> Result<JointLimitCloud> {
    let w = options.spacing_m;
    if !(w.is_finite() && w > 0.0) {
        return Err(Error::InvalidSpacing { spacing_m: w });
    }
    let face_w = |l: &Limit| {
        options.face_spacing_m[l.surface.index()]
            .filter(|f| f.is_finite() && *f > 0.0)
            .map_or(w, |f| f.min(w))
    };
    let actuated = actuated_box(arm);
    let grids: Vec<FaceGrid> = arm
        .limits()
        .iter()
        .filter_map(|l| FaceGrid::new(arm, l, &actuated, face_w(l)))
        .collect();

    // Refuse before allocating anything large.
    let estimate: f64 = grids
        .iter()
        .map(|g| {
            let (a, b) = (g.count[0] as f64, g.count[1] as f64);
            a * b + 4.0 * (a + b)
        })
        .sum();
    let budget = options
        .memory_budget_bytes
        .unwrap_or_else(available_memory_bytes);
    let needed = estimate * BYTES_PER_SAMPLE as f64;
    if needed.is_nan() || needed > budget as f64 || estimate >= u32::MAX as f64 {
        return Err(Error::TooLarge {
            spacing_m: w,
            points: estimate.min(u64::MAX as f64) as u64,
            needed_mib: (needed / 1048576.0).min(u64::MAX as f64) as u64,
            budget_mib: budget / 1048576,
        });
    }

    let total: u64 = grids.iter().map(|g| g.cell_count() as u64).sum();
    let done = std::sync::atomic::AtomicU64::new(0);
    // Faces are independent: sample them on all cores, biggest first.
    let mut order: Vec<usize> = (0..grids.len()).collect();
    order.sort_by_key(|&k| std::cmp::Reverse(grids[k].cell_count()));
    let next = std::sync::atomic::AtomicUsize::new(0);
    let threads = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .min(grids.len().max(1));
    let mut parts: Vec<Option<FacePart>> = (0..grids.len()).map(|_| None).collect();
    let results = std::sync::Mutex::new(&mut parts);
    let progress = std::sync::Mutex::new(progress);
    std::thread::scope(|scope| {
        for _ in 0..threads {
            scope.spawn(|| loop {
                let k = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                let Some(&face) = order.get(k) else { break };
                let sampler =
                    FaceSampler::new(arm, grids[face].clone(), face_w(&grids[face].limit));
                let raw = sampler.run(&mut |_| {});
                let part = if raw.is_empty() {
                    FacePart::Empty(sampler.why_empty())
                } else {
                    FacePart::Sampled(place(arm, &sampler.grid, raw))
                };
                let cells = sampler.grid.cell_count() as u64;
                let d = done.fetch_add(cells, std::sync::atomic::Ordering::Relaxed) + cells;
                if let Ok(mut p) = progress.lock() {
                    (*p)(Progress {
                        stage: Stage::Sampling,
                        done: d,
                        total,
                    });
                }
                if let Ok(mut r) = results.lock() {
                    r[face] = Some(part);
                }
            });
        }
    });
    let points: usize = parts
        .iter()
        .map(|p| match p {
            Some(FacePart::Sampled(s)) => s.positions.len(),
            _ => 0,
        })
        .sum();
    let mut cloud = JointLimitCloud {
        arm_name: arm.name().to_string(),
        frame: arm.frame().to_string(),
        spacing_m: w,
        positions: Vec::with_capacity(points),
        angles: Vec::with_capacity(points),
        surfaces: Vec::with_capacity(points),
        faces: Vec::new(),
        face_of: [None; Surface::MAX],
        table: arm.surfaces().clone(),
        columns: arm.joint_columns().to_vec(),
        provenance: arm.provenance(),
        unreachable: Vec::new(),
    };
    for (grid, part) in grids.into_iter().zip(parts) {
        match part {
            Some(FacePart::Sampled(placed)) => append_face(&mut cloud, grid, placed),
            Some(FacePart::Empty(why)) => cloud.unreachable.push(why),
            None => {}
        }
    }
    Ok(cloud)
}

/// A sample before it is placed: its configuration and free parameters.
struct Raw {
    q: Actuated,
    cell: u32,
}

pub(crate) struct FaceSampler<'a, A: ArmModel + ?Sized> {
    arm: &'a A,
    grid: FaceGrid,
    others: Vec<Limit>,
    /// The joint value of each of `others` as an affine map, evaluated per grid point.
    other_affines: Vec<Affine>,
    face_box: JointBox,
    spacing_m: f64,
}

impl<'a, A: ArmModel + ?Sized> FaceSampler<'a, A> {
    pub(crate) fn new(arm: &'a A, grid: FaceGrid, spacing_m: f64) -> Self {
        let others = arm
            .limits()
            .iter()
            .filter(|l| l.surface != grid.limit.surface)
            .copied()
            .collect::<Vec<Limit>>();
        let actuated = actuated_box(arm);
        let face_box = grid.face_box(&actuated);
        let other_affines = others
            .iter()
            .map(|l: &Limit| arm.joint_affine(l.joint))
            .collect();
        FaceSampler {
            arm,
            grid,
            others,
            other_affines,
            face_box,
            spacing_m,
        }
    }

    fn limits_ok(&self, q: &Actuated) -> bool {
        self.others
            .iter()
            .zip(&self.other_affines)
            .all(|(l, a)| l.slack(a.eval(q)) >= -SLACK_TOLERANCE_RAD)
    }

    fn branch_ok(&self, q: &Actuated) -> bool {
        self.arm.branch_margin_m(q) >= 0.0
    }

    pub(crate) fn feasible(&self, q: &Actuated) -> bool {
        self.limits_ok(q) && self.branch_ok(q)
    }

    fn raw(&self, q: Actuated) -> Raw {
        let (u, v) = self.grid.params_of(&q);
        let cell = self
            .grid
            .cell_index(self.grid.cell_along(0, u), self.grid.cell_along(1, v));
        Raw {
            q,
            cell: cell as u32,
        }
    }

    /// The configuration at the feasible end of `[feasible_t, infeasible_t]` next to the
    /// boundary, along the path `at(t)`.
    pub(crate) fn bisect(
        &self,
        at: &dyn Fn(f64) -> Actuated,
        mut feasible_t: f64,
        mut infeasible_t: f64,
    ) -> Actuated {
        for _ in 0..64 {
            let mid = 0.5 * (feasible_t + infeasible_t);
            if mid == feasible_t || mid == infeasible_t {
                break;
            }
            if self.feasible(&at(mid)) {
                feasible_t = mid;
            } else {
                infeasible_t = mid;
            }
        }
        at(feasible_t)
    }

    fn run(&self, progress: &mut dyn FnMut(u64)) -> Vec<Raw> {
        let g = &self.grid;
        let [nu, nv] = g.count;
        let mut out = Vec::new();
        let stride = self.row_strides();
        let from_upper = self.arm.sample_from_upper_end(g.free[0]);
        // Grid points; remember which are on the branch and feasible.
        let mut state = vec![(false, false); nu * nv];
        for i in 0..nu {
            let u = g.param(0, i);
            for j in 0..nv {
                let q = g.config(u, g.param(1, j));
                let (lim, br) = (self.limits_ok(&q), self.branch_ok(&q));
                state[g.cell_index(i, j)] = (lim, br);
                if lim && br && kept_along_row(i, stride[j], nu, from_upper) {
                    out.push(self.raw(q));
                }
            }
            if i % 64 == 63 {
                progress((i * nv) as u64);
            }
        }
        // Where the branch boundary crosses a grid line, sample the crossing.
        let crossing = |a: (usize, usize), b: (usize, usize), out: &mut Vec<Raw>| {
            let (sa, sb) = (state[g.cell_index(a.0, a.1)], state[g.cell_index(b.0, b.1)]);
            if sa.1 == sb.1 {
                return;
            }
            let (f, n) = if sa.0 && sa.1 { (a, b) } else { (b, a) };
            let sf = state[g.cell_index(f.0, f.1)];
            if !(sf.0 && sf.1) {
                return;
            }
            let (uf, vf) = (g.param(0, f.0), g.param(1, f.1));
            let (un, vn) = (g.param(0, n.0), g.param(1, n.1));
            let at = |t: f64| g.config(uf + t * (un - uf), vf + t * (vn - vf));
            out.push(self.raw(self.bisect(&at, 0.0, 1.0)));
        };
        for i in 0..nu {
            for j in 0..nv {
                if j + 1 < nv {
                    crossing((i, j), (i, j + 1), &mut out);
                }
                if i + 1 < nu {
                    crossing((i, j), (i + 1, j), &mut out);
                }
            }
        }
        for other in &self.others {
            self.sample_edge(other, &mut out);
        }
        out
    }

    /// For each grid row (fixed v), keep every k-th grid point along u, with k as large as
    /// the row allows: the grid's u step is set by the face's largest lever, and rows
    /// where the command point moves less per radian (close to the A1 axis, or with the
    /// elbow folded) would otherwise be sampled far more densely than w.
    fn row_strides(&self) -> Vec<usize> {
        let g = &self.grid;
        let [nu, nv] = g.count;
        let step = g.step_rad[0];
        if nu <= 2 || step <= 0.0 {
            return vec![1; nv];
        }
        let mut single = [0.0; 3];
        single[g.free[0]] = 1.0;
        let along = g.direction(0);
        (0..nv)
            .map(|j| {
                let v = g.param(1, j);
                let mut row = self.face_box;
                row[g.free[1]] = Interval::new(v, v);
                let (a, b) = (
                    g.config(g.origin_rad[0], v)[g.solved],
                    g.config(g.param_max(0), v)[g.solved],
                );
                row[g.solved] = Interval::new(a.min(b), a.max(b));
                let need = chord_angle(self.spacing_m, self.arm.speed_bound(&single, &row)).min(
                    chord_angle(self.spacing_m, self.arm.speed_bound(&along, &row)),
                );
                ((need / step) * (1.0 - 1e-9)).floor().clamp(1.0, nu as f64) as usize
            })
            .collect()
    }

    /// Walk the edge where `other`'s plane meets this face, at the spacing, with its
    /// corners (where it leaves the feasible region) found by bisection.
    fn sample_edge(&self, other: &Limit, out: &mut Vec<Raw>) {
        let g = &self.grid;
        let a = self.arm.joint_affine(other.joint);
        let dot = |d: [f64; 3]| {
            a.coefficients
                .iter()
                .zip(d)
                .map(|(c, x)| c * x)
                .sum::<f64>()
        };
        // other's joint value on the face: a0 + au u + av v.
        let (au, av) = (dot(g.direction(0)), dot(g.direction(1)));
        let a0 = a.eval(&g.config(0.0, 0.0));
        let rhs = other.bound_rad - a0;
        const FLAT: f64 = 1e-12;
        if au.abs() < FLAT && av.abs() < FLAT {
            return; // parallel planes
        }
        let on_grid_line = |axis: usize, x: f64| {
            let n = g.count[axis];
            if g.step_rad[axis] <= 0.0 {
                return (x - g.origin_rad[axis]).abs() < FLAT;
            }
            let t = ((x - g.origin_rad[axis]) / g.step_rad[axis]).round();
            t >= 0.0 && t <= (n - 1) as f64 && (g.param(axis, t as usize) - x).abs() < FLAT
        };
        if au.abs() < FLAT && on_grid_line(1, rhs / av) {
            return;
        }
        if av.abs() < FLAT && on_grid_line(0, rhs / au) {
            return;
        }
        // Parametrise by the axis along which the line is least steep.
        let (p, o) = if av.abs() >= au.abs() { (0, 1) } else { (1, 0) };
        let (ap, ao) = if p == 0 { (au, av) } else { (av, au) };
        // o = (rhs - ap * t) / ao; keep o within its grid range.
        let other_at = |t: f64| (rhs - ap * t) / ao;
        let (mut t_lo, mut t_hi) = (g.origin_rad[p], g.param_max(p));
        let (o_lo, o_hi) = (g.origin_rad[o], g.param_max(o));
        if ap.abs() >= FLAT {
            let (t1, t2) = ((rhs - ao * o_lo) / ap, (rhs - ao * o_hi) / ap);
            t_lo = t_lo.max(t1.min(t2));
            t_hi = t_hi.min(t1.max(t2));
        } else {
            let x = other_at(0.0);
            if !(o_lo - FLAT..=o_hi + FLAT).contains(&x) {
                return;
            }
        }
        if t_lo.is_nan() || t_hi.is_nan() || t_lo > t_hi {
            return;
        }
        let at = |t: f64| {
            let x = other_at(t).clamp(o_lo, o_hi);
            if p == 0 {
                g.config(t, x)
            } else {
                g.config(x, t)
            }
        };
        let mut d = [0.0; 3];
        let (dp, dout) = (g.direction(p), g.direction(o));
        for k in 0..3 {
            d[k] = dp[k] - ap / ao * dout[k];
        }
        let step = chord_angle(self.spacing_m, self.arm.speed_bound(&d, &self.face_box));
        let n = ((t_hi - t_lo) / step).ceil().clamp(0.0, 1e8) as usize;
        let mut previous: Option<(f64, bool)> = None;
        for k in 0..=n {
            let t = if n == 0 {
                t_lo
            } else {
                t_lo + (t_hi - t_lo) * k as f64 / n as f64
            };
            let q = at(t);
            let ok = self.feasible(&q);
            if ok {
                out.push(self.raw(q));
            }
            if let Some((tp, okp)) = previous {
                if okp != ok {
                    let (tf, ti) = if ok { (t, tp) } else { (tp, t) };
                    out.push(self.raw(self.bisect(&at, tf, ti)));
                }
            }
            previous = Some((t, ok));
        }
    }

    fn why_empty(&self) -> Unreachable {
        let g = &self.grid;
        let mut fails = vec![0usize; self.others.len()];
        let (mut branch_fails, mut points) = (0usize, 0usize);
        for i in 0..g.count[0] {
            for j in 0..g.count[1] {
                let q = g.config(g.param(0, i), g.param(1, j));
                points += 1;
                for (f, l) in fails.iter_mut().zip(&self.others) {
                    if self.arm.slack(l, &q) < -SLACK_TOLERANCE_RAD {
                        *f += 1;
                    }
                }
                if !self.branch_ok(&q) {
                    branch_fails += 1;
                }
            }
        }
        let pick = |all: bool| {
            self.others
                .iter()
                .zip(&fails)
                .filter(|(_, &f)| if all { f == points } else { f > 0 })
                .map(|(l, _)| l.surface)
                .collect::<Vec<_>>()
        };
        Unreachable {
            surface: g.limit.surface,
            excluded_everywhere_by: pick(true),
            outside_branch_everywhere: branch_fails == points,
            excluded_somewhere_by: pick(false),
            outside_branch_somewhere: branch_fails > 0,
        }
    }
}

/// Whether grid index `i` of a row of `nu` points is kept when the row keeps every
/// `stride`-th point, counted from the row's first point (or from its last, `from_upper`),
/// and both ends.
fn kept_along_row(i: usize, stride: usize, nu: usize, from_upper: bool) -> bool {
    let k = if from_upper { nu - 1 - i } else { i };
    stride <= 1 || k % stride == 0 || i == 0 || i + 1 == nu
}

enum FacePart {
    Sampled(Placed),
    Empty(Unreachable),
}

/// One face's samples, sorted by cell, with positions and angles computed.
struct Placed {
    positions: Vec<[f64; 3]>,
    angles: Vec<[f64; 4]>,
    cell_start: Vec<u32>,
}

/// Sort a face's raw samples by cell (counting sort) and compute their positions.
fn place<A: ArmModel + ?Sized>(arm: &A, grid: &FaceGrid, raw: Vec<Raw>) -> Placed {
    let cells = grid.cell_count();
    let mut cell_start = vec![0u32; cells + 1];
    for r in &raw {
        cell_start[r.cell as usize + 1] += 1;
    }
    for c in 0..cells {
        cell_start[c + 1] += cell_start[c];
    }
    let mut order = vec![0u32; raw.len()];
    let mut next = cell_start.clone();
    for (k, r) in raw.iter().enumerate() {
        let slot = &mut next[r.cell as usize];
        order[*slot as usize] = k as u32;
        *slot += 1;
    }
    let mut positions = Vec::with_capacity(raw.len());
    let mut angles = Vec::with_capacity(raw.len());
    for &k in &order {
        let q = raw[k as usize].q;
        let p: Point3<f64> = arm.forward(&q);
        positions.push([p.x, p.y, p.z]);
        angles.push(arm.angles(&q).theta_rad);
    }
    Placed {
        positions,
        angles,
        cell_start,
    }
}

fn append_face(cloud: &mut JointLimitCloud, grid: FaceGrid, placed: Placed) {
    let base = cloud.positions.len();
    let surface = grid.limit.surface;
    cloud.positions.extend_from_slice(&placed.positions);
    cloud.angles.extend_from_slice(&placed.angles);
    cloud
        .surfaces
        .extend(std::iter::repeat_n(surface, placed.positions.len()));
    let nearest_filled = super::cloud::nearest_filled_cells(grid.count, &placed.cell_start);
    let mut cell_start = placed.cell_start;
    for s in cell_start.iter_mut() {
        *s += base as u32;
    }
    cloud.face_of[surface.index()] = Some(cloud.faces.len() as u8);
    cloud.faces.push(Face {
        grid,
        points: base..cloud.positions.len(),
        cell_start,
        nearest_filled,
    });
}

/// How many times [`refine_holes`] resamples before it gives up.
pub const REFINE_ROUNDS: usize = 4;

/// [`sample_boundary_with`], then the sampler's promise checked and kept: the gaps are
/// measured ([`measure_gaps`](super::gap::measure_gaps), `probes` per surface), and every
/// surface with a gap wider than w is sampled again on a grid finer by the ratio (and a
/// tenth), up to [`REFINE_ROUNDS`] times. Returns the cloud, its gaps and how many
/// rounds it took; an error naming the surface, the gap and where it is when a hole
/// remains.
pub fn refine_holes<A: ArmModel + ?Sized>(
    arm: &A,
    options: &SamplingOptions,
    probes: usize,
    progress: &mut (dyn FnMut(Progress) + Send),
) -> Result<(JointLimitCloud, super::gap::GapReport, usize)> {
    let w = options.spacing_m;
    let mut options = options.clone();
    let mut round = 0;
    loop {
        let cloud = sample_boundary_with(arm, &options, progress)?;
        let gaps = super::gap::measure_gaps(arm, &cloud, probes, 1, progress);
        let holes: Vec<_> = gaps
            .surfaces
            .iter()
            .copied()
            .filter(|g| g.largest_m > w)
            .collect();
        let Some(worst) = holes
            .iter()
            .copied()
            .max_by(|a, b| a.largest_m.total_cmp(&b.largest_m))
        else {
            return Ok((cloud, gaps, round));
        };
        if round == REFINE_ROUNDS {
            return Err(Error::Hole {
                surface: arm.surfaces().label(worst.surface).to_string(),
                gap_mm: worst.largest_m * 1e3,
                ratio: worst.largest_m / w,
                at: [worst.at.x, worst.at.y, worst.at.z],
                rounds: REFINE_ROUNDS,
            });
        }
        for hole in holes {
            let now = options.face_spacing_m[hole.surface.index()].unwrap_or(w);
            options.face_spacing_m[hole.surface.index()] = Some(now * w / hole.largest_m * 0.9);
        }
        round += 1;
    }
}

/// Memory the operating system reports available, bytes (8 GiB where it reports none).
pub fn available_memory_bytes() -> u64 {
    std::fs::read_to_string("/proc/meminfo")
        .ok()
        .and_then(|text| {
            text.lines()
                .find(|l| l.starts_with("MemAvailable:"))
                .and_then(|l| l.split_whitespace().nth(1))
                .and_then(|kib| kib.parse::<u64>().ok())
        })
        .map(|kib| kib * 1024)
        .unwrap_or(8 << 30)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::arm::LevelledArm;

    /// A finer grid for one surface densifies that surface only; the cloud keeps w.
    #[test]
    fn a_finer_face_spacing_refines_that_face_alone() {
        let arm = LevelledArm::youbot();
        let plain = sample_boundary(&arm, 0.01).unwrap();
        let mut options = SamplingOptions::new(0.01);
        options.face_spacing_m[Surface::A2Max.index()] = Some(0.005);
        let finer = sample_boundary_with(&arm, &options, &mut |_| {}).unwrap();
        assert_eq!(finer.spacing_m(), 0.01);
        for s in Surface::all() {
            if s == Surface::A2Max {
                assert!(finer.count(s) > 3 * plain.count(s), "{s:?}");
            } else {
                assert_eq!(finer.count(s), plain.count(s), "{s:?}");
            }
        }
        // The youBot's grids leave no hole: nothing to refine.
        let (_, gaps, rounds) =
            refine_holes(&arm, &SamplingOptions::new(0.01), 2000, &mut |_| {}).unwrap();
        assert_eq!(rounds, 0);
        assert!(gaps.largest_m() <= 0.01);
    }
}
