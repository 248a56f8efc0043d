//! The constant-time table, read through Cartesian cells: every point of a cloud filed
//! under the cube of side `cell_m` it lies in, with its configuration, so that a gather
//! reads only the points of the 8 cubes round the query and keeps those within the
//! radius whose configuration is in the joint-space box round the query's.
//!
//! Reading the joint-space windows ([`LocalCloud`](super::LocalCloud)) cell by cell is
//! constant time in the number of windows, but not in the points it reads: next to a
//! singular configuration (on the youBot's A1 axis) a window spans every value of the
//! base joint and holds tens of thousands of samples, of which a few hundred are near the
//! query. Filed by cube, a gather reads the points of a fixed volume round the query, and
//! joint space still decides which points are the right ones: a point is kept when its
//! base angle is in the base joint's interval of the preimage box of the ball round the
//! query's configuration. Within the ball, points of one base angle and one elbow branch
//! are near in joint space too (the planar inverse kinematics is unique there); what
//! overlaps in space is another turn of the base joint, or its far side (the youBot
//! reaching over its top), and the base angle tells those apart.

use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};

use nalgebra::Point3;

use crate::arm::Interval;
use crate::sampling::JointLimitCloud;

/// A multiply-shift hash for the cube keys: the default SipHash costs more than the
/// lookups it serves.
#[derive(Default, Clone, Copy)]
pub(crate) struct CubeHasher(u64);

impl Hasher for CubeHasher {
    fn finish(&self) -> u64 {
        self.0
    }

    fn write(&mut self, bytes: &[u8]) {
        // An [i32; 3] key comes as its 12 bytes: four at a time.
        for chunk in bytes.chunks(4) {
            let mut word = [0u8; 4];
            word[..chunk.len()].copy_from_slice(chunk);
            self.write_u64(u64::from(u32::from_le_bytes(word)));
        }
    }

    fn write_i32(&mut self, x: i32) {
        self.write_u64(x as u32 as u64);
    }

    fn write_u64(&mut self, x: u64) {
        self.0 = (self.0.rotate_left(21) ^ x).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    }
}

/// The cube coordinate of `v` (far enough from the ends of i32 that its neighbours are
/// too).
pub(crate) fn cube_of(v: f64, cell_m: f64) -> i32 {
    (v / cell_m).floor().clamp(-1e9, 1e9) as i32
}

/// Positions farther than this from the origin are not filed (the renderer parks points
/// that have no offset position far away), metres.
const FAR_M: f64 = 1e3;

/// Cubes per gather radius: a gather reads the columns and heights of `2 * CUBES + 1`
/// cubes a side (finer cubes read fewer points beyond the ball, for more columns).
const CUBES: i32 = 2;

/// Slack of the single-precision first pass: a point it lets through is checked again in
/// double precision, so this only has to cover f32 rounding (about 6e-5 m at 1 km).
const PREFILTER_SLACK_M: f64 = 1e-4;
const PREFILTER_SLACK_RAD: f64 = 1e-5;

/// A map keyed by cube, hashed by [`CubeHasher`] (the thinning uses it too).
pub(crate) type CubeMap<V> = HashMap<[i32; 3], V, BuildHasherDefault<CubeHasher>>;

/// A count per cube.
type Cubes = CubeMap<usize>;

/// The largest sum of `counts` over a block of `2 CUBES + 1` cubes a side, summed one axis
/// at a time.
fn max_block_sum(counts: Cubes) -> usize {
    let mut sums = counts;
    for axis in 0..3 {
        let mut next: Cubes = HashMap::default();
        for (cube, &count) in &sums {
            for d in -CUBES..=CUBES {
                let mut c = *cube;
                c[axis] += d;
                *next.entry(c).or_default() += count;
            }
        }
        sums = next;
    }
    sums.values().copied().max().unwrap_or(0)
}

