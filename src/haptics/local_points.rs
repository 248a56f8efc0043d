//! The cloud renderer's local points: what a gather keeps of the cloud round the proxy,
//! as columns so that the renderer's distance loops vectorise, in fixed buffers so that
//! a gather allocates nothing.

/// Most local points kept at once; more are ignored (counted in the renderer's
/// `overflows`).
pub(super) const BUFFER: usize = 1 << 15;

/// The most points a renderer files: a [`Record`] keeps the index in the cloud in 28
/// bits, beside the surface code in four.
pub(super) const MAX_POINTS: usize = 1 << 28;

// Every surface code fits the record's four bits.
const _: () = assert!(crate::arm::Surface::MAX <= 16);

/// One local point as the renderer files it and a gather copies it in: its offset
/// position, outward normal and base angle of an A1 wall point (NaN for the others), in
/// single precision, and its index in the cloud with its surface code, in half a cache
/// line. The renderer keeps one per point, in the order its neighbourhood files them, so
/// that two points a gather keeps cost one line read, and the copy reads one record where
/// it read a position and a record (with the position in double precision beside it, a
/// point took a whole line). Single precision rounds a position a metre from the base by
/// 0.06 um at most, the normal by about 1e-7 rad and a base angle within a turn either
/// way by 2.4e-7 rad at most, far below any sampling of a limit.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(32))]
pub(super) struct Record {
    position: [f32; 3],
    normal: [f32; 3],
    turn: f32,
    /// Index in the cloud, shifted up four bits, and the surface code below.
    tag: u32,
}

impl Record {
    /// The record of a point at `position` with outward unit `normal`, `turn` its base
    /// angle (NaN if not an A1 wall point); `index` below [`MAX_POINTS`] and `code` below
    /// 16 (the bits above are dropped).
    #[inline]
    pub(super) fn new(
        position: [f64; 3],
        turn: f64,
        normal: [f64; 3],
        index: u32,
        code: u8,
    ) -> Record {
        Record {
            position: position.map(|v| v as f32),
            normal: normal.map(|v| v as f32),
            turn: turn as f32,
            tag: (index << 4) | u32::from(code & 0xf),
        }
    }

    /// The offset position, metres.
    #[inline]
    pub(super) fn position(&self) -> [f64; 3] {
        self.position.map(f64::from)
    }

    /// The outward unit normal.
    #[inline]
    pub(super) fn normal(&self) -> nalgebra::Vector3<f64> {
        let [x, y, z] = self.normal;
        nalgebra::Vector3::new(f64::from(x), f64::from(y), f64::from(z))
    }

    /// The base angle of an A1 wall point, radians; NaN for the others.
    #[inline]
    pub(super) fn turn(&self) -> f64 {
        f64::from(self.turn)
    }

    /// Whether the point is an A1 wall point.
    #[inline]
    pub(super) fn is_wall(&self) -> bool {
        !self.turn.is_nan()
    }

    /// The index in the cloud.
    #[inline]
    pub(super) fn index(&self) -> u32 {
        self.tag >> 4
    }

    /// The surface code.
    #[inline]
    pub(super) fn code(&self) -> u8 {
        (self.tag & 0xf) as u8
    }
}

/// The local points: offset position in three columns, in double precision (for the
/// distance loops), and each point's record beside them (for the few points a loop looks
/// at further); first the points that are obstacles whatever the base angle (turn NaN,
/// "fixed"), then the A1 wall points. They are in place as they are added, without a
/// partition: the buffers are twice [`BUFFER`] long, the fixed points fill down from the
/// middle and the wall points up from it, so that the points are
/// `[middle - fixed, middle + walls)`, in that order, and a point's place is chosen
/// without a branch. The three columns are one
/// buffer (x, then y, then z) and every length a power of two, so that the copy loop
/// needs one pointer for them and no bounds check.
#[derive(Clone, Debug, Default)]
pub(super) struct LocalPoints {
    /// x in `[0, LEN)`, y in `[LEN, 2 LEN)`, z in `[2 LEN, 3 LEN)`.
    xyz: Vec<f64>,
    record: Vec<Record>,
    /// How many fixed points, and how many A1 wall points.
    fixed: usize,
    walls: usize,
}

/// The length of each column: [`BUFFER`] points either side of the middle.
const LEN: usize = 2 * BUFFER;

