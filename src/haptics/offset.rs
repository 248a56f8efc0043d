//! Outward surface normals of the cloud's samples, and the cloud moved out along them.
//!
//! A proxy sphere of radius r resting on points keeps its centre r inside them, so a user
//! would feel the limits one radius early. Moving every sample out of the feasible set by r
//! along its surface normal puts the resting centre, the point that sets the force, on the
//! joint-limit boundary itself.

use nalgebra::Vector3;

use crate::arm::{ArmModel, IkSolution, Limit, Surface};
use crate::sampling::JointLimitCloud;

/// Outward unit normal of every sample of `cloud`, from the tangents of its face
/// (the model's Jacobian along the face's two free directions), oriented by the inverse
/// kinematics: moving out along it takes the command across the sample's limit.
pub fn outward_normals<A: ArmModel + ?Sized>(arm: &A, cloud: &JointLimitCloud) -> Vec<[f64; 3]> {
    let mut normals = vec![[0.0; 3]; cloud.len()];
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    for face in cloud.faces() {
        let range = face.points.clone();
        let chunk = range.len().div_ceil(threads).max(1);
        let out = &mut normals[range.clone()];
        std::thread::scope(|scope| {
            for (c, slice) in out.chunks_mut(chunk).enumerate() {
                let start = range.start + c * chunk;
                scope.spawn(move || {
                    for (k, n) in slice.iter_mut().enumerate() {
                        *n = normal_of(arm, cloud, face, start + k);
                    }
                });
            }
        });
    }
    normals
}

fn normal_of<A: ArmModel + ?Sized>(
    arm: &A,
    cloud: &JointLimitCloud,
    face: &crate::sampling::Face,
    i: usize,
) -> [f64; 3] {
    let a = cloud.angles()[i];
    outward_normal_at(arm, face, &[a[0], a[1], a[2]])
}

/// Outward unit normal of `face`'s surface at configuration `q` on it (zero where the
/// surface degenerates to a line, on the A1 axis).
pub fn outward_normal_at<A: ArmModel + ?Sized>(
    arm: &A,
    face: &crate::sampling::Face,
    q: &crate::arm::Actuated,
) -> [f64; 3] {
    let q = *q;
    let grid = &face.grid;
    let tangent_normal = |q: &[f64; 3]| {
        let j = arm.jacobian(q);
        let along = |d: [f64; 3]| {
            Vector3::new(
                j[0][0] * d[0] + j[1][0] * d[1] + j[2][0] * d[2],
                j[0][1] * d[0] + j[1][1] * d[1] + j[2][1] * d[2],
                j[0][2] * d[0] + j[1][2] * d[1] + j[2][2] * d[2],
            )
        };
        along(grid.direction(0)).cross(&along(grid.direction(1)))
    };
    let mut n = tangent_normal(&q);
    if n.norm() < 1e-12 {
        // On the A1 axis the theta1 tangent vanishes: take the normal just beside it.
        for dv in [1e-4, -1e-4] {
            let mut q2 = q;
            q2[grid.free[1]] += dv;
            n = tangent_normal(&q2);
            if n.norm() >= 1e-12 {
                break;
            }
        }
    }
    if n.norm() < 1e-12 {
        return [0.0; 3];
    }
    let n = n.normalize();
    let p = arm.forward(&q);
    let surface = face.surface();
    let eps = 1e-5;
    let slack =
        |ik: Option<IkSolution>| ik.map_or(0.0, |ik| surface_slack(arm, &ik, surface, q[0]));
    let outside = slack(arm.inverse_near(&(p + n * eps), &q).ok());
    let inside = slack(arm.inverse_near(&(p - n * eps), &q).ok());
    let n = if outside <= inside { n } else { -n };
    [n.x, n.y, n.z]
}

/// How far inside `surface`'s limit an IK answer is (negative beyond it); for the
/// workspace, minus the distance beyond reach. A base joint's limit reads the answer's
/// base angle on the turn of `theta1` (the sample's): where the base range is a whole
/// turn, the two limits meet, and the IK reads a point just beyond one as just inside
/// the other.
fn surface_slack<A: ArmModel + ?Sized>(
    arm: &A,
    ik: &IkSolution,
    surface: Surface,
    theta1: f64,
) -> f64 {
    if let Some(limit) = base_limit(arm, surface) {
        let mut q = ik.angles.actuated();
        q[0] = theta1 + super::base::wrap(q[0] - theta1);
        return arm.slack(&limit, &q);
    }
    if ik.violations.is_violated(surface) {
        return -ik.violations.amount(surface);
    }
    let q = ik.angles.actuated();
    arm.limits()
        .iter()
        .find(|l| l.surface == surface)
        .map_or(0.0, |l| arm.slack(l, &q))
}