/// Every point of a cloud filed by cube, with its base angle: sorted by cube column
/// (x, y), then by cube height, so that the cubes of a column a gather reads are one run
/// of points, found through a dense directory of columns and a short list per column.
/// A first pass reads compact single-precision records; what it lets through is checked
/// exactly.
#[derive(Clone, Debug)]
pub struct VoxelIndex {
    /// The gather radius this index is for, metres; cubes are `radius / CUBES` a side.
    radius_m: f64,
    cell_m: f64,
    /// Cube coordinates of the directory's first column, and its size in columns.
    origin: [i32; 2],
    size: [usize; 2],
    /// Per column: its range in `heights`.
    columns: Vec<(u32, u32)>,
    /// Per occupied cube, column by column and upwards: its height and the index of its
    /// first point; a last entry holds the number of points.
    heights: Vec<(i32, u32)>,
    /// The most points one gather reads ([`max_read`](Self::max_read)).
    max_read: usize,
    /// By cube: x, y, z and base angle in single precision, for the first pass.
    compact: Vec<[f32; 4]>,
    /// The same in double precision, and the point's index in the cloud.
    exact: Vec<([f64; 3], f64)>,
    index: Vec<u32>,
}

impl std::fmt::Debug for CubeHasher {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("CubeHasher")
    }
}

impl VoxelIndex {
    /// File every sample of `cloud` at `positions` (one per sample, in the cloud's order:
    /// the samples' own or moved ones), for gathers of radius up to `radius_m` (> 0).
    pub fn build(cloud: &JointLimitCloud, positions: &[[f64; 3]], radius_m: f64) -> VoxelIndex {
        let radius_m = if radius_m > 0.0 && radius_m.is_finite() {
            radius_m
        } else {
            1.0
        };
        let cell_m = radius_m / f64::from(CUBES);
        let key = |p: &[f64; 3]| p.map(|c| cube_of(c, cell_m));
        let mut entries: Vec<([i32; 3], u32)> = (0..cloud.len().min(positions.len()))
            .filter(|&k| {
                positions[k]
                    .iter()
                    .all(|c| c.is_finite() && c.abs() < FAR_M)
            })
            .map(|k| (key(&positions[k]), k as u32))
            .collect();
        entries.sort_unstable();
        let n = entries.len();
        let (mut lo, mut hi) = ([i32::MAX; 2], [i32::MIN; 2]);
        for (c, _) in &entries {
            for a in 0..2 {
                lo[a] = lo[a].min(c[a]);
                hi[a] = hi[a].max(c[a]);
            }
        }
        let size = if n == 0 {
            [0, 0]
        } else {
            [0, 1].map(|a| (hi[a] - lo[a]) as usize + 1)
        };
        let mut out = VoxelIndex {
            radius_m,
            cell_m,
            origin: if n == 0 { [0, 0] } else { lo },
            size,
            columns: vec![(0, 0); size[0] * size[1]],
            heights: Vec::new(),
            max_read: 0,
            compact: Vec::with_capacity(n),
            exact: Vec::with_capacity(n),
            index: Vec::with_capacity(n),
        };
        let mut counts: Cubes = HashMap::default();
        let mut last: Option<[i32; 3]> = None;
        for (at, (cube, k)) in entries.iter().enumerate() {
            let p = positions[*k as usize];
            let base = cloud.angles()[*k as usize][0];
            out.compact
                .push([p[0] as f32, p[1] as f32, p[2] as f32, base as f32]);
            out.exact.push((p, base));
            out.index.push(*k);
            *counts.entry(*cube).or_default() += 1;
            if last != Some(*cube) {
                let column = out.column_of(cube[0], cube[1]).unwrap_or(0);
                let h = out.heights.len() as u32;
                let range = &mut out.columns[column];
                if range.0 == range.1 {
                    *range = (h, h);
                }
                range.1 = h + 1;
                out.heights.push((cube[2], at as u32));
                last = Some(*cube);
            }
        }
        out.heights.push((i32::MAX, n as u32));
        out.max_read = max_block_sum(counts);
        out
    }

    /// The directory's slot of column (x, y), if it is within the directory.
    fn column_of(&self, x: i32, y: i32) -> Option<usize> {
        let (dx, dy) = (
            i64::from(x) - i64::from(self.origin[0]),
            i64::from(y) - i64::from(self.origin[1]),
        );
        (dx >= 0 && dy >= 0 && (dx as usize) < self.size[0] && (dy as usize) < self.size[1])
            .then(|| dx as usize * self.size[1] + dy as usize)
    }

