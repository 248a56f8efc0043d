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
//! configuration is in the preimage box of the ball round the query's configuration
//! (the windows' own test, per point rather than per cell), so where surfaces overlap
//! in space (turns of a base joint, the walls of the youBot's wedge) only those on the
//! query's side of joint space come back.

use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};

use nalgebra::Point3;

use crate::arm::{Actuated, JointBox};
use crate::sampling::JointLimitCloud;

/// A multiply-shift hash for the cube keys: the default SipHash costs more than the
/// lookups it serves.
#[derive(Default, Clone, Copy)]
struct CubeHasher(u64);

impl Hasher for CubeHasher {
    fn finish(&self) -> u64 {
        self.0
    }

    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.write_u64(u64::from(b));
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
fn cube_of(v: f64, cell_m: f64) -> i32 {
    (v / cell_m).floor().clamp(-1e9, 1e9) as i32
}

/// Every point of a cloud filed by cube, with its configuration.
#[derive(Clone, Debug)]
pub struct VoxelIndex {
    cell_m: f64,
    cubes: HashMap<[i32; 3], (u32, u32), BuildHasherDefault<CubeHasher>>,
    /// By cube: the point's index in the cloud, position and configuration (the
    /// actuated joints, radians).
    index: Vec<u32>,
    x: Vec<f64>,
    y: Vec<f64>,
    z: Vec<f64>,
    q: Vec<Actuated>,
}

impl std::fmt::Debug for CubeHasher {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("CubeHasher")
    }
}

impl VoxelIndex {
    /// File every sample of `cloud` at `positions` (one per sample, in the cloud's order:
    /// the samples' own or moved ones) by cubes of side `cell_m` (> 0). A gather of
    /// radius up to `cell_m` reads at most 27 cubes.
    pub fn build(cloud: &JointLimitCloud, positions: &[[f64; 3]], cell_m: f64) -> VoxelIndex {
        let cell_m = if cell_m > 0.0 && cell_m.is_finite() {
            cell_m
        } else {
            1.0
        };
        let key = |p: &[f64; 3]| p.map(|c| cube_of(c, cell_m));
        let mut entries: Vec<([i32; 3], u32)> = (0..cloud.len().min(positions.len()))
            .filter(|&k| positions[k].iter().all(|c| c.is_finite()))
            .map(|k| (key(&positions[k]), k as u32))
            .collect();
        entries.sort_unstable();
        let n = entries.len();
        let mut out = VoxelIndex {
            cell_m,
            cubes: HashMap::default(),
            index: Vec::with_capacity(n),
            x: Vec::with_capacity(n),
            y: Vec::with_capacity(n),
            z: Vec::with_capacity(n),
            q: Vec::with_capacity(n),
        };
        for (at, (cube, k)) in entries.iter().enumerate() {
            let p = positions[*k as usize];
            let a = cloud.angles()[*k as usize];
            out.index.push(*k);
            out.x.push(p[0]);
            out.y.push(p[1]);
            out.z.push(p[2]);
            out.q.push([a[0], a[1], a[2]]);
            let range = out.cubes.entry(*cube).or_insert((at as u32, at as u32));
            range.1 = at as u32 + 1;
        }
        out
    }

    /// The most points one [`gather`](Self::gather) can read, wherever its centre: the
    /// largest number of points in any 3 x 3 x 3 block of cubes.
    pub fn max_read(&self) -> usize {
        let mut block: HashMap<[i32; 3], usize, BuildHasherDefault<CubeHasher>> =
            HashMap::default();
        for (cube, &(from, to)) in &self.cubes {
            for dx in -1..=1 {
                for dy in -1..=1 {
                    for dz in -1..=1 {
                        *block
                            .entry([cube[0] + dx, cube[1] + dy, cube[2] + dz])
                            .or_default() += (to - from) as usize;
                    }
                }
            }
        }
        block.values().copied().max().unwrap_or(0)
    }

    /// The cubes' side, metres.
    pub fn cell_m(&self) -> f64 {
        self.cell_m
    }

    /// Call `found` with the cloud index of every point within `radius_m` of `centre`
    /// whose configuration is in `within` (the preimage box of a ball round the query's
    /// configuration: the points on its own turn and branch, which is what tells
    /// surfaces that overlap in space apart); returns how many points were read. A
    /// radius beyond `cell_m` is taken as `cell_m`. Allocation-free.
    pub fn gather(
        &self,
        within: &JointBox,
        centre: &Point3<f64>,
        radius_m: f64,
        mut found: impl FnMut(usize),
    ) -> usize {
        if !(centre.coords.iter().all(|v| v.is_finite()) && radius_m >= 0.0) {
            return 0;
        }
        let r = radius_m.min(self.cell_m);
        let r2 = r * r;
        let c = [centre.x, centre.y, centre.z];
        let lo = c.map(|v| cube_of(v - r, self.cell_m));
        let hi = c.map(|v| cube_of(v + r, self.cell_m));
        // A NaN bound (the box could not be computed) excludes nothing.
        let inside = |q: &Actuated| {
            q.iter().zip(within).all(|(v, b)| {
                v.partial_cmp(&b.lo) != Some(std::cmp::Ordering::Less)
                    && v.partial_cmp(&b.hi) != Some(std::cmp::Ordering::Greater)
            })
        };
        let mut read = 0;
        for ix in lo[0]..=hi[0] {
            for iy in lo[1]..=hi[1] {
                for iz in lo[2]..=hi[2] {
                    let Some(&(from, to)) = self.cubes.get(&[ix, iy, iz]) else {
                        continue;
                    };
                    let (from, to) = (from as usize, to as usize);
                    read += to - from;
                    for k in from..to {
                        let d2 = (self.x[k] - centre.x).powi(2)
                            + (self.y[k] - centre.y).powi(2)
                            + (self.z[k] - centre.z).powi(2);
                        if d2 <= r2 && inside(&self.q[k]) {
                            found(self.index[k] as usize);
                        }
                    }
                }
            }
        }
        read
    }
}
