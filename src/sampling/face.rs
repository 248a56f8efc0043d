//! One limit surface as a grid: the limit's joint held at its bound, the two free joints
//! stepped at their increments (Algorithm 1 for one joint and side).
//!
//! A face is the plane `limit joint = bound` of joint space, parametrised by two actuated
//! joints `(u, v)` (the third, "solved", joint follows from the plane). Grid point `(i, j)`
//! is `(u0 + i du, v0 + j dv)`; cell `(i, j)` is the square of parameters whose lower
//! corner is grid point `(i, j)`. Cells are the unit of the constant-time table.

use crate::arm::{Actuated, Affine, ArmModel, Interval, JointBox, Limit};

/// The grid of one face.
#[derive(Clone, Debug, PartialEq)]
pub struct FaceGrid {
    /// The limit held active on this face.
    pub limit: Limit,
    /// Actuated joints that are free on the face, `[u, v]`.
    pub free: [usize; 2],
    /// The actuated joint that follows from the face's plane.
    pub solved: usize,
    /// Parameter of grid index 0 along u and v, radians.
    pub origin_rad: [f64; 2],
    /// Increment along u and v, radians.
    pub step_rad: [f64; 2],
    /// Number of grid points (and cells) along u and v.
    pub count: [usize; 2],
    affine: Affine,
}

impl FaceGrid {
    /// The grid for `limit` on `arm`, with increments for `spacing_m`; `None` when the
    /// limit's plane does not meet the box of actuated joint ranges.
    pub fn new<A: ArmModel + ?Sized>(
        arm: &A,
        limit: &Limit,
        actuated_box: &JointBox,
        spacing_m: f64,
    ) -> Option<FaceGrid> {
        let affine = arm.joint_affine(limit.joint);
        let c = affine.coefficients;
        // Solve for the joint with the largest coefficient (ties: the later joint, so the
        // levelling A4 face is parametrised by theta1 and theta2).
        let mut solved = 0;
        for k in 1..3 {
            if c[k].abs() >= c[solved].abs() {
                solved = k;
            }
        }
        if c[solved] == 0.0 {
            return None;
        }
        let free = match solved {
            0 => [1, 2],
            1 => [0, 2],
            _ => [0, 1],
        };
        let mut grid = FaceGrid {
            limit: *limit,
            free,
            solved,
            origin_rad: [actuated_box[free[0]].lo, actuated_box[free[1]].lo],
            step_rad: [0.0; 2],
            count: [1; 2],
            affine,
        };
        let face_box = grid.face_box(actuated_box);
        for axis in 0..2 {
            let range = actuated_box[free[axis]];
            let mut single = [0.0; 3];
            single[free[axis]] = 1.0;
            let along = grid.direction(axis);
            let step = super::increments::increment_for(arm, &single, &face_box, spacing_m).min(
                super::increments::increment_for(arm, &along, &face_box, spacing_m),
            );
            let width = range.width();
            if width > 0.0 {
                let n = (width / step).ceil().max(1.0);
                if n.is_nan() || n >= u32::MAX as f64 {
                    // Reported as too large by the sampler's estimate; keep a marker.
                    grid.count[axis] = usize::MAX;
                    grid.step_rad[axis] = step;
                    continue;
                }
                grid.count[axis] = n as usize + 1;
                grid.step_rad[axis] = width / n;
            }
        }
        Some(grid)
    }

    /// Joint-space direction of a unit step along free axis `axis` (0 = u, 1 = v), with
    /// the solved joint following the face's plane.
    pub fn direction(&self, axis: usize) -> [f64; 3] {
        let c = self.affine.coefficients;
        let mut d = [0.0; 3];
        d[self.free[axis]] = 1.0;
        d[self.solved] = -c[self.free[axis]] / c[self.solved];
        d
    }

    /// The box of actuated joint values the face spans: the free joints' ranges and the
    /// range the solved joint takes on them, within its own range (where the plane misses
    /// that range, the range it takes).
    pub fn face_box(&self, actuated_box: &JointBox) -> JointBox {
        let (u, v) = (actuated_box[self.free[0]], actuated_box[self.free[1]]);
        let corners = [(u.lo, v.lo), (u.lo, v.hi), (u.hi, v.lo), (u.hi, v.hi)];
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for (a, b) in corners {
            let s = self.config(a, b)[self.solved];
            lo = lo.min(s);
            hi = hi.max(s);
        }
        let own = actuated_box[self.solved];
        let solved = Interval::new(lo.max(own.lo), hi.min(own.hi));
        let mut out = *actuated_box;
        out[self.solved] = if solved.lo <= solved.hi {
            solved
        } else {
            // The plane misses the solved joint's range: the face is empty, but keep a
            // degenerate box so that it can still be reported.
            Interval::new(lo, hi)
        };
        out
    }

    /// The configuration on the face at free parameters `(u, v)`.
    pub fn config(&self, u: f64, v: f64) -> Actuated {
        let c = self.affine.coefficients;
        let mut q = [0.0; 3];
        q[self.free[0]] = u;
        q[self.free[1]] = v;
        let rest = self.affine.offset_rad + c[self.free[0]] * u + c[self.free[1]] * v;
        q[self.solved] = (self.limit.bound_rad - rest) / c[self.solved];
        q
    }

    /// Free parameter `axis` of grid index `i`.
    pub fn param(&self, axis: usize, i: usize) -> f64 {
        self.origin_rad[axis] + i as f64 * self.step_rad[axis]
    }

    /// Largest parameter along `axis`.
    pub fn param_max(&self, axis: usize) -> f64 {
        self.param(axis, self.count[axis].saturating_sub(1))
    }

    /// Number of cells.
    pub fn cell_count(&self) -> usize {
        self.count[0].saturating_mul(self.count[1])
    }

    /// Cell index along `axis` that parameter `x` falls in, clamped to the grid.
    /// Monotonic in `x`, so an interval of parameters maps to an interval of cells.
    pub fn cell_along(&self, axis: usize, x: f64) -> usize {
        let n = self.count[axis];
        if n <= 1 || self.step_rad[axis] <= 0.0 {
            return 0;
        }
        let t = ((x - self.origin_rad[axis]) / self.step_rad[axis]).floor();
        if t.is_nan() || t <= 0.0 {
            0
        } else if t >= (n - 1) as f64 {
            n - 1
        } else {
            t as usize
        }
    }

    /// Flat cell index `i * count_v + j`.
    pub fn cell_index(&self, i: usize, j: usize) -> usize {
        i * self.count[1] + j
    }

    /// The free parameters of configuration `q`.
    pub fn params_of(&self, q: &Actuated) -> (f64, f64) {
        (q[self.free[0]], q[self.free[1]])
    }

    /// `q` moved onto the face: its free parameters clamped to the grid, the solved
    /// joint from the plane.
    pub fn clamp(&self, q: &Actuated) -> Actuated {
        let (u, v) = self.params_of(q);
        let u = u.clamp(self.origin_rad[0], self.param_max(0));
        let v = v.clamp(self.origin_rad[1], self.param_max(1));
        self.config(u, v)
    }

    /// The cells whose parameters may lie in `u` x `v`: inclusive index ranges.
    pub fn cells_within(&self, u: Interval, v: Interval) -> [(usize, usize); 2] {
        [
            (self.cell_along(0, u.lo), self.cell_along(0, u.hi)),
            (self.cell_along(1, v.lo), self.cell_along(1, v.hi)),
        ]
    }
}
