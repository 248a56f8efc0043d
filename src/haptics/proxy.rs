//! The sampled renderer: a proxy after Ryden and Chizeck that cannot pass the local
//! joint-limit cloud.
//!
//! The proxy is a sphere of radius r1 whose centre follows the HIP. Each iteration finds
//! the nearest cloud point (distance d) and the normal n from the points within r3 of the
//! centre: the average of their surface normals, weighted by (r3 - distance), which the
//! arm model gives exactly for every sample (Ryden and Chizeck sum the unit vectors from
//! the points to the proxy instead, having no normals; on a grid whose density varies that
//! sum leans by up to 15 degrees, so it is the fallback only); then
//! - d > r2 (free): sweep the sphere towards the HIP, as far as it goes without touching a
//!   point and at most `max_step_m`;
//! - r1 <= d <= r2 (contact): along n, lift off towards the HIP or close the remaining
//!   gap d - r1; along the tangent, step towards the HIP unless it pushes in within the
//!   friction cone (angle between -u and n below atan(mu));
//! - d < r1 (penetrating): push out along n to d = r1.
//!
//! The cloud it runs against is the joint-limit cloud moved out by r1 along the surface
//! normals ([`offset`](super::offset)), so the resting centre is on the boundary itself.
//! The points come from the local retrieval around the proxy's own configuration, so a HIP
//! that goes through a surface, or round the wedge behind the robot, keeps the proxy on
//! the surface it came through.

use nalgebra::{Point3, Vector3};

use super::offset::{offset_positions, outward_normals};
use super::renderer::{Contact, ProxyState, Renderer};
use crate::arm::{feasible_configuration_near, home_configuration, ArmModel, SurfaceSet};
use crate::retrieval::{GlobalKdTree, LocalRetrieval, SampleTree};
use crate::sampling::JointLimitCloud;
use crate::{Error, Result};

/// Where the renderer gets its local points from.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Default)]
pub enum Neighbourhood {
    /// Windows around the proxy's configuration, read from the constant-time table.
    #[default]
    Table,
    /// The same windows, read through the paper's tree.
    Tree,
    /// A radius query on a kd-tree over the whole cloud (Cartesian, ignores joint space).
    KdTree,
}

impl Neighbourhood {
    /// `table`, `tree` or `kdtree`.
    pub fn name(self) -> &'static str {
        match self {
            Neighbourhood::Table => "table",
            Neighbourhood::Tree => "tree",
            Neighbourhood::KdTree => "kdtree",
        }
    }
}

/// Parameters of the point-cloud proxy. Lengths in metres, robot frame.
#[derive(Clone, Debug, PartialEq)]
pub struct ProxyParams {
    /// r1, the proxy radius. Default 1.5 w: at least the largest spacing (so the sphere
    /// cannot fall through a gap, r >= s / sqrt 2) and large enough that the centre sags
    /// little between points.
    pub radius_m: f64,
    /// r2 - r1: how far from the points the proxy still counts as in contact. Default 0.25 r1.
    pub contact_band_m: f64,
    /// r3: points within this distance of the centre shape the normal. Default 1.5 r1.
    pub normal_radius_m: f64,
    /// Coulomb friction coefficient mu: the proxy sticks while the HIP pushes within
    /// atan(mu) of the normal. Default 0.1; 0 turns friction off.
    pub friction: f64,
    /// Longest step of one iteration. Default 0.5 r1.
    pub max_step_m: f64,
    /// Iterations per tick at most; the proxy converges over ticks too. Default 8.
    pub max_iterations: usize,
    /// Where local points come from. Default: the constant-time table.
    pub neighbourhood: Neighbourhood,
}

impl ProxyParams {
    /// Defaults for a cloud sampled at spacing `spacing_m`.
    pub fn for_spacing(spacing_m: f64) -> ProxyParams {
        let r = 1.5 * spacing_m;
        ProxyParams {
            radius_m: r,
            contact_band_m: 0.25 * r,
            normal_radius_m: 1.5 * r,
            friction: 0.1,
            max_step_m: 0.5 * r,
            max_iterations: 8,
            neighbourhood: Neighbourhood::Table,
        }
    }

