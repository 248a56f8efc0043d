//! The cloud renderer's local points: what a gather keeps of the cloud round the proxy,
//! as columns so that the renderer's distance loops vectorise, in fixed buffers so that
//! a gather allocates nothing.

/// Most local points kept at once; more are ignored (counted in the renderer's
/// `overflows`).
pub(super) const BUFFER: usize = 1 << 15;

/// One local point as a gather copies it in: offset position, outward normal, base angle
/// of an A1 wall point (NaN for the others), index in the cloud and surface code. The
/// table keeps one per point in its own order, in one cache line, so that each point it
/// keeps costs one line read.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(64))]
pub(super) struct Filed {
    pub(super) position: [f64; 3],
    pub(super) normal: [f64; 3],
    pub(super) turn: f64,
    pub(super) index: u32,
    pub(super) code: u8,
}

/// The local points, `[0, len)` of each column: offset position in three columns (for
/// the distance loops), and each point's whole record beside them (for the few points a
/// loop looks at further). [`put_fixed_first`](Self::put_fixed_first) puts first the
/// points that are obstacles whatever the base angle, then the A1 wall points.
#[derive(Clone, Debug, Default)]
pub(super) struct LocalPoints {
    pub(super) x: Vec<f64>,
    pub(super) y: Vec<f64>,
    pub(super) z: Vec<f64>,
    pub(super) record: Vec<Filed>,
    len: usize,
    /// How many of them are A1 wall points.
    walls: usize,
}

impl LocalPoints {
    /// Room for [`BUFFER`] points (allocated once, here).
    pub(super) fn new() -> LocalPoints {
        let none = Filed {
            position: [0.0; 3],
            normal: [0.0; 3],
            turn: f64::NAN,
            index: 0,
            code: 0,
        };
        LocalPoints {
            x: vec![0.0; BUFFER],
            y: vec![0.0; BUFFER],
            z: vec![0.0; BUFFER],
            record: vec![none; BUFFER],
            len: 0,
            walls: 0,
        }
    }

    /// Number of local points.
    pub(super) fn len(&self) -> usize {
        self.len
    }

    /// The local points' indices in the cloud.
    pub(super) fn indices(&self) -> impl Iterator<Item = u32> + '_ {
        self.record[..self.len].iter().map(|r| r.index)
    }

    /// No local points.
    pub(super) fn clear(&mut self) {
        self.len = 0;
        self.walls = 0;
    }

    /// Add a point, unless the buffer is full: then false.
    #[inline(always)]
    pub(super) fn push(&mut self, point: &Filed) -> bool {
        let at = self.len;
        let (Some(x), Some(y), Some(z), Some(record)) = (
            self.x.get_mut(at),
            self.y.get_mut(at),
            self.z.get_mut(at),
            self.record.get_mut(at),
        ) else {
            return false;
        };
        (*x, *y, *z) = (point.position[0], point.position[1], point.position[2]);
        *record = *point;
        self.len = at + 1;
        self.walls += usize::from(!point.turn.is_nan());
        true
    }

    /// Put first the points that are obstacles whatever the base angle (turn NaN), then
    /// the A1 wall points; returns how many the first are. Nothing to do where no wall
    /// point was gathered, as away from the A1 walls; else a wall point from the front
    /// swapped with a fixed one from the back, as few swaps as there are misplaced.
    pub(super) fn put_fixed_first(&mut self) -> usize {
        let fixed = self.len - self.walls;
        if self.walls == 0 {
            return fixed;
        }
        let is_wall = |r: &Filed| !r.turn.is_nan();
        let (mut front, mut back) = (0, self.len);
        loop {
            while front < back && !is_wall(&self.record[front]) {
                front += 1;
            }
            while front < back && is_wall(&self.record[back - 1]) {
                back -= 1;
            }
            if front + 1 >= back {
                break;
            }
            self.swap(front, back - 1);
        }
        fixed
    }

    /// Swap local points `i` and `j`.
    #[inline]
    pub(super) fn swap(&mut self, i: usize, j: usize) {
        if i != j {
            self.x.swap(i, j);
            self.y.swap(i, j);
            self.z.swap(i, j);
            self.record.swap(i, j);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record(j: usize, wall: bool) -> Filed {
        Filed {
            position: [j as f64, 2.0 * j as f64, 3.0 * j as f64],
            normal: [1.0, 0.0, j as f64],
            turn: if wall { j as f64 } else { f64::NAN },
            index: 100 + j as u32,
            code: (j % 7) as u8,
        }
    }

    #[test]
    fn the_fixed_points_go_first_each_record_whole() {
        let mut local = LocalPoints::new();
        for walls in [|j: usize| j % 3 == 0, |_| false, |_| true] {
            local.clear();
            for j in 0..20 {
                assert!(local.push(&record(j, walls(j))));
            }
            let fixed = local.put_fixed_first();
            assert_eq!(local.len(), 20);
            // Against a count by hand.
            assert_eq!(fixed, (0..20).filter(|&j| !walls(j)).count());
            for k in 0..local.len() {
                let got = local.record[k];
                let j = (got.index - 100) as usize;
                let want = record(j, walls(j));
                assert_eq!([local.x[k], local.y[k], local.z[k]], want.position);
                assert_eq!(got.position, want.position);
                assert_eq!(got.normal, want.normal);
                assert_eq!(got.code, want.code);
                assert_eq!(got.turn.is_nan(), want.turn.is_nan());
                assert_eq!(k < fixed, !walls(j), "point {k} (record {j})");
            }
            let mut seen: Vec<u32> = local.indices().collect();
            seen.sort_unstable();
            assert_eq!(seen, (100..120).collect::<Vec<u32>>(), "every record once");
        }
    }

    #[test]
    fn any_mix_of_walls_is_partitioned_with_nothing_lost() {
        let mut local = LocalPoints::new();
        // Lengths 0 to 40, walls drawn from a multiply-shift hash of (trial, j).
        for trial in 0..400u64 {
            let n = (trial % 41) as usize;
            let walls = |j: usize| {
                let h = (trial * 1000 + j as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15);
                (h >> 61) < (trial % 9)
            };
            local.clear();
            for j in 0..n {
                assert!(local.push(&record(j, walls(j))));
            }
            let fixed = local.put_fixed_first();
            assert_eq!(
                fixed,
                (0..n).filter(|&j| !walls(j)).count(),
                "trial {trial}"
            );
            for k in 0..n {
                let j = (local.record[k].index - 100) as usize;
                assert_eq!(k < fixed, !walls(j), "trial {trial}, point {k}");
                assert_eq!(local.x[k], j as f64, "trial {trial}: a column out of step");
            }
            let mut seen: Vec<u32> = local.indices().collect();
            seen.sort_unstable();
            assert_eq!(seen, (100..100 + n as u32).collect::<Vec<u32>>());
        }
    }

    #[test]
    fn a_full_buffer_refuses_more() {
        let mut local = LocalPoints::new();
        for j in 0..BUFFER {
            assert!(local.push(&record(j, false)));
        }
        assert!(!local.push(&record(0, false)));
        assert_eq!(local.len(), BUFFER);
        local.clear();
        assert_eq!(local.len(), 0);
    }
}
