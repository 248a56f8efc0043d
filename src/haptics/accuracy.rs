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
//! - **Continuity**: the HIP slides 3 mm deep along a surface, and across an edge from one
//!   surface to the next, at 50 mm/s and 1 kHz; the largest change of force from one tick
//!   to the next, newtons, for both renderers.

use nalgebra::{Point3, Vector3};

use super::exact::{ExactParams, ExactRenderer};
use super::proxy::{CloudRenderer, ProxyParams};
use super::renderer::Renderer;
use crate::arm::ArmModel;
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
    // The renderer has computed the normals already; a copy, since it is used mutably below.
    let normals = sampled.normals().to_vec();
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
        angles.push(
            force
                .normalize()
                .dot(&inward)
                .clamp(-1.0, 1.0)
                .acos()
                .to_degrees(),
        );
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
    // Across an edge: between samples of two surfaces that meet.
    let mut edge = (0.0f64, 0.0f64);
    let mut crossings = 0;
    let mut guard = 0;
    while crossings < options.paths && guard < 100 * options.paths.max(1) && !cloud.is_empty() {
        guard += 1;
        let i = (rng.next_u64() % cloud.len() as u64) as usize;
        let Some(kd) = &kd else { break };
        let s = cloud.position(i);
        let other = kd
            .within(&s, 1.5 * cloud.spacing_m())
            .into_iter()
            .find(|&j| cloud.surfaces()[j] != cloud.surfaces()[i]);
        let Some(j) = other else { continue };
        // 10 mm either side of the edge, on each surface, pushed 3 mm in.
        let (ni, nj) = (Vector3::from(normals[i]), Vector3::from(normals[j]));
        let across = (ni - nj).try_normalize(1e-6);
        let Some(across) = across else { continue };
        let a = s - across * 0.010 + ni * 0.003;
        let b = s + across * 0.010 + nj * 0.003;
        let start = s - (ni + nj).normalize() * 0.012;
        if !arm.inverse(&start).is_ok_and(|ik| ik.is_reachable()) {
            continue;
        }
        let path: Vec<Point3<f64>> = (0..=400)
            .map(|t| a + (b - a) * (t as f64 / 400.0))
            .collect();
        let (x, y) = jumps(&mut sampled, &mut exact, &start, &path, k);
        edge = (edge.0.max(x), edge.1.max(y));
        crossings += 1;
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
        slide_jump_n: slide,
        edge_jump_n: edge,
        discarded,
    })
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
