//! A serial kinematic chain read from a URDF: the joints from a root link to a tip link,
//! each a fixed transform (the joint's `<origin>`) followed by a motion about its `<axis>`.
//!
//! This is the chain any arm is built from: forward kinematics composes nalgebra
//! isometries, `T = prod_i origin_i * rotation(axis_i, q_i)`, with `q` the moving joints in
//! chain order. Revolute and continuous joints move (a continuous joint has no limits);
//! fixed joints only place the next link. Prismatic, floating and planar joints are
//! refused on the chain (by name, with what to do). Parsing is urdf-rs's; every number is
//! checked here (NaN, infinities, lower > upper, a zero axis), and every error names the
//! file, the element and what to do.

use std::collections::HashMap;
use std::path::Path;

use nalgebra::{Isometry3, Point3, Translation3, Unit, UnitQuaternion, Vector3};

use crate::{Error, Result};

/// How a joint of the chain moves.
#[derive(Copy, Clone, Debug, PartialEq)]
pub enum JointMotion {
    /// Places the next link only.
    Fixed,
    /// Turns about the axis within `[lower_rad, upper_rad]` (a range may exceed 360 degrees).
    Revolute {
        /// Lower limit, radians (URDF `<limit lower>`).
        lower_rad: f64,
        /// Upper limit, radians (URDF `<limit upper>`).
        upper_rad: f64,
    },
    /// Turns about the axis without limits.
    Continuous,
}

/// One joint of the chain.
#[derive(Clone, Debug, PartialEq)]
pub struct ChainJoint {
    /// The URDF joint name.
    pub name: String,
    /// The child link it moves.
    pub child_link: String,
    /// Parent link frame to joint frame (`<origin xyz rpy>`).
    pub origin: Isometry3<f64>,
    /// Unit axis in the joint frame (`<axis xyz>`).
    pub axis: Unit<Vector3<f64>>,
    /// How it moves.
    pub motion: JointMotion,
    /// `<limit velocity>`, radians per second; `None` where the URDF gives none (or 0).
    pub max_velocity_rad_s: Option<f64>,
}

impl ChainJoint {
    /// Whether the joint moves (revolute or continuous).
    pub fn moves(&self) -> bool {
        self.motion != JointMotion::Fixed
    }

    /// Parent link frame to child link frame at joint value `q` (ignored when fixed).
    pub fn transform(&self, q: f64) -> Isometry3<f64> {
        match self.motion {
            JointMotion::Fixed => self.origin,
            _ => self.origin * UnitQuaternion::from_axis_angle(&self.axis, q),
        }
    }
}

/// The joints from `root` to `tip`, in order.
#[derive(Clone, Debug, PartialEq)]
pub struct Chain {
    /// The URDF's robot name.
    pub robot: String,
    /// The link positions are given in.
    pub root_link: String,
    /// The last link.
    pub tip_link: String,
    /// Root to tip.
    pub joints: Vec<ChainJoint>,
}

fn urdf_error(source: &str, element: impl Into<String>, problem: impl Into<String>) -> Error {
    Error::Urdf {
        file: source.to_string(),
        element: element.into(),
        problem: problem.into(),
    }
}

fn finite3(v: &[f64; 3]) -> bool {
    v.iter().all(|x| x.is_finite())
}