    fn validate(&self, spacing_m: f64) -> Result<()> {
        let bad = |name, problem: String| Err(Error::InvalidParameter { name, problem });
        if !(self.radius_m.is_finite() && self.radius_m >= spacing_m / std::f64::consts::SQRT_2) {
            return bad(
                "radius_m",
                format!(
                    "is {} m; it must be at least w / sqrt 2 = {} m or the proxy falls through the cloud",
                    self.radius_m,
                    spacing_m / std::f64::consts::SQRT_2
                ),
            );
        }
        for (name, v) in [
            ("contact_band_m", self.contact_band_m),
            ("normal_radius_m", self.normal_radius_m),
            ("max_step_m", self.max_step_m),
            ("friction", self.friction),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(name, format!("must be finite and >= 0, got {v}"));
            }
        }
        if self.max_step_m <= 0.0 || self.max_iterations == 0 {
            return bad("max_step_m", "and max_iterations must be positive".into());
        }
        Ok(())
    }
}

/// A step shorter than this ends the tick's iterations, metres (0.1 um: 7 uN on an Omni
/// at the default stiffness and scale).
const SETTLED_M: f64 = 1e-7;

/// A proxy this close to its radius from the nearest point is resting on it, metres.
const RESTING_M: f64 = 1e-9;

/// Most local points kept at once; more are ignored (counted in `overflows`).
const BUFFER: usize = 1 << 15;

/// The point-cloud proxy renderer.
pub struct CloudRenderer<'a, A: ArmModel + ?Sized> {
    arm: &'a A,
    cloud: &'a JointLimitCloud,
    retrieval: LocalRetrieval<'a, A>,
    tree: Option<SampleTree>,
    kd: Option<GlobalKdTree>,
    offset: Vec<[f64; 3]>,
    normals: Vec<[f64; 3]>,
    params: ProxyParams,
    proxy: Point3<f64>,
    /// Local points, as columns so that the distance loop vectorises: offset position,
    /// outward normal, surface code; and a scratch column of squared distances.
    local_x: Vec<f64>,
    local_y: Vec<f64>,
    local_z: Vec<f64>,
    local_normal: Vec<[f64; 3]>,
    local_code: Vec<u8>,
    scratch: Vec<f64>,
    /// How far the proxy may move from where the points were gathered, metres.
    travel_m: f64,
    gathered_at: Point3<f64>,
    gather_radius_m: f64,
    gathered: bool,
    overflows: u64,
}

impl<'a, A: ArmModel + ?Sized> std::fmt::Debug for CloudRenderer<'a, A> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CloudRenderer")
            .field("params", &self.params)
            .field("proxy", &self.proxy)
            .finish_non_exhaustive()
    }
}

impl<'a, A: ArmModel + ?Sized> CloudRenderer<'a, A> {
    /// A renderer on `cloud` (sampled from `arm`). Computes the surface normals and the
    /// offset cloud once (about 0.2 s for the 2 mm youBot cloud).
    pub fn new(arm: &'a A, cloud: &'a JointLimitCloud, params: ProxyParams) -> Result<Self> {
        params.validate(cloud.spacing_m())?;
        let normals = outward_normals(arm, cloud);
        let offset = offset_positions(arm, cloud, &normals, params.radius_m);
        // Gather once per this much proxy motion, with room for the normal's radius.
        let travel_m = params.radius_m;
        let reach = params
            .normal_radius_m
            .max(params.radius_m + params.contact_band_m)
            .max(params.radius_m + params.max_step_m);
        let gather_radius_m = reach + travel_m;
        let retrieval = LocalRetrieval::new(arm, cloud, gather_radius_m)?;
        let tree = (params.neighbourhood == Neighbourhood::Tree).then(|| SampleTree::build(cloud));
        let kd = match params.neighbourhood {
            Neighbourhood::KdTree => {
                Some(
                    GlobalKdTree::build_from(&offset).ok_or_else(|| Error::InvalidParameter {
                        name: "cloud",
                        problem: "is empty".into(),
                    })?,
                )
            }
            _ => None,
        };
        let start = arm.forward(&home_configuration(arm));
        Ok(CloudRenderer {
            arm,
            cloud,
            retrieval,
            tree,
            kd,
            offset,
            normals,
            params,
            proxy: start,
            local_x: Vec::with_capacity(BUFFER),
            local_y: Vec::with_capacity(BUFFER),
            local_z: Vec::with_capacity(BUFFER),
            local_normal: Vec::with_capacity(BUFFER),
            local_code: Vec::with_capacity(BUFFER),
            scratch: vec![0.0; BUFFER],
            travel_m,
            gathered_at: start,
            gather_radius_m,
            gathered: false,
            overflows: 0,
        })
    }

    /// The parameters.
    pub fn params(&self) -> &ProxyParams {
        &self.params
    }

    /// Times the local buffer was full and points were left out.
    pub fn overflows(&self) -> u64 {
        self.overflows
    }

