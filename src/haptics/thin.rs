//! The point set the cloud proxy runs against: the offset cloud thinned so that no two
//! points of one surface are closer than a minimum spacing.
//!
//! The sampler spaces its samples in joint space so that no hole is wider than w; where a
//! joint's lever is short the samples crowd (next to the youBot's A1 axis a ring of a
//! few millimetres carries as many samples as one of half a metre), and a proxy there
//! read tens of thousands of points in a tick. A point within the minimum spacing of a
//! kept point of its own surface adds nothing the sphere can feel, so it is dropped:
//! every dropped point is within that spacing of a kept one, gaps between kept points
//! stay below twice the spacing (w at the default w / 2), and the points of one surface
//! in any ball of radius R are at most about (2R / spacing + 1)^2, wherever the ball is.
//! That is what bounds the work of every tick.

use crate::retrieval::voxels::{cube_of, CubeMap};
use crate::sampling::JointLimitCloud;

/// For every sample of `cloud`, whether it is kept: a sample is dropped when an earlier
/// kept sample of its face is closer than `min_spacing_m` at `positions` (one per sample,
/// in the cloud's order; the renderer's offset positions). Samples are taken in the
/// cloud's order, so the result is deterministic. A spacing of 0 keeps everything.
pub fn thin_by_spacing(
    cloud: &JointLimitCloud,
    positions: &[[f64; 3]],
    min_spacing_m: f64,
) -> Vec<bool> {
    let mut keep = vec![true; cloud.len()];
    if !(min_spacing_m > 0.0 && min_spacing_m.is_finite()) {
        return keep;
    }
    let d2 = min_spacing_m * min_spacing_m;
    let key = |p: &[f64; 3]| p.map(|c| cube_of(c, min_spacing_m));
    for face in cloud.faces() {
        let mut kept: CubeMap<Vec<[f64; 3]>> = CubeMap::default();
        for i in face.points.clone() {
            let p = positions[i];
            if !p.iter().all(|c| c.is_finite()) {
                continue;
            }
            let k = key(&p);
            let mut near = false;
            'search: for dx in -1..=1 {
                for dy in -1..=1 {
                    for dz in -1..=1 {
                        if let Some(points) = kept.get(&[k[0] + dx, k[1] + dy, k[2] + dz]) {
                            if points.iter().any(|q| {
                                (p[0] - q[0]).powi(2)
                                    + (p[1] - q[1]).powi(2)
                                    + (p[2] - q[2]).powi(2)
                                    < d2
                            }) {
                                near = true;
                                break 'search;
                            }
                        }
                    }
                }
            }
            if near {
                keep[i] = false;
            } else {
                kept.entry(k).or_default().push(p);
            }
        }
    }
    keep
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::arm::LevelledArm;
    use crate::sampling::sample_boundary;

    /// Against brute force on a coarse youBot cloud: no two kept points of a surface
    /// closer than the spacing, and every dropped point within it of a kept one.
    #[test]
    fn kept_points_are_spaced_and_cover_the_dropped_ones() {
        let arm = LevelledArm::youbot();
        let cloud = sample_boundary(&arm, 0.02).unwrap();
        let spacing = 0.01;
        let keep = thin_by_spacing(&cloud, cloud.positions(), spacing);
        let dropped = keep.iter().filter(|k| !**k).count();
        assert!(dropped > 0, "the coarse cloud crowds next to the A1 axis");
        let d = |a: [f64; 3], b: [f64; 3]| {
            ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
        };
        for face in cloud.faces() {
            let kept: Vec<usize> = face.points.clone().filter(|&i| keep[i]).collect();
            for (n, &i) in kept.iter().enumerate() {
                for &j in &kept[n + 1..] {
                    assert!(d(cloud.positions()[i], cloud.positions()[j]) >= spacing);
                }
            }
            for i in face.points.clone().filter(|&i| !keep[i]) {
                assert!(kept
                    .iter()
                    .any(|&j| d(cloud.positions()[i], cloud.positions()[j]) < spacing));
            }
        }
        let subset = cloud.subset(&keep);
        assert_eq!(subset.len(), cloud.len() - dropped);
        for face in subset.faces() {
            for i in face.points.clone() {
                assert_eq!(subset.surfaces()[i], face.surface());
            }
        }
    }
}
