//! The sampler's promise on arms it has never seen: no point of any face of the boundary is
//! farther than w from a sample of its own surface. Random chains, written as a URDF and an
//! arm file the way a user would (random origins, axes, ranges, a held or a coupled fourth
//! joint; with and without the closed form's structure), are sampled by limen and probed by
//! brute force: random points of every face, their feasibility decided from the generated
//! numbers alone and their position by `k` on the URDF, each matched to its nearest sample.
//! The cloud is made as `limen sample` makes it ([`refine_holes`]: a surface whose measured
//! gap exceeds w is sampled again on a finer grid).

mod common;

use limen::arm::{ArmModel, LoadedArm};
use limen::sampling::{gap::SplitMix64, refine_holes, SamplingOptions};
use nalgebra::{Point3, Vector3};
use proptest::prelude::*;

/// The spacing, metres: coarse, so that the clouds and the brute force stay small.
const W: f64 = 0.02;
/// Probes per face.
const PROBES: usize = 3000;

/// One generated joint: origin in its parent (xyz, rpy), axis, range in degrees.
#[derive(Clone, Debug)]
struct Joint {
    xyz: [f64; 3],
    rpy: [f64; 3],
    axis: [f64; 3],
    range_deg: (f64, f64),
}

/// What the fourth joint does.
#[derive(Clone, Debug)]
enum Fourth {
    /// Held at this many degrees.
    Held(f64),
    /// `offset + a q2 + b q3`, degrees.
    Coupled(f64, f64, f64),
}

#[derive(Clone, Debug)]
struct Chain {
    joints: [Joint; 4],
    fourth: Fourth,
    point: [f64; 3],
    /// The closed form's structure (a yaw and two parallel pitch joints, elbow straight at
    /// 0, bending positive): the arm file states the branch, and a home, which says which
    /// side of the base axis is in front.
    closed: bool,
    /// Home as fractions of the three ranges (the elbow's of its positive part).
    home: [f64; 3],
}

fn unit(v: [f64; 3]) -> [f64; 3] {
    let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    [v[0] / n, v[1] / n, v[2] / n]
}

fn arb_range() -> impl Strategy<Value = (f64, f64)> {
    (-150.0..-20.0f64, 20.0..150.0f64)
}

fn arb_vec(lo: f64, hi: f64) -> impl Strategy<Value = [f64; 3]> {
    [lo..hi, lo..hi, lo..hi]
}

fn arb_general() -> impl Strategy<Value = Chain> {
    let joint = |len: (f64, f64)| {
        (
            arb_vec(-0.1, 0.1),
            len.0..len.1,
            arb_vec(-1.5, 1.5),
            arb_vec(-1.0, 1.0)
                .prop_filter("an axis", |a| a[0] * a[0] + a[1] * a[1] + a[2] * a[2] > 0.1),
            arb_range(),
        )
            .prop_map(|(xyz, along, rpy, axis, range_deg)| Joint {
                xyz: [xyz[0], xyz[1], xyz[2] + along],
                rpy,
                axis: unit(axis),
                range_deg,
            })
    };
    (
        [
            joint((0.05, 0.2)),
            joint((0.1, 0.35)),
            joint((0.1, 0.35)),
            joint((0.1, 0.3)),
        ],
        prop_oneof![
            (-10.0..10.0f64).prop_map(Fourth::Held),
            (-10.0..10.0f64, -1.0..1.0f64, -1.0..1.0f64)
                .prop_map(|(o, a, b)| Fourth::Coupled(o, a, b)),
        ],
        arb_vec(-0.05, 0.05),
    )
        .prop_map(|(joints, fourth, p)| Chain {
            joints,
            fourth,
            point: [p[0], p[1], p[2] + 0.1],
            closed: false,
            home: [0.5; 3],
        })
}

