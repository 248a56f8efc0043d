//! Any serial arm from its URDF: three joints position a point on the chain, every other
//! joint is held or follows the three (an affine coupling), and the pipeline sees an
//! [`ArmModel`] whose joint space is the three positioning joints' URDF values.
//!
//! Kinematics. Forward kinematics is the chain's (nalgebra isometries). Where the chain
//! has the usual structure (the first positioning joint a yaw, the other two pitch axes
//! parallel to each other and perpendicular to it, nothing between them that moves), it is
//! detected within [`AXIS_TOLERANCE_RAD`] and the inverse kinematics is closed-form
//! ([`YawPitchPitch`]); when the axes are parallel only to within the tolerance (CAD
//! exports), the closed form starts a Newton polish on the true chain, so the answer stays
//! exact. Other chains get damped Newton on the chain, from the arm's home configuration.
//! Both are total: finite in, finite out.
//!
//! The boundary: a face for each limit of each positioning or coupled joint, and, for the
//! closed form, the singular surface where the elbow is straight (`workspace`), which is
//! also the elbow branch the arm file states.

use nalgebra::{Matrix3, Point3, Vector3};

use super::chain::{Chain, ChainJoint, JointMotion};
use super::joints::{Actuated, Interval, JointBox};
use super::limit::{Limit, Violations};
use super::model::{Affine, ArmModel, IkSolution, JointColumn, RateLimit};
use super::surface::{Side, Surface, SurfaceEntry, SurfaceKind, SurfaceTable};
use super::yaw_pitch::{wrap_angle, YawPitchPitch};
use crate::{Error, Result};

/// Axes count as parallel (or perpendicular) within this angle, radians: CAD exports are
/// parallel to about 1e-5.
pub const AXIS_TOLERANCE_RAD: f64 = 1e-4;

/// The closed form is used as it is where it agrees with the chain to this, metres (a
/// nanometre: CAD exports of parallel axes are off by picometres); beyond, its answer is
/// polished by Newton steps on the chain.
pub const EXACT_M: f64 = 1e-9;

/// Most moving joints on a chain (a 7-joint arm and a spare).
pub const MAX_CHAIN_JOINTS: usize = 8;

/// A moving joint's range: the URDF's `<limit>`, narrowed by the arm file's `min_deg` and
/// `max_deg` (widening is an error); `None` for a joint without limits.
pub(crate) fn joint_range(
    joint: &ChainJoint,
    name: &str,
    s: Option<&JointSettings>,
) -> Result<Option<(f64, f64)>> {
    let (lo, hi) = match joint.motion {
        JointMotion::Revolute {
            lower_rad,
            upper_rad,
        } => (lower_rad, upper_rad),
        _ => (f64::NEG_INFINITY, f64::INFINITY),
    };
    let lo2 = s.and_then(|s| s.min_rad).unwrap_or(lo);
    let hi2 = s.and_then(|s| s.max_rad).unwrap_or(hi);
    for (key, v, urdf) in [("min_deg", lo2, lo), ("max_deg", hi2, hi)] {
        if v.is_nan() {
            return Err(Error::arm(
                format!("joints.{name}.{key}"),
                "must be a number",
            ));
        }
        let wider = if key == "min_deg" {
            v < urdf - 1e-9
        } else {
            v > urdf + 1e-9
        };
        if wider {
            return Err(Error::arm(
                format!("joints.{name}.{key}"),
                format!(
                    "{} degrees is outside the URDF's limit of {} degrees; the arm file may only narrow a range",
                    v.to_degrees(),
                    urdf.to_degrees()
                ),
            ));
        }
    }
    if lo2 >= hi2 {
        return Err(Error::arm(
            format!("joints.{name}.max_deg"),
            format!(
                "the range is empty ({} >= {} degrees)",
                lo2.to_degrees(),
                hi2.to_degrees()
            ),
        ));
    }
    Ok((lo2.is_finite() || hi2.is_finite()).then_some((lo2, hi2)))
}

/// A moving joint's velocity and acceleration limits: the arm file's, else the URDF's
/// `<limit velocity>` (90 degrees per second without one) and 4 x the velocity.
pub(crate) fn joint_rate(
    joint: &ChainJoint,
    name: &str,
    s: Option<&JointSettings>,
) -> Result<RateLimit> {
    let v = s
        .and_then(|s| s.max_velocity_rad_s)
        .or(joint.max_velocity_rad_s)
        .unwrap_or(std::f64::consts::FRAC_PI_2);
    let a = s.and_then(|s| s.max_acceleration_rad_s2).unwrap_or(4.0 * v);
    for (key, value) in [("max_velocity_deg_s", v), ("max_acceleration_deg_s2", a)] {
        if !(value.is_finite() && value > 0.0) {
            return Err(Error::arm(
                format!("joints.{name}.{key}"),
                "must be a positive number of degrees per second (squared)",
            ));
        }
    }
    Ok(RateLimit {
        max_velocity_rad_s: v,
        max_acceleration_rad_s2: a,
    })
}

/// A held joint's value: finite and within the URDF's limits.
pub(crate) fn check_hold(joint: &ChainJoint, name: &str, hold: f64) -> Result<()> {
    if !hold.is_finite() {
        return Err(Error::arm(
            format!("joints.{name}.hold_deg"),
            "must be finite",
        ));
    }
    if let JointMotion::Revolute {
        lower_rad,
        upper_rad,
    } = joint.motion
    {
        if !(lower_rad..=upper_rad).contains(&hold) {
            return Err(Error::arm(
                format!("joints.{name}.hold_deg"),
                format!(
                    "{} degrees is outside the URDF's limits ({} to {} degrees)",
                    hold.to_degrees(),
                    lower_rad.to_degrees(),
                    upper_rad.to_degrees()
                ),
            ));
        }
    }
    Ok(())
}

/// Most limited joints (three positioning, the rest coupled): the width of
/// [`JointAngles`](super::JointAngles).
pub const MAX_LIMITED_JOINTS: usize = 4;

/// How one held joint follows the positioning joints: `value = offset + sum(c_i q_i)`.
#[derive(Clone, Debug, PartialEq)]
pub struct Coupling {
    /// The coupled joint (URDF name).
    pub joint: String,
    /// Constant part, radians.
    pub offset_rad: f64,
    /// `(positioning joint, coefficient)` terms.
    pub terms: Vec<(String, f64)>,
}

/// How the paper (or a lab) names and measures a joint: `theta = sign * (q - zero)`, with
/// `label` the short name of its surfaces (`A1` gives `A1min`, `A1max` in theta's sense).
#[derive(Clone, Debug, PartialEq)]
pub struct PaperJoint {
    /// Short name.
    pub label: String,
    /// +1 or -1.
    pub sign: f64,
    /// URDF value at which theta is zero, radians.
    pub zero_rad: f64,
}

