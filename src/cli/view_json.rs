//! The live view's JSON, one shape for both kinds of arm: `/meta.json` (the arm, its
//! limits and its cloud, once) and the frames of the stream (one tick each). Written by
//! serde_json, so that any name an arm file or a URDF gives a joint or a surface arrives
//! as the same string in the browser.

use limen::haptics::{TickConfig, TickOutput};
use serde::Serialize;

/// One surface of the cloud, as the view colours it.
#[derive(Serialize)]
pub(super) struct SurfaceMeta<'a> {
    /// Its code (the cloud's `/cloud.bin` labels each point with it).
    pub code: u8,
    /// Its label (`A2max`, `shoulder_lift_joint:max`).
    pub name: &'a str,
    /// `#rrggbb`.
    pub colour: String,
    /// Samples on it.
    pub count: usize,
}

/// `/meta.json`.
#[derive(Serialize)]
pub(super) struct Meta<'a> {
    /// The frame positions are in (the arm's root link).
    pub frame: &'a str,
    /// The cloud's spacing, metres (0 without a cloud).
    pub spacing_m: f64,
    /// The cloud's samples (0 without one).
    pub points: usize,
    /// Its surfaces (none without one).
    pub surfaces: Vec<SurfaceMeta<'a>>,
    /// Each joint's range, degrees (an unbounded end drawn at -180 or 180).
    pub limits_deg: Vec<[f64; 2]>,
    /// The joints, in the order of `limits_deg` and of a frame's `theta_deg`.
    pub joint_names: Vec<&'a str>,
    /// Robot metres per device metre.
    pub device_scale: f64,
}

/// A joint's range for [`Meta::limits_deg`], degrees, from radians.
pub(super) fn range_deg(lower_rad: f64, upper_rad: f64) -> [f64; 2] {
    let finite = |x: f64, d: f64| if x.is_finite() { x.to_degrees() } else { d };
    [
        round(finite(lower_rad, -180.0), 3),
        round(finite(upper_rad, 180.0), 3),
    ]
}

/// One frame of the stream.
#[derive(Serialize)]
pub(super) struct Frame<'a> {
    /// Ticks since the stream began.
    pub tick: u64,
    /// The session's name.
    pub session: &'a str,
    /// `free`, `contact` or `penetrating`.
    pub state: &'a str,
    /// The stylus, robot frame, metres.
    pub hip: [f64; 3],
    /// The proxy, robot frame, metres.
    pub proxy: [f64; 3],
    /// The force's magnitude, newtons.
    pub force_n: f64,
    /// The force in the robot frame, newtons.
    pub force_robot: [f64; 3],
    /// The joints of `/meta.json`'s `joint_names` at the command, degrees.
    pub theta_deg: Vec<f64>,
    /// The limits holding the proxy back, by name.
    pub active: Vec<String>,
    /// The arm drawn from its chain at the command: every joint origin, then the
    /// commanded point, robot frame, metres.
    pub joints: Vec<[f64; 3]>,
    /// The cloud's points near the proxy, x, y, z one after another, metres (none for the
    /// joint-space proxy).
    pub local: Vec<f64>,
}

impl<'a> Frame<'a> {
    /// The parts every frame takes from the tick alone; `theta_deg`, `active`, `joints`
    /// and `local` are the caller's.
    pub(super) fn of(
        out: &TickOutput,
        config: &TickConfig,
        session: &'a str,
        tick: u64,
    ) -> Frame<'a> {
        let force_robot = config.mapping.rotation * out.force_in_device_n;
        Frame {
            tick,
            session,
            state: out.state.name(),
            hip: point(&out.hip_in_robot.coords),
            proxy: point(&out.proxy_in_robot.coords),
            force_n: round(out.force_in_device_n.norm(), 4),
            force_robot: point(&force_robot),
            theta_deg: Vec::new(),
            active: Vec::new(),
            joints: Vec::new(),
            local: Vec::new(),
        }
    }
}

/// `x` to `digits` decimals (the view draws millimetres; a frame stays small).
pub(super) fn round(x: f64, digits: i32) -> f64 {
    let scale = 10f64.powi(digits);
    (x * scale).round() / scale
}

/// A position for a frame, metres, to 5 decimals.
pub(super) fn point(p: &nalgebra::Vector3<f64>) -> [f64; 3] {
    [round(p.x, 5), round(p.y, 5), round(p.z, 5)]
}

/// The JSON text of `value`. The view's types serialize without fail (plain numbers,
/// strings and lists); a non-finite number is written `null`.
pub(super) fn to_json<T: Serialize>(value: &T) -> String {
    serde_json::to_string(value).expect("the view's JSON is plain numbers, strings and lists")
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Names with quotes, backslashes and control characters (an arm file's label, a
    /// URDF's joint name) arrive as themselves: the JSON parses and reads them back.
    #[test]
    fn any_name_survives_the_json() {
        let odd = "joint \"1\" \\ back\tslash\n";
        let meta = Meta {
            frame: odd,
            spacing_m: 0.002,
            points: 1,
            surfaces: vec![SurfaceMeta {
                code: 3,
                name: odd,
                colour: "#ff0000".into(),
                count: 1,
            }],
            limits_deg: vec![range_deg(f64::NEG_INFINITY, 1.0)],
            joint_names: vec![odd],
            device_scale: 5.0,
        };
        let v: serde_json::Value = serde_json::from_str(&to_json(&meta)).unwrap();
        assert_eq!(v["frame"], odd);
        assert_eq!(v["surfaces"][0]["name"], odd);
        assert_eq!(v["joint_names"][0], odd);
        assert_eq!(v["limits_deg"][0][0], -180.0);
        assert_eq!(v["limits_deg"][0][1], round(1f64.to_degrees(), 3));
    }
}
