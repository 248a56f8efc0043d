//! The constant-time table, read through Cartesian cells: every point of a cloud filed
//! under the cube of side `cell_m` it lies in, so that a gather reads only the points of
//! the 27 cubes round the query and keeps those of the joint-space windows
//! ([`LocalCloud`]) within the radius.
//!
//! Reading the windows cell by cell is constant time in the number of windows, but not
//! in the points it reads: next to a singular configuration (on the youBot's A1 axis) a
//! window spans every value of the base joint and holds tens of thousands of samples, of
//! which a few hundred are near the query. Filed by cube, a gather reads the points of a
//! fixed volume round the query, at most `27 cell_m^3` times the cloud's density, and
//! the windows still decide which surface's points are the right ones: the result is
//! the windows' points within the radius, where they overlap others in space or not.

use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};

use nalgebra::Point3;

use super::local::{LocalCloud, MAX_WINDOWS};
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

/// Every point of a cloud filed by cube, with its face and table cell.
#[derive(Clone, Debug)]
pub struct VoxelIndex {
    cell_m: f64,
    cubes: HashMap<[i32; 3], (u32, u32), BuildHasherDefault<CubeHasher>>,
    /// By cube: the point's index in the cloud, position, face and table cell.
    index: Vec<u32>,
    x: Vec<f64>,
    y: Vec<f64>,
    z: Vec<f64>,
    face: Vec<u8>,
    cell: Vec<[u32; 2]>,
}

impl std::fmt::Debug for CubeHasher {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("CubeHasher")
    }
}

impl VoxelIndex {
    /// File every sample of `cloud` at `positions` (one per sample, in the cloud's order:
    /// the samples' own or moved ones) by cubes of side `cell_m` (> 0).
    pub fn build(cloud: &JointLimitCloud, positions: &[[f64; 3]], cell_m: f64) -> VoxelIndex {
        let cell_m = if cell_m > 0.0 && cell_m.is_finite() {
            cell_m
        } else {
            1.0
        };
        let key = |p: &[f64; 3]| p.map(|c| (c / cell_m).floor().clamp(-1e9, 1e9) as i32);
        let mut entries: Vec<([i32; 3], u32, u8, [u32; 2])> = Vec::with_capacity(cloud.len());
        for (f, face) in cloud.faces().iter().enumerate() {
            let n1 = face.grid.count[1];
            for c in 0..face.grid.cell_count() {
                let (i, j) = ((c / n1) as u32, (c % n1) as u32);
                for k in face.cell_range(c / n1, c % n1) {
                    if let Some(p) = positions.get(k).filter(|p| p.iter().all(|c| c.is_finite())) {
                        entries.push((key(p), k as u32, f as u8, [i, j]));
                    }
                }
            }
        }
        entries.sort_unstable_by_key(|e| (e.0, e.1));
        let mut out = VoxelIndex {
            cell_m,
            cubes: HashMap::default(),
            index: Vec::with_capacity(entries.len()),
            x: Vec::with_capacity(entries.len()),
            y: Vec::with_capacity(entries.len()),
            z: Vec::with_capacity(entries.len()),
            face: Vec::with_capacity(entries.len()),
            cell: Vec::with_capacity(entries.len()),
        };
        for (n, (cube, k, f, cell)) in entries.iter().enumerate() {
            let p = positions[*k as usize];
            out.index.push(*k);
            out.x.push(p[0]);
            out.y.push(p[1]);
            out.z.push(p[2]);
            out.face.push(*f);
            out.cell.push(*cell);
            let range = out.cubes.entry(*cube).or_insert((n as u32, n as u32));
            range.1 = n as u32 + 1;
        }
        out
    }

    /// The most points one [`gather`](Self::gather) can read, wherever its centre: the
    /// largest number of points in the 27 cubes round any cube.
    pub fn max_read(&self) -> usize {
        let mut round: HashMap<[i32; 3], usize, BuildHasherDefault<CubeHasher>> =
            HashMap::default();
        for (cube, &(from, to)) in &self.cubes {
            for dx in -1..=1 {
                for dy in -1..=1 {
                    for dz in -1..=1 {
                        *round
                            .entry([cube[0] + dx, cube[1] + dy, cube[2] + dz])
                            .or_default() += (to - from) as usize;
                    }
                }
            }
        }
        round.values().copied().max().unwrap_or(0)
    }

    /// The cubes' side, metres.
    pub fn cell_m(&self) -> f64 {
        self.cell_m
    }

    /// Call `found` with the cloud index of every point of `local`'s windows within
    /// `radius_m` of `centre`; returns how many points were read. A radius beyond
    /// `cell_m` is taken as `cell_m` (the 27 cubes hold no more). Allocation-free.
    pub fn gather(
        &self,
        local: &LocalCloud,
        centre: &Point3<f64>,
        radius_m: f64,
        mut found: impl FnMut(usize),
    ) -> usize {
        let mut windows = [None; MAX_WINDOWS];
        for w in local.windows() {
            if let Some(slot) = windows.get_mut(w.face) {
                *slot = Some(w.cells);
            }
        }
        let r2 = radius_m.min(self.cell_m).powi(2);
        let c = [centre.x, centre.y, centre.z].map(|v| (v / self.cell_m).floor() as i32);
        let mut read = 0;
        for dx in -1..=1 {
            for dy in -1..=1 {
                for dz in -1..=1 {
                    let key = [c[0] + dx, c[1] + dy, c[2] + dz];
                    let Some(&(from, to)) = self.cubes.get(&key) else {
                        continue;
                    };
                    let (from, to) = (from as usize, to as usize);
                    read += to - from;
                    for k in from..to {
                        let d2 = (self.x[k] - centre.x).powi(2)
                            + (self.y[k] - centre.y).powi(2)
                            + (self.z[k] - centre.z).powi(2);
                        if d2 > r2 {
                            continue;
                        }
                        let Some(Some([(ilo, ihi), (jlo, jhi)])) =
                            windows.get(usize::from(self.face[k]))
                        else {
                            continue;
                        };
                        let [i, j] = self.cell[k].map(|v| v as usize);
                        if (*ilo..=*ihi).contains(&i) && (*jlo..=*jhi).contains(&j) {
                            found(self.index[k] as usize);
                        }
                    }
                }
            }
        }
        read
    }
}
