//! How good the sampled renderer is, measured against the exact one.
//!
//! - **Felt surface**: a probe pushes the HIP 3 mm into a surface along its normal from a
//!   point 10 mm inside; both renderers settle (friction off); the felt-surface error is
//!   the distance between the cloud proxy and the exact proxy along the true normal
//!   (positive: felt before the boundary, negative: beyond it).
//! - **Force direction**: the angle between the cloud renderer's force and the true
//!   normal at the same probe.
//! - Probes are kept away from edges: the exact proxy touches one surface only and no
//!   sample of another surface is within `edge_clearance_m` of it.
//! - **Force at edges**: at points where two surfaces meet at a convex edge
//!   ([`edge_points`]), the HIP pushed 3 mm beyond the edge along the bisector of the two
//!   normals; the angle between the two renderers' settled forces.
//! - **Continuity**: the HIP slides 3 mm deep along a surface, and across an edge from one
//!   surface to the next, at 50 mm/s and 1 kHz; the largest change of force from one tick
//!   to the next, newtons, for both renderers.

use nalgebra::{Point3, Vector3};

use super::base::BaseAxis;
use super::exact::{ExactParams, ExactRenderer};
use super::proxy::{CloudRenderer, ProxyParams};
use super::renderer::Renderer;
use crate::arm::{home_configuration, ArmModel, Surface};
use crate::retrieval::GlobalKdTree;
use crate::sampling::{gap::SplitMix64, JointLimitCloud};
use crate::Result;

/// Summary of a sample of values.
#[derive(Copy, Clone, Debug, PartialEq, Default)]
pub struct Stats {
    /// Number of values.
    pub count: usize,
    /// Mean.
    pub mean: f64,
    /// 95th percentile.
    pub p95: f64,
    /// Largest.
    pub max: f64,
}

impl Stats {
    /// Statistics of `values` (empty: all zero).
    pub fn of(values: &mut [f64]) -> Stats {
        if values.is_empty() {
            return Stats::default();
        }
        values.sort_by(f64::total_cmp);
        let n = values.len();
        Stats {
            count: n,
            mean: values.iter().sum::<f64>() / n as f64,
            p95: values[((n as f64 * 0.95).ceil() as usize).clamp(1, n) - 1],
            max: values[n - 1],
        }
    }
}

/// The measurement's settings.
#[derive(Clone, Debug, PartialEq)]
pub struct AccuracyOptions {
    /// Static probes. Default 300.
    pub probes: usize,
    /// Sliding paths along a surface, and across an edge. Default 20 each.
    pub paths: usize,
    /// Stiffness used to turn proxy-HIP distance into force, N/m. Default 350 (half an Omni's).
    pub stiffness_n_per_m: f64,
    /// Probes closer than this to another surface's samples count as at an edge. Default 10 mm.
    pub edge_clearance_m: f64,
    /// Seed of the probe positions.
    pub seed: u64,
}

impl Default for AccuracyOptions {
    fn default() -> Self {
        AccuracyOptions {
            probes: 300,
            paths: 20,
            stiffness_n_per_m: 350.0,
            edge_clearance_m: 0.010,
            seed: 1,
        }
    }
}

/// What was measured.
#[derive(Clone, Debug, PartialEq)]
pub struct AccuracyReport {
    /// Cloud spacing w, metres.
    pub spacing_m: f64,
    /// |felt surface - boundary|, metres.
    pub felt_surface_m: Stats,
    /// Signed mean (positive: felt early, inside the feasible set), metres.
    pub felt_surface_signed_mean_m: f64,
    /// Angle between the rendered force and the true normal, degrees.
    pub force_angle_deg: Stats,
    /// Angle between the sampled and the exact renderer's forces at convex edges, degrees.
    pub edge_force_angle_deg: Stats,
    /// Largest tick-to-tick force change sliding along a surface: cloud, exact (N).
    pub slide_jump_n: (f64, f64),
    /// Largest tick-to-tick force change crossing an edge: cloud, exact (N).
    pub edge_jump_n: (f64, f64),
    /// Probes that were discarded (start not feasible, or at an edge).
    pub discarded: usize,
}

