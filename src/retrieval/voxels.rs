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
use wide::{f32x4, u32x4, CmpGe, CmpLe};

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

/// The cell coordinate of `v` in cells of `per_m` a metre (clamped as [`cube_of`]; NaN
/// to 0). Rounded down by hand: without SSE4.1, `f64::floor` is a call.
#[inline]
fn cell_of(v: f64, per_m: f64) -> i32 {
    let x = (v * per_m).clamp(-1e9, 1e9);
    let t = x as i32;
    t - i32::from(f64::from(t) > x)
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

/// Points the first pass tests at once, one [`Block`]: four single-precision lanes, one
/// SSE register, the x86-64 baseline.
const LANES: usize = 4;

/// Four points as the first pass reads them: x, y, z and base angle in single precision,
/// each four lanes, in one cache line (one aligned load per field, one line for four
/// points, where four columns had four lines in flight for each run).
#[derive(Clone, Copy, Debug)]
#[repr(C, align(64))]
struct Block {
    x: f32x4,
    y: f32x4,
    z: f32x4,
    base: f32x4,
}

impl Block {
    /// Four points no query reaches (the last block's lanes past the points).
    fn none() -> Block {
        Block {
            x: f32x4::splat(f32::INFINITY),
            y: f32x4::splat(f32::INFINITY),
            z: f32x4::splat(f32::INFINITY),
            base: f32x4::splat(f32::NAN),
        }
    }
}

/// The lanes set in each four-bit mask, first to last, padded with zeros.
const COMPACT: [[u32; LANES]; 16] = {
    let mut table = [[0; LANES]; 16];
    let mut mask = 0;
    while mask < 16 {
        let (mut lane, mut n) = (0, 0);
        while lane < LANES {
            if mask & (1 << lane) != 0 {
                table[mask][n] = lane as u32;
                n += 1;
            }
            lane += 1;
        }
        mask += 1;
    }
    table
};

/// The number of lanes set in each four-bit mask (a table: `popcnt` is not in the
/// x86-64 baseline).
const KEPT: [u8; 16] = [0, 1, 1, 2, 1, 2, 2, 3, 1, 2, 2, 3, 2, 3, 3, 4];

/// What one [`VoxelIndex::gather`] did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Gathered {
    /// Points kept: the first this many places were written.
    pub kept: usize,
    /// Points read (at most [`VoxelIndex::max_read`]).
    pub read: usize,
    /// Whether points were left out for want of room.
    pub overflowed: bool,
}

/// The first pass's bounds for one gather, in single precision, one per lane: the ball's
/// centre, its squared radius and the base interval, widened (`out_`) and narrowed
/// (`in_`) by the slack.
struct FirstPass {
    centre: [f32x4; 3],
    out_r2: f32x4,
    in_r2: f32x4,
    out_base: (f32x4, f32x4),
    in_base: (f32x4, f32x4),
}

impl FirstPass {
    /// The bounds for a ball of radius `r` round `c` and base angles in `base`.
    fn new(c: &[f64; 3], r: f64, base: (f64, f64)) -> FirstPass {
        let lanes = |v: f64| f32x4::splat(v as f32);
        let slack_m =
            PREFILTER_SLACK_PER_M * (c[0].abs().max(c[1].abs()).max(c[2].abs()) + 2.0 * r);
        FirstPass {
            centre: c.map(lanes),
            out_r2: lanes((r + slack_m) * (r + slack_m)),
            in_r2: lanes((r - slack_m).max(0.0).powi(2)),
            out_base: (
                lanes(base.0 - PREFILTER_SLACK_RAD),
                lanes(base.1 + PREFILTER_SLACK_RAD),
            ),
            in_base: (
                lanes(base.0 + PREFILTER_SLACK_RAD),
                lanes(base.1 - PREFILTER_SLACK_RAD),
            ),
        }
    }