/// Where the fixed points end and the wall points begin, in the buffers.
const MIDDLE: usize = BUFFER;

impl LocalPoints {
    /// Room for [`BUFFER`] points (allocated once, here).
    pub(super) fn new() -> LocalPoints {
        let none = Record::new([0.0; 3], f64::NAN, [0.0; 3], 0, 0);
        LocalPoints {
            xyz: vec![0.0; 3 * LEN],
            record: vec![none; LEN],
            fixed: 0,
            walls: 0,
        }
    }

    /// Number of local points.
    pub(super) fn len(&self) -> usize {
        self.fixed + self.walls
    }

    /// How many of them are fixed points: `[0, fixed)` are, the rest are A1 wall points.
    pub(super) fn fixed(&self) -> usize {
        self.fixed
    }

    /// The buffers' range of the points, in column `axis` (0 for the records).
    fn span(&self, axis: usize) -> std::ops::Range<usize> {
        axis * LEN + MIDDLE - self.fixed..axis * LEN + MIDDLE + self.walls
    }

    /// The points' x, metres, `[0, len)` (and so on for y, z and the records).
    pub(super) fn xs(&self) -> &[f64] {
        self.xyz.get(self.span(0)).unwrap_or_default()
    }

    /// The points' y, metres.
    pub(super) fn ys(&self) -> &[f64] {
        self.xyz.get(self.span(1)).unwrap_or_default()
    }

    /// The points' z, metres.
    pub(super) fn zs(&self) -> &[f64] {
        self.xyz.get(self.span(2)).unwrap_or_default()
    }

    /// The points' records.
    pub(super) fn records(&self) -> &[Record] {
        self.record.get(self.span(0)).unwrap_or_default()
    }

    /// The local points' indices in the cloud.
    pub(super) fn indices(&self) -> impl ExactSizeIterator<Item = u32> + '_ {
        self.records().iter().map(Record::index)
    }

    /// No local points.
    pub(super) fn clear(&mut self) {
        self.fixed = 0;
        self.walls = 0;
    }

    /// Add a point, unless the buffer is full: then false.
    pub(super) fn push(&mut self, point: &Record) -> bool {
        self.extend(std::iter::once(point)) == 1
    }

    /// Add `points`, as many as there is room for, each written straight to its place
    /// (chosen without a branch: below the fixed points or above the wall points): how
    /// many were added.
    pub(super) fn extend<P: std::borrow::Borrow<Record>>(
        &mut self,
        points: impl Iterator<Item = P>,
    ) -> usize {
        let (before, up, down) = (self.len(), MIDDLE + self.walls, MIDDLE - self.fixed);
        let (Ok(xyz), Ok(records)) = (
            <&mut [f64; 3 * LEN]>::try_from(self.xyz.as_mut_slice()),
            <&mut [Record; LEN]>::try_from(self.record.as_mut_slice()),
        ) else {
            return 0;
        };
        let room = BUFFER.saturating_sub(before);
        let (up, down) = fill(xyz, records, points.take(room), up, down);
        (self.fixed, self.walls) = (MIDDLE - down, up - MIDDLE);
        self.len() - before
    }

    /// Swap local points `i` and `j` (both `< len`; else nothing happens).
    #[inline]
    pub(super) fn swap(&mut self, i: usize, j: usize) {
        let start = MIDDLE - self.fixed;
        let (i, j) = (start + i, start + j);
        if i != j && i.max(j) < MIDDLE + self.walls && self.xyz.len() == 3 * LEN {
            for axis in 0..3 {
                self.xyz.swap(axis * LEN + i, axis * LEN + j);
            }
            self.record.swap(i, j);
        }
    }
}

