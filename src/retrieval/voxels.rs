//! The constant-time table, read through Cartesian cells: every point of a cloud filed
//! under the cell it lies in (columns the gather radius wide, cut into heights a quarter
//! of it), with its configuration, so that a gather reads only the points of the 3 x 3
//! columns round the query over the heights the ball spans, and keeps those within the
//! radius whose configuration is in the joint-space box round the query's.
//!
//! Reading the joint-space windows ([`LocalCloud`](super::LocalCloud)) cell by cell is
//! constant time in the number of windows, but not in the points it reads: next to a
//! singular configuration (on the youBot's A1 axis) a window spans every value of the
//! base joint and holds tens of thousands of samples, of which a few hundred are near the
//! query. Filed by cell, a gather reads the points of a fixed volume round the query, and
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

/// The cell coordinate of `v` in cells of `per_m` a metre (clamped as [`cube_of`]).
fn cell_of(v: f64, per_m: f64) -> i32 {
    (v * per_m).floor().clamp(-1e9, 1e9) as i32
}

/// Positions farther than this from the origin are not filed (the renderer parks points
/// that have no offset position far away), metres.
const FAR_M: f64 = 1e3;

/// Columns per gather radius, across: a column is the gather radius wide, so that a
/// gather reads the 3 x 3 columns round the query (the fewest that cover the ball).
/// Narrower columns read fewer points beyond the ball but cost more lookups: at half the
/// radius (25 columns) the youBot's gathers took 10% longer.
const COLUMNS: i32 = 1;

/// Heights per gather radius: a column is cut into heights a quarter of the radius, and a
/// gather reads the heights the ball spans (9 at most), which leaves out most of the
/// columns' points above and below it (2 heights a radius: 5% slower; 8: no faster, for
/// twice the directory).
const HEIGHTS: i32 = 4;

/// The most columns and heights a side one gather reads, x, y and z.
const SPAN: [i32; 3] = [2 * COLUMNS + 1, 2 * COLUMNS + 1, 2 * HEIGHTS + 1];

/// Points the first pass tests at once (the records are padded with that many unreachable
/// points, so that a run's last test reads within the records).
const LANES: usize = 8;

/// Lanes of 0 or 1 as the bits of a byte, lane l at bit l (each byte's bit moved into
/// the top byte by one multiplication).
fn bits(lanes: [u8; LANES]) -> u32 {
    (u64::from_le_bytes(lanes).wrapping_mul(0x0102_0408_1020_4080) >> 56) as u32
}

/// Slack of the single-precision first pass: it lets through every point within the
/// bounds plus the slack, and takes as certain only those within the bounds less the
/// slack; the rest are checked in double precision. So the slack only has to cover f32
/// rounding: a point and a centre each rounded by half a unit in the last place per axis
/// put the distance off by at most 1.1e-4 m at 1 km ([`FAR_M`]), and an angle of a few
/// turns by about 2e-6 rad.
const PREFILTER_SLACK_M: f64 = 2e-4;
const PREFILTER_SLACK_RAD: f64 = 1e-5;

/// A map keyed by cube or cell, hashed by [`CubeHasher`] (the thinning uses it too).
pub(crate) type CubeMap<V> = HashMap<[i32; 3], V, BuildHasherDefault<CubeHasher>>;

/// A count per cell.
type Cells = CubeMap<usize>;

/// The largest sum of `counts` over a block of [`SPAN`] cells, summed one axis at a time.
fn max_block_sum(counts: Cells) -> usize {
    let mut sums = counts;
    for (axis, span) in SPAN.iter().enumerate() {
        let mut next: Cells = HashMap::default();
        for (cell, &count) in &sums {
            for d in 0..*span {
                let mut c = *cell;
                c[axis] += d;
                *next.entry(c).or_default() += count;
            }
        }
        sums = next;
    }
    sums.values().copied().max().unwrap_or(0)
}

/// A column of the directory: where its run of first points starts, its lowest height and
/// how many heights it spans.
#[derive(Clone, Copy, Debug, Default)]
struct Column {
    first: u32,
    lowest: i32,
    heights: u32,
}

