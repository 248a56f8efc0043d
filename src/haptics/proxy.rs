//! The sampled renderer: a proxy after Ryden and Chizeck that cannot pass the local
//! joint-limit cloud.
//!
//! The proxy is a sphere of radius r1 whose centre follows the HIP. Each iteration probes
//! the points within r3 of the centre and finds, for every surface among them, its
//! distance D and inward normal: the
//! weighted mean distance to the tangent planes of the surface's points, each with the
//! exact normal the arm model gives (a sphere on points sinks between them; the planes do
//! not), kept within reach of the nearest point's distance. Then
//! - every D > r2 (free): sweep the sphere towards the HIP, as far as it goes without
//!   touching a point, no further than the nearest surface and at most `max_step_m`;
//! - some D <= r2 (contact, or penetrating below r1): the step towards the HIP that keeps
//!   every surface within one step at D >= r1, all at once (a god-object step): lift off,
//!   close a gap, push out, slide along a face or an edge, stay in a corner; along what
//!   the surfaces leave free, it slides unless the HIP pushes within the friction cone.
//!
//! Each surface being its own half-space is what keeps the proxy still at an edge: one
//! blended normal at a time (Ryden and Chizeck sum the unit vectors from the points)
//! pushes it off one surface onto the other and back on every tick.
//!
//! The cloud it runs against is the joint-limit cloud moved out by r1 along the surface
//! normals ([`offset`](super::offset)), so the resting centre is on the boundary itself.
//! The points come from the local retrieval around the proxy's own configuration, so a HIP
//! that goes through a surface, or round the wedge behind the robot, keeps the proxy on
//! the surface it came through.
//!
//! The proxy's configuration is followed continuously, not re-read from the inverse
//! kinematics each tick. The IK's base angle is an atan2: behind the robot it wraps from
//! +180 to -180 degrees in the middle of the infeasible wedge between A1max and A1min, and
//! on the A1 axis it is undefined. So the renderer keeps the proxy's base angle theta1
//! from tick to tick, reading every new position on the proxy's own turn
//! (t + wrap(atan2 - t)), and
//! - a point of the wedge's walls is an obstacle only for a proxy on its own side
//!   ([`base_angles`](super::offset::base_angles)): near the axis the wedge is thinner
//!   than r1, the offset A1max points land in the A1min side's free space and the other
//!   way round; dropped, they left a hole in both walls next to the axis through which
//!   the proxy crossed the wedge and its configuration jumped by 340 degrees;
//! - theta1 moves by at most `max_base_step_rad` per tick: a step that would turn it
//!   further (next to the axis a short step turns it a long way) ends at the nearest
//!   point the budget allows, on the axis for a step through it, and a proxy held on the
//!   axis that way turns on the spot towards the HIP's base angle, the short way round.

use nalgebra::{Point3, Vector3};

use super::base::{base_angle_near, base_range, base_target, wrap, BaseAxis};
use super::local_points::{LocalPoints, Record, BUFFER, MAX_POINTS};
use super::offset::{base_angles, base_limit, offset_positions, outward_normals};
use super::planes::{nearest_step, HalfSpace, MAX_HALF_SPACES};
use super::renderer::{Contact, ProxyState, Renderer};
use super::thin::thin_by_spacing;
use crate::arm::{
    feasible_configuration_near, home_configuration, project_to_limits, Actuated, ArmModel, Limit,
    Surface, SurfaceSet,
};
use crate::retrieval::{GlobalKdTree, LocalRetrieval, SampleTree, VoxelIndex};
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
    /// r2 - r1: how far beyond r1 a surface's distance D may be with the proxy still in
    /// contact with it. Default 0.25 r1.
    pub contact_band_m: f64,
    /// r3: the points within this distance of the centre shape each surface's distance D
    /// and normal. Default 1.5 r1.
    pub normal_radius_m: f64,
    /// Static friction coefficient mu_s: a proxy at rest on a limit sticks while the HIP
    /// pushes within atan(mu_s) of the normal. Default 0.1; 0 turns friction off.
    pub friction: f64,
    /// Dynamic friction as a fraction of static, mu_d / mu_s, in (0, 1]: once it slips,
    /// the proxy slides just far enough to keep the HIP on the cone of atan(mu_d), so
    /// that a steady slide pulls back with a steady mu_d times the normal force, and it
    /// sticks again only when the HIP comes back inside that cone. Default 0.8.
    pub dynamic_friction_ratio: f64,
    /// Longest step of one iteration. Default 0.5 r1.
    pub max_step_m: f64,
    /// Iterations per tick at most; the proxy converges over ticks too. Default 8.
    pub max_iterations: usize,
    /// Where local points come from. Default: the constant-time table.
    pub neighbourhood: Neighbourhood,
    /// Largest change of the proxy's base angle theta1 in one tick, radians (infinity: no
    /// limit). Default 1 degree, 17 rad/s at 1 kHz: it only binds near the A1 axis, where
    /// a short step of the proxy turns theta1 a long way.
    pub max_base_step_rad: f64,
    /// The proxy moves in one tick at most as far as the HIP did plus this, metres, so
    /// that it never jumps (a proxy held back, by the turn budget or a gather, catches up
    /// over ticks rather than in one). Default 0.5 mm; infinity: no limit.
    pub max_jump_m: f64,
    /// The points the proxy runs against are thinned so that no two of one surface are
    /// closer than this ([`thin_by_spacing`]): what bounds the points a tick reads where
    /// the samples crowd (next to the A1 axis). Default w / 2; 0 keeps every sample.
    pub min_point_spacing_m: f64,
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
            dynamic_friction_ratio: 0.8,
            max_step_m: 0.5 * r,
            max_iterations: 8,
            neighbourhood: Neighbourhood::Table,
            max_base_step_rad: 1f64.to_radians(),
            max_jump_m: 0.5e-3,
            min_point_spacing_m: 0.5 * spacing_m,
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
            ("min_point_spacing_m", self.min_point_spacing_m),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(name, format!("must be finite and >= 0, got {v}"));
            }
        }
        // Gaps grow to below w + 2 * spacing (from w), and the sphere must not fall through.
        let widest = spacing_m + 2.0 * self.min_point_spacing_m;
        if self.radius_m < widest / std::f64::consts::SQRT_2 {
            return bad(
                "min_point_spacing_m",
                format!(
                    "is {} m; with radius_m {} m it must be at most (sqrt 2 radius_m - w) / 2 = {} m or the proxy falls through the thinned cloud",
                    self.min_point_spacing_m,
                    self.radius_m,
                    (std::f64::consts::SQRT_2 * self.radius_m - spacing_m) / 2.0
                ),
            );
        }
        if !(self.dynamic_friction_ratio > 0.0 && self.dynamic_friction_ratio <= 1.0) {
            return bad(
                "dynamic_friction_ratio",
                format!(
                    "must be in (0, 1] (dynamic friction is at most static), got {}",
                    self.dynamic_friction_ratio
                ),
            );
        }
        if self.max_step_m <= 0.0 || self.max_iterations == 0 {
            return bad("max_step_m", "and max_iterations must be positive".into());
        }
        if self.max_jump_m.is_nan() || self.max_jump_m <= 0.0 {
            return bad(
                "max_jump_m",
                format!("must be positive, got {}", self.max_jump_m),
            );
        }
        if self.max_base_step_rad.is_nan() || self.max_base_step_rad <= 0.0 {
            return bad(
                "max_base_step_rad",
                format!("must be positive, got {}", self.max_base_step_rad),
            );
        }
        Ok(())
    }
}

