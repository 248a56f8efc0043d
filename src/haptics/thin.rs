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
//! in any ball of radius R are at most about (2R / spacing + 1)^2 per half turn of the
//! joint ranges that meet there (twice that at the youBot's A1 axis, where A1's 338
//! degrees meet), wherever the ball is. That is what bounds the work of every tick.
//!
//! Near is near in joint space too: a kept point covers another only where every joint
//! angle of the two is within half a turn. Where a joint turns more than a full turn (a
//! UR's +-360 degree shoulder pan) each surface lies in space twice, once per turn, at the
//! same places; the retrieval tells the turns apart by the base angle, so each turn keeps
//! its own points (thinned among themselves), or the proxy on the turn whose points were
//! dropped would find none and pass through the limit.

use crate::retrieval::voxels::{cube_of, CubeMap};
use crate::sampling::JointLimitCloud;

/// How far apart two samples' joint angles may be for one to stand for the other, radians:
/// half a turn. Points of one surface within the spacing of each other differ by far less
/// on one turn (except right at a joint's axis, where the retrieval takes every angle), and
/// by about a full turn on two.
pub const SAME_TURN_RAD: f64 = std::f64::consts::PI;

/// For every sample of `cloud`, whether it is kept: a sample is dropped when an earlier
/// kept sample of its face is closer than `min_spacing_m` at `positions` (one per sample,
/// in the cloud's order; the renderer's offset positions) and on the same turn of every
/// joint ([`SAME_TURN_RAD`]). Samples are taken in the cloud's order, so the result is
/// deterministic. A spacing of 0 keeps everything.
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
    let angles = cloud.angles();
    let same_turn =
        |a: &[f64; 4], b: &[f64; 4]| a.iter().zip(b).all(|(x, y)| (x - y).abs() < SAME_TURN_RAD);
    for face in cloud.faces() {
        let mut kept: CubeMap<Vec<([f64; 3], usize)>> = CubeMap::default();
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
                            if points.iter().any(|(q, j)| {
                                (p[0] - q[0]).powi(2)
                                    + (p[1] - q[1]).powi(2)
                                    + (p[2] - q[2]).powi(2)
                                    < d2
                                    && same_turn(&angles[i], &angles[*j])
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
                kept.entry(k).or_default().push((p, i));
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
    use std::f64::consts::PI;

    /// Against brute force on a coarse youBot cloud: no two kept points of a surface and a
    /// turn closer than the spacing, and every dropped point within it of a kept one of
    /// its turn; at the A1 axis, where the A1 faces meet at -169 and +169 degrees, both
    /// ends are kept.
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
        let a = cloud.angles();
        let same_turn = |i: usize, j: usize| (0..4).all(|k| (a[i][k] - a[j][k]).abs() < PI);
        let mut kept_across_turns = 0;
        for face in cloud.faces() {
            let kept: Vec<usize> = face.points.clone().filter(|&i| keep[i]).collect();
            for (n, &i) in kept.iter().enumerate() {
                for &j in &kept[n + 1..] {
                    let near = d(cloud.positions()[i], cloud.positions()[j]) < spacing;
                    assert!(!near || !same_turn(i, j));
                    kept_across_turns += usize::from(near);
                }
            }
            for i in face.points.clone().filter(|&i| !keep[i]) {
                assert!(kept.iter().any(|&j| {
                    d(cloud.positions()[i], cloud.positions()[j]) < spacing && same_turn(i, j)
                }));
            }
        }
        assert!(
            kept_across_turns > 0,
            "the A1 faces' ends meet behind the axis"
        );
        let subset = cloud.subset(&keep);
        assert_eq!(subset.len(), cloud.len() - dropped);
        for face in subset.faces() {
            for i in face.points.clone() {
                assert_eq!(subset.surfaces()[i], face.surface());
            }
        }
    }
}