/// Measure the cloud renderer on `cloud` against the exact renderer.
pub fn measure<A: ArmModel + ?Sized>(
    arm: &A,
    cloud: &JointLimitCloud,
    options: &AccuracyOptions,
) -> Result<AccuracyReport> {
    let mut params = ProxyParams::for_spacing(cloud.spacing_m());
    params.friction = 0.0;
    let mut sampled = CloudRenderer::new(arm, cloud, params)?;
    let mut exact = ExactRenderer::new(arm, ExactParams::default());
    let kd = GlobalKdTree::build(cloud);
    let mut rng = SplitMix64::new(options.seed);
    let k = options.stiffness_n_per_m;
    let at_edge = |p: &Point3<f64>, surface| {
        kd.as_ref().is_none_or(|kd| {
            kd.within(p, options.edge_clearance_m)
                .iter()
                .any(|&i| cloud.surfaces()[i] != surface)
        })
    };
    let (mut felt, mut signed, mut angles) = (Vec::new(), Vec::new(), Vec::new());
    let mut discarded = 0;
    // Probe points: (surface point, inward normal, start inside).
    let mut probe_points = Vec::new();
    let mut tries = 0;
    while probe_points.len() < options.probes + options.paths
        && tries < 200 * (options.probes + options.paths)
        && !cloud.is_empty()
    {
        tries += 1;
        // A random point of a random face (not a sample: between samples is where the
        // cloud is least like the surface).
        let i = (rng.next_u64() % cloud.len() as u64) as usize;
        let Some(face) = cloud.face(cloud.surfaces()[i]) else {
            continue;
        };
        let g = &face.grid;
        let a = cloud.angles()[i];
        let (u, v) = g.params_of(&[a[0], a[1], a[2]]);
        let q = g.config(
            u + rng.range(-1.0, 1.0) * g.step_rad[0],
            v + rng.range(-1.0, 1.0) * g.step_rad[1],
        );
        if !arm
            .inverse(&arm.forward(&q))
            .is_ok_and(|ik| ik.is_reachable() || ik.violations.iter().all(|(_, x)| x < 1e-9))
        {
            discarded += 1;
            continue;
        }
        let s = arm.forward(&q);
        let n_out = Vector3::from(super::offset::outward_normal_at(arm, face, &q));
        if n_out == Vector3::zeros() {
            discarded += 1;
            continue;
        }
        let start = s - n_out * 0.010;
        if !arm.inverse(&start).is_ok_and(|ik| ik.is_reachable())
            || at_edge(&s, cloud.surfaces()[i])
        {
            discarded += 1;
            continue;
        }
        probe_points.push((i, s, n_out, start));
    }
    for &(i, s, n_out, start) in probe_points.iter().take(options.probes) {
        let hip = s + n_out * 0.003;
        let (truth, active) = exact.project_from(&start, &hip);
        if active.len() != 1
            || !active.contains(cloud.surfaces()[i])
            || at_edge(&truth, cloud.surfaces()[i])
        {
            discarded += 1;
            continue;
        }
        sampled.reset(&start);
        let mut contact = sampled.update(&hip);
        for _ in 0..200 {
            let before = contact.proxy_in_robot;
            contact = sampled.update(&hip);
            if (contact.proxy_in_robot - before).norm() < 1e-12 {
                break;
            }
        }
        let inward = (truth - hip).normalize();
        let e = (contact.proxy_in_robot - truth).dot(&inward);

        felt.push(e.abs());
        signed.push(e);
        let force = contact.proxy_in_robot - hip;
        angles.push(angle_deg(&force, &inward).unwrap_or(f64::NAN));
    }
    // Sliding along a surface: 3 mm deep, 20 mm along a tangent, 50 mm/s.
    let mut slide = (0.0f64, 0.0f64);
    for &(_, s, n_out, start) in probe_points.iter().skip(options.probes) {
        let tangent = n_out.cross(&Vector3::new(0.3, -0.5, 0.8)).normalize();
        let path: Vec<Point3<f64>> = (0..=400)
            .map(|t| s + n_out * 0.003 + tangent * (0.020 * t as f64 / 400.0 - 0.010))
            .collect();
        let (a, b) = jumps(&mut sampled, &mut exact, &start, &path, k);
        slide = (slide.0.max(a), slide.1.max(b));
    }
    // Round convex edges, and pushed into them.
    let mut edge = (0.0f64, 0.0f64);
    let mut edge_angles = Vec::new();
    let per_pair = options.paths.div_ceil(4).max(1);
    let edges = kd.as_ref().map_or_else(Vec::new, |kd| {
        edges_found_with(arm, cloud, kd, per_pair, 0.010, options.seed)
    });
    for e in edges.iter().take(options.paths) {
        let (na, nb) = e.normals_in_robot;
        let bisector = (na + nb).normalize();
        let start = e.point_in_robot - bisector * 0.012;
        let path = e.round_path(0.003, 0.05e-3);
        let (x, y) = jumps(&mut sampled, &mut exact, &start, &path, k);
        edge = (edge.0.max(x), edge.1.max(y));
        let hip = e.point_in_robot + bisector * 0.003;
        let renderers: [&mut dyn Renderer; 2] = [&mut sampled, &mut exact];
        let forces = renderers.map(|r| {
            r.reset(&start);
            let mut contact = r.update(&hip);
            for _ in 0..300 {
                contact = r.update(&hip);
            }
            contact.proxy_in_robot - hip
        });
        if let Some(angle) = angle_deg(&forces[0], &forces[1]) {
            edge_angles.push(angle);
        }
    }
    Ok(AccuracyReport {
        spacing_m: cloud.spacing_m(),
        felt_surface_signed_mean_m: if signed.is_empty() {
            0.0
        } else {
            signed.iter().sum::<f64>() / signed.len() as f64
        },
        felt_surface_m: Stats::of(&mut felt),
        force_angle_deg: Stats::of(&mut angles),
        edge_force_angle_deg: Stats::of(&mut edge_angles),
        slide_jump_n: slide,
        edge_jump_n: edge,
        discarded,
    })
}

