//! An independent reading of a shipped three-joint arm file, for the tests that judge limen
//! by it: the arm file as plain TOML, the URDF by urdf-rs, forward kinematics by `k`.

use nalgebra::Point3;

/// A joint as the oracle reads it: name, value as `offset + c . q`, range (radians).
pub type OracleJoint = (String, [f64; 3], f64, (f64, f64));

/// An independent reading of a shipped arm: the arm file parsed as plain TOML, the URDF by
/// urdf-rs, forward kinematics by the `k` crate. Nothing here uses limen's chain.
pub struct Oracle {
    pub robot: urdf_rs::Robot,
    pub k: k::Chain<f64>,
    pub root: String,
    pub tip: String,
    pub point: Point3<f64>,
    /// Every moving joint of the chain.
    pub joints: Vec<OracleJoint>,
    /// The branch: elbow `>= bound` (true) or `<= bound`, radians.
    pub branch: (bool, f64),
    /// The file's `home_deg` (zero where absent), radians.
    pub home: [f64; 3],
}

impl Oracle {
    pub fn new(file: &str) -> Oracle {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("arms");
        let text = std::fs::read_to_string(dir.join(file)).unwrap();
        let v: toml::Value = toml::from_str(&text).unwrap();
        let s = |k: &str| v[k].as_str().unwrap().to_string();
        let urdf_path = dir.join(s("urdf"));
        let robot = urdf_rs::read_file(&urdf_path).unwrap();
        let k = k::Chain::<f64>::from_urdf_file(&urdf_path).unwrap();
        let point = v.get("point_m").map_or([0.0; 3], |p| {
            let a = p.as_array().unwrap();
            [0, 1, 2].map(|i| a[i].as_float().unwrap())
        });
        let positioning: [String; 3] = {
            let a = v["positioning"].as_array().unwrap();
            [0, 1, 2].map(|i| a[i].as_str().unwrap().to_string())
        };
        let d = f64::to_radians;
        let num = |x: &toml::Value| x.as_float().or(x.as_integer().map(|i| i as f64)).unwrap();
        // The moving joints from root to tip, walked in the URDF here.
        let (root, tip) = (s("root"), s("tip"));
        let mut names = Vec::new();
        let mut link = tip.clone();
        while link != root {
            let j = robot.joints.iter().find(|j| j.child.link == link).unwrap();
            if !matches!(j.joint_type, urdf_rs::JointType::Fixed) {
                names.push(j.name.clone());
            }
            link = j.parent.link.clone();
        }
        names.reverse();
        let joints = names
            .iter()
            .map(|name| {
                let j = robot.joints.iter().find(|j| &j.name == name).unwrap();
                let mut range = match j.joint_type {
                    urdf_rs::JointType::Continuous => (f64::NEG_INFINITY, f64::INFINITY),
                    _ => (j.limit.lower, j.limit.upper),
                };
                let table = v.get("joints").and_then(|t| t.get(name));
                if let Some(t) = table {
                    if let Some(x) = t.get("min_deg") {
                        range.0 = d(num(x));
                    }
                    if let Some(x) = t.get("max_deg") {
                        range.1 = d(num(x));
                    }
                }
                let mut c = [0.0; 3];
                let mut offset = 0.0;
                if let Some(k) = positioning.iter().position(|p| p == name) {
                    c[k] = 1.0;
                } else if let Some(coupling) = v
                    .get("couplings")
                    .and_then(|c| c.as_array())
                    .and_then(|a| a.iter().find(|c| c["joint"].as_str() == Some(name)))
                {
                    offset = d(coupling.get("offset_deg").map_or(0.0, num));
                    for (other, coefficient) in coupling["terms"].as_table().unwrap() {
                        let k = positioning.iter().position(|p| p == other).unwrap();
                        c[k] = num(coefficient);
                    }
                } else {
                    offset = d(num(&table.unwrap()["hold_deg"]));
                }
                (name.clone(), c, offset, range)
            })
            .collect();
        let home = v.get("home_deg").map_or([0.0; 3], |h| {
            let a = h.as_array().unwrap();
            [0, 1, 2].map(|i| d(num(&a[i])))
        });
        let b = &v["branch"];
        let branch = (b["side"].as_str() == Some("min"), d(num(&b["bound_deg"])));
        Oracle {
            robot,
            k,
            root,
            tip,
            point: Point3::new(point[0], point[1], point[2]),
            joints,
            branch,
            home,
        }
    }

    pub fn values(&self, q: &[f64; 3]) -> Vec<(String, f64)> {
        self.joints
            .iter()
            .map(|(n, c, o, _)| (n.clone(), o + c[0] * q[0] + c[1] * q[1] + c[2] * q[2]))
            .collect()
    }

    pub fn position(&self, q: &[f64; 3]) -> Point3<f64> {
        let values = self.values(q);
        let named: Vec<(&str, f64)> = values.iter().map(|(n, v)| (n.as_str(), *v)).collect();
        super::oracle::k_pose(&self.k, &self.robot, &named, &self.root, &self.tip) * self.point
    }

    /// Within every joint's range (URDF, narrowed by the arm file) and on the elbow's side.
    pub fn within(&self, q: &[f64; 3], tol: f64) -> bool {
        let ok = self
            .values(q)
            .iter()
            .zip(&self.joints)
            .all(|((_, v), (_, _, _, (lo, hi)))| *v >= lo - tol && *v <= hi + tol);
        let elbow = q[2] - self.branch.1;
        ok && if self.branch.0 {
            elbow >= -tol
        } else {
            elbow <= tol
        }
    }

    /// Whether the arm at `q` has its point in front of the base axis (the root's z), on
    /// the side the home configuration turned by the same base angle has it: the IK's
    /// branch (docs/BOUNDARY.md), where the arm never leans back over its base.
    pub fn in_front(&self, q: &[f64; 3]) -> bool {
        let p = self.position(q);
        let ahead = self.position(&[q[0], self.home[1], self.home[2]]);
        p.x * ahead.x + p.y * ahead.y > 0.0
    }

    /// The positioning joint `j`'s own range, within a turn about its middle (the
    /// kinematics repeat every turn; a Jaco's joint 2 runs from 47 to 313 degrees).
    pub fn range(&self, j: usize) -> (f64, f64) {
        let (lo, hi) = self
            .joints
            .iter()
            .find(|(_, cj, o, _)| *o == 0.0 && cj[j] == 1.0 && cj.iter().sum::<f64>() == 1.0)
            .map(|(_, _, _, r)| *r)
            .unwrap_or((-std::f64::consts::PI, std::f64::consts::PI));
        let middle = if lo.is_finite() && hi.is_finite() {
            0.5 * (lo + hi)
        } else {
            0.0
        };
        use std::f64::consts::PI;
        (lo.max(middle - PI), hi.min(middle + PI))
    }

    /// The faces: (label, the joint held at its bound as (c, offset), bound).
    pub fn faces(&self) -> Vec<(String, [f64; 3], f64, f64)> {
        let mut out = Vec::new();
        for (name, c, o, (lo, hi)) in &self.joints {
            if *c == [0.0; 3] {
                continue;
            }
            for (side, b) in [("min", lo), ("max", hi)] {
                if b.is_finite() {
                    out.push((format!("{name}:{side}"), *c, *o, *b));
                }
            }
        }
        let mut elbow = [0.0; 3];
        elbow[2] = 1.0;
        out.push(("workspace".into(), elbow, 0.0, self.branch.1));
        out
    }
}
