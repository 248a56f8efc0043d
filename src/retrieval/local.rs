//! Algorithm 2: from the commanded position, the part of the cloud near the current
//! configuration, on each surface whose limit is reached.
//!
//! The surfaces overlap in Cartesian space but not in joint space, so the local cloud is
//! found in joint space: inverse kinematics gives the configuration; for every limit it
//! reaches or violates, the configuration is clamped onto that limit's face and a window
//! of cells around it is taken (where the clamp lands on a part of the face that has no
//! samples, on the nearest cell that has, precomputed per cell). The window's half-widths R_i are not fixed: they come
//! from the contact radius rho through the arm model's
//! [`preimage_box`](crate::arm::ArmModel::preimage_box), so that the window holds every
//! sample of the surface within rho of the clamped point, wherever on the surface it is.
//! Everything here is arithmetic on the cloud's cell index: constant time, no allocation.

use nalgebra::Point3;

use crate::arm::{Actuated, ArmModel, IkSolution, Surface};
use crate::sampling::{JointLimitCloud, SLACK_TOLERANCE_RAD};
use crate::{Error, Result};

/// At most one window per surface.
pub const MAX_WINDOWS: usize = Surface::MAX;

/// The cells of one face taken for the local cloud.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Window {
    /// The surface whose limit is reached.
    pub surface: Surface,
    /// Index of the face in [`JointLimitCloud::faces`].
    pub face: usize,
    /// The configuration clamped onto the face, paper convention, radians.
    pub clamped: Actuated,
    /// Its command point, metres.
    pub clamped_point: Point3<f64>,
    /// Cell (u, v) of the clamped configuration: the paper's q_j, q_k.
    pub center: [usize; 2],
    /// Inclusive cell ranges along u and v: `center - R_lo ..= center + R_hi`.
    pub cells: [(usize, usize); 2],
}

impl Window {
    /// The window's half-widths in cells, `[(R_u below, R_u above), (R_v below, R_v above)]`.
    pub fn half_widths(&self) -> [(usize, usize); 2] {
        [0, 1].map(|a| {
            (
                self.center[a] - self.cells[a].0,
                self.cells[a].1 - self.center[a],
            )
        })
    }
}

/// The local joint-limit cloud for one command: the IK answer and one window per surface
/// whose limit is reached (none when every limit holds).
#[derive(Copy, Clone, Debug)]
pub struct LocalCloud {
    /// The inverse kinematics of the command.
    pub ik: IkSolution,
    windows: [Option<Window>; MAX_WINDOWS],
    len: usize,
}

impl LocalCloud {
    /// The windows, one per reached surface.
    pub fn windows(&self) -> impl Iterator<Item = &Window> + '_ {
        self.windows[..self.len].iter().flatten()
    }

    /// Number of windows.
    pub fn window_count(&self) -> usize {
        self.len
    }

    /// Whether no limit is reached (no local cloud: move freely).
    pub fn is_free(&self) -> bool {
        self.len == 0
    }

    /// The window on `surface`, if its limit is reached.
    pub fn window(&self, surface: Surface) -> Option<&Window> {
        self.windows().find(|w| w.surface == surface)
    }

    /// Sample indices of the local cloud, read from the constant-time table of `cloud`.
    pub fn points<'a>(&'a self, cloud: &'a JointLimitCloud) -> impl Iterator<Item = usize> + 'a {
        self.windows().flat_map(move |w| {
            let face = &cloud.faces()[w.face];
            let (j_lo, j_hi) = w.cells[1];
            (w.cells[0].0..=w.cells[0].1).flat_map(move |i| face.row_range(i, j_lo, j_hi))
        })
    }
}

/// Local retrieval over a sampled cloud.
#[derive(Clone, Copy, Debug)]
pub struct LocalRetrieval<'a, A: ArmModel + ?Sized> {
    arm: &'a A,
    cloud: &'a JointLimitCloud,
    contact_radius_m: f64,
}

impl<'a, A: ArmModel + ?Sized> LocalRetrieval<'a, A> {
    /// Retrieval from `cloud` (sampled from `arm`) with contact radius `contact_radius_m`:
    /// every window holds every sample of its surface within this distance of the clamped
    /// point.
    pub fn new(arm: &'a A, cloud: &'a JointLimitCloud, contact_radius_m: f64) -> Result<Self> {
        if !(contact_radius_m.is_finite() && contact_radius_m >= 0.0) {
            return Err(Error::InvalidParameter {
                name: "contact_radius_m",
                problem: format!("must be a finite length >= 0 m, got {contact_radius_m}"),
            });
        }
        Ok(LocalRetrieval {
            arm,
            cloud,
            contact_radius_m,
        })
    }