/// A point where two limit surfaces meet, as the samples show it.
#[derive(Clone, Debug, PartialEq)]
pub struct EdgePoint {
    /// The two surfaces.
    pub surfaces: (Surface, Surface),
    /// Midway between a sample of each, within w of the edge, robot frame.
    pub point_in_robot: Point3<f64>,
    /// The surfaces' exact outward unit normals at those samples, robot frame.
    pub normals_in_robot: (Vector3<f64>, Vector3<f64>),
}

impl EdgePoint {
    /// The unit tangent of each surface at the edge, pointing from the surface towards
    /// the edge (for the first: the second's normal, less its part along the first's).
    pub fn towards_edge(&self) -> (Vector3<f64>, Vector3<f64>) {
        let (a, b) = self.normals_in_robot;
        (
            (b - a * b.dot(&a)).normalize(),
            (a - b * a.dot(&b)).normalize(),
        )
    }
}

impl EdgePoint {
    /// A HIP path round the edge `depth_m` beyond the surfaces, `step_m` a tick: 10 mm
    /// along the first surface towards the edge, round it on an arc of radius `depth_m`,
    /// 10 mm along the second away from it.
    pub fn round_path(&self, depth_m: f64, step_m: f64) -> Vec<Point3<f64>> {
        let (na, nb) = self.normals_in_robot;
        let (ta, tb) = self.towards_edge();
        let s = self.point_in_robot;
        let length = 0.010;
        let ticks = (length / step_m).ceil() as usize;
        let angle = na.angle(&nb);
        let arc = ((angle * depth_m) / step_m).ceil() as usize;
        let along = |from: Point3<f64>, to: Point3<f64>, k: usize| {
            from + (to - from) * (k as f64 / ticks as f64)
        };
        let first = (0..ticks).map(|k| along(s - ta * length + na * depth_m, s + na * depth_m, k));
        let round = (0..arc).map(|k| {
            let t = k as f64 / arc as f64;
            s + (na * ((1.0 - t) * angle).sin() + nb * (t * angle).sin()) / angle.sin() * depth_m
        });
        let second =
            (0..=ticks).map(|k| along(s + nb * depth_m, s - tb * length + nb * depth_m, k));
        first.chain(round).chain(second).collect()
    }

    /// A HIP path 20 mm along the edge, `depth_m` beyond it along the bisector of the
    /// normals, `step_m` a tick.
    pub fn along_path(&self, depth_m: f64, step_m: f64) -> Vec<Point3<f64>> {
        let (na, nb) = self.normals_in_robot;
        let along = na.cross(&nb).normalize();
        let from = self.point_in_robot - along * 0.010 + (na + nb).normalize() * depth_m;
        let ticks = (0.020 / step_m).ceil() as usize;
        (0..=ticks)
            .map(|k| from + along * (0.020 * k as f64 / ticks as f64))
            .collect()
    }
}

/// Points of the convex edges of the boundary: pairs of samples of two surfaces within
/// 1.2 w of each other, whose normals differ by at least 20 degrees, more than
/// `axis_clearance_m` from the base joint's axis (where every base angle meets), with
/// free space 12 mm inside and along both surfaces, and where the feasible set is the
/// intersection of the two sides (just beyond the edge along either surface is outside).
/// At most `per_pair` per pair of surfaces, from random samples (`seed`).
pub fn edge_points<A: ArmModel + ?Sized>(
    arm: &A,
    cloud: &JointLimitCloud,
    per_pair: usize,
    axis_clearance_m: f64,
    seed: u64,
) -> Vec<EdgePoint> {
    GlobalKdTree::build(cloud).map_or_else(Vec::new, |kd| {
        edges_found_with(arm, cloud, &kd, per_pair, axis_clearance_m, seed)
    })
}