/// A step shorter than this ends the tick's iterations, metres (0.1 um: 7 uN on an Omni
/// at the default stiffness and scale).
const SETTLED_M: f64 = 1e-7;

/// A proxy this close to its radius from the nearest point is resting on it, metres.
const RESTING_M: f64 = 1e-9;

/// A slipping proxy sticks again once the HIP is within this fraction of the dynamic
/// friction cone: back towards the normal, not merely on the cone's edge, where the
/// iterations of one tick leave it just inside or just outside by rounding.
const STICK_AGAIN: f64 = 0.5;

/// Most gathers in one tick ([`CloudRenderer::visit_bound`]).
const GATHERS_PER_TICK: usize = 2;

/// What a probe finds round the proxy.
#[derive(Copy, Clone, Debug)]
struct Probe {
    /// The distance to the nearest surface's offset points (at most what the gather
    /// guarantees), metres.
    nearest: f64,
    /// The surfaces within one step: distance and inward unit gradient, nearest first.
    near: [(f64, Vector3<f64>); MAX_HALF_SPACES],
    /// How many of `near` there are.
    count: usize,
    /// The surfaces in contact (within r2).
    active: SurfaceSet,
}

impl Probe {
    /// Keep a surface at `dist` among the [`MAX_HALF_SPACES`] nearest.
    fn add(&mut self, dist: f64, gradient: Vector3<f64>) {
        let mut at = self.count.min(MAX_HALF_SPACES);
        while at > 0 && self.near[at - 1].0 > dist {
            if at < MAX_HALF_SPACES {
                self.near[at] = self.near[at - 1];
            }
            at -= 1;
        }
        if at < MAX_HALF_SPACES {
            self.near[at] = (dist, gradient);
            self.count = (self.count + 1).min(MAX_HALF_SPACES);
        }
    }

    /// The steps that keep the proxy at least `radius_m` from each surface within reach.
    fn half_spaces(&self, radius_m: f64) -> [HalfSpace; MAX_HALF_SPACES] {
        std::array::from_fn(|i| {
            let (dist, normal) = self.near[i];
            HalfSpace {
                normal,
                offset: if i < self.count {
                    radius_m - dist
                } else {
                    f64::NEG_INFINITY
                },
            }
        })
    }

    /// The inward normal the HIP at `u` from the proxy is pushed along: against the part
    /// of `u` the surfaces hold back, or the nearest surface's when they hold none.
    fn normal_towards(&self, u: &Vector3<f64>, radius_m: f64) -> Vector3<f64> {
        if self.count == 0 {
            return Vector3::zeros();
        }
        let halves = self.half_spaces(radius_m);
        let held = nearest_step(u, &halves[..self.count]).step - u;
        held.try_normalize(1e-12).unwrap_or(self.near[0].1)
    }
}

/// Points the sweep handles at a time.
const BLOCK: usize = 64;

/// `step` from `x`, shortened so that it ends within `jump` of `start` (where the tick
/// began), and whether it had to be.
fn shortened_to_jump(
    start: &Point3<f64>,
    x: &Point3<f64>,
    step: Vector3<f64>,
    jump: f64,
) -> (Vector3<f64>, bool) {
    let w = x - start;
    if (w + step).norm() <= jump {
        return (step, false);
    }
    // The largest t in [0, 1] with |w + t step| <= jump: a root of a quadratic.
    let (a, b, c) = (step.dot(&step), 2.0 * w.dot(&step), w.dot(&w) - jump * jump);
    if a < 1e-30 || c > 0.0 {
        return (Vector3::zeros(), true);
    }
    let t = (-b + (b * b - 4.0 * a * c).max(0.0).sqrt()) / (2.0 * a);
    (step * t.clamp(0.0, 1.0), true)
}