    /// For four points, as lane masks: those within the widened bounds, and those within
    /// the narrowed ones (certain); their base angles only when `BASE`. A handful of SSE
    /// instructions; a mask's sign bits give its lanes by one `movmskps`.
    #[inline(always)]
    fn test<const BASE: bool>(&self, block: &Block) -> (f32x4, f32x4) {
        let x = block.x - self.centre[0];
        let y = block.y - self.centre[1];
        let z = block.z - self.centre[2];
        let d2 = x * x + y * y + z * z;
        let (mut maybe, mut sure) = (d2.cmp_le(self.out_r2), d2.cmp_le(self.in_r2));
        if BASE {
            let b = block.base;
            maybe = maybe & b.cmp_ge(self.out_base.0) & b.cmp_le(self.out_base.1);
            sure = sure & b.cmp_ge(self.in_base.0) & b.cmp_le(self.in_base.1);
        }
        (maybe, sure)
    }

    /// [`test`](Self::test) as bits (lane l at bit l), only the lanes set in `live`: for a
    /// run's first and last blocks, whose other lanes are outside the run.
    #[inline(always)]
    fn test_lanes<const BASE: bool>(&self, block: &Block, live: u32) -> (u32, u32) {
        let (maybe, sure) = self.test::<BASE>(block);
        (
            maybe.move_mask() as u32 & live,
            sure.move_mask() as u32 & live,
        )
    }
}

/// A gather's ball in double precision: its centre, squared radius and base interval.
struct Ball<'a> {
    centre: &'a Point3<f64>,
    r2: f64,
    base: (f64, f64),
}

/// Slack of the single-precision first pass: it lets through every point within the
/// bounds plus the slack, and takes as certain only those within the bounds less the
/// slack; the rest are checked in double precision. So the slack only has to cover f32
/// rounding. For the distance it is this much per metre of the largest coordinate the
/// gather can meet, `M = max |centre_i| + radius`: a point and the centre each rounded by
/// half a unit in the last place per axis (at most `2^-24 M` each) put the distance off
/// by at most `2 sqrt(3) 2^-24 M`, and the subtractions, products and sums in f32 and the
/// rounded squared radius by about `3 2^-24 (radius + slack)` more; `2^-20 (M + radius)`
/// is four times their sum. (About 1e-6 m for an arm a metre across, so that few points
/// of a gather need the second check; 1e-3 m at 1 km, [`FAR_M`].)
const PREFILTER_SLACK_PER_M: f64 = 1.0 / (1u32 << 20) as f64;
/// The same for the base angle, radians: an angle of a few turns and the interval's ends
/// rounded by about 2e-6 rad together.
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
    /// The lowest and highest base angle of its points, radians.
    base: (f64, f64),
}