    /// The outward unit normal of every sample (same order as the cloud).
    pub fn normals(&self) -> &[[f64; 3]] {
        &self.normals
    }

    /// The offset cloud the proxy runs against (same order as the cloud).
    pub fn offset_positions(&self) -> &[[f64; 3]] {
        &self.offset
    }

    fn gather(&mut self) {
        self.local_x.clear();
        self.local_y.clear();
        self.local_z.clear();
        self.local_normal.clear();
        self.local_code.clear();
        let centre = self.proxy;
        let r2 = self.gather_radius_m * self.gather_radius_m;
        let mut overflow = false;
        let mut keep = |this: &mut Self, i: usize| {
            let y = this.offset[i];
            let d2 =
                (y[0] - centre.x).powi(2) + (y[1] - centre.y).powi(2) + (y[2] - centre.z).powi(2);
            if d2 <= r2 {
                if this.local_x.len() < BUFFER {
                    this.local_x.push(y[0]);
                    this.local_y.push(y[1]);
                    this.local_z.push(y[2]);
                    this.local_normal.push(this.normals[i]);
                    this.local_code.push(this.cloud.surfaces()[i].code());
                } else {
                    overflow = true;
                }
            }
        };
        match self.params.neighbourhood {
            Neighbourhood::KdTree => {
                // The baseline allocates its result; it is not the real-time path.
                let found = self
                    .kd
                    .as_ref()
                    .map(|kd| kd.within(&centre, self.gather_radius_m));
                for i in found.into_iter().flatten() {
                    keep(self, i);
                }
            }
            mode => {
                if let Ok(ik) = self.arm.inverse(&centre) {
                    let q = ik.angles.actuated();
                    // The offset points are up to r1 further out than the samples.
                    let local = self
                        .retrieval
                        .around(&q, self.gather_radius_m + self.params.radius_m);
                    if mode == Neighbourhood::Tree {
                        if let Some(tree) = self.tree.take() {
                            for i in tree.points(&local) {
                                keep(self, i);
                            }
                            self.tree = Some(tree);
                        }
                    } else {
                        for i in local.points(self.cloud) {
                            keep(self, i);
                        }
                    }
                }
            }
        }
        if overflow {
            self.overflows += 1;
        }
        self.gathered_at = centre;
        self.gathered = true;
    }

    /// How far the sphere of radius r1 at `x` can move along unit `direction` (at most
    /// `limit`) before it touches a local point, and within what the gather guarantees.
    fn sweep(&self, x: &Point3<f64>, direction: &Vector3<f64>, limit: f64) -> f64 {
        let r1 = self.params.radius_m;
        let mut t = limit.min(self.gather_radius_m - (x - self.gathered_at).norm() - r1);
        for k in 0..self.local_x.len() {
            let rel = Vector3::new(
                x.x - self.local_x[k],
                x.y - self.local_y[k],
                x.z - self.local_z[k],
            );
            let b = direction.dot(&rel);
            if b >= 0.0 {
                continue; // moving away from this point
            }
            let c = rel.norm_squared() - r1 * r1;
            let disc = b * b - c;
            if disc < 0.0 {
                continue;
            }
            let hit = -b - disc.sqrt();
            t = t.min(hit.max(0.0));
        }
        t.max(0.0)
    }

    /// Nearest distance (bounded by what the gather guarantees), normal and contacts at `x`.
    fn probe(&mut self, x: &Point3<f64>) -> (f64, Vector3<f64>, SurfaceSet) {
        let r3 = self.params.normal_radius_m;
        let contact = self.params.radius_m + self.params.contact_band_m;
        let bound = (self.gather_radius_m - (x - self.gathered_at).norm()).max(0.0);
        let n = self.local_x.len();
        // Squared distances, in one branch-free pass the compiler vectorises.
        let d2 = &mut self.scratch[..n];
        for (((d, a), b), c) in d2
            .iter_mut()
            .zip(&self.local_x)
            .zip(&self.local_y)
            .zip(&self.local_z)
        {
            let (dx, dy, dz) = (x.x - a, x.y - b, x.z - c);
            *d = dx * dx + dy * dy + dz * dz;
        }
        let mut nearest_sq = bound * bound;
        let mut sum = Vector3::zeros();
        let mut fallback = Vector3::zeros();
        let mut active = SurfaceSet::EMPTY;
        let (r3_sq, contact_sq) = (r3 * r3, contact * contact);
        for (k, &dist_sq) in d2.iter().enumerate() {
            nearest_sq = nearest_sq.min(dist_sq);
            if dist_sq < r3_sq {
                let dist = dist_sq.sqrt();
                // Inward normal: the samples' normals point out of the feasible set.
                sum -= Vector3::from(self.local_normal[k]) * (r3 - dist);
                if dist > 1e-12 {
                    let d = Vector3::new(
                        x.x - self.local_x[k],
                        x.y - self.local_y[k],
                        x.z - self.local_z[k],
                    );
                    fallback += d / dist;
                }
                if dist_sq <= contact_sq {
                    if let Some(s) = crate::arm::Surface::from_code(self.local_code[k]) {
                        active.insert(s);
                    }
                }
            }
        }
        let normal = sum
            .try_normalize(1e-12)
            .or_else(|| fallback.try_normalize(1e-12))
            .unwrap_or_else(Vector3::zeros);
        (nearest_sq.sqrt(), normal, active)
    }
}