/// The point-cloud proxy renderer.
pub struct CloudRenderer<'a, A: ArmModel + ?Sized> {
    arm: &'a A,
    /// The samples the proxy runs against ([`thin_by_spacing`]), with their own table,
    /// and for each its index in `cloud`.
    thinned: std::sync::Arc<(JointLimitCloud, Vec<u32>)>,
    tree: Option<SampleTree>,
    /// The table's windows read by Cartesian cell ([`VoxelIndex`]), for the table
    /// neighbourhood.
    voxels: Option<VoxelIndex>,
    /// What a gather copies of every point it can keep, in the order its neighbourhood
    /// files them: the table's own order (`voxels`), else the thinned cloud's (the tree's
    /// and the kd-tree's indices), so that two kept points are one line read.
    records: Vec<Record>,
    /// The table's places of one gather (empty for the other neighbourhoods).
    places: Vec<u32>,
    /// The proxy's configuration at the end of the last update, and where it was.
    proxy_q: Option<(Point3<f64>, Actuated)>,
    kd: Option<GlobalKdTree>,
    offset: Vec<[f64; 3]>,
    normals: Vec<[f64; 3]>,
    /// The base joint's limits, by surface code ([`base_limit`]).
    base_limits: [Option<Limit>; Surface::MAX],
    /// The base joint's range, radians.
    base_range: (f64, f64),
    /// The axis it turns the arm about.
    axis: BaseAxis,
    params: ProxyParams,
    proxy: Point3<f64>,
    /// The proxy's base angle theta1, followed continuously (on the proxy's own turn;
    /// beyond the range by as much as the proxy sags beyond A1min or A1max).
    theta1: f64,
    /// Local points ([`LocalPoints`]), in three runs: `[0, walls)` the points that are
    /// obstacles whatever the base angle, `[walls, seen)` the A1 wall points that are
    /// obstacles for the proxy's base angle ([`sees`](Self::sees)), `[seen, len)` those
    /// that are not; so the loops over the obstacles run over `[0, seen)` and decide
    /// nothing per point.
    local: LocalPoints,
    /// Scratch: squared distances of the local points.
    scratch: Vec<f64>,
    /// Scratch: the indices of the points within r3 of a probe.
    within: Vec<u32>,
    walls: usize,
    seen: usize,
    /// The base angles for which `[walls, seen)` are the wall points that are obstacles:
    /// about the one they were sorted for, up to the nearest at which a wall point's
    /// reading changes turn ([`place_walls`](Self::place_walls)).
    walls_hold: (f64, f64),
    /// The last probe and where it was made, while the obstacles are the same.
    probed: Option<(Point3<f64>, Probe)>,
    /// How far the proxy may move from where the points were gathered, metres.
    travel_m: f64,
    gathered_at: Point3<f64>,
    gather_radius_m: f64,
    gathered: bool,
    overflows: u64,
    /// Points read in this update ([`Renderer::points_visited`]).
    visits: std::cell::Cell<usize>,
    /// Whether the proxy is slipping (dynamic friction) rather than sticking.
    slipping: bool,
    /// The HIP of the last update, for the jump limit (none after a reset).
    last_hip: Option<Point3<f64>>,
    /// The most points one gather reads ([`visit_bound`](Self::visit_bound)).
    max_read: Option<usize>,
    /// How far below the nearest point's distance a surface's plane distance may be:
    /// how far the sphere of radius r1 sinks where the nearest point is w across and w / 2
    /// along from below its centre (at a convex edge, whose last row of samples can be w
    /// short of it), `r1 - sqrt(r1^2 - 5 w^2 / 4)`, metres.
    sag_m: f64,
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
    /// offset cloud once, thins it and files it by cell (about 1.1 s on 2 cores for the
    /// 2 mm youBot cloud of 471,000 samples: 0.25 s the normals and offsets, 0.4 s the
    /// thinning, 0.4 s the cells).
    pub fn new(arm: &'a A, cloud: &'a JointLimitCloud, params: ProxyParams) -> Result<Self> {
        params.validate(cloud.spacing_m())?;
        if cloud.len() > MAX_POINTS {
            return Err(Error::InvalidParameter {
                name: "cloud",
                problem: format!(
                    "has {} samples, and the cloud renderer files at most {MAX_POINTS}: sample at a coarser spacing",
                    cloud.len()
                ),
            });
        }
        let normals = outward_normals(arm, cloud);
        let offset = offset_positions(arm, cloud, &normals, params.radius_m);
        let turns = base_angles(arm, cloud, &offset);
        let base_limits =
            std::array::from_fn(|k| Surface::from_code(k as u8).and_then(|s| base_limit(arm, s)));
        let base_range = base_range(arm);
        let r1 = params.radius_m;
        let sag_m = r1 - (r1 * r1 - 1.25 * cloud.spacing_m().powi(2)).max(0.0).sqrt();
        // Gather once per this much proxy motion, with room for the normal's radius.
        let travel_m = params.radius_m;
        let reach = params
            .normal_radius_m
            .max(params.radius_m + params.contact_band_m)
            .max(params.radius_m + params.max_step_m);
        let gather_radius_m = reach + travel_m;
        LocalRetrieval::new(arm, cloud, gather_radius_m)?;
        let keep = thin_by_spacing(cloud, &offset, params.min_point_spacing_m);
        let thinned = cloud.subset(&keep);
        let kept: Vec<u32> = (0..cloud.len() as u32)
            .filter(|&i| keep[i as usize])
            .collect();
        let tree =
            (params.neighbourhood == Neighbourhood::Tree).then(|| SampleTree::build(&thinned));
        let kept_offset: Vec<[f64; 3]> = kept.iter().map(|&i| offset[i as usize]).collect();
        // The table reads the cells round the query; the kd-tree's radius query returns
        // points within the same cells, so they bound its reads too. The tree has no bound.
        let cells = (params.neighbourhood != Neighbourhood::Tree)
            .then(|| VoxelIndex::build(&thinned, &kept_offset, gather_radius_m));
        let max_read = cells.as_ref().map(VoxelIndex::max_read);
        let voxels = cells.filter(|_| params.neighbourhood == Neighbourhood::Table);
        // The record of the thinned cloud's point t.
        let filed = |t: usize| {
            let i = kept[t] as usize;
            Record::new(
                offset[i],
                turns[i],
                normals[i],
                i as u32,
                cloud.surfaces()[i].code(),
            )
        };
        let records: Vec<Record> = match &voxels {
            Some(v) => (0..v.len()).map(|k| filed(v.cloud_index(k))).collect(),
            None => (0..kept.len()).map(filed).collect(),
        };
        let kd = match params.neighbourhood {
            Neighbourhood::KdTree => {
                Some(GlobalKdTree::build_from(&kept_offset).ok_or_else(|| {
                    Error::InvalidParameter {
                        name: "cloud",
                        problem: "is empty".into(),
                    }
                })?)
            }
            _ => None,
        };
        let home = home_configuration(arm);
        let start = arm.forward(&home);
        let axis = BaseAxis::of(arm, &home).ok_or_else(|| Error::InvalidParameter {
            name: "arm",
            problem: "turning its base joint does not turn the arm about an axis".into(),
        })?;
        let places = vec![0; if voxels.is_some() { BUFFER } else { 0 }];
        Ok(CloudRenderer {
            arm,
            thinned: std::sync::Arc::new((thinned, kept)),
            tree,
            voxels,
            records,
            places,
            proxy_q: None,
            kd,
            offset,
            normals,
            base_limits,
            base_range,
            axis,
            params,
            proxy: start,
            theta1: home[0],
            local: LocalPoints::new(),
            scratch: vec![0.0; BUFFER],
            within: vec![0; BUFFER],
            walls: 0,
            seen: 0,
            walls_hold: (f64::INFINITY, f64::NEG_INFINITY),
            probed: None,
            travel_m,
            gathered_at: start,
            gather_radius_m,
            gathered: false,
            overflows: 0,
            visits: std::cell::Cell::new(0),
            slipping: false,
            last_hip: None,
            max_read,
            sag_m,
        })
    }

    /// The parameters.
    pub fn params(&self) -> &ProxyParams {
        &self.params
    }

    /// The radius of a gather, metres: the proxy's reach in one iteration and its travel
    /// between gathers.
    pub fn gather_radius_m(&self) -> f64 {
        self.gather_radius_m
    }

    /// The inverse kinematics of `p`, continued from the last tick's configuration where
    /// there is one (a numerical IK stays on the proxy's branch).
    fn inverse_from_last(&self, p: &Point3<f64>) -> crate::Result<crate::arm::IkSolution> {
        match self.proxy_q {
            Some((_, near)) => self.arm.inverse_near(p, &near),
            None => self.arm.inverse(p),
        }
    }

    /// The configuration of a proxy at `proxy_in_robot` whose base angle is near
    /// `base_angle_rad`: its inverse kinematics, on that turn of the base joint (what a
    /// tick keeps for its proxy, and what [`gather_at`](Self::gather_at) takes).
    pub fn configuration_of(
        &self,
        proxy_in_robot: &Point3<f64>,
        base_angle_rad: f64,
    ) -> Option<Actuated> {
        let ik = self.inverse_from_last(proxy_in_robot).ok()?;
        let mut q = ik.angles.actuated();
        q[0] = base_angle_near(self.arm, proxy_in_robot, base_angle_rad);
        Some(q)
    }

    /// Gather the local points round `proxy_in_robot` as a tick does when its proxy has
    /// moved far enough, and return how many were kept ([`local_indices`](Self::local_indices)
    /// gives them; nothing is copied out, so that a benchmark measures the gather alone).
    /// The next update gathers afresh round its own proxy. `proxy_q` is the proxy's
    /// configuration (actuated joints, on its turn of the base joint), as a tick has it
    /// from the last: the gather takes the points of the proxy's own part of joint space
    /// round it.
    pub fn gather_at(&mut self, proxy_in_robot: &Point3<f64>, proxy_q: &Actuated) -> usize {
        let (proxy, theta1, known) = (self.proxy, self.theta1, self.proxy_q);
        self.proxy = *proxy_in_robot;
        self.theta1 = proxy_q[0];
        self.proxy_q = Some((*proxy_in_robot, *proxy_q));
        self.gather();
        (self.proxy, self.theta1, self.proxy_q) = (proxy, theta1, known);
        self.gathered = false;
        self.local.len()
    }

    /// The cloud indices of the local points: those the last gather kept (a tick's or
    /// [`gather_at`](Self::gather_at)'s), in the renderer's order.
    pub fn local_indices(&self) -> impl ExactSizeIterator<Item = usize> + '_ {
        self.local.indices().map(|i| i as usize)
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

    /// Gather the local points round the proxy: those within the gather radius, each
    /// copied once into the local points as the neighbourhood finds it (the table's from
    /// its own records, by the places it wrote), the A1 wall points after the others.
    fn gather(&mut self) {
        let centre = self.proxy;
        let r2 = self.gather_radius_m * self.gather_radius_m;
        let mut local = std::mem::take(&mut self.local);
        local.clear();
        let mut overflow = false;
        let records: &[Record] = &self.records;
        let thinned = &self.thinned.0;
        match self.params.neighbourhood {
            Neighbourhood::KdTree => {
                // The baseline allocates its result (kiddo's); it is not the real-time
                // path.
                if let Some(kd) = &self.kd {
                    let found = kd.within_iter(&centre, self.gather_radius_m);
                    let n = found.len();
                    self.count_visits(n);
                    let points = found.filter_map(|i| records.get(i));
                    overflow |= local.extend(points) != n;
                }
            }
            mode => {
                // The proxy's configuration: the last tick's, when the proxy is where it
                // left it (as at the start of a tick); else its IK, on the proxy's own turn
                // of the base joint (the IK's is one of them: a UR5's shoulder pan has two
                // turns, and only the outer ones have its limits).
                let known = self
                    .proxy_q
                    .filter(|(at, q)| *at == centre && q.iter().all(|v| v.is_finite()))
                    .map(|(_, q)| q);
                let q = known.or_else(|| self.configuration_of(&centre, self.theta1));
                if let Some(q) = q {
                    // The offset points are up to r1 further out than the samples.
                    let radius = self.gather_radius_m + self.params.radius_m;
                    if mode == Neighbourhood::Tree {
                        let retrieval = LocalRetrieval::new(self.arm, thinned, radius)
                            .map(|r| r.around(&q, radius));
                        if let (Ok(retrieved), Some(tree)) = (retrieval, &self.tree) {
                            let mut visited = 0;
                            for i in tree.points(&retrieved) {
                                visited += 1;
                                let Some(point) = records.get(i) else {
                                    continue;
                                };
                                let y = point.position();
                                let d2 = (y[0] - centre.x).powi(2)
                                    + (y[1] - centre.y).powi(2)
                                    + (y[2] - centre.z).powi(2);
                                if d2 <= r2 {
                                    overflow |= !local.push(point);
                                }
                            }
                            self.count_visits(visited);
                        }
                    } else if let Some(voxels) = &self.voxels {
                        // The cells give each point's place in their own order, where the
                        // renderer keeps its record too: the copy reads memory in order.
                        let within = self.arm.base_interval(&q, &centre, radius);
                        let got =
                            voxels.gather(&within, &centre, self.gather_radius_m, &mut self.places);
                        overflow |= got.overflowed;
                        let places = &self.places[..got.kept];
                        let points = places.iter().filter_map(|&k| records.get(k as usize));
                        overflow |= local.extend(points) != places.len();
                        self.count_visits(got.read);
                    }
                }
            }
        }
        self.count_visits(local.len());
        self.walls = local.fixed();
        self.seen = local.len();
        self.local = local;
        if overflow {
            self.overflows += 1;
        }
        self.walls_hold = (f64::INFINITY, f64::NEG_INFINITY);
        self.probed = None;
        self.gathered_at = centre;
        self.gathered = true;
    }

    /// Move the proxy at `x` (base angle `theta1`) by `step`, which
    /// [`within_turn`](Self::within_turn) gave with the base angle `turned` it ends at,
    /// shortened to the tick's jump limit `(start, jump)` (its base angle then read at the shorter end,
    /// within the turn `budget`), and sort the wall points for the new angle. Returns how
    /// far it moved and whether the jump limit shortened it.
    fn take_step(
        &mut self,
        x: &mut Point3<f64>,
        theta1: &mut f64,
        step: Vector3<f64>,
        turned: f64,
        (start, jump): (&Point3<f64>, f64),
        budget: (f64, f64),
    ) -> (f64, bool) {
        let (step, capped) = shortened_to_jump(start, x, step, jump);
        *x += step;
        *theta1 = if capped {
            base_angle_near(self.arm, x, *theta1).clamp(budget.0, budget.1)
        } else {
            turned
        };
        self.follow_walls(*theta1);
        (step.norm(), capped)
    }

    fn count_visits(&self, n: usize) {
        self.visits.set(self.visits.get() + n);
    }

    /// The wall points that are obstacles for base angle `theta1` first, unless they
    /// already are.
    #[inline]
    fn follow_walls(&mut self, theta1: f64) {
        let (lo, hi) = self.walls_hold;
        if !(lo < theta1 && theta1 < hi) {
            self.place_walls(theta1);
        }
    }

    /// Sort the wall points for base angle `theta1`: those that are obstacles for it
    /// ([`sees`](Self::sees)) first. Whether a point is one depends on the base angle t
    /// only through its reading on t's turn, `t + wrap(turn - t)`, which changes only
    /// where t is half a turn from the point's angle: the sort holds for every t nearer
    /// than that to `theta1`, for every point ([`walls_hold`](Self::walls_hold)), so
    /// that away from the A1 axis it is made once per gather, not per step.
    fn place_walls(&mut self, theta1: f64) {
        use std::f64::consts::PI;
        // Rounding of the readings near the half turn: re-sort rather than guess.
        const SLACK_RAD: f64 = 1e-9;
        let (mut below, mut above) = (PI, PI);
        let mut seen = self.walls;
        self.count_visits(self.local.len() - self.walls);
        for k in self.walls..self.local.len() {
            let off = wrap(self.local.records()[k].turn() - theta1);
            below = below.min(PI - off);
            above = above.min(PI + off);
            if self.sees(k, theta1) {
                self.local.swap(seen, k);
                seen += 1;
            }
        }
        self.seen = seen;
        self.probed = None;
        self.walls_hold = (theta1 - below + SLACK_RAD, theta1 + above - SLACK_RAD);
    }

    /// Whether local point `k` is an obstacle for a proxy whose base angle is `theta1`:
    /// always, unless it is a point of an A1 wall, which is one only when read on the
    /// proxy's turn it is beyond its own limit ([`base_angles`]). Decided when the points
    /// are sorted, not per use: the loops over the obstacles run over `[0, seen)`.
    fn sees(&self, k: usize, theta1: f64) -> bool {
        let point = &self.local.records()[k];
        let turn = point.turn();
        if turn.is_nan() {
            return true;
        }
        self.base_limits[usize::from(point.code())]
            .is_none_or(|l| l.slack(theta1 + wrap(turn - theta1)) < 0.0)
    }

    /// `step` from `x` (base angle `theta1`), kept within this tick's budget `[lo, hi]`
    /// for the base angle; with the base angle it ends at and whether the budget bound.
    ///
    /// The budget is a region of space, the points whose base angle is within it: a wedge
    /// about the A1 axis. A step that would end outside ends at the nearest point of the
    /// wedge instead (on its bounding half-plane, or on the axis when it would end more
    /// than a quarter turn round), reached along a straight line as far as the sphere
    /// sweeps freely. So next to the axis, where a step turns theta1 a long way, the proxy
    /// still moves out and up and down as it would, and only turns no faster than the
    /// budget; a step through the axis stops on it.
    ///
    /// `swept`: whether `step` was swept against the points (a free step), so that the
    /// shortened path must be too; contact slides and push-outs are not swept (a slide
    /// that ends inside r1 is pushed out), and sweeping them would stop a proxy resting
    /// on the cloud for good.
    fn within_turn(
        &self,
        x: &Point3<f64>,
        step: Vector3<f64>,
        theta1: f64,
        (lo, hi): (f64, f64),
        swept: bool,
    ) -> (Vector3<f64>, f64, bool) {
        let end = x + step;
        let t = base_angle_near(self.arm, &end, theta1);
        if (lo..=hi).contains(&t) {
            return (step, t, false);
        }
        let edge = t.clamp(lo, hi);
        let inside = self.axis.onto_turned_half_plane(&end, edge - t);
        let v = inside - x;
        let len = v.norm();
        if len < 1e-15 {
            return (Vector3::zeros(), theta1, true);
        }
        let v = if swept {
            v * (self.sweep(x, &(v / len), len) / len)
        } else {
            v
        };
        // From x (angle theta1) to a point at `edge` or on the axis, the line turns
        // monotonically between the two: it stays within the budget.
        let t = base_angle_near(self.arm, &(x + v), theta1);
        if (lo..=hi).contains(&t) {
            (v, t, true)
        } else {
            (Vector3::zeros(), theta1, true)
        }
    }

    /// Turn the proxy at `x` about the A1 axis towards `hip`'s base angle, within
    /// `[lo, hi]` and as far as the sphere sweeps freely. For a proxy held on the axis by
    /// the budget: a step towards a HIP on the far side would end beyond the axis and
    /// stops on it, and turning on the spot is what moves the proxy on.
    ///
    /// `swept` as for [`within_turn`](Self::within_turn): a proxy in contact turns
    /// without a sweep (the push-out that follows keeps it out of the points).
    fn turn_towards(
        &self,
        x: &Point3<f64>,
        theta1: f64,
        hip: &Point3<f64>,
        (lo, hi): (f64, f64),
        swept: bool,
    ) -> (Point3<f64>, f64) {
        let Some(target) = base_target(self.arm, hip, theta1, self.base_range) else {
            return (*x, theta1);
        };
        let mut delta = target.clamp(lo, hi) - theta1;
        if delta.abs() < 1e-12 {
            return (*x, theta1);
        }
        let mut chord = self.axis.turn(x, delta) - x;
        let len = chord.norm();
        if len > self.params.max_step_m {
            delta *= self.params.max_step_m / len;
            chord = self.axis.turn(x, delta) - x;
        }
        let len = chord.norm();
        if swept && len > 1e-15 {
            let free = self.sweep(x, &(chord / len), len);
            if free < len {
                delta *= free / len;
                chord = self.axis.turn(x, delta) - x;
            }
        }
        (x + chord, theta1 + delta)
    }

    /// How far the sphere of radius r1 at `x` can move along unit `direction` (at most
    /// `limit`) before it touches a local point that is an obstacle (for the proxy's base
    /// angle: `[0, seen)`), and within what the gather guarantees.
    fn sweep(&self, x: &Point3<f64>, direction: &Vector3<f64>, limit: f64) -> f64 {
        let r1 = self.params.radius_m;
        let mut t = limit.min(self.gather_radius_m - (x - self.gathered_at).norm() - r1);
        let r1_sq = r1 * r1;
        // A block of points at a time: in a pass the compiler vectorises, b and the
        // discriminant (-1 for the points the sphere moves away from, b >= 0); then where
        // it touches those it does not pass by (disc >= 0), a few percent of them: that
        // branch is predicted, where one on b would be mispredicted half the time.
        let (mut bs, mut discs) = ([0.0; BLOCK], [0.0; BLOCK]);
        let n = self.seen;
        self.count_visits(n);
        for from in (0..n).step_by(BLOCK) {
            let to = n.min(from + BLOCK);
            for ((((b, disc), px), py), pz) in bs
                .iter_mut()
                .zip(discs.iter_mut())
                .zip(&self.local.xs()[from..to])
                .zip(&self.local.ys()[from..to])
                .zip(&self.local.zs()[from..to])
            {
                let (rx, ry, rz) = (x.x - px, x.y - py, x.z - pz);
                *b = direction.x * rx + direction.y * ry + direction.z * rz;
                let c = (rx * rx + ry * ry + rz * rz) - r1_sq;
                *disc = if *b >= 0.0 { -1.0 } else { *b * *b - c };
            }
            for (&b, &disc) in bs.iter().zip(&discs).take(to - from) {
                if disc >= 0.0 || disc.is_nan() {
                    let hit = -b - disc.sqrt();
                    t = t.min(hit.max(0.0));
                }
            }
        }
        t.max(0.0)
    }

    /// Nearest distance (bounded by what the gather guarantees), normal and contacts at `x`,
    /// among the obstacles for the proxy's base angle (`[0, seen)`).
    fn probe(&mut self, x: &Point3<f64>) -> Probe {
        // A proxy held by the budget probes where it stands two or three times a tick.
        if let Some((at, found)) = self.probed {
            if at == *x {
                return found;
            }
        }
        let found = self.probe_points(x);
        self.probed = Some((*x, found));
        found
    }

    /// [`probe`](Self::probe), without the last probe to answer from.
    ///
    /// Per surface among the points within r3: the distance D from `x` to the surface's
    /// offset points, and its inward gradient. D is the weighted mean distance from `x`
    /// to the points' tangent planes (weights `(1 - d^2 / r3^2)^2`, which fade to nothing
    /// at r3, so that D changes smoothly as points come and go), kept within
    /// `[d - sag, d]` of the nearest point's distance d: on a face it is the distance to
    /// the face itself, so the proxy does not sink between samples as a sphere on points
    /// does; it is never more than the sphere's (the proxy never goes deeper into the
    /// points than the paper's); and past the end of a surface (a concave edge, where its
    /// tangent planes reach over free space) it follows the sphere. Where the points'
    /// normals disagree (a surface folded within r3), it blends to the sphere's distance.
    fn probe_points(&mut self, x: &Point3<f64>) -> Probe {
        let r3 = self.params.normal_radius_m;
        let r1 = self.params.radius_m;
        let contact = r1 + self.params.contact_band_m;
        let reach = r1 + self.params.max_step_m;
        let bound = (self.gather_radius_m - (x - self.gathered_at).norm()).max(0.0);
        let n = self.seen;
        self.count_visits(n);
        let r3_sq = r3 * r3;
        // Squared distances, in one branch-free pass the compiler vectorises.
        let d2 = &mut self.scratch[..n];
        for (((d, a), b), c) in d2
            .iter_mut()
            .zip(&self.local.xs()[..n])
            .zip(&self.local.ys()[..n])
            .zip(&self.local.zs()[..n])
        {
            let (dx, dy, dz) = (x.x - a, x.y - b, x.z - c);
            *d = dx * dx + dy * dy + dz * dz;
        }
        // The points within r3, in order, without a branch per point (a third or so of
        // them are: the branch would be mispredicted often).
        let mut within = 0;
        for (k, &dist_sq) in d2.iter().enumerate() {
            self.within[within] = k as u32;
            within += usize::from(dist_sq < r3_sq);
        }
        // Per surface: sums of weights, of weighted plane distances and normals; the
        // nearest point.
        let mut weight = [0.0; Surface::MAX];
        let mut plane = [0.0; Surface::MAX];
        let mut normal = [Vector3::zeros(); Surface::MAX];
        let mut nearest = [(f64::INFINITY, 0u32); Surface::MAX];
        // The local points' columns, taken once for both loops below.
        let (xs, ys, zs, records) = (
            self.local.xs(),
            self.local.ys(),
            self.local.zs(),
            self.local.records(),
        );
        for &k in &self.within[..within] {
            let k = k as usize;
            let c = usize::from(records[k].code()) % Surface::MAX;
            let dist_sq = self.scratch[k];
            let fade = 1.0 - dist_sq / r3_sq;
            let w = fade * fade;
            let out = records[k].normal();
            let towards = Vector3::new(xs[k] - x.x, ys[k] - x.y, zs[k] - x.z);
            weight[c] += w;
            plane[c] += w * out.dot(&towards);
            normal[c] += out * w;
            if dist_sq < nearest[c].0 {
                nearest[c] = (dist_sq, k as u32);
            }
        }
        // With no point within r3, D is at least r3 - sag.
        let mut found = Probe {
            nearest: bound.min(r3 - self.sag_m),
            near: [(f64::INFINITY, Vector3::zeros()); MAX_HALF_SPACES],
            count: 0,
            active: SurfaceSet::EMPTY,
        };
        for c in 0..Surface::MAX {
            let (dist_sq, k) = nearest[c];
            if !dist_sq.is_finite() || weight[c] <= 0.0 {
                continue;
            }
            let k = k as usize;
            let d = dist_sq.sqrt();
            let from_point = Vector3::new(x.x - xs[k], x.y - ys[k], x.z - zs[k]);
            // Inward: away from the point, or failing that against its normal.
            let sphere = from_point
                .try_normalize(1e-12)
                .unwrap_or_else(|| -records[k].normal());
            let h = plane[c] / weight[c];
            let agreement = normal[c].norm() / weight[c];
            // 0 where the normals within r3 spread by 37 degrees or more, 1 below 18.
            let trust = ((agreement - 0.8) / 0.15).clamp(0.0, 1.0);
            let clamped = h.clamp(d - self.sag_m, d);
            let face = -normal[c] / normal[c].norm().max(1e-300);
            let dist = trust * clamped + (1.0 - trust) * d;
            let gradient = (face * trust + sphere * (1.0 - trust))
                .try_normalize(1e-12)
                .unwrap_or(sphere);
            found.nearest = found.nearest.min(dist);
            if dist <= contact {
                if let Some(s) = Surface::from_code(c as u8) {
                    found.active.insert(s);
                }
            }
            if dist <= reach {
                found.add(dist, gradient);
            }
        }
        found
    }
}