/// Every point of a cloud filed by cell, with its base angle: sorted by column (x, y),
/// then by height, so that the heights of a column a gather reads are one run of points,
/// found through a dense directory of columns and, per column, the first point of each
/// height from its lowest to its highest (no search), and the range of its base angles:
/// where that range is all inside the gather's interval (most columns away from the A1
/// axis), only distances are tested, and where it is all outside, the column is not read.
/// A first pass tests single-precision coordinates four at a time (SSE through `wide`)
/// and writes the kept places without a branch; the few it cannot decide are checked
/// exactly.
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
    /// By cell, four points a block: x, y, z and base angle in single precision, for the
    /// first pass (point k in block k / 4, lane k % 4; the last block's lanes past the
    /// points reach no query).
    blocks: Vec<Block>,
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
            blocks: vec![Block::none(); n.div_ceil(LANES)],
            exact: Vec::with_capacity(n),
            index: Vec::with_capacity(n),
        };
        let mut counts: Cells = HashMap::default();
        for (place, (cell, k)) in entries.iter().enumerate() {
            let p = positions[*k as usize];
            let base = cloud.angles()[*k as usize][0];
            if let Some(block) = out.blocks.get_mut(place / LANES) {
                let lane = place % LANES;
                let set = |v: &mut f32x4, x: f64| {
                    let mut lanes = v.to_array();
                    lanes[lane] = x as f32;
                    *v = f32x4::new(lanes);
                };
                set(&mut block.x, p[0]);
                set(&mut block.y, p[1]);
                set(&mut block.z, p[2]);
                set(&mut block.base, base);
            }
            out.exact.push((p, base));
            out.index.push(*k);
            *counts.entry(*cell).or_default() += 1;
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
                let angles = entries[at..end]
                    .iter()
                    .map(|(_, k)| cloud.angles()[*k as usize][0]);
                out.columns[slot] = Column {
                    first,
                    lowest,
                    heights: (highest - lowest + 1) as u32,
                    // (A NaN angle, which sampling never gives, leaves the range NaN:
                    // then the column is neither skipped nor spared the base test.)
                    base: angles.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), b| {
                        if b.is_nan() || lo.is_nan() {
                            (f64::NAN, f64::NAN)
                        } else {
                            (lo.min(b), hi.max(b))
                        }
                    }),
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

    /// Gather into `places` the place (in the index's own order: [`position`](Self::position),
    /// [`cloud_index`](Self::cloud_index)) of every point within `radius_m` of `centre`
    /// whose base angle is in `base` (the base joint's interval of the preimage box round
    /// the query's configuration, [`ArmModel::base_interval`](crate::arm::ArmModel::base_interval):
    /// the points on the query's turn and side of the base, which is what tells apart the
    /// places that overlap in space), in the index's order; points beyond the room of
    /// `places` are left out ([`Gathered::overflowed`]). A radius beyond the index's is
    /// taken as the index's. Allocation-free.
    pub fn gather(
        &self,
        base: &Interval,
        centre: &Point3<f64>,
        radius_m: f64,
        places: &mut [u32],
    ) -> Gathered {
        let mut out = Gathered::default();
        if !(centre.coords.iter().all(|v| v.is_finite()) && radius_m >= 0.0) {
            return out;
        }
        let r = radius_m.min(self.radius_m);
        let r2 = r * r;
        // A NaN bound (the interval could not be computed) excludes nothing.
        let bounds = (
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
        let pass = FirstPass::new(&c, r, bounds);
        let ball = Ball {
            centre,
            r2,
            base: bounds,
        };
        // The runs of the columns round the query, each with whether its base angles need
        // testing, all found before any is read (4% faster than reading each as found).
        let mut runs = [(0usize, 0usize, false); (SPAN[0] * SPAN[1]) as usize];
        let mut n_runs: usize = 0;
        for ix in x0..=x1 {
            for iy in y0..=y1 {
                let Some(slot) = self.column_of(ix, iy) else {
                    continue;
                };
                let column = self.columns[slot];
                // The column's base angles decide for all its points, when they are all
                // on one side of an end of the interval.
                let (lo, hi) = column.base;
                if hi < bounds.0 || lo > bounds.1 {
                    continue;
                }
                // The column's heights from z0 to z1: one run of points.
                let heights = i64::from(column.heights);
                let lowest = i64::from(column.lowest);
                let from = (z0 - lowest).clamp(0, heights) as usize;
                let to = (z1 + 1 - lowest).clamp(0, heights) as usize;
                let first = column.first as usize;
                let (Some(&start), Some(&end)) =
                    (self.starts.get(first + from), self.starts.get(first + to))
                else {
                    continue;
                };
                let (start, end) = (start as usize, end as usize);
                if start == end {
                    continue;
                }
                if let Some(slot) = runs.get_mut(n_runs) {
                    *slot = (start, end, !(lo >= bounds.0 && hi <= bounds.1));
                    n_runs += 1;
                }
            }
        }
        for &(start, end, test_base) in &runs[..n_runs] {
            let run = start..end;
            out.read += run.len();
            let kept = if test_base {
                self.scan::<true>(&pass, run.clone(), &mut places[out.kept..])
            } else {
                self.scan::<false>(&pass, run.clone(), &mut places[out.kept..])
            };
            match kept {
                Some(kept) => out.kept += kept,
                None => {
                    let (kept, overflowed) = self.scan_exactly(&ball, run, &mut places[out.kept..]);
                    out.kept += kept;
                    out.overflowed |= overflowed;
                }
            }
        }
        out
    }

    /// The kept places of one run of points into `places`, by the first pass (the base
    /// angles tested when `BASE`): how many, or `None` where the first pass could not
    /// decide a point (the run is then read exactly: it happens within a micrometre of
    /// the ball or a hundred-thousandth of a radian of the interval) or `places` has no
    /// room for four places a block. The first and last blocks are taken apart, with the
    /// lanes outside the run masked off, so that the blocks between take no mask; no call
    /// inside the loop, so that its bounds stay in registers.
    #[inline(always)]
    fn scan<const BASE: bool>(
        &self,
        pass: &FirstPass,
        run: std::ops::Range<usize>,
        places: &mut [u32],
    ) -> Option<usize> {
        if run.is_empty() {
            return Some(0);
        }
        let (first, last) = (run.start / LANES, (run.end - 1) / LANES);
        let blocks = self.blocks.get(first..=last)?;
        let room = places.get_mut(..blocks.len() * LANES)?;
        let head = (0xf << (run.start % LANES)) & 0xf;
        let tail = 0xf >> (LANES - 1 - (run.end - 1) % LANES);
        // Branch-free: the kept lanes' places written over the next four (never past the
        // room's last four, which the count keeps them within anyway), as many of them
        // counted as were kept.
        let top = room.len() - LANES;
        let mut kept = 0;
        let mut keep = |sure: u32, at: u32x4| {
            let to = kept.min(top);
            let lanes = at + u32x4::new(COMPACT[(sure & 0xf) as usize]);
            room[to..to + LANES].copy_from_slice(&lanes.to_array());
            kept += usize::from(KEPT[(sure & 0xf) as usize]);
        };
        let four = u32x4::splat(LANES as u32);
        let mut at = u32x4::splat((first * LANES) as u32);
        // The first block, and the last if it is the only one, with the lanes outside
        // the run masked off.
        let (head_block, rest) = blocks.split_first()?;
        let live = if rest.is_empty() { head & tail } else { head };
        let (maybe, sure) = pass.test_lanes::<BASE>(head_block, live);
        let mut doubt_edges = maybe ^ sure;
        keep(sure, at);
        let mut doubt = f32x4::ZERO;
        if let Some((tail_block, between)) = rest.split_last() {
            for block in between {
                at += four;
                let (maybe, sure) = pass.test::<BASE>(block);
                doubt |= maybe ^ sure;
                keep(sure.move_mask() as u32, at);
            }
            at += four;
            let (maybe, sure) = pass.test_lanes::<BASE>(tail_block, tail);
            doubt_edges |= maybe ^ sure;
            keep(sure, at);
        }
        (doubt_edges | doubt.move_mask() as u32 == 0).then_some(kept)
    }

    /// The places of one run of points within the ball, each tested exactly, into what
    /// room `places` has: how many, and whether any were left out.
    #[cold]
    #[inline(never)]
    fn scan_exactly(
        &self,
        ball: &Ball,
        run: std::ops::Range<usize>,
        places: &mut [u32],
    ) -> (usize, bool) {
        let (mut kept, mut overflowed) = (0, false);
        for k in run {
            if self.exactly_within(k, ball) {
                match places.get_mut(kept) {
                    Some(place) => {
                        *place = k as u32;
                        kept += 1;
                    }
                    None => overflowed = true,
                }
            }
        }
        (kept, overflowed)
    }

    /// Whether the point at `k` is in `ball`, in double precision.
    fn exactly_within(&self, k: usize, ball: &Ball) -> bool {
        let Some(&(q, b)) = self.exact.get(k) else {
            return false;
        };
        let c = ball.centre;
        let d2 = (q[0] - c.x).powi(2) + (q[1] - c.y).powi(2) + (q[2] - c.z).powi(2);
        d2 <= ball.r2 && b >= ball.base.0 && b <= ball.base.1
    }
}