/// Per-joint settings of the arm file.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct JointSettings {
    /// The joint (URDF name).
    pub joint: String,
    /// Narrower lower limit, radians.
    pub min_rad: Option<f64>,
    /// Narrower upper limit, radians.
    pub max_rad: Option<f64>,
    /// Held at this value (joints that neither position nor follow), radians.
    pub hold_rad: Option<f64>,
    /// Largest speed, radians per second (default: the URDF's `velocity`).
    pub max_velocity_rad_s: Option<f64>,
    /// Largest acceleration, radians per second squared (default: 4 x the velocity).
    pub max_acceleration_rad_s2: Option<f64>,
    /// Robot controller convention: `driver = sign * q + offset` (default 1, 0).
    pub driver_sign: f64,
    /// See `driver_sign`, radians.
    pub driver_offset_rad: f64,
    /// The paper's name and convention, if any.
    pub paper: Option<PaperJoint>,
}

/// The IK branch, stated as a linear inequality on one positioning joint: for the usual
/// structure, the elbow on one side of straight (`joint >= bound` or `joint <= bound`,
/// `bound` the value at which the arm is stretched).
#[derive(Clone, Debug, PartialEq)]
pub struct Branch {
    /// The elbow joint (URDF name).
    pub joint: String,
    /// `Min`: the joint stays `>= bound_rad`; `Max`: `<=`.
    pub side: Side,
    /// Radians.
    pub bound_rad: f64,
}

/// Everything an arm file says about the arm, resolved to radians and metres.
#[derive(Clone, Debug, PartialEq)]
pub struct ArmSpec {
    /// Human-readable name.
    pub name: String,
    /// Where the URDF came from (for headers and errors).
    pub urdf_source: String,
    /// The commanded point, tip link frame, metres.
    pub point_in_tip_m: Point3<f64>,
    /// The three positioning joints, in chain order.
    pub positioning: [String; 3],
    /// Per-joint settings (any joint of the chain).
    pub joints: Vec<JointSettings>,
    /// Couplings.
    pub couplings: Vec<Coupling>,
    /// The IK branch (required for the closed form).
    pub branch: Option<Branch>,
    /// Where to start, URDF values of the positioning joints (default: the middle of the
    /// ranges, projected onto the limits).
    pub home_rad: Option<[f64; 3]>,
}

#[allow(clippy::large_enum_variant)] // one per arm, read every tick: no indirection
#[derive(Clone)]
enum Kinematics {
    /// The usual structure, in the model frame `root = origin + rotation * model`, with
    /// `theta = sign * q + zero`.
    Closed {
        core: YawPitchPitch,
        origin: Vector3<f64>,
        rotation: Matrix3<f64>,
        sign: [f64; 3],
        zero: [f64; 3],
        /// Closed-form FK equals the chain's to 1e-12 m: no polish needed.
        exact: bool,
    },
    /// Damped Newton on the chain.
    Numeric,
}

/// The closed form's parts, when it is used as it is (it agrees with the chain).
struct Exact<'a> {
    core: &'a YawPitchPitch,
    origin: &'a Vector3<f64>,
    rotation: &'a Matrix3<f64>,
    sign: &'a [f64; 3],
    zero: &'a [f64; 3],
}

impl Exact<'_> {
    /// Model angles of URDF values `q`.
    fn theta(&self, q: &Actuated) -> Actuated {
        [0, 1, 2].map(|k| self.sign[k] * q[k] + self.zero[k])
    }

    /// A root-frame position in the model frame.
    fn local(&self, p: &Point3<f64>) -> Point3<f64> {
        Point3::from(self.rotation.transpose() * (p.coords - self.origin))
    }

    /// The point at URDF values `q`, root frame.
    fn forward(&self, q: &Actuated) -> Point3<f64> {
        Point3::from(self.origin + self.rotation * self.core.forward(&self.theta(q)).coords)
    }

    /// d(point)/d(q_k), root frame, at URDF values `q`.
    fn jacobian(&self, q: &Actuated) -> Matrix3<f64> {
        let j = Matrix3::from(self.core.jacobian(&self.theta(q)));
        self.rotation * j * Matrix3::from_diagonal(&Vector3::from(*self.sign))
    }
}

/// The closed form's parts of `kin`, whether or not it is exact.
fn closed_parts(kin: &Kinematics) -> Option<Exact<'_>> {
    match kin {
        Kinematics::Closed {
            core,
            origin,
            rotation,
            sign,
            zero,
            ..
        } => Some(Exact {
            core,
            origin,
            rotation,
            sign,
            zero,
        }),
        Kinematics::Numeric => None,
    }
}

/// An arm loaded from a URDF and an arm file.
#[derive(Clone)]
pub struct UrdfArm {
    name: String,
    chain: Chain,
    point: Point3<f64>,
    /// Each moving joint's value as an affine function of the positioning joints.
    moving: Vec<Affine>,
    moving_names: Vec<String>,
    /// Limited joints: moving-joint indices (positioning first, then coupled).
    limited: Vec<usize>,
    rates: Vec<RateLimit>,
    limits: Vec<Limit>,
    surfaces: SurfaceTable,
    columns: Vec<JointColumn>,
    command: Vec<JointColumn>,
    kinematics: Kinematics,
    /// Positioning joints whose paper convention runs against the URDF's.
    reversed: [bool; 3],
    /// The surface a position beyond reach violates (`workspace`), and each limit's
    /// joint value as an affine map (read many times a tick).
    workspace: Surface,
    limited_affines: Vec<Affine>,
    /// The elbow's branch side and bound, which the numerical IK keeps to: the stretched
    /// arm for the closed form, the arm file's statement otherwise.
    elbow_branch: Option<(Side, f64)>,
    /// The first positioning joint's axis in the root frame: a point on it and its
    /// direction (joints before it are held, so it is fixed).
    first_axis: (Vector3<f64>, Vector3<f64>),
    /// Middle of each positioning joint's range: where the IK picks its turn.
    middle: [f64; 3],
    /// Each positioning joint's URDF range (unbounded for continuous joints).
    ranges: JointBox,
    home: Actuated,
    provenance: Vec<String>,
    /// Largest distance of the point from each positioning joint's axis (numeric speed
    /// bound), metres.
    levers: [f64; 3],
}

impl std::fmt::Debug for UrdfArm {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("UrdfArm")
            .field("name", &self.name)
            .field("root", &self.chain.root_link)
            .field("tip", &self.chain.tip_link)
            .field("closed_form", &self.is_closed_form())
            .finish()
    }
}

