//! The independent URDF kinematics the tests judge limen by: the `k` crate (its own URDF
//! reading, its own nalgebra).

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};

/// `k`'s transform of `link` in its world (the URDF's root): the world transform of the
/// joint whose child is `link`, or the identity for the root.
pub fn k_link(k_chain: &k::Chain<f64>, robot: &urdf_rs::Robot, link: &str) -> Isometry3<f64> {
    let Some(joint) = robot.joints.iter().find(|j| j.child.link == link) else {
        return Isometry3::identity();
    };
    let t = k_chain
        .find(&joint.name)
        .unwrap()
        .world_transform()
        .unwrap();
    let v = t.translation.vector;
    let r = t.rotation.quaternion().coords;
    Isometry3::from_parts(
        Translation3::new(v[0], v[1], v[2]),
        UnitQuaternion::from_quaternion(Quaternion::new(r[3], r[0], r[1], r[2])),
    )
}

/// `k`'s pose of `tip` in `root` with the named joints at the given values (others at 0).
pub fn k_pose(
    k_chain: &k::Chain<f64>,
    robot: &urdf_rs::Robot,
    joints: &[(&str, f64)],
    root: &str,
    tip: &str,
) -> Isometry3<f64> {
    for (name, value) in joints {
        k_chain
            .find(name)
            .unwrap_or_else(|| panic!("k has no joint {name}"))
            .set_joint_position_unchecked(*value);
    }
    k_chain.update_transforms();
    k_link(k_chain, robot, root).inverse() * k_link(k_chain, robot, tip)
}