/// [`edge_points`] with the cloud's kd-tree already built.
fn edges_found_with<A: ArmModel + ?Sized>(
    arm: &A,
    cloud: &JointLimitCloud,
    kd: &GlobalKdTree,
    per_pair: usize,
    axis_clearance_m: f64,
    seed: u64,
) -> Vec<EdgePoint> {
    let Some(axis) = BaseAxis::of(arm, &home_configuration(arm)) else {
        return Vec::new();
    };
    let normal = |i: usize| {
        let a = cloud.angles()[i];
        cloud
            .face(cloud.surfaces()[i])
            .map_or(Vector3::zeros(), |face| {
                Vector3::from(super::offset::outward_normal_at(
                    arm,
                    face,
                    &[a[0], a[1], a[2]],
                ))
            })
    };
    let feasible = |p: Point3<f64>| arm.inverse(&p).is_ok_and(|ik| ik.is_reachable());
    let mut rng = SplitMix64::new(seed);
    let mut found: Vec<EdgePoint> = Vec::new();
    let mut per = [[0usize; Surface::MAX]; Surface::MAX];
    for _ in 0..cloud.len().min(400_000) {
        let i = (rng.next_u64() % cloud.len() as u64) as usize;
        let p = cloud.position(i);
        let a = cloud.surfaces()[i];
        let Some(j) = kd
            .within(&p, 1.2 * cloud.spacing_m())
            .into_iter()
            .find(|&j| cloud.surfaces()[j] != a)
        else {
            continue;
        };
        let b = cloud.surfaces()[j];
        let (lo, hi) = (a.code().min(b.code()), a.code().max(b.code()));
        let count = &mut per[usize::from(lo)][usize::from(hi)];
        let s = nalgebra::center(&p, &cloud.position(j));
        if *count >= per_pair || axis.distance(&s) < axis_clearance_m {
            continue;
        }
        let (na, nb) = (normal(i), normal(j));
        // Not an edge: surfaces that meet nearly flat (normals within 20 degrees), and the
        // two sides of one thin wall (normals within 10 degrees of opposite: where a
        // joint's range is a whole turn or more, as a UR's +-360 degree pan, its two ends
        // lie in the same place), which have no bisector to push along.
        let cos = na.dot(&nb);
        if na.norm() < 0.5
            || nb.norm() < 0.5
            || cos > 20f64.to_radians().cos()
            || cos < -(10f64.to_radians().cos())
        {
            continue;
        }
        let edge = EdgePoint {
            surfaces: (a, b),
            point_in_robot: s,
            normals_in_robot: (na, nb),
        };
        let (ta, tb) = edge.towards_edge();
        let convex =
            !feasible(s + ta * 0.003 - na * 0.001) && !feasible(s + tb * 0.003 - nb * 0.001);
        let room = feasible(s - (na + nb).normalize() * 0.012)
            && feasible(s - ta * 0.012 - na * 0.002)
            && feasible(s - tb * 0.012 - nb * 0.002);
        if convex && room {
            *count += 1;
            found.push(edge);
        }
    }
    found
}

/// The angle between `a` and `b`, degrees; None if either is zero.
fn angle_deg(a: &Vector3<f64>, b: &Vector3<f64>) -> Option<f64> {
    let (a, b) = (a.try_normalize(1e-12)?, b.try_normalize(1e-12)?);
    Some(a.dot(&b).clamp(-1.0, 1.0).acos().to_degrees())
}

/// Largest tick-to-tick force change along `path` for both renderers, after approaching
/// its first point from `start`.
fn jumps<A: ArmModel + ?Sized>(
    sampled: &mut CloudRenderer<'_, A>,
    exact: &mut ExactRenderer<'_, A>,
    start: &Point3<f64>,
    path: &[Point3<f64>],
    k: f64,
) -> (f64, f64) {
    let mut out = [0.0f64; 2];
    let renderers: [&mut dyn Renderer; 2] = [sampled, exact];
    for (slot, r) in out.iter_mut().zip(renderers) {
        r.reset(start);
        // Approach the first point slowly, so that the jump measured is the sliding one.
        for t in 0..=200 {
            let p = start + (path[0] - start) * (t as f64 / 200.0);
            r.update(&p);
        }
        let mut last: Option<Vector3<f64>> = None;
        for p in path {
            let c = r.update(p);
            let f = (c.proxy_in_robot - p) * k;
            if let Some(l) = last {
                *slot = slot.max((f - l).norm());
            }
            last = Some(f);
        }
    }
    (out[0], out[1])
}