impl UrdfArm {
    /// Build the arm from its chain and the arm file's settings. Errors name the field.
    pub fn new(chain: Chain, spec: &ArmSpec) -> Result<UrdfArm> {
        let moving: Vec<usize> = (0..chain.joints.len())
            .filter(|&k| chain.joints[k].moves())
            .collect();
        if moving.len() > MAX_CHAIN_JOINTS {
            return Err(Error::arm(
                "tip",
                format!(
                    "the chain has {} moving joints; limen takes at most {MAX_CHAIN_JOINTS}",
                    moving.len()
                ),
            ));
        }
        let moving_names: Vec<String> = moving
            .iter()
            .map(|&k| chain.joints[k].name.clone())
            .collect();
        let index_of = |name: &str, field: &str| -> Result<usize> {
            moving_names.iter().position(|n| n == name).ok_or_else(|| {
                let fixed = chain.joints.iter().any(|j| j.name == name);
                Error::arm(
                    field,
                    if fixed {
                        format!("`{name}` is a fixed joint; name a revolute or continuous one")
                    } else {
                        format!(
                            "`{name}` is not a moving joint of the chain {} -> {}; its joints are {}",
                            chain.root_link,
                            chain.tip_link,
                            moving_names.join(", ")
                        )
                    },
                )
            })
        };
        let mut positioning = [0usize; 3];
        for (k, name) in spec.positioning.iter().enumerate() {
            positioning[k] = index_of(name, "positioning")?;
        }
        if positioning[0] >= positioning[1] || positioning[1] >= positioning[2] {
            return Err(Error::arm(
                "positioning",
                "name three different joints, in chain order (root to tip)",
            ));
        }
        for s in &spec.joints {
            index_of(&s.joint, &format!("joints.{}", s.joint))?;
        }
        let settings = |m: usize| spec.joints.iter().find(|s| s.joint == moving_names[m]);
        // Every moving joint as an affine function of the positioning joints.
        let mut affines = vec![
            Affine {
                coefficients: [0.0; 3],
                offset_rad: 0.0
            };
            moving.len()
        ];
        for (k, &m) in positioning.iter().enumerate() {
            affines[m].coefficients[k] = 1.0;
        }
        let mut coupled = Vec::new();
        for c in &spec.couplings {
            let field = format!("couplings.{}", c.joint);
            let m = index_of(&c.joint, &field)?;
            if positioning.contains(&m) || coupled.contains(&m) {
                return Err(Error::arm(
                    field,
                    "a positioning joint, or coupled twice; couple each held joint once",
                ));
            }
            let mut a = Affine {
                coefficients: [0.0; 3],
                offset_rad: c.offset_rad,
            };
            for (name, coefficient) in &c.terms {
                let p = spec.positioning.iter().position(|n| n == name).ok_or_else(|| {
                    Error::arm(
                        field.clone(),
                        format!("`{name}` is not a positioning joint; a coupled joint follows the positioning joints only"),
                    )
                })?;
                if !coefficient.is_finite() {
                    return Err(Error::arm(field.clone(), "coefficients must be finite"));
                }
                a.coefficients[p] += coefficient;
            }
            if !a.offset_rad.is_finite() {
                return Err(Error::arm(field, "offset_deg must be finite"));
            }
            affines[m] = a;
            coupled.push(m);
        }
        for (m, name) in moving_names.iter().enumerate() {
            if positioning.contains(&m) || coupled.contains(&m) {
                if settings(m).and_then(|s| s.hold_rad).is_some() {
                    return Err(Error::arm(
                        format!("joints.{name}.hold_deg"),
                        "a positioning or coupled joint cannot also be held; remove hold_deg",
                    ));
                }
                continue;
            }
            let hold = settings(m).and_then(|s| s.hold_rad).ok_or_else(|| {
                Error::arm(
                    format!("joints.{name}"),
                    format!("`{name}` neither positions the point nor is coupled: say where it is held (hold_deg = ...)"),
                )
            })?;
            check_hold(&chain.joints[moving[m]], name, hold)?;
            affines[m].offset_rad = hold;
        }
        // Ranges: the URDF's, narrowed by the arm file.
        let range_of =
            |m: usize| joint_range(&chain.joints[moving[m]], &moving_names[m], settings(m));
        let limited: Vec<usize> = positioning
            .iter()
            .copied()
            .chain(coupled.iter().copied())
            .collect();
        if limited.len() > MAX_LIMITED_JOINTS {
            return Err(Error::arm(
                "couplings",
                format!(
                    "limen takes at most {} coupled joint(s) for now",
                    MAX_LIMITED_JOINTS - 3
                ),
            ));
        }
        let mut ranges = [Interval::EVERYTHING; 3];
        let mut limits = Vec::new();
        let mut entries = Vec::new();
        for (j, &m) in limited.iter().enumerate() {
            let name = &moving_names[m];
            let Some((lo, hi)) = range_of(m)? else {
                continue;
            };
            if j < 3 {
                ranges[j] = Interval::new(lo, hi);
            }
            let paper = settings(m).and_then(|s| s.paper.clone());
            // The lower end of the paper's angle first, so that the youBot keeps its codes.
            let sides = match &paper {
                Some(p) if p.sign < 0.0 => [Side::Max, Side::Min],
                _ => [Side::Min, Side::Max],
            };
            for side in sides {
                let bound_rad = if side == Side::Min { lo } else { hi };
                if !bound_rad.is_finite() {
                    continue;
                }
                let label = match &paper {
                    Some(p) => {
                        let paper_side = if p.sign < 0.0 { side.opposite() } else { side };
                        format!("{}{}", p.label, paper_side.name())
                    }
                    None => format!("{name}:{}", side.name()),
                };
                let surface = Surface::from_code(entries.len() as u8)
                    .ok_or_else(|| Error::arm("joints", "more than 16 limit surfaces"))?;
                entries.push(SurfaceEntry {
                    name: format!("{name}:{}", side.name()),
                    label,
                    kind: SurfaceKind::Joint {
                        joint: name.clone(),
                        side,
                    },
                });
                limits.push(Limit {
                    surface,
                    joint: j,
                    side,
                    bound_rad,
                });
            }
        }
        let rates = limited
            .iter()
            .map(|&m| joint_rate(&chain.joints[moving[m]], &moving_names[m], settings(m)))
            .collect::<Result<Vec<_>>>()?;
        let point = spec.point_in_tip_m;
        if !(point.x.is_finite() && point.y.is_finite() && point.z.is_finite()) {
            return Err(Error::arm(
                "point_m",
                "must be three finite numbers (metres)",
            ));
        }
        let middle = ranges.map(|r| {
            if r.lo.is_finite() && r.hi.is_finite() {
                0.5 * (r.lo + r.hi)
            } else {
                0.0
            }
        });
        let reversed = [0, 1, 2].map(|k| {
            settings(positioning[k])
                .and_then(|s| s.paper.as_ref())
                .is_some_and(|p| p.sign < 0.0)
        });
        let mut arm = UrdfArm {
            name: spec.name.clone(),
            point,
            moving: affines,
            moving_names,
            limited,
            rates,
            limits,
            surfaces: SurfaceTable::default(),
            columns: Vec::new(),
            command: Vec::new(),
            kinematics: Kinematics::Numeric,
            reversed,
            workspace: Surface::Workspace,
            limited_affines: Vec::new(),
            elbow_branch: spec
                .branch
                .as_ref()
                .filter(|b| !b.bound_rad.is_nan())
                .map(|b| (b.side, b.bound_rad)),
            first_axis: (Vector3::zeros(), Vector3::z()),
            middle,
            ranges,
            home: middle,
            provenance: vec![
                format!("urdf {}", spec.urdf_source),
                format!(
                    "chain {} -> {}, point ({}, {}, {}) m in {}",
                    chain.root_link, chain.tip_link, point.x, point.y, point.z, chain.tip_link
                ),
            ],
            chain,
            levers: [0.0; 3],
        };
        arm.levers = arm.lever_bounds(&positioning);
        arm.check_spans_three_dimensions(&spec.positioning)?;
        let (direction, on_axis) = arm.axes_at(&[0.0; 3]).0[positioning[0]];
        arm.first_axis = (on_axis, direction);
        arm.kinematics = arm.detect(&positioning, spec)?;
        // The workspace surface: for the closed form also a limit, the elbow straight on
        // the branch's side (the numerical IK has no plane to sample, but a position beyond
        // reach still violates it).
        arm.workspace = Surface::from_code(entries.len() as u8)
            .ok_or_else(|| Error::arm("joints", "more than 16 limit surfaces"))?;
        entries.push(SurfaceEntry {
            name: "workspace".into(),
            label: "workspace".into(),
            kind: SurfaceKind::Singular,
        });
        if let Kinematics::Closed { sign, zero, .. } = &arm.kinematics {
            let straight = arm.straight_elbow(sign[2], zero[2]);
            let side = if sign[2] > 0.0 { Side::Min } else { Side::Max };
            arm.limits.push(Limit {
                surface: arm.workspace,
                joint: 2,
                side,
                bound_rad: straight,
            });
            arm.elbow_branch = Some((side, straight));
        }
        arm.limited_affines = arm.limited.iter().map(|&m| arm.moving[m]).collect();
        arm.surfaces = SurfaceTable::new(entries).ok_or_else(|| {
            Error::arm(
                "joints",
                "two surfaces share a name; give the paper labels distinct names",
            )
        })?;
        arm.columns = arm.make_columns(spec);
        arm.command = arm.make_command(spec)?;
        arm.home = match spec.home_rad {
            Some(h) => {
                if !arm.within(&h) {
                    return Err(Error::arm("home_deg", arm.outside_at_home(&h)));
                }
                h
            }
            None => {
                // The middle of each range, the elbow in the middle of its branch side (not
                // on the stretched arm, which is singular).
                let mut start = arm.middle;
                if let (Some(l), Kinematics::Closed { .. }) = (arm.limits.last(), &arm.kinematics) {
                    let r = arm.ranges[2];
                    let far = match l.side {
                        Side::Min => r.hi,
                        Side::Max => r.lo,
                    };
                    if far.is_finite() {
                        start[2] = 0.5 * (l.bound_rad + far);
                    }
                }
                let home = super::projection::project_to_limits(&arm, &start);
                if !super::projection::within_limits(&arm, &home, 1e-9) {
                    return Err(Error::arm(
                        "couplings",
                        "no configuration satisfies every limit at once: check the couplings' \
                         offset_deg (a coupled joint must be within its range somewhere) and \
                         the narrowed ranges",
                    ));
                }
                home
            }
        };
        Ok(arm)
    }