impl<'a, A: ArmModel + ?Sized> Renderer for CloudRenderer<'a, A> {
    fn name(&self) -> &'static str {
        "cloud"
    }

    fn reset(&mut self, proxy_in_robot: &Point3<f64>) {
        self.proxy = self
            .arm
            .forward(&feasible_configuration_near(self.arm, proxy_in_robot));
        self.gathered = false;
    }

    fn update(&mut self, hip_in_robot: &Point3<f64>) -> Contact {
        let p = self.params.clone(); // no heap fields: a copy
        let (r1, r2) = (p.radius_m, p.radius_m + p.contact_band_m);
        let cos_cone = (1.0 / (1.0 + p.friction * p.friction)).sqrt(); // cos(atan(mu))
        let travel = self.travel_m;
        let hip = if hip_in_robot.coords.iter().all(|c| c.is_finite()) {
            *hip_in_robot
        } else {
            self.proxy
        };
        let mut x = self.proxy;
        if !self.gathered || (x - self.gathered_at).norm() > travel {
            self.gather();
        }
        let mut state = ProxyState::Free;
        for _ in 0..p.max_iterations {
            if (x - self.gathered_at).norm() > travel {
                self.proxy = x;
                self.gather();
            }
            let (d, n, _) = self.probe(&x);
            let u = hip - x;
            let dist = u.norm();
            if dist < 1e-12 {
                break;
            }
            let direction = u / dist;
            // Free motion: as far along u as the sphere can sweep without touching a point.
            let free_step = |this: &Self| {
                let reach = this.sweep(&x, &direction, dist.min(p.max_step_m));
                direction * reach
            };
            let un = u.dot(&n);
            let step = if d < r1 - RESTING_M {
                state = ProxyState::Penetrating;
                if n == Vector3::zeros() {
                    break;
                }
                n * (r1 - d)
            } else if d > r2 || n == Vector3::zeros() {
                state = ProxyState::Free;
                free_step(self)
            } else {
                // In contact: along the normal, lift off towards the HIP or close the gap to
                // r1; along the tangent, slide towards it unless pushing in within the
                // friction cone. A slide that ends inside r1 is pushed out next iteration.
                state = ProxyState::Contact;
                let along_normal = n * un.clamp(-(d - r1).max(0.0), p.max_step_m);
                let ut = u - n * un;
                let len = ut.norm();
                let sticking = un < 0.0 && p.friction > 0.0 && -un / dist >= cos_cone;
                let slide = if sticking || len < 1e-12 {
                    Vector3::zeros()
                } else {
                    ut * (p.max_step_m.min(len) / len)
                };
                along_normal + slide
            };
            x += step;
            if step.norm() < SETTLED_M {
                break;
            }
        }
        // Leave no penetration behind.
        let (mut d, mut n, mut active) = self.probe(&x);
        for _ in 0..2 {
            if d >= r1 - RESTING_M || n == Vector3::zeros() {
                break;
            }
            x += n * (r1 - d);
            (d, n, active) = self.probe(&x);
        }
        self.proxy = x;
        let state = if d < r1 - RESTING_M {
            ProxyState::Penetrating
        } else if (d <= r2 && !active.is_empty()) || state == ProxyState::Penetrating {
            ProxyState::Contact
        } else {
            ProxyState::Free
        };
        let proxy_angles = self.arm.angles(&feasible_configuration_near(self.arm, &x));
        Contact {
            proxy_in_robot: x,
            proxy_angles,
            state,
            normal_in_robot: if state == ProxyState::Free {
                Vector3::zeros()
            } else {
                n
            },
            active: if state == ProxyState::Free {
                SurfaceSet::EMPTY
            } else {
                active
            },
        }
    }
}