    /// The contact radius rho, metres.
    pub fn contact_radius_m(&self) -> f64 {
        self.contact_radius_m
    }

    /// The cloud retrieved from.
    pub fn cloud(&self) -> &'a JointLimitCloud {
        self.cloud
    }

    /// The local cloud for a commanded position (metres, arm frame).
    pub fn at_position(&self, command: &Point3<f64>) -> Result<LocalCloud> {
        Ok(self.at_solution(&self.arm.inverse(command)?))
    }

    /// The local cloud around a configuration on the branch (a haptic proxy's): every face
    /// with samples within `radius_m` of `forward(q)`, each with the window of cells that
    /// holds all of them. Nothing is clamped: the window covers the preimage box of the
    /// ball itself, so it follows the configuration continuously. Constant time.
    pub fn around(&self, q: &Actuated, radius_m: f64) -> LocalCloud {
        let bounds = self.arm.preimage_box(q, radius_m);
        let mut local = LocalCloud {
            ik: IkSolution {
                angles: self.arm.angles(q),
                violations: crate::arm::Violations::NONE,
                shoulder_distance_m: f64::NAN,
            },
            windows: [None; MAX_WINDOWS],
            len: 0,
        };
        for (index, face) in self.cloud.faces().iter().enumerate() {
            let limit = &face.grid.limit;
            // The range of the limit's joint over the box, by interval arithmetic.
            let a = self.arm.joint_affine(limit.joint);
            let (mut lo, mut hi) = (a.offset_rad, a.offset_rad);
            for (c, b) in a.coefficients.iter().zip(&bounds) {
                let (x, y) = (c * b.lo, c * b.hi);
                lo += x.min(y);
                hi += x.max(y);
            }
            let reaches = match limit.side {
                crate::arm::Side::Min => lo.is_nan() || lo <= limit.bound_rad,
                crate::arm::Side::Max => hi.is_nan() || hi >= limit.bound_rad,
            };
            if !reaches || local.len == MAX_WINDOWS {
                continue;
            }
            let clamped = face.grid.clamp(q);
            let (u, v) = face.grid.params_of(&clamped);
            let center = [face.grid.cell_along(0, u), face.grid.cell_along(1, v)];
            self.push_window(&mut local, index, clamped, center, &bounds);
        }
        local
    }

    /// The local cloud for an IK answer.
    pub fn at_solution(&self, ik: &IkSolution) -> LocalCloud {
        let q = ik.angles.actuated();
        let mut local = LocalCloud {
            ik: *ik,
            windows: [None; MAX_WINDOWS],
            len: 0,
        };
        for (index, face) in self.cloud.faces().iter().enumerate() {
            let limit = &face.grid.limit;
            let reached = ik.violations.is_violated(limit.surface)
                || self.arm.slack(limit, &q) <= SLACK_TOLERANCE_RAD;
            if !reached || local.len == MAX_WINDOWS {
                continue;
            }
            let grid = &face.grid;
            let mut clamped = grid.clamp(&q);
            let (u, v) = grid.params_of(&clamped);
            let mut center = [grid.cell_along(0, u), grid.cell_along(1, v)];
            if face.cell_range(center[0], center[1]).is_empty() {
                // The joint-space clamp left the feasible part of the face (e.g. behind
                // the A1 axis): move to the nearest cell that has samples.
                let (cell, sample) = face.nearest_filled(center[0], center[1]);
                center = [cell.0, cell.1];
                let a = self.cloud.angles()[sample];
                clamped = [a[0], a[1], a[2]];
            }
            let bounds = self.arm.preimage_box(&clamped, self.contact_radius_m);
            self.push_window(&mut local, index, clamped, center, &bounds);
        }
        local
    }

    /// Add the window of face `index` around `clamped` (in cell `center`) covering the
    /// free joints' intervals of `bounds`.
    fn push_window(
        &self,
        local: &mut LocalCloud,
        index: usize,
        clamped: Actuated,
        center: [usize; 2],
        bounds: &crate::arm::JointBox,
    ) {
        let grid = &self.cloud.faces()[index].grid;
        local.windows[local.len] = Some(Window {
            surface: grid.limit.surface,
            face: index,
            clamped,
            clamped_point: self.arm.forward(&clamped),
            center,
            cells: grid.cells_within(bounds[grid.free[0]], bounds[grid.free[1]]),
        });
        local.len += 1;
    }
}