    /// The most points one [`gather`](Self::gather) can read, wherever its centre: the
    /// largest number of points in any block of `2 CUBES + 1` cubes a side.
    pub fn max_read(&self) -> usize {
        self.max_read
    }

    /// The gather radius the index is for, metres.
    pub fn radius_m(&self) -> f64 {
        self.radius_m
    }

    /// Position of the point at `k` in the index's own order (as [`gather`](Self::gather)
    /// gives it), metres.
    #[inline]
    pub fn position(&self, k: usize) -> [f64; 3] {
        self.exact[k].0
    }

    /// Index in the cloud of the point at `k` in the index's own order.
    #[inline]
    pub fn cloud_index(&self, k: usize) -> usize {
        self.index[k] as usize
    }

    /// Number of points filed.
    pub fn len(&self) -> usize {
        self.index.len()
    }

    /// Whether no point is filed.
    pub fn is_empty(&self) -> bool {
        self.index.is_empty()
    }

    /// Call `found` with the place (in the index's own order: [`position`](Self::position),
    /// [`cloud_index`](Self::cloud_index)) of every point within `radius_m` of `centre`
    /// whose base angle is in `base` (the base joint's interval of the preimage box round
    /// the query's configuration, [`ArmModel::base_interval`](crate::arm::ArmModel::base_interval):
    /// the points on the query's turn and side of the base, which is what tells apart the
    /// places that overlap in space); returns how many points were read. A radius beyond
    /// the index's is taken as the index's. Allocation-free.
    pub fn gather(
        &self,
        base: &Interval,
        centre: &Point3<f64>,
        radius_m: f64,
        mut found: impl FnMut(usize),
    ) -> usize {
        if !(centre.coords.iter().all(|v| v.is_finite()) && radius_m >= 0.0) {
            return 0;
        }
        let r = radius_m.min(self.radius_m);
        let r2 = r * r;
        // A NaN bound (the interval could not be computed) excludes nothing.
        let (b_lo, b_hi) = (
            if base.lo.is_nan() {
                f64::NEG_INFINITY
            } else {
                base.lo
            },
            if base.hi.is_nan() {
                f64::INFINITY
            } else {
                base.hi
            },
        );
        let c = [centre.x, centre.y, centre.z];
        let lo = c.map(|v| cube_of(v - r, self.cell_m));
        let hi = c.map(|v| cube_of(v + r, self.cell_m));
        // The first pass, in single precision with slack.
        let (fx, fy, fz) = (centre.x as f32, centre.y as f32, centre.z as f32);
        let fr2 = ((r + PREFILTER_SLACK_M) * (r + PREFILTER_SLACK_M)) as f32;
        let (f_lo, f_hi) = (
            (b_lo - PREFILTER_SLACK_RAD) as f32,
            (b_hi + PREFILTER_SLACK_RAD) as f32,
        );
        let mut read = 0;
        for ix in lo[0]..=hi[0] {
            for iy in lo[1]..=hi[1] {
                let Some(column) = self.column_of(ix, iy) else {
                    continue;
                };
                let (from, to) = self.columns[column];
                let cubes = &self.heights[from as usize..to as usize];
                // The column's cubes from height lo[2] to hi[2]: one run of points.
                let first = cubes.partition_point(|h| h.0 < lo[2]);
                let last = cubes.partition_point(|h| h.0 <= hi[2]);
                if first >= last {
                    continue;
                }
                let start = cubes[first].1 as usize;
                let end = self.heights[from as usize + last].1 as usize;
                read += end - start;
                for (k, p) in self.compact[start..end].iter().enumerate() {
                    let d2 = (p[0] - fx) * (p[0] - fx)
                        + (p[1] - fy) * (p[1] - fy)
                        + (p[2] - fz) * (p[2] - fz);
                    if d2 <= fr2 && p[3] >= f_lo && p[3] <= f_hi {
                        let k = start + k;
                        let (q, b) = self.exact[k];
                        let d2 = (q[0] - centre.x).powi(2)
                            + (q[1] - centre.y).powi(2)
                            + (q[2] - centre.z).powi(2);
                        if d2 <= r2 && b >= b_lo && b <= b_hi {
                            found(k);
                        }
                    }
                }
            }
        }
        read
    }
}