fn arb_closed() -> impl Strategy<Value = Chain> {
    (
        (0.05..0.2f64, arb_range()),
        (
            -0.05..0.05f64,
            -0.15..0.15f64,
            (-120.0..-20.0f64, 20.0..120.0f64),
        ),
        (0.15..0.45f64, -0.1..0.1f64, (-60.0..0.0f64, 60.0..175.0f64)),
        (0.1..0.4f64, -0.05..0.05f64),
        prop_oneof![
            (-10.0..10.0f64).prop_map(Fourth::Held),
            (-90.0..90.0f64).prop_map(|o| Fourth::Coupled(o, -1.0, -1.0)),
        ],
        (-150.0..-100.0f64, 100.0..150.0f64),
        [0.1..0.9f64, 0.1..0.9f64, 0.2..0.9f64],
    )
        .prop_map(
            |((h, r1), (forward, side, r2), (l1, side2, r3), (l2, side3), fourth, r4, home)| {
                let j = |xyz, axis, range_deg| Joint {
                    xyz,
                    rpy: [0.0; 3],
                    axis,
                    range_deg,
                };
                let mut chain = Chain {
                    joints: [
                        j([0.0, 0.0, h], [0.0, 0.0, 1.0], r1),
                        j([forward, side, 0.05], [0.0, 1.0, 0.0], r2),
                        j([0.0, side2, l1], [0.0, 1.0, 0.0], r3),
                        // The point is on the fourth joint's axis: it does not move it.
                        j([0.0, side3, l2], [0.0, 1.0, 0.0], r4),
                    ],
                    fourth,
                    point: [0.0, 0.0, 0.0],
                    closed: true,
                    home,
                };
                // A coupled fourth joint is at the generated value at home: within range.
                if let Fourth::Coupled(at_home, a, b) = chain.fourth {
                    let h = chain.home_deg();
                    chain.fourth = Fourth::Coupled(at_home - a * h[1] - b * h[2], a, b);
                }
                chain
            },
        )
}

impl Chain {
    fn urdf(&self) -> String {
        let mut s = String::from("<robot name=\"random\">\n<link name=\"l0\"/>\n");
        for (k, j) in self.joints.iter().enumerate() {
            let (lo, hi) = (j.range_deg.0.to_radians(), j.range_deg.1.to_radians());
            s += &format!(
                "<link name=\"l{c}\"/>\n<joint name=\"j{c}\" type=\"revolute\">\
                 <parent link=\"l{k}\"/><child link=\"l{c}\"/>\
                 <origin xyz=\"{} {} {}\" rpy=\"{} {} {}\"/><axis xyz=\"{} {} {}\"/>\
                 <limit lower=\"{lo}\" upper=\"{hi}\" effort=\"10\" velocity=\"1\"/></joint>\n",
                j.xyz[0],
                j.xyz[1],
                j.xyz[2],
                j.rpy[0],
                j.rpy[1],
                j.rpy[2],
                j.axis[0],
                j.axis[1],
                j.axis[2],
                c = k + 1,
            );
        }
        s + "</robot>\n"
    }

    fn arm_file(&self) -> String {
        let mut s = format!(
            "name = \"random\"\nurdf = \"random.urdf\"\nroot = \"l0\"\ntip = \"l4\"\n\
             point_m = [{}, {}, {}]\npositioning = [\"j1\", \"j2\", \"j3\"]\n",
            self.point[0], self.point[1], self.point[2]
        );
        if self.closed {
            let h = self.home_deg();
            s += &format!("home_deg = [{}, {}, {}]\n", h[0], h[1], h[2]);
            s += "[branch]\njoint = \"j3\"\nside = \"min\"\nbound_deg = 0.0\n";
        }
        match self.fourth {
            Fourth::Held(v) => s += &format!("[joints.j4]\nhold_deg = {v}\n"),
            Fourth::Coupled(o, a, b) => {
                s += &format!(
                    "[[couplings]]\njoint = \"j4\"\noffset_deg = {o}\nterms = {{ j2 = {a}, j3 = {b} }}\n"
                )
            }
        }
        s
    }

    /// Home, degrees: the fractions of the ranges (the elbow's of its part >= 0).
    fn home_deg(&self) -> [f64; 3] {
        [0, 1, 2].map(|k| {
            let (lo, hi) = self.joints[k].range_deg;
            let lo = if k == 2 { lo.max(0.0) } else { lo };
            lo + self.home[k] * (hi - lo)
        })
    }

    /// The fourth joint's value at `q` (radians) as (offset, coefficients).
    fn fourth(&self) -> (f64, [f64; 3]) {
        match self.fourth {
            Fourth::Held(v) => (v.to_radians(), [0.0; 3]),
            Fourth::Coupled(o, a, b) => (o.to_radians(), [0.0, a, b]),
        }
    }