    /// The same arm with the numerical inverse kinematics (damped Newton on the chain from
    /// the home configuration) in place of the closed form: to test one against the other
    /// and to measure what the closed form saves.
    pub fn with_numerical_ik(&self) -> UrdfArm {
        UrdfArm {
            kinematics: Kinematics::Numeric,
            ..self.clone()
        }
    }

    /// The closed form, when it is used as it is.
    fn exact(&self) -> Option<Exact<'_>> {
        match &self.kinematics {
            Kinematics::Closed { exact: true, .. } => closed_parts(&self.kinematics),
            _ => None,
        }
    }

    /// Whether the inverse kinematics is closed-form.
    pub fn is_closed_form(&self) -> bool {
        matches!(self.kinematics, Kinematics::Closed { .. })
    }

    /// The chain.
    pub fn chain(&self) -> &Chain {
        &self.chain
    }

    /// The commanded point, tip link frame, metres.
    pub fn point_in_tip(&self) -> Point3<f64> {
        self.point
    }

    /// Names of the chain's moving joints, in chain order.
    pub fn moving_joint_names(&self) -> &[String] {
        &self.moving_names
    }

    /// Every moving joint's value at `q`, in chain order (the first `dof` entries).
    pub fn chain_configuration(&self, q: &Actuated) -> [f64; MAX_CHAIN_JOINTS] {
        let mut out = [0.0; MAX_CHAIN_JOINTS];
        for (o, a) in out.iter_mut().zip(&self.moving) {
            *o = a.eval(q);
        }
        out
    }

    /// The position of every joint origin of the chain and of the point at `q`, root
    /// frame (for drawing the arm).
    pub fn link_points(&self, q: &Actuated) -> Vec<Point3<f64>> {
        let values = self.chain_configuration(q);
        self.chain
            .link_points(&values[..self.moving.len()], &self.point)
    }

    fn chain_point(&self, q: &Actuated) -> Point3<f64> {
        let values = self.chain_configuration(q);
        self.chain
            .point_in_root(&values[..self.moving.len()], &self.point)
    }

    fn within(&self, q: &Actuated) -> bool {
        super::projection::within_limits(self, q, 1e-9) && self.branch_margin_m(q) >= 0.0
    }

    /// What is wrong with `home` (outside a limit or the branch), naming the joint, its
    /// value there and its range, for the error that refuses it.
    fn outside_at_home(&self, home: &Actuated) -> String {
        let given = home.map(|v| format!("{:.3}", v.to_degrees())).join(", ");
        for l in &self.limits {
            if self.slack(l, home) < -1e-9 {
                let value = self.joint_affine(l.joint).eval(home);
                if l.surface == self.workspace {
                    return format!(
                        "[{given}] puts `{}` at {:.3} degrees, past the straight arm at {:.3} \
                         degrees (the branch, `branch.side`); bend the elbow the branch's way",
                        self.joint_name(l.joint),
                        value.to_degrees(),
                        l.bound_rad.to_degrees(),
                    );
                }
                let bound = |side: Side| {
                    self.limits
                        .iter()
                        .find(|m| m.joint == l.joint && m.side == side)
                        .map_or("unlimited".to_string(), |m| {
                            format!("{:.3}", m.bound_rad.to_degrees())
                        })
                };
                return format!(
                    "[{given}] puts `{}` at {:.3} degrees, outside its range {} to {} degrees \
                     (`{}`); choose a configuration within every joint's range",
                    self.joint_name(l.joint),
                    value.to_degrees(),
                    bound(Side::Min),
                    bound(Side::Max),
                    self.surfaces.name(l.surface),
                );
            }
        }
        format!(
            "[{given}] is off the IK's branch (the elbow bent the other way than `branch.side`, \
             or the arm leaning behind its base axis); choose a configuration on it"
        )
    }

    /// The elbow's limit at its folded end when it is at the fold or before it (the
    /// closed form only), with the shorter link's length: a target inside the folded
    /// arm's reach violates it by the distance short over that length, radians.
    fn folded_limit(&self) -> Option<(&Limit, f64)> {
        let Kinematics::Closed { core, .. } = &self.kinematics else {
            return None;
        };
        let straight = self.limits.iter().find(|l| l.surface == self.workspace)?;
        self.limits
            .iter()
            .find(|l| l.joint == 2 && l.surface != self.workspace && l.side != straight.side)
            .filter(|l| (l.bound_rad - straight.bound_rad).abs() <= std::f64::consts::PI + 1e-9)
            .map(|l| (l, core.link1_m.min(core.link2_m)))
    }

    /// The elbow value where the arm is stretched, nearest the middle of its range.
    fn straight_elbow(&self, sign: f64, zero: f64) -> f64 {
        let q = -zero / sign;
        self.middle[2] + wrap_angle(q - self.middle[2])
    }

    /// Refuse positioning joints that move the point in fewer than three dimensions
    /// everywhere (three parallel axes, say): the Jacobian is singular at every one of a
    /// grid of configurations over the ranges.
    fn check_spans_three_dimensions(&self, names: &[String; 3]) -> Result<()> {
        let b = self.ranges.map(|r| {
            if r.lo.is_finite() && r.hi.is_finite() {
                r
            } else {
                Interval::new(-std::f64::consts::PI, std::f64::consts::PI)
            }
        });
        let mut largest: f64 = 0.0;
        for i in 0..5 {
            for j in 0..5 {
                for k in 0..5 {
                    let f = |a: usize, n: usize| b[a].lo + b[a].width() * (n as f64 + 0.5) / 5.0;
                    let q = [f(0, i), f(1, j), f(2, k)];
                    let jac = nalgebra::Matrix3::from(self.chain_jacobian(&q));
                    largest = largest.max(jac.determinant().abs());
                }
            }
        }
        // Cubic metres per cubic radian: a 1 mm lever on every joint is 1e-9.
        if largest < 1e-12 {
            return Err(Error::arm(
                "positioning",
                format!(
                    "{}, {} and {} move the point in fewer than three dimensions (their \
                     Jacobian is singular everywhere): choose joints whose axes do not all \
                     share one direction, and a point off their axes",
                    names[0], names[1], names[2]
                ),
            ));
        }
        Ok(())
    }

    /// One pass down the chain at `q`: each moving joint's axis (direction) and a point on
    /// it, root frame, in chain order, and the commanded point.
    fn axes_at(&self, q: &Actuated) -> ([Axis; MAX_CHAIN_JOINTS], Vector3<f64>) {
        let values = self.chain_configuration(q);
        let mut axes = [(Vector3::zeros(), Vector3::zeros()); MAX_CHAIN_JOINTS];
        let mut t = nalgebra::Isometry3::identity();
        let mut m = 0;
        for j in &self.chain.joints {
            if j.moves() {
                let pre = t * j.origin;
                axes[m] = (pre.rotation * j.axis.into_inner(), pre.translation.vector);
                t = pre * nalgebra::UnitQuaternion::from_axis_angle(&j.axis, values[m]);
                m += 1;
            } else {
                t *= j.origin;
            }
        }
        (axes, (t * self.point).coords)
    }

    /// A bound on the distance of the point from each positioning joint's axis: the sum
    /// of the chain's translations after it, plus the point's offset.
    fn lever_bounds(&self, positioning: &[usize; 3]) -> [f64; 3] {
        let mut out = [0.0; 3];
        for (k, &m) in positioning.iter().enumerate() {
            let start = (0..self.chain.joints.len())
                .filter(|&i| self.chain.joints[i].moves())
                .nth(m)
                .unwrap_or(0);
            let rest: f64 = self.chain.joints[start + 1..]
                .iter()
                .map(|j| j.origin.translation.vector.norm())
                .sum();
            out[k] = rest + self.point.coords.norm();
        }
        out
    }

    /// Look for the yaw and two parallel pitch joints; check the closed form against the
    /// chain.
    fn detect(&self, positioning: &[usize; 3], spec: &ArmSpec) -> Result<Kinematics> {
        let Some(branch) = &spec.branch else {
            return Ok(Kinematics::Numeric);
        };
        if branch.joint != spec.positioning[2] {
            return Err(Error::arm(
                "branch.joint",
                format!(
                    "the branch is stated on the elbow, the third positioning joint `{}`",
                    spec.positioning[2]
                ),
            ));
        }
        // Axes and points on them at q = 0 (held joints at their values).
        let (axes, p0) = self.axes_at(&[0.0; 3]);
        // Nothing between the positioning joints moves with them (couplings there would
        // bend the planar chain).
        let coupled_between = (0..self.moving.len()).any(|m| {
            m > positioning[0]
                && m < positioning[2]
                && !positioning.contains(&m)
                && self.moving[m].coefficients != [0.0; 3]
        });
        if coupled_between {
            return Ok(Kinematics::Numeric);
        }
        let (wa, ca) = axes[positioning[0]];
        let (wb, cb) = axes[positioning[1]];
        let (wc, cc) = axes[positioning[2]];
        let wa = wa.normalize();
        if wa.dot(&wb).abs() > AXIS_TOLERANCE_RAD || wb.cross(&wc).norm() > AXIS_TOLERANCE_RAD {
            return Ok(Kinematics::Numeric);
        }
        // The model frame: x outward, y along the pitch axes, z = x cross y along the yaw
        // axis, with the pitch axes' sense chosen so that the branch is theta3 >= 0. Which
        // way is outward (and so which of the two configurations with the elbow on the
        // branch's side the IK takes: facing the point, or leaning back over the axis
        // towards it) is the side the arm faces at home (the file's, else mid-range); where
        // home does not tell, the side of the first pitch axis (the shoulder offset >= 0).
        let y0 = (wb - wa * wa.dot(&wb)).normalize();
        let x0 = y0.cross(&wa);
        let by_offset = if (cb - ca).dot(&x0) < 0.0 { -x0 } else { x0 };
        let elbow_up = branch.side == Side::Min; // q3 >= bound: theta3 grows with q3
        let y = if (wc.dot(&y0) > 0.0) == elbow_up {
            y0
        } else {
            -y0
        };
        let model = |x: Vector3<f64>| {
            let z = x.cross(&y);
            let sign = [
                wa.dot(&z).signum(),
                wb.dot(&y).signum(),
                wc.dot(&y).signum(),
            ];
            // The reference direction for theta1: the root's x projected off the yaw axis.
            let mut xl = Vector3::x() - z * z.x;
            if xl.norm() < 1e-6 {
                xl = Vector3::y() - z * z.y;
            }
            let xl = xl.normalize();
            let yl = z.cross(&xl);
            let rotation = Matrix3::from_columns(&[xl, yl, z]);
            let planar = |v: Vector3<f64>| (v.dot(&x), v.dot(&z));
            let (bx, bz) = planar(cb - ca);
            let (l1x, l1z) = planar(cc - cb);
            let (l2x, l2z) = planar(p0 - cc);
            let core = YawPitchPitch {
                axis_x_m: 0.0,
                axis_y_m: 0.0,
                shoulder_height_m: bz,
                shoulder_offset_m: bx,
                lateral_m: (p0 - ca).dot(&y),
                link1_m: l1x.hypot(l1z),
                link2_m: l2x.hypot(l2z),
            };
            let phi1 = l1x.atan2(l1z);
            let phi2 = l2x.atan2(l2z);
            let psi = x.dot(&yl).atan2(x.dot(&xl));
            // The elbow's zero within half a turn: atan2 of a -0.0 component is -pi, and a
            // zero a turn off would put the branch's theta3 in [-2 pi, -pi], where the
            // bounds of the kinematics (the sampler's increments) do not look.
            (core, rotation, sign, [psi, phi1, wrap_angle(phi2 - phi1)])
        };
        // How far in front of the yaw axis a model puts the arm at home: the file's, else
        // the middle of the ranges with the elbow in the middle of the branch's side.
        let in_front =
            |(core, _, sign, zero): &(YawPitchPitch, Matrix3<f64>, [f64; 3], [f64; 3])| {
                let home = spec.home_rad.unwrap_or_else(|| {
                    let mut q = self.middle;
                    let straight = self.straight_elbow(sign[2], zero[2]);
                    let r = self.ranges[2];
                    let far = if elbow_up { r.hi } else { r.lo };
                    if far.is_finite() {
                        q[2] = 0.5 * (straight + far);
                    }
                    q
                });
                core.branch_margin_m(&[0, 1, 2].map(|k| sign[k] * home[k] + zero[k]))
            };
        let (first, flipped) = (model(by_offset), model(-by_offset));
        let (core, rotation, sign, zero) = if in_front(&first) < 0.0 && in_front(&flipped) > 0.0 {
            flipped
        } else {
            first
        };
        if core.link1_m < 1e-9 || core.link2_m < 1e-9 {
            return Ok(Kinematics::Numeric);
        }
        let candidate = Exact {
            core: &core,
            origin: &ca,
            rotation: &rotation,
            sign: &sign,
            zero: &zero,
        };
        // Check the closed form against the chain over the box.
        let mut worst: f64 = 0.0;
        let b = self.ranges.map(|r| {
            if r.lo.is_finite() && r.hi.is_finite() {
                r
            } else {
                Interval::new(-std::f64::consts::PI, std::f64::consts::PI)
            }
        });
        for i in 0..7 {
            for j in 0..7 {
                for l in 0..7 {
                    let f = |k: usize, n: usize| b[k].lo + (b[k].width()) * (n as f64 + 0.3) / 7.0;
                    let q = [f(0, i), f(1, j), f(2, l)];
                    worst = worst.max((candidate.forward(&q) - self.chain_point(&q)).norm());
                }
            }
        }
        if worst > 1e-3 {
            return Ok(Kinematics::Numeric);
        }
        // The stated branch bound must be where the elbow is straight.
        let straight = self.straight_elbow(sign[2], zero[2]);
        // NaN: "find it for me" (`limen arm init`).
        if !branch.bound_rad.is_nan() && (straight - branch.bound_rad).abs() > 1e-6 {
            return Err(Error::arm(
                "branch.bound_deg",
                format!(
                    "the arm is stretched at {} = {:.6} degrees, not at {:.6}; write bound_deg = {:.6}",
                    branch.joint,
                    straight.to_degrees(),
                    branch.bound_rad.to_degrees(),
                    straight.to_degrees()
                ),
            ));
        }
        Ok(Kinematics::Closed {
            core,
            origin: ca,
            rotation,
            sign,
            zero,
            exact: worst <= EXACT_M,
        })
    }

    fn make_columns(&self, spec: &ArmSpec) -> Vec<JointColumn> {
        let mut out: Vec<JointColumn> = self
            .moving_names
            .iter()
            .zip(&self.moving)
            .map(|(n, a)| JointColumn {
                name: format!("q_{}", column_word(n)),
                value: *a,
            })
            .collect();
        let papers: Vec<(usize, PaperJoint)> = self
            .limited
            .iter()
            .filter_map(|&m| {
                spec.joints
                    .iter()
                    .find(|s| s.joint == self.moving_names[m])
                    .and_then(|s| s.paper.clone())
                    .map(|p| (m, p))
            })
            .collect();
        if papers.len() == self.limited.len() {
            for (k, (m, p)) in papers.iter().enumerate() {
                let a = self.moving[*m];
                out.push(JointColumn {
                    name: format!("theta{}", k + 1),
                    value: Affine {
                        coefficients: a.coefficients.map(|c| p.sign * c),
                        offset_rad: p.sign * (a.offset_rad - p.zero_rad),
                    },
                });
            }
        }
        out
    }

    fn make_command(&self, spec: &ArmSpec) -> Result<Vec<JointColumn>> {
        self.moving_names
            .iter()
            .zip(&self.moving)
            .map(|(n, a)| {
                let s = spec.joints.iter().find(|s| &s.joint == n);
                let (sign, offset) = s.map_or((1.0, 0.0), |s| (s.driver_sign, s.driver_offset_rad));
                if sign != 1.0 && sign != -1.0 {
                    return Err(Error::arm(
                        format!("joints.{n}.driver_sign"),
                        "must be 1 or -1",
                    ));
                }
                if !offset.is_finite() {
                    return Err(Error::arm(
                        format!("joints.{n}.driver_offset_deg"),
                        "must be finite",
                    ));
                }
                Ok(JointColumn {
                    name: n.clone(),
                    value: Affine {
                        coefficients: a.coefficients.map(|c| sign * c),
                        offset_rad: sign * a.offset_rad + offset,
                    },
                })
            })
            .collect()
    }

    /// theta (model angles) to q, each on the turn nearest the middle of its range.
    fn q_of_theta(&self, sign: &[f64; 3], zero: &[f64; 3], theta: &Actuated) -> Actuated {
        [0, 1, 2].map(|k| {
            let q = (theta[k] - zero[k]) * sign[k];
            self.middle[k] + wrap_angle(q - self.middle[k])
        })
    }

    /// The inverse kinematics behind [`ArmModel::inverse`] and [`ArmModel::inverse_near`]
    /// (`near`: the caller's start for the numerical IK).
    fn solve(&self, p: &Point3<f64>, near: Option<&Actuated>) -> Result<IkSolution> {
        super::model::finite_position(p)?;
        let exact = matches!(self.kinematics, Kinematics::Closed { exact: true, .. });
        // Metres short of the folded arm's reach (closer to the shoulder than |L1 - L2|).
        let mut folded_short_m = 0.0;
        let (q, shoulder_distance_m, reach_excess) = match closed_parts(&self.kinematics) {
            Some(e) => {
                let (core, local) = (e.core, e.local(p));
                let s = core.inverse(&local);
                let mut q = self.q_of_theta(e.sign, e.zero, &s.theta);
                if !exact && s.shoulder_distance_m < core.reach_m() {
                    q = self.polish(p, q, &e);
                }
                // Beyond reach: past the stretched arm, or closer to the yaw axis than the
                // point's side offset (a UR5's shoulder), which no configuration reaches.
                let from_axis = (local.x - core.axis_x_m).hypot(local.y - core.axis_y_m);
                let inside_offset = core.lateral_m.abs() - from_axis;
                folded_short_m = core.inner_radius_m() - s.shoulder_distance_m;
                (
                    q,
                    s.shoulder_distance_m,
                    (s.shoulder_distance_m - core.reach_m()).max(inside_offset),
                )
            }
            None => {
                let (q, miss) = self.numerical(p, near);
                (q, f64::NAN, miss)
            }
        };
        let q = q.map(|x| if x.is_finite() { x } else { 0.0 });
        let angles = self.angles(&q);
        let mut violations = Violations::NONE;
        for limit in &self.limits {
            if limit.surface != self.workspace {
                violations.set(limit.surface, -limit.slack(angles.theta_rad[limit.joint]));
            }
        }
        // Metres beyond reach (the numerical IK's miss when it cannot reach).
        let mut excess = if reach_excess > 1e-9 {
            reach_excess
        } else {
            0.0
        };
        if folded_short_m > 1e-9 {
            // Inside the folded arm's reach: the folded arm points at the target but does
            // not reach it. The elbow's limit at the folded end bounds it when that limit
            // is at the fold or before it; a range past the fold leaves only the branch.
            match self.folded_limit() {
                Some((limit, lever_m)) => {
                    let beyond = -limit.slack(angles.theta_rad[limit.joint]).min(0.0);
                    violations.set(limit.surface, beyond + folded_short_m / lever_m);
                }
                None => excess = excess.max(folded_short_m),
            }
        }
        violations.set(self.workspace, excess.min(f64::MAX));
        Ok(IkSolution {
            angles,
            violations,
            shoulder_distance_m: if shoulder_distance_m.is_finite() {
                shoulder_distance_m
            } else {
                0.0
            },
        })
    }

    /// The numerical IK, continued from the caller's `near` when its point is close to the
    /// target (a tick's calls are a few millimetres apart) and that converges, else from
    /// [`numerical_start`](Self::numerical_start): the configuration and how far it misses.
    fn numerical(&self, target: &Point3<f64>, near: Option<&Actuated>) -> (Actuated, f64) {
        /// Targets within this of the start's point continue from it, metres.
        const NEAR_M: f64 = 0.02;
        if let Some(&start) = near.filter(|q| q.iter().all(|x| x.is_finite())) {
            if (self.chain_point(&start) - target).norm() < NEAR_M {
                let q = self.newton(target, start, 12);
                let miss = (self.chain_point(&q) - target).norm();
                if miss < 1e-9 {
                    return (q, miss);
                }
            }
        }
        let q = self.newton(target, self.numerical_start(target), 60);
        let miss = (self.chain_point(&q) - target).norm();
        (q, miss)
    }

    /// Where the numerical IK starts for `target`: the home configuration turned about the
    /// first positioning joint's axis (at home) towards the target, so that the solution
    /// found is the one in front of the arm, as the closed form's is.
    fn numerical_start(&self, target: &Point3<f64>) -> Actuated {
        let mut q = self.home;
        let (origin, axis) = self.first_axis;
        let azimuth = |p: &Point3<f64>| {
            let v = p.coords - origin;
            let v = v - axis * axis.dot(&v);
            let (e1, e2) = orthonormal_pair(&axis);
            v.dot(&e2).atan2(v.dot(&e1))
        };
        let at = self.chain_point(&q);
        q[0] += wrap_angle(azimuth(target) - azimuth(&at));
        q
    }

    /// Keep `q` on the branch side of the elbow.
    fn onto_branch(&self, mut q: Actuated) -> Actuated {
        match self.elbow_branch {
            Some((Side::Min, bound)) => q[2] = q[2].max(bound),
            Some((Side::Max, bound)) => q[2] = q[2].min(bound),
            None => {}
        }
        q
    }

    /// Newton steps on the chain with the closed form's Jacobian (the axes are nearly
    /// parallel, so it is nearly the chain's: each step gains about five digits).
    fn polish(&self, target: &Point3<f64>, mut q: Actuated, closed: &Exact<'_>) -> Actuated {
        for _ in 0..4 {
            let r = target - self.chain_point(&q);
            if r.norm() < 1e-14 {
                break;
            }
            let Some(dq) = closed.jacobian(&q).lu().solve(&r) else {
                break;
            };
            let candidate = [q[0] + dq[0], q[1] + dq[1], q[2] + dq[2]];
            if !candidate.iter().all(|x| x.is_finite()) {
                break;
            }
            q = candidate;
        }
        q
    }

    /// Damped least squares on the chain from `start`, at most `iterations` steps, each
    /// kept on the elbow's branch side.
    fn newton(&self, target: &Point3<f64>, start: Actuated, iterations: usize) -> Actuated {
        let mut q = self.onto_branch(start);
        let mut lambda = 1e-6;
        let mut error = (self.chain_point(&q) - target).norm();
        for _ in 0..iterations {
            if error < 1e-13 {
                break;
            }
            let p = self.chain_point(&q);
            let r = target - p;
            // Columns are d(position)/d(q_k): this is J.
            let j = nalgebra::Matrix3::from(self.chain_jacobian(&q));
            // (J^T J + lambda I) dq = J^T r
            let jt = j.transpose();
            let a = jt * j + Matrix3::identity() * lambda;
            let Some(dq) = a.lu().solve(&(jt * r)) else {
                break;
            };
            let candidate = self.onto_branch([q[0] + dq[0], q[1] + dq[1], q[2] + dq[2]]);
            let e = (self.chain_point(&candidate) - target).norm();
            if e.is_finite() && e < error {
                q = candidate;
                error = e;
                lambda = (lambda * 0.3).max(1e-12);
            } else {
                lambda *= 10.0;
                if lambda > 1e3 {
                    break;
                }
            }
        }
        q
    }

    /// The chain's Jacobian (the numerical path): d(point)/d(q_k) = sum over the moving
    /// joints of (d value_j / d q_k) axis_j x (point - on_axis_j), the positioning joints'
    /// own and their couplings', from one pass down the chain.
    fn chain_jacobian(&self, q: &Actuated) -> [[f64; 3]; 3] {
        let (axes, p) = self.axes_at(q);
        let mut out = [[0.0; 3]; 3];
        for (joint, affine) in self.moving.iter().enumerate() {
            let (w, c) = axes[joint];
            let v = w.cross(&(p - c));
            for (k, column) in out.iter_mut().enumerate() {
                let coefficient = affine.coefficients[k];
                if coefficient != 0.0 {
                    column[0] += coefficient * v.x;
                    column[1] += coefficient * v.y;
                    column[2] += coefficient * v.z;
                }
            }
        }
        out
    }
}