/// [`LocalPoints::extend`]'s loop: `points` (no more than there is room for) into the
/// columns and records, the wall points at `up` and upwards, the fixed points below
/// `down` and downwards; the two ends afterwards. Not inlined, and with nothing else
/// live, so that the loop keeps all it needs in registers (inlined into the gather, or
/// with the points' count live beside it, it kept two on the stack).
#[inline(never)]
fn fill<P: std::borrow::Borrow<Record>>(
    xyz: &mut [f64; 3 * LEN],
    records: &mut [Record; LEN],
    points: impl Iterator<Item = P>,
    mut up: usize,
    mut down: usize,
) -> (usize, usize) {
    for point in points {
        // (Read through the reference: a copy of the record on the stack first took
        // twice the instructions.)
        let record: &Record = point.borrow();
        let wall = usize::from(record.is_wall());
        // (In the buffers: down > 0 while there is room. The mask only shows the compiler
        // that the place is within them.)
        let place = if wall == 1 { up } else { down.wrapping_sub(1) } & (LEN - 1);
        let [x, y, z] = record.position();
        xyz[place] = x;
        xyz[LEN + place] = y;
        xyz[2 * LEN + place] = z;
        records[place] = *record;
        up += wall;
        down -= 1 - wall;
    }
    (up, down)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record(j: usize, wall: bool) -> Record {
        Record::new(
            [j as f64, 2.0 * j as f64, 3.0 * j as f64],
            if wall { j as f64 } else { f64::NAN },
            [1.0, 0.0, j as f64],
            100 + j as u32,
            (j % 7) as u8,
        )
    }

    #[test]
    fn the_fixed_points_go_first_each_record_whole() {
        let mut local = LocalPoints::new();
        for walls in [|j: usize| j % 3 == 0, |_| false, |_| true] {
            local.clear();
            for j in 0..20 {
                assert!(local.push(&record(j, walls(j))));
            }
            let fixed = local.fixed();
            assert_eq!(local.len(), 20);
            // Against a count by hand.
            assert_eq!(fixed, (0..20).filter(|&j| !walls(j)).count());
            for k in 0..local.len() {
                let got = local.records()[k];
                let j = (got.index() - 100) as usize;
                let want = record(j, walls(j));
                assert_eq!(
                    [local.xs()[k], local.ys()[k], local.zs()[k]],
                    want.position()
                );
                assert_eq!(got.normal(), want.normal());
                assert_eq!(got.code(), want.code());
                assert_eq!(got.is_wall(), want.is_wall());
                assert_eq!(k < fixed, !walls(j), "point {k} (record {j})");
            }
            let mut seen: Vec<u32> = local.indices().collect();
            seen.sort_unstable();
            assert_eq!(seen, (100..120).collect::<Vec<u32>>(), "every record once");
        }
    }

    #[test]
    fn a_record_keeps_its_normal_to_a_ten_millionth_of_a_radian() {
        // Unit normals all round the sphere (a Fibonacci lattice), against the double
        // precision ones they were made from.
        let n = 10_000;
        let mut worst: f64 = 0.0;
        for k in 0..n {
            let z = 1.0 - (2.0 * k as f64 + 1.0) / n as f64;
            let phi = k as f64 * 2.399_963_229_728_653;
            let r = (1.0 - z * z).sqrt();
            let want = nalgebra::Vector3::new(r * phi.cos(), r * phi.sin(), z);
            let got = Record::new([0.0; 3], f64::NAN, want.into(), 0, 0).normal();
            worst = worst.max(got.cross(&want).norm().atan2(got.dot(&want)));
        }
        assert!(worst < 1e-7, "{worst} rad");
        assert!(worst > 0.0, "the normal is rounded: the test must see it");
    }

    #[test]
    fn a_record_keeps_its_position_and_angle_as_documented() {
        // Positions within a metre of the base and angles within a turn either way, from a
        // multiply-shift hash, against the bounds the record's documentation gives:
        // 0.06 um a metre from the base, 2.4e-7 rad; and the index and code kept whole.
        let (mut worst_m, mut worst_rad): (f64, f64) = (0.0, 0.0);
        for k in 0..10_000u64 {
            let h = |salt: u64| {
                let x = (k ^ (salt << 32)).wrapping_mul(0x9E37_79B9_7F4A_7C15);
                (x >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
            };
            let position = [h(1), h(2), h(3)].map(|v| v / 3f64.sqrt());
            let turn = 2.0 * std::f64::consts::PI * h(4);
            let (index, code) = (
                (k as u32).wrapping_mul(26_843) % MAX_POINTS as u32,
                k as u8 % 16,
            );
            let record = Record::new(position, turn, [0.0, 0.0, 1.0], index, code);
            let got = record.position();
            let off = (0..3)
                .map(|a| (got[a] - position[a]).powi(2))
                .sum::<f64>()
                .sqrt();
            worst_m = worst_m.max(off);
            worst_rad = worst_rad.max((record.turn() - turn).abs());
            assert_eq!((record.index(), record.code()), (index, code));
            assert!(record.is_wall());
        }
        assert!(worst_m <= 0.06e-6, "{worst_m} m");
        assert!(worst_rad <= 2.4e-7, "{worst_rad} rad");
        assert!(
            worst_m > 0.0 && worst_rad > 0.0,
            "rounded: the test must see it"
        );
        let top = Record::new([0.0; 3], f64::NAN, [0.0; 3], MAX_POINTS as u32 - 1, 15);
        assert_eq!((top.index(), top.code()), (MAX_POINTS as u32 - 1, 15));
        assert!(!top.is_wall());
    }

    #[test]
    fn any_mix_of_walls_added_at_once_is_in_place_in_order() {
        let mut local = LocalPoints::new();
        // The model: the fixed points and the wall points, each in the order added.
        let (mut fixed, mut walls): (Vec<usize>, Vec<usize>) = (Vec::new(), Vec::new());
        // Lengths 0 to 40, walls drawn from a multiply-shift hash of (trial, j), added
        // onto what is there (cleared every fifth trial), one at a time or all at once.
        for trial in 0..400u64 {
            if trial % 5 == 0 {
                local.clear();
                (fixed, walls) = (Vec::new(), Vec::new());
            }
            let n = (trial % 41) as usize;
            let first = 1000 * trial as usize;
            let is_wall = |j: usize| {
                let h = (j as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15);
                (h >> 61) < (trial % 9)
            };
            let points: Vec<Record> = (first..first + n).map(|j| record(j, is_wall(j))).collect();
            if trial % 2 == 0 {
                assert_eq!(local.extend(points.iter()), n);
            } else {
                for p in &points {
                    assert!(local.push(p));
                }
            }
            for j in first..first + n {
                if is_wall(j) {
                    walls.push(j);
                } else {
                    fixed.push(j);
                }
            }
            // The fixed points last added first (they fill down), then the walls in order.
            let want: Vec<usize> = fixed.iter().rev().chain(&walls).copied().collect();
            let got: Vec<usize> = local.indices().map(|i| i as usize - 100).collect();
            assert_eq!(got, want, "trial {trial}");
            assert_eq!(local.fixed(), fixed.len(), "trial {trial}");
            for (k, &j) in want.iter().enumerate() {
                assert_eq!(
                    local.xs()[k],
                    j as f64,
                    "trial {trial}: a column out of step"
                );
                assert_eq!(local.zs()[k], 3.0 * j as f64);
                assert_eq!(!local.records()[k].is_wall(), k < fixed.len());
            }
        }
    }

    #[test]
    fn a_swap_moves_whole_points_and_nothing_else() {
        let mut local = LocalPoints::new();
        for j in 0..10 {
            assert!(local.push(&record(j, j >= 4)));
        }
        let before: Vec<u32> = local.indices().collect();
        local.swap(5, 8);
        local.swap(2, 10); // beyond the points: nothing
        let mut want = before.clone();
        want.swap(5, 8);
        assert_eq!(local.indices().collect::<Vec<u32>>(), want);
        assert_eq!(local.xs()[5], f64::from(want[5] - 100));
        assert_eq!(local.ys()[8], 2.0 * f64::from(want[8] - 100));
    }

    #[test]
    fn a_full_buffer_takes_what_fits_and_says_so() {
        let mut local = LocalPoints::new();
        for j in 0..BUFFER - 10 {
            assert!(local.push(&record(j, j % 3 == 0)));
        }
        let walls_before = local.len() - local.fixed();
        let points: Vec<Record> = (0..40).map(|j| record(j, j % 2 == 0)).collect();
        assert_eq!(local.extend(points.iter()), 10);
        assert_eq!(local.len(), BUFFER);
        assert_eq!(
            local.len() - local.fixed(),
            walls_before + 5,
            "five walls of the ten"
        );
        assert!(!local.push(&record(0, false)));
        assert!(!local.push(&record(0, true)));
        assert_eq!(local.len(), BUFFER);
        // All walls, or none: the buffer holds BUFFER either way.
        for wall in [true, false] {
            local.clear();
            assert_eq!(local.extend((0..BUFFER).map(|j| record(j, wall))), BUFFER);
            assert!(!local.push(&record(0, wall)));
            assert_eq!(
                (local.len(), local.fixed()),
                (BUFFER, if wall { 0 } else { BUFFER })
            );
        }
        local.clear();
        assert_eq!(local.len(), 0);
    }
}