impl Chain {
    /// Read the chain from `root_link` to `tip_link` of a URDF file.
    pub fn from_urdf_file(path: &Path, root_link: &str, tip_link: &str) -> Result<Chain> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        Chain::from_urdf_str(&text, &path.display().to_string(), root_link, tip_link)
    }

    /// Read the chain from `root_link` to `tip_link` of URDF text; `source` names it in
    /// errors (a file name).
    pub fn from_urdf_str(
        text: &str,
        source: &str,
        root_link: &str,
        tip_link: &str,
    ) -> Result<Chain> {
        let robot = urdf_rs::read_from_string(text).map_err(|e| {
            urdf_error(
                source,
                "<robot>",
                format!("is not a URDF that can be read ({e}); check the XML and the joint and link elements"),
            )
        })?;
        let links: std::collections::HashSet<&str> =
            robot.links.iter().map(|l| l.name.as_str()).collect();
        for (what, name) in [("root", root_link), ("tip", tip_link)] {
            if !links.contains(name) {
                let mut known: Vec<&str> = links.iter().copied().collect();
                known.sort_unstable();
                return Err(urdf_error(
                    source,
                    format!("<link name=\"{name}\">"),
                    format!(
                        "is not in the URDF: the arm file's `{what}` names no link of it; set `{what}` to one of {}",
                        known.join(", ")
                    ),
                ));
            }
        }
        // Each link has at most one parent joint, or the URDF is not a tree.
        let mut parent_of: HashMap<&str, &urdf_rs::Joint> = HashMap::new();
        for j in &robot.joints {
            if let Some(other) = parent_of.insert(j.child.link.as_str(), j) {
                return Err(urdf_error(
                    source,
                    format!("<joint name=\"{}\">", j.name),
                    format!(
                        "link `{}` is also the child of joint `{}`: a closed loop; limen needs a \
                         serial chain (remove one of the two joints)",
                        j.child.link, other.name
                    ),
                ));
            }
        }
        // Walk up from the tip to the root.
        let mut path = Vec::new();
        let mut link = tip_link;
        while link != root_link {
            let Some(j) = parent_of.get(link) else {
                return Err(urdf_error(
                    source,
                    format!("<link name=\"{tip_link}\">"),
                    format!(
                        "the tip link is not below the root link `{root_link}` (walking up from \
                         it ends at `{link}`); choose a tip on the chain from the root"
                    ),
                ));
            };
            path.push(*j);
            link = j.parent.link.as_str();
            if path.len() > robot.joints.len() {
                return Err(urdf_error(
                    source,
                    format!("<joint name=\"{}\">", j.name),
                    "the joints form a cycle; limen needs a serial chain",
                ));
            }
        }
        path.reverse();
        let mut joints = Vec::with_capacity(path.len());
        for j in path {
            joints.push(Self::joint(source, j)?);
        }
        Ok(Chain {
            robot: robot.name.clone(),
            root_link: root_link.to_string(),
            tip_link: tip_link.to_string(),
            joints,
        })
    }

    fn joint(source: &str, j: &urdf_rs::Joint) -> Result<ChainJoint> {
        let element = format!("<joint name=\"{}\">", j.name);
        let (xyz, rpy) = (&*j.origin.xyz, &*j.origin.rpy);
        if !finite3(xyz) || !finite3(rpy) {
            return Err(urdf_error(
                source,
                &element,
                format!("has a non-finite <origin xyz=\"{xyz:?}\" rpy=\"{rpy:?}\">; give finite metres and radians"),
            ));
        }
        let origin = Isometry3::from_parts(
            Translation3::new(xyz[0], xyz[1], xyz[2]),
            UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]),
        );
        let motion = match &j.joint_type {
            urdf_rs::JointType::Fixed => JointMotion::Fixed,
            urdf_rs::JointType::Continuous => JointMotion::Continuous,
            urdf_rs::JointType::Revolute => {
                let (lower_rad, upper_rad) = (j.limit.lower, j.limit.upper);
                if !(lower_rad.is_finite() && upper_rad.is_finite()) {
                    return Err(urdf_error(
                        source,
                        &element,
                        format!("has a non-finite <limit lower=\"{lower_rad}\" upper=\"{upper_rad}\">; give finite radians, or make the joint continuous"),
                    ));
                }
                if lower_rad > upper_rad {
                    return Err(urdf_error(
                        source,
                        &element,
                        format!("has <limit lower=\"{lower_rad}\"> above upper=\"{upper_rad}\"; swap them"),
                    ));
                }
                JointMotion::Revolute {
                    lower_rad,
                    upper_rad,
                }
            }
            other => {
                return Err(urdf_error(
                    source,
                    &element,
                    format!(
                        "is a {other:?} joint; limen's chains have revolute, continuous and fixed \
                         joints only (fix it in the URDF, or end the chain before it)"
                    ),
                ))
            }
        };
        let axis = Vector3::from(*j.axis.xyz);
        let axis = if motion == JointMotion::Fixed {
            Unit::new_normalize(Vector3::x())
        } else {
            match Unit::try_new(axis, 1e-9) {
                Some(a) if finite3(&j.axis.xyz) => a,
                _ => {
                    return Err(urdf_error(
                        source,
                        &element,
                        format!(
                        "has <axis xyz=\"{:?}\">, not a direction; give a non-zero finite vector",
                        *j.axis.xyz
                    ),
                    ))
                }
            }
        };
        let velocity = j.limit.velocity;
        Ok(ChainJoint {
            name: j.name.clone(),
            child_link: j.child.link.clone(),
            origin,
            axis,
            motion,
            max_velocity_rad_s: (velocity.is_finite() && velocity > 0.0).then_some(velocity),
        })
    }

    /// The moving joints, in chain order.
    pub fn moving(&self) -> impl Iterator<Item = &ChainJoint> {
        self.joints.iter().filter(|j| j.moves())
    }

    /// Number of moving joints.
    pub fn dof(&self) -> usize {
        self.moving().count()
    }

    /// Root frame to each link frame in turn at `q` (one value per moving joint in chain
    /// order; missing values count as 0, extra ones are ignored): `visit` gets every
    /// child link's frame, root to tip; returns the tip's. No allocation.
    fn walk(&self, q: &[f64], mut visit: impl FnMut(&Isometry3<f64>)) -> Isometry3<f64> {
        let mut t = Isometry3::identity();
        let mut values = q.iter();
        for j in &self.joints {
            let value = if j.moves() {
                values.next().copied().unwrap_or(0.0)
            } else {
                0.0
            };
            t *= j.transform(value);
            visit(&t);
        }
        t
    }

    /// Every moving joint's unit axis in the root frame at `q` (one value per moving joint
    /// in chain order, as for [`tip_in_root`](Self::tip_in_root)), in chain order: the
    /// direction a coupling or a hold is reasoned about in.
    pub fn axes_in_root(&self, q: &[f64]) -> Vec<Vector3<f64>> {
        let mut frames = Vec::with_capacity(self.joints.len());
        self.walk(q, |t| frames.push(*t));
        // A joint turns its child link about its own axis, which the turn leaves fixed:
        // the axis in the child's frame is the joint's.
        self.joints
            .iter()
            .zip(frames)
            .filter(|(j, _)| j.moves())
            .map(|(j, t)| t.rotation * j.axis.into_inner())
            .collect()
    }

    /// Root frame to tip frame at `q`, one value per moving joint in chain order (missing
    /// values count as 0, extra ones are ignored).
    pub fn tip_in_root(&self, q: &[f64]) -> Isometry3<f64> {
        self.walk(q, |_| {})
    }

    /// The origin of every link frame at `q` (the root's first) and `point_in_tip` last,
    /// root frame, metres.
    pub fn link_points(&self, q: &[f64], point_in_tip: &Point3<f64>) -> Vec<Point3<f64>> {
        let mut out = vec![Point3::origin()];
        let tip = self.walk(q, |t| out.push(t * Point3::origin()));
        out.push(tip * point_in_tip);
        out
    }

    /// The point `point_in_tip` (tip link frame, metres) in the root frame at `q`.
    pub fn point_in_root(&self, q: &[f64], point_in_tip: &Point3<f64>) -> Point3<f64> {
        self.tip_in_root(q) * point_in_tip
    }
}
