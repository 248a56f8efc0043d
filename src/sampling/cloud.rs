//! The joint-limit cloud: every sample with its surface and joint angles, and, per
//! surface, the grid of cells that indexes it (the constant-time table of the retrieval
//! stage is this index).

use std::ops::Range;

use nalgebra::Point3;

use super::face::FaceGrid;
use crate::arm::{JointAngles, JointColumn, Surface, SurfaceKind, SurfaceTable};

/// One sample of the boundary.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Sample {
    /// Position of the command point, metres, in the arm's frame.
    pub position: Point3<f64>,
    /// The surface it lies on.
    pub surface: Surface,
    /// Its configuration, paper convention, radians.
    pub angles: JointAngles,
}

/// One surface's samples and their cell index.
#[derive(Clone, Debug)]
pub struct Face {
    /// The face's grid.
    pub grid: FaceGrid,
    /// Where its samples are in the cloud's arrays.
    pub points: Range<usize>,
    /// `cell_start[c] .. cell_start[c + 1]` are the samples of cell `c` (absolute indices).
    pub(crate) cell_start: Vec<u32>,
    /// For every cell, the nearest cell (8-connected grid steps) that has samples.
    pub(crate) nearest_filled: Vec<u32>,
}

impl Face {
    /// The surface.
    pub fn surface(&self) -> Surface {
        self.grid.limit.surface
    }

    /// Sample indices of cells `j_lo ..= j_hi` in row `i`: one contiguous range.
    #[inline]
    pub fn row_range(&self, i: usize, j_lo: usize, j_hi: usize) -> Range<usize> {
        let a = self.grid.cell_index(i, j_lo);
        let b = self.grid.cell_index(i, j_hi) + 1;
        self.cell_start[a] as usize..self.cell_start[b] as usize
    }

    /// Sample indices of cell `(i, j)`.
    pub fn cell_range(&self, i: usize, j: usize) -> Range<usize> {
        self.row_range(i, j, j)
    }

    /// The cell nearest to `(i, j)` (in grid steps) that has samples, and its first sample.
    #[inline]
    pub fn nearest_filled(&self, i: usize, j: usize) -> ((usize, usize), usize) {
        let c = self.nearest_filled[self.grid.cell_index(i, j)] as usize;
        let n = self.grid.count[1];
        ((c / n, c % n), self.cell_start[c] as usize)
    }
}

/// For every cell of a `count[0] x count[1]` grid, the nearest cell with samples, by a
/// multi-source breadth-first search over 8-connected cells.
pub(crate) fn nearest_filled_cells(count: [usize; 2], cell_start: &[u32]) -> Vec<u32> {
    let [nu, nv] = count;
    let cells = nu * nv;
    let mut nearest = vec![u32::MAX; cells];
    let mut queue = std::collections::VecDeque::with_capacity(cells);
    for c in 0..cells {
        if cell_start[c + 1] > cell_start[c] {
            nearest[c] = c as u32;
            queue.push_back(c);
        }
    }
    while let Some(c) = queue.pop_front() {
        let (i, j) = ((c / nv) as isize, (c % nv) as isize);
        for di in -1..=1isize {
            for dj in -1..=1isize {
                let (a, b) = (i + di, j + dj);
                if a < 0 || b < 0 || a >= nu as isize || b >= nv as isize {
                    continue;
                }
                let d = a as usize * nv + b as usize;
                if nearest[d] == u32::MAX {
                    nearest[d] = nearest[c];
                    queue.push_back(d);
                }
            }
        }
    }
    nearest
}

/// Why a limit surface has no samples.
#[derive(Clone, Debug, PartialEq)]
pub struct Unreachable {
    /// The surface.
    pub surface: Surface,
    /// Other limits that fail on the whole face (in every configuration of it).
    pub excluded_everywhere_by: Vec<Surface>,
    /// Whether the inverse kinematics' branch excludes the whole face.
    pub outside_branch_everywhere: bool,
    /// Limits that fail somewhere on the face.
    pub excluded_somewhere_by: Vec<Surface>,
    /// Whether the branch fails somewhere on the face.
    pub outside_branch_somewhere: bool,
}

impl Unreachable {
    /// A sentence saying why, naming surfaces from `table` (the arm's).
    pub fn reason(&self, table: &SurfaceTable) -> String {
        let names = |v: &[Surface]| {
            v.iter()
                .map(|s| describe(table, *s))
                .collect::<Vec<_>>()
                .join(", ")
        };
        let branch = "the IK branch (the arm would lean behind its base axis, and atan2 \
                      puts the base angle on the other side instead)";
        if !self.excluded_everywhere_by.is_empty() {
            format!(
                "every configuration on it violates {}",
                names(&self.excluded_everywhere_by)
            )
        } else if self.outside_branch_everywhere {
            format!("every configuration on it is outside {branch}")
        } else {
            let mut parts = Vec::new();
            if !self.excluded_somewhere_by.is_empty() {
                parts.push(names(&self.excluded_somewhere_by));
            }
            if self.outside_branch_somewhere {
                parts.push(branch.to_string());
            }
            format!(
                "every configuration on it violates at least one of: {}",
                parts.join("; ")
            )
        }
    }
}

fn describe(table: &SurfaceTable, s: Surface) -> String {
    match table.entry(s).map(|e| &e.kind) {
        Some(SurfaceKind::Singular) => format!(
            "the {} limit (the elbow straight: the IK's elbow branch never bends back)",
            table.label(s)
        ),
        _ => format!("the {} limit", table.label(s)),
    }
}