/// A joint axis in the root frame: its direction and a point on it.
type Axis = (Vector3<f64>, Vector3<f64>);

/// Two unit vectors perpendicular to `axis` and to each other.
fn orthonormal_pair(axis: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    let helper = if axis.x.abs() < 0.9 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    let e1 = (helper - axis * axis.dot(&helper)).normalize();
    (e1, axis.cross(&e1))
}

/// A joint name as a column word: letters, digits and `_` kept, anything else `_`.
pub fn column_word(name: &str) -> String {
    name.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

impl ArmModel for UrdfArm {
    fn name(&self) -> &str {
        &self.name
    }

    fn frame(&self) -> &str {
        &self.chain.root_link
    }

    fn limits(&self) -> &[Limit] {
        &self.limits
    }

    fn surfaces(&self) -> &SurfaceTable {
        &self.surfaces
    }

    fn joint_name(&self, joint: usize) -> &str {
        self.moving_names[self.limited[joint]].as_str()
    }

    fn joint_columns(&self) -> &[JointColumn] {
        &self.columns
    }

    fn command_joints(&self) -> &[JointColumn] {
        &self.command
    }

    fn provenance(&self) -> Vec<String> {
        self.provenance.clone()
    }

    fn home(&self) -> Actuated {
        self.home
    }

    fn sample_from_upper_end(&self, actuated: usize) -> bool {
        self.reversed.get(actuated).copied().unwrap_or(false)
    }

    fn joint_affine(&self, joint: usize) -> Affine {
        self.limited_affines[joint]
    }

    fn joint_count(&self) -> usize {
        self.limited.len()
    }

    fn rate_limit(&self, joint: usize) -> RateLimit {
        self.rates[joint]
    }

    fn forward(&self, q: &Actuated) -> Point3<f64> {
        match self.exact() {
            Some(e) => Point3::from(e.origin + e.rotation * e.core.forward(&e.theta(q)).coords),
            None => self.chain_point(q),
        }
    }

    fn inverse(&self, p: &Point3<f64>) -> Result<IkSolution> {
        self.solve(p, None)
    }

    fn inverse_near(&self, p: &Point3<f64>, near: &Actuated) -> Result<IkSolution> {
        self.solve(p, Some(near))
    }

    fn branch_margin_m(&self, q: &Actuated) -> f64 {
        match &self.kinematics {
            Kinematics::Closed {
                core, sign, zero, ..
            } => core.branch_margin_m(&[0, 1, 2].map(|k| sign[k] * q[k] + zero[k])),
            Kinematics::Numeric => 1.0,
        }
    }

    fn base_angle(&self, p: &Point3<f64>) -> Option<f64> {
        match self.exact() {
            Some(e) => {
                let theta1 = e.core.base_angle(&e.local(p))?;
                let q = (theta1 - e.zero[0]) * e.sign[0];
                Some(self.middle[0] + wrap_angle(q - self.middle[0]))
            }
            None => {
                let ik = self.inverse(p).ok()?;
                let q = ik.angles.actuated();
                (self.branch_margin_m(&q) >= 0.0).then_some(q[0])
            }
        }
    }

    fn speed_bound(&self, dq: &[f64; 3], within: &JointBox) -> f64 {
        match self.exact() {
            Some(e) => {
                let dtheta = [0, 1, 2].map(|k| e.sign[k] * dq[k]);
                let b = [0, 1, 2].map(|k| {
                    let (a, c) = (
                        e.sign[k] * within[k].lo + e.zero[k],
                        e.sign[k] * within[k].hi + e.zero[k],
                    );
                    Interval::new(a.min(c), a.max(c))
                });
                e.core.speed_bound(&dtheta, &b)
            }
            None => (0..3).map(|k| dq[k].abs() * self.levers[k]).sum(),
        }
    }

    fn jacobian(&self, q: &Actuated) -> [[f64; 3]; 3] {
        match self.exact() {
            Some(e) => e.jacobian(q).into(),
            None => self.chain_jacobian(q),
        }
    }

    fn preimage_box(&self, q: &Actuated, radius_m: f64) -> JointBox {
        let Some(e) = self.exact() else {
            return [Interval::EVERYTHING; 3];
        };
        let theta = e.theta(q);
        let b = e.core.preimage_box(&theta, radius_m);
        // theta was computed from q itself, so each window is on q's turn; the base angle's
        // is taken about q directly: joint space has no wrap here (a range may be wider
        // than a turn), so the model's +-pi does not matter.
        let mut out = [0, 1, 2].map(|k| {
            if !(b[k].lo.is_finite() && b[k].hi.is_finite()) {
                return Interval::EVERYTHING;
            }
            let (lo, hi) = (
                (b[k].lo - e.zero[k]) * e.sign[k],
                (b[k].hi - e.zero[k]) * e.sign[k],
            );
            Interval::new(lo.min(hi), lo.max(hi))
        });
        out[0] = about_base(q, e.core.base_half_width(&theta, radius_m));
        out
    }

    fn base_interval(&self, q: &Actuated, point: &Point3<f64>, radius_m: f64) -> Interval {
        let Some(e) = self.exact() else {
            return Interval::EVERYTHING;
        };
        about_base(q, e.core.base_half_width_at(&e.local(point), radius_m))
    }
}

/// The base angles within `half` of `q`'s (joint space has no wrap here: a range may be
/// wider than a turn); every angle where the ball holds the axis (`half` None).
fn about_base(q: &Actuated, half: Option<f64>) -> Interval {
    half.map_or(Interval::EVERYTHING, |h| Interval::new(q[0] - h, q[0] + h))
}