    /// Every limited joint as (offset, coefficients, lo, hi), radians; the branch's
    /// elbow half-plane (q3 >= 0) counts as one more for the closed form.
    fn limits(&self) -> Vec<(f64, [f64; 3], f64, f64)> {
        let mut out: Vec<_> = (0..3)
            .map(|k| {
                let mut c = [0.0; 3];
                c[k] = 1.0;
                let r = self.joints[k].range_deg;
                (0.0, c, r.0.to_radians(), r.1.to_radians())
            })
            .collect();
        let (o, c) = self.fourth();
        let r = self.joints[3].range_deg;
        if c != [0.0; 3] {
            out.push((o, c, r.0.to_radians(), r.1.to_radians()));
        }
        out
    }

    /// Position of the point by `k`, and, for the closed form, its distance in front of
    /// the base axis in the arm's plane.
    fn position(
        &self,
        k: &k::Chain<f64>,
        robot: &urdf_rs::Robot,
        q: &[f64; 3],
    ) -> (Point3<f64>, f64) {
        let (o, c) = self.fourth();
        let q4 = o + c[0] * q[0] + c[1] * q[1] + c[2] * q[2];
        let joints = [("j1", q[0]), ("j2", q[1]), ("j3", q[2]), ("j4", q4)];
        let tip = common::oracle::k_pose(k, robot, &joints, "l0", "l4");
        let p = tip * Point3::from(Vector3::from(self.point));
        (p, p.coords.dot(&self.facing(k, robot, q[0])))
    }

    /// The way the arm faces at base angle `q1`: across its pitch axes (the generated
    /// chain's y, turned by the base angle about z), towards the side its point is on at
    /// home.
    fn facing(&self, k: &k::Chain<f64>, robot: &urdf_rs::Robot, q1: f64) -> Vector3<f64> {
        let h = self.home_deg().map(f64::to_radians);
        let (o, c) = self.fourth();
        let q4 = o + c[0] * h[0] + c[1] * h[1] + c[2] * h[2];
        let joints = [("j1", h[0]), ("j2", h[1]), ("j3", h[2]), ("j4", q4)];
        let at_home = common::oracle::k_pose(k, robot, &joints, "l0", "l4")
            * Point3::from(Vector3::from(self.point));
        let across = |a: f64| Vector3::new(a.cos(), a.sin(), 0.0);
        let side = at_home.coords.dot(&across(h[0])).signum();
        across(q1) * side
    }
}

/// Whether the generated joint values are within every range and, for the closed form,
/// on the branch (elbow bent the positive way, the point in front of the base axis).
fn feasible(chain: &Chain, limits: &[(f64, [f64; 3], f64, f64)], q: &[f64; 3], ahead: f64) -> bool {
    let within = limits.iter().all(|(o, c, lo, hi)| {
        let v = o + c[0] * q[0] + c[1] * q[1] + c[2] * q[2];
        v >= *lo && v <= *hi
    });
    // The fourth joint's own range, held or coupled.
    let (o, c) = chain.fourth();
    let q4 = o + c[0] * q[0] + c[1] * q[1] + c[2] * q[2];
    let r = chain.joints[3].range_deg;
    let fourth = q4 >= r.0.to_radians() && q4 <= r.1.to_radians();
    within && fourth && (!chain.closed || (q[2] >= 0.0 && ahead >= 1e-6))
}