/// The sampled joint-limit boundary of an arm at spacing w.
#[derive(Clone, Debug)]
pub struct JointLimitCloud {
    pub(crate) arm_name: String,
    pub(crate) frame: String,
    pub(crate) spacing_m: f64,
    pub(crate) positions: Vec<[f64; 3]>,
    pub(crate) angles: Vec<[f64; 4]>,
    pub(crate) surfaces: Vec<Surface>,
    pub(crate) faces: Vec<Face>,
    pub(crate) face_of: [Option<u8>; Surface::MAX],
    pub(crate) table: SurfaceTable,
    pub(crate) columns: Vec<JointColumn>,
    pub(crate) provenance: Vec<String>,
    pub(crate) unreachable: Vec<Unreachable>,
}

impl JointLimitCloud {
    /// The samples for which `keep[i]` holds, with every face's cell index rebuilt over
    /// them (the same grids, faces and table; a face may be left with empty cells). The
    /// kept samples keep their order; `keep` has one entry per sample (missing entries
    /// count as kept). A face left with no samples is dropped.
    pub fn subset(&self, keep: &[bool]) -> JointLimitCloud {
        let kept = |i: usize| keep.get(i).copied().unwrap_or(true);
        let mut out = JointLimitCloud {
            positions: Vec::new(),
            angles: Vec::new(),
            surfaces: Vec::new(),
            faces: Vec::with_capacity(self.faces.len()),
            ..self.clone_meta()
        };
        for face in &self.faces {
            let base = out.positions.len() as u32;
            let cells = face.grid.cell_count();
            let mut cell_start = vec![0u32; cells + 1];
            for c in 0..cells {
                let (a, b) = (face.cell_start[c] as usize, face.cell_start[c + 1] as usize);
                let mut n = 0;
                for i in a..b {
                    if kept(i) {
                        out.positions.push(self.positions[i]);
                        out.angles.push(self.angles[i]);
                        out.surfaces.push(self.surfaces[i]);
                        n += 1;
                    }
                }
                cell_start[c + 1] = cell_start[c] + n;
            }
            if cell_start[cells] == 0 {
                continue;
            }
            let nearest_filled = nearest_filled_cells(face.grid.count, &cell_start);
            for s in cell_start.iter_mut() {
                *s += base;
            }
            out.face_of[face.surface().index()] = Some(out.faces.len() as u8);
            out.faces.push(Face {
                grid: face.grid.clone(),
                points: base as usize..out.positions.len(),
                cell_start,
                nearest_filled,
            });
        }
        out
    }

    /// Everything but the samples and the faces.
    fn clone_meta(&self) -> JointLimitCloud {
        JointLimitCloud {
            arm_name: self.arm_name.clone(),
            frame: self.frame.clone(),
            spacing_m: self.spacing_m,
            positions: Vec::new(),
            angles: Vec::new(),
            surfaces: Vec::new(),
            faces: Vec::new(),
            face_of: [None; Surface::MAX],
            table: self.table.clone(),
            columns: self.columns.clone(),
            provenance: self.provenance.clone(),
            unreachable: self.unreachable.clone(),
        }
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.positions.len()
    }

    /// Whether there are no samples.
    pub fn is_empty(&self) -> bool {
        self.positions.is_empty()
    }

    /// The spacing w it was sampled at, metres.
    pub fn spacing_m(&self) -> f64 {
        self.spacing_m
    }

    /// Name of the arm model.
    pub fn arm_name(&self) -> &str {
        &self.arm_name
    }

    /// Frame of the positions.
    pub fn frame(&self) -> &str {
        &self.frame
    }

    /// The joint columns files carry (the arm's [`joint_columns`](crate::arm::ArmModel::joint_columns)).
    pub fn joint_columns(&self) -> &[JointColumn] {
        &self.columns
    }

    /// Value of joint column `column` at sample `i`, radians.
    pub fn column_value(&self, i: usize, column: usize) -> f64 {
        let a = self.angles[i];
        self.columns[column].value.eval(&[a[0], a[1], a[2]])
    }

    /// Where the arm came from (URDF, chain, point), for file headers.
    pub fn provenance(&self) -> &[String] {
        &self.provenance
    }

    /// The names of the surfaces its labels index (the arm's table).
    pub fn surface_table(&self) -> &SurfaceTable {
        &self.table
    }

    /// Sample `i`.
    pub fn sample(&self, i: usize) -> Sample {
        Sample {
            position: self.position(i),
            surface: self.surfaces[i],
            angles: JointAngles {
                theta_rad: self.angles[i],
            },
        }
    }

    /// Position of sample `i`, metres.
    #[inline]
    pub fn position(&self, i: usize) -> Point3<f64> {
        let p = self.positions[i];
        Point3::new(p[0], p[1], p[2])
    }

    /// All positions, metres (for building spatial indices).
    pub fn positions(&self) -> &[[f64; 3]] {
        &self.positions
    }

    /// All joint angles, paper convention, radians.
    pub fn angles(&self) -> &[[f64; 4]] {
        &self.angles
    }

    /// All surface labels.
    pub fn surfaces(&self) -> &[Surface] {
        &self.surfaces
    }

    /// Every sample, in storage order (grouped by surface, then cell).
    pub fn iter(&self) -> impl Iterator<Item = Sample> + '_ {
        (0..self.len()).map(|i| self.sample(i))
    }

    /// The faces that have samples.
    pub fn faces(&self) -> &[Face] {
        &self.faces
    }

    /// The face of `surface`, if it has samples.
    pub fn face(&self, surface: Surface) -> Option<&Face> {
        self.face_of[surface.index()].map(|k| &self.faces[usize::from(k)])
    }

    /// Number of samples on `surface`.
    pub fn count(&self, surface: Surface) -> usize {
        self.face(surface).map_or(0, |f| f.points.len())
    }

    /// Surfaces of the arm that the IK branch can never reach, with the reason.
    pub fn unreachable(&self) -> &[Unreachable] {
        &self.unreachable
    }
}