/// Where an offset point that would land inside the feasible set is put instead: far
/// away, so that no query ever finds it.
pub const DROPPED: [f64; 3] = [1e9, 1e9, 1e9];

/// The limit of `surface` if it bounds the base joint alone: a limit on joint 0 whose value
/// is theta1 itself (A1min and A1max for the youBot). The inverse kinematics gives the base
/// angle of a position as an atan2, defined only up to a whole turn, so whether a point
/// is beyond such a limit depends on which turn it is read on (see [`base_angles`]).
pub fn base_limit<A: ArmModel + ?Sized>(arm: &A, surface: Surface) -> Option<Limit> {
    arm.limits().iter().copied().find(|l| {
        let a = arm.joint_affine(l.joint);
        l.surface == surface && a.coefficients == [1.0, 0.0, 0.0] && a.offset_rad == 0.0
    })
}

/// Every sample moved out along its normal by `distance_m`. Where the feasible set is
/// thinner than that (the 20 degree wedge behind the youBot, within ~9 mm of the A1 axis
/// for a 3 mm offset) a moved point can land inside the feasible set on the far side,
/// where it would be an obstacle in free space. Such points of the base joint's limits
/// are kept: they are beyond their limit when read on the turn of a proxy on their own
/// side of the wedge, and the renderer decides per proxy configuration
/// ([`base_angles`]); dropping them would leave a hole in the wedge's wall next to the
/// axis, through which a proxy could cross to the other side. Such points of the other
/// limits are dropped (`DROPPED`).
pub fn offset_positions<A: ArmModel + ?Sized>(
    arm: &A,
    cloud: &JointLimitCloud,
    normals: &[[f64; 3]],
    distance_m: f64,
) -> Vec<[f64; 3]> {
    let base: [bool; Surface::MAX] = std::array::from_fn(|k| {
        Surface::from_code(k as u8).is_some_and(|s| base_limit(arm, s).is_some())
    });
    cloud
        .positions()
        .iter()
        .zip(normals)
        .zip(cloud.surfaces())
        .map(|((p, n), surface)| {
            let y = [
                p[0] + distance_m * n[0],
                p[1] + distance_m * n[1],
                p[2] + distance_m * n[2],
            ];
            if base[surface.code() as usize] {
                return y;
            }
            let inside = arm
                .inverse(&nalgebra::Point3::new(y[0], y[1], y[2]))
                .is_ok_and(|ik| ik.is_reachable());
            if inside {
                DROPPED
            } else {
                y
            }
        })
        .collect()
}

/// For every offset point of a base-joint limit ([`base_limit`]), the base angle (theta1)
/// of its inverse kinematics, radians, in (-pi, pi]; NaN for the other points, whose being
/// beyond their limit does not depend on the turn.
///
/// A proxy whose base angle is t reads the point on its own turn, t + wrap(angle - t);
/// the point is an obstacle for it when that reading is beyond the point's limit. On the
/// youBot's wedge: an A1max point is a wall for a proxy on the A1max side, and free space
/// (a point of the far side's feasible set) for a proxy that has come round the front to
/// the A1min side, and the other way round.
pub fn base_angles<A: ArmModel + ?Sized>(
    arm: &A,
    cloud: &JointLimitCloud,
    offset: &[[f64; 3]],
) -> Vec<f64> {
    let base: [bool; Surface::MAX] = std::array::from_fn(|k| {
        Surface::from_code(k as u8).is_some_and(|s| base_limit(arm, s).is_some())
    });
    offset
        .iter()
        .zip(cloud.surfaces())
        .map(|(y, surface)| {
            if !base[surface.code() as usize] {
                return f64::NAN;
            }
            arm.inverse(&nalgebra::Point3::new(y[0], y[1], y[2]))
                .map_or(f64::NAN, |ik| ik.angles.theta_rad[0])
        })
        .collect()
}