/// Every point of a cloud filed by cell, with its base angle: sorted by column (x, y),
/// then by height, so that the heights of a column a gather reads are one run of points,
/// found through a dense directory of columns and, per column, the first point of each
/// height from its lowest to its highest (no search). A first pass tests single-precision
/// coordinates eight at a time; the few it cannot decide are checked exactly.
#[derive(Clone, Debug)]
pub struct VoxelIndex {
    /// The gather radius this index is for, metres: the columns' width.
    radius_m: f64,
    /// 1 / the columns' width and 1 / the heights' height, per metre.
    per_column_m: f64,
    per_height_m: f64,
    /// Column coordinates of the directory's first column, and its size in columns.
    origin: [i32; 2],
    size: [usize; 2],
    columns: Vec<Column>,
    /// Per column, from its lowest height to one past its highest: the index of the first
    /// point at or above that height.
    starts: Vec<u32>,
    /// The most points one gather reads ([`max_read`](Self::max_read)).
    max_read: usize,
    /// By cell: x, y, z and base angle in single precision, one column each, for the
    /// first pass, padded with [`LANES`] points no query reaches.
    xs: Vec<f32>,
    ys: Vec<f32>,
    zs: Vec<f32>,
    bases: Vec<f32>,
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
        let (per_column_m, per_height_m) =
            (f64::from(COLUMNS) / radius_m, f64::from(HEIGHTS) / radius_m);
        let key = |p: &[f64; 3]| {
            [
                cell_of(p[0], per_column_m),
                cell_of(p[1], per_column_m),
                cell_of(p[2], per_height_m),
            ]
        };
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
            per_column_m,
            per_height_m,
            origin: if n == 0 { [0, 0] } else { lo },
            size,
            columns: vec![Column::default(); size[0] * size[1]],
            starts: Vec::new(),
            max_read: 0,
            xs: Vec::with_capacity(n + LANES),
            ys: Vec::with_capacity(n + LANES),
            zs: Vec::with_capacity(n + LANES),
            bases: Vec::with_capacity(n + LANES),
            exact: Vec::with_capacity(n),
            index: Vec::with_capacity(n),
        };
        let mut counts: Cells = HashMap::default();
        for (cell, k) in &entries {
            let p = positions[*k as usize];
            let base = cloud.angles()[*k as usize][0];
            out.xs.push(p[0] as f32);
            out.ys.push(p[1] as f32);
            out.zs.push(p[2] as f32);
            out.bases.push(base as f32);
            out.exact.push((p, base));
            out.index.push(*k);
            *counts.entry(*cell).or_default() += 1;
        }
        for _ in 0..LANES {
            out.xs.push(f32::INFINITY);
            out.ys.push(f32::INFINITY);
            out.zs.push(f32::INFINITY);
            out.bases.push(f32::NAN);
        }
        // Each column's run of first points, height by height.
        let mut at = 0;
        while at < n {
            let column = [entries[at].0[0], entries[at].0[1]];
            let end = at + entries[at..].partition_point(|(c, _)| [c[0], c[1]] == column);
            let (lowest, highest) = (entries[at].0[2], entries[end - 1].0[2]);
            let first = out.starts.len() as u32;
            let mut k = at;
            for height in lowest..=highest.saturating_add(1) {
                k += entries[k..end].partition_point(|(c, _)| c[2] < height);
                out.starts.push(k as u32);
            }
            if let Some(slot) = out.column_of(column[0], column[1]) {
                out.columns[slot] = Column {
                    first,
                    lowest,
                    heights: (highest - lowest + 1) as u32,
                };
            }
            at = end;
        }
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
    /// largest number of points in any block of 3 x 3 columns and 9 heights.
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
        let (x0, x1) = (
            cell_of(c[0] - r, self.per_column_m),
            cell_of(c[0] + r, self.per_column_m),
        );
        let (y0, y1) = (
            cell_of(c[1] - r, self.per_column_m),
            cell_of(c[1] + r, self.per_column_m),
        );
        let (z0, z1) = (
            i64::from(cell_of(c[2] - r, self.per_height_m)),
            i64::from(cell_of(c[2] + r, self.per_height_m)),
        );
        // The first pass, in single precision: out beyond the bounds plus the slack, in
        // within the bounds less the slack, checked exactly between the two.
        let f = [c[0] as f32, c[1] as f32, c[2] as f32];
        let out_r2 = ((r + PREFILTER_SLACK_M) * (r + PREFILTER_SLACK_M)) as f32;
        let in_r2 = ((r - PREFILTER_SLACK_M).max(0.0).powi(2)) as f32;
        let (out_lo, out_hi) = (
            (b_lo - PREFILTER_SLACK_RAD) as f32,
            (b_hi + PREFILTER_SLACK_RAD) as f32,
        );
        let (in_lo, in_hi) = (
            (b_lo + PREFILTER_SLACK_RAD) as f32,
            (b_hi - PREFILTER_SLACK_RAD) as f32,
        );
        let mut read = 0;
        for ix in x0..=x1 {
            for iy in y0..=y1 {
                let Some(slot) = self.column_of(ix, iy) else {
                    continue;
                };
                let column = self.columns[slot];
                // The column's heights from z0 to z1: one run of points.
                let heights = i64::from(column.heights);
                let lowest = i64::from(column.lowest);
                let from = (z0 - lowest).clamp(0, heights) as usize;
                let to = (z1 + 1 - lowest).clamp(0, heights) as usize;
                let first = column.first as usize;
                let (start, end) = (
                    self.starts[first + from] as usize,
                    self.starts[first + to] as usize,
                );
                read += end - start;
                let mut k = start;
                while k < end {
                    let lanes = |v: &[f32]| -> [f32; LANES] {
                        let mut out = [0.0; LANES];
                        out.copy_from_slice(&v[k..k + LANES]);
                        out
                    };
                    let (xs, ys, zs, bs) = (
                        lanes(&self.xs),
                        lanes(&self.ys),
                        lanes(&self.zs),
                        lanes(&self.bases),
                    );
                    let mut d2 = [0f32; LANES];
                    for l in 0..LANES {
                        let (x, y, z) = (xs[l] - f[0], ys[l] - f[1], zs[l] - f[2]);
                        d2[l] = x * x + y * y + z * z;
                    }
                    let (mut maybe, mut sure) = ([0u8; LANES], [0u8; LANES]);
                    for l in 0..LANES {
                        maybe[l] =
                            u8::from((d2[l] <= out_r2) & (bs[l] >= out_lo) & (bs[l] <= out_hi));
                        sure[l] = u8::from((d2[l] <= in_r2) & (bs[l] >= in_lo) & (bs[l] <= in_hi));
                    }
                    let (mut maybe, sure) = (bits(maybe), bits(sure));
                    // Lanes past the run's end belong to the next run.
                    if end - k < LANES {
                        maybe &= (1u32 << (end - k)) - 1;
                    }
                    while maybe != 0 {
                        let l = maybe.trailing_zeros() as usize;
                        maybe &= maybe - 1;
                        if (sure >> l) & 1 == 1
                            || self.exactly_within(k + l, centre, r2, (b_lo, b_hi))
                        {
                            found(k + l);
                        }
                    }
                    k += LANES;
                }
            }
        }
        read
    }

    /// Whether the point at `k` is within `sqrt(r2)` of `centre` with its base angle in
    /// `[lo, hi]`, in double precision.
    fn exactly_within(
        &self,
        k: usize,
        centre: &Point3<f64>,
        r2: f64,
        (lo, hi): (f64, f64),
    ) -> bool {
        let (q, b) = self.exact[k];
        let d2 = (q[0] - centre.x).powi(2) + (q[1] - centre.y).powi(2) + (q[2] - centre.z).powi(2);
        d2 <= r2 && b >= lo && b <= hi
    }
}