impl<'a, A: ArmModel + ?Sized> Renderer for CloudRenderer<'a, A> {
    fn name(&self) -> &'static str {
        "cloud"
    }

    fn reset(&mut self, proxy_in_robot: &Point3<f64>) {
        let q = feasible_configuration_near(self.arm, proxy_in_robot);
        self.proxy = self.arm.forward(&q);
        self.theta1 = q[0];
        self.gathered = false;
        self.slipping = false;
        self.last_hip = None;
    }

    fn points_visited(&self) -> usize {
        self.visits.get()
    }

    /// The most points one tick can read ([`Renderer::points_visited`]), for the table and
    /// the kd-tree neighbourhoods (`None` for the tree, whose windows next to the A1 axis
    /// hold every value of the base joint). A tick gathers at most twice, each gather
    /// reads at most M points (the most the cells round any position hold, of the thinned
    /// offset cloud: [`VoxelIndex::max_read`]) and keeps at most M; each of its
    /// `max_iterations` iterations probes, sweeps, bounds the turn and re-sorts the wall
    /// points at most once (4 M), and the tick ends with a turn, a probe and two
    /// push-outs (7 M): `(2 * 2 + 4 * max_iterations + 7) M`. M depends on the spacing
    /// (through the thinning at `min_point_spacing_m`) and on the proxy's radii (the
    /// cells' width is the gather radius), not on where the proxy is.
    fn visit_bound(&self) -> Option<usize> {
        let m = self.max_read?;
        Some((2 * GATHERS_PER_TICK + 4 * self.params.max_iterations + 7) * m)
    }

    fn update(&mut self, hip_in_robot: &Point3<f64>) -> Contact {
        self.visits.set(0);
        let p = self.params.clone(); // no heap fields: a copy
        let (r1, r2) = (p.radius_m, p.radius_m + p.contact_band_m);
        let travel = self.travel_m;
        let hip = if hip_in_robot.coords.iter().all(|c| c.is_finite()) {
            *hip_in_robot
        } else {
            self.proxy
        };
        let mut x = self.proxy;
        let mut theta1 = self.theta1;
        // This tick's room to move: the HIP's own motion and `max_jump_m`.
        let start = x;
        let jump = self
            .last_hip
            .map_or(f64::INFINITY, |h| (hip - h).norm() + p.max_jump_m);
        self.last_hip = Some(hip);
        // This tick's room for the base angle: every move below stays within it.
        let budget = (theta1 - p.max_base_step_rad, theta1 + p.max_base_step_rad);
        let mut turn_limited = false;
        let mut gathers = 0;
        if !self.gathered || (x - self.gathered_at).norm() > travel {
            self.gather();
            gathers += 1;
        }
        self.follow_walls(theta1);
        let mut state = ProxyState::Free;
        for _ in 0..p.max_iterations {
            if (x - self.gathered_at).norm() > travel {
                // At most two gathers a tick: a proxy that has gone further goes on next tick.
                if gathers == GATHERS_PER_TICK {
                    break;
                }
                gathers += 1;
                self.proxy = x;
                self.gather();
                self.follow_walls(theta1);
            }
            let probe = self.probe(&x);
            let u = hip - x;
            let dist = u.norm();
            if dist < 1e-12 {
                break;
            }
            let direction = u / dist;
            let step = if probe.nearest > r2 || probe.count == 0 {
                // Free motion: along u as far as the sphere sweeps without touching a
                // point, and no further than the nearest surface (D is within one of
                // the sphere's distance, and changes no faster than x).
                state = ProxyState::Free;
                self.slipping = false;
                let limit = dist.min(p.max_step_m).min(probe.nearest - r1);
                direction * self.sweep(&x, &direction, limit.max(0.0))
            } else {
                // In contact: the step towards the HIP that keeps every surface within
                // reach at r1 or more ([`nearest_step`]: lifting off, closing a gap,
                // pushing out, sliding along a face, an edge, or staying in a corner);
                // then friction holds back the slide.
                state = if probe.nearest < r1 - RESTING_M {
                    ProxyState::Penetrating
                } else {
                    ProxyState::Contact
                };
                let halves = probe.half_spaces(r1);
                let projection = nearest_step(&u, &halves[..probe.count]);
                let (fixed, slide) = projection.split(&halves[..probe.count]);
                let len = slide.norm();
                // Friction: the HIP `depth` beyond the surfaces may be `mu depth` off to
                // the side before the proxy moves (static mu while it sticks, dynamic
                // once it slips), and a slipping proxy slides only as far as keeps it
                // so: no jump to the HIP, no sawtooth.
                let depth = (u - projection.step).norm();
                let pressed = p.friction > 0.0 && depth > 0.0;
                let mu_d = p.friction * p.dynamic_friction_ratio;
                let holds = if self.slipping { mu_d } else { p.friction } * depth;
                if self.slipping && len < STICK_AGAIN * mu_d * depth {
                    self.slipping = false;
                }
                let excess = if pressed { len - holds } else { len };
                let slide = if excess <= 0.0 || len < 1e-12 {
                    Vector3::zeros()
                } else {
                    self.slipping = pressed;
                    slide * (excess / len)
                };
                let step = fixed + slide;
                let len = step.norm();
                if len > p.max_step_m {
                    step * (p.max_step_m / len)
                } else {
                    step
                }
            };
            let swept = state == ProxyState::Free;
            let (step, turned, limited) = self.within_turn(&x, step, theta1, budget, swept);
            turn_limited |= limited;
            let (moved, capped) =
                self.take_step(&mut x, &mut theta1, step, turned, (&start, jump), budget);
            if capped || moved < SETTLED_M {
                break;
            }
        }
        if turn_limited {
            // Held by the budget: on the axis, turn on the spot with what is left of it
            // (and of the jump limit).
            let free = state == ProxyState::Free;
            let (mut turned_x, mut turned) = self.turn_towards(&x, theta1, &hip, budget, free);
            // Beyond the jump limit: a shorter turn about the axis, halving until within.
            let delta = turned - theta1;
            let mut f = 1.0;
            while (turned_x - start).norm() > jump && f > 1e-3 {
                f *= 0.5;
                turned = theta1 + f * delta;
                turned_x = self.axis.turn(&x, f * delta);
            }
            if (turned_x - start).norm() <= jump {
                (x, theta1) = (turned_x, turned);
            }
            self.follow_walls(theta1);
        }
        // Leave no penetration behind: the shortest step out of every surface.
        let mut probe = self.probe(&x);
        for _ in 0..2 {
            if probe.nearest >= r1 - RESTING_M || probe.count == 0 {
                break;
            }
            let halves = probe.half_spaces(r1);
            let out = nearest_step(&Vector3::zeros(), &halves[..probe.count]).step;
            let (step, turned, _) = self.within_turn(&x, out, theta1, budget, false);
            self.take_step(&mut x, &mut theta1, step, turned, (&start, jump), budget);
            probe = self.probe(&x);
        }
        let (d, n, active) = (
            probe.nearest,
            probe.normal_towards(&(hip - x), r1),
            probe.active,
        );
        self.proxy = x;
        self.theta1 = theta1;
        let state = if d < r1 - RESTING_M {
            ProxyState::Penetrating
        } else if (d <= r2 && !active.is_empty()) || state == ProxyState::Penetrating {
            ProxyState::Contact
        } else {
            ProxyState::Free
        };
        // The configuration on the proxy's own turn, then within the limits: continuous,
        // where clamping the atan2 angle would swap between A1max and A1min in the wedge.
        let mut q = self
            .inverse_from_last(&x)
            .map_or([f64::NAN; 3], |ik| ik.angles.actuated());
        q[0] = theta1;
        self.proxy_q = Some((x, q));
        let proxy_angles = self.arm.angles(&project_to_limits(self.arm, &q));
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