/// The largest distance from a probe of any face to the nearest sample of its surface,
/// over `w`, with where it was.
fn largest_gap(chain: &Chain) -> Result<Option<(f64, String)>, TestCaseError> {
    let urdf = chain.urdf();
    let loaded = match LoadedArm::from_str_with_urdf(&chain.arm_file(), "random.toml", &urdf) {
        Ok(l) => l,
        // A chain that does not span three dimensions is refused, with a reason; nothing
        // else the generator makes may be.
        Err(e) => {
            let text = e.to_string();
            prop_assert!(
                text.contains("fewer than three dimensions"),
                "refused: {text}\nURDF:\n{urdf}\narm file:\n{}",
                chain.arm_file()
            );
            return Ok(None);
        }
    };
    let arm = loaded.arm;
    // As `limen sample` does: a surface that leaves a hole is sampled again, finer.
    let (cloud, _, _) = refine_holes(&arm, &SamplingOptions::new(W), 4000, &mut |_| {})
        .map_err(|e| TestCaseError::fail(e.to_string()))?;
    let robot = urdf_rs::read_from_string(&urdf).unwrap();
    // `k` reads the URDF with its own urdf-rs, from a file.
    let file = std::env::temp_dir().join(format!("limen-holes-{}.urdf", std::process::id()));
    std::fs::write(&file, &urdf).unwrap();
    let k = k::Chain::<f64>::from_urdf_file(&file).unwrap();
    let _ = std::fs::remove_file(&file);
    let limits = chain.limits();
    let table = arm.surfaces();
    let mut rng = SplitMix64::new(7);
    let mut worst: Option<(f64, String)> = None;
    let mut faces: Vec<(String, f64, [f64; 3], f64)> = Vec::new();
    for (o, c, lo, hi) in &limits {
        let name = joint_name(c);
        faces.push((format!("{name}:min"), *o, *c, *lo));
        faces.push((format!("{name}:max"), *o, *c, *hi));
    }
    if chain.closed {
        // The elbow straight: the branch's bound, the workspace limit.
        faces.push(("workspace".into(), 0.0, [0.0, 0.0, 1.0], 0.0));
    }
    for (label, o, c, bound) in &faces {
        let (o, c, bound) = (o, c, *bound);
        // The face's joint: the positioning joint with the largest coefficient, solved for.
        let j = (0..3)
            .max_by(|&a, &b| c[a].abs().total_cmp(&c[b].abs()))
            .unwrap();
        {
            let Some(surface) = table.find(label) else {
                return Err(TestCaseError::fail(format!("no surface {label}")));
            };
            let samples: Vec<Point3<f64>> = cloud
                .positions()
                .iter()
                .zip(cloud.surfaces())
                .filter(|(_, s)| **s == surface)
                .map(|(p, _)| Point3::from(*p))
                .collect();
            for _ in 0..PROBES {
                let mut q = [0, 1, 2].map(|m| {
                    let r = chain.joints[m].range_deg;
                    rng.range(r.0.to_radians(), r.1.to_radians())
                });
                let rest: f64 = (0..3).filter(|&m| m != j).map(|m| c[m] * q[m]).sum();
                q[j] = (bound - o - rest) / c[j];
                // The face's own limit holds exactly there; the rest decide.
                let (p, ahead) = chain.position(&k, &robot, &q);
                let others: Vec<_> = limits
                    .iter()
                    .filter(|l| label == "workspace" || l.1 != *c || l.0 != *o)
                    .copied()
                    .collect();
                let own_range = {
                    let v = o + c[0] * q[0] + c[1] * q[1] + c[2] * q[2];
                    (v - bound).abs() < 1e-9
                };
                if !own_range || !feasible(chain, &others, &q, ahead) {
                    continue;
                }
                let nearest = samples
                    .iter()
                    .map(|s| (s - p).norm())
                    .fold(f64::INFINITY, f64::min);
                if worst.as_ref().is_none_or(|(d, _)| nearest > *d) {
                    worst = Some((
                        nearest,
                        format!("{label} at q = {:.3?} deg, {p}", q.map(f64::to_degrees)),
                    ));
                }
            }
        }
    }
    Ok(worst)
}

/// The URDF name of the joint whose value is `c . q` (+ offset).
fn joint_name(c: &[f64; 3]) -> String {
    match c {
        [1.0, 0.0, 0.0] => "j1".into(),
        [0.0, 1.0, 0.0] => "j2".into(),
        [0.0, 0.0, 1.0] => "j3".into(),
        _ => "j4".into(),
    }
}

fn check(chain: Chain) -> Result<(), TestCaseError> {
    if let Some((gap, at)) = largest_gap(&chain)? {
        prop_assert!(
            gap <= W,
            "a hole of {:.2} w: a point of {at} is {:.2} mm from the nearest sample of its \
             surface\nURDF:\n{}\narm file:\n{}",
            gap / W,
            gap * 1e3,
            chain.urdf(),
            chain.arm_file()
        );
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 32, ..ProptestConfig::default() })]

    #[test]
    fn no_hole_wider_than_w_on_random_chains(chain in arb_general()) {
        check(chain)?;
    }

    #[test]
    fn no_hole_wider_than_w_on_random_closed_form_chains(chain in arb_closed()) {
        check(chain)?;
    }
}
