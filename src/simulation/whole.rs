//! Sessions for an arm positioned by all of its joints ([`WholeArm`]): a simulated hand
//! drives the tool to the edge of its reach in six directions, and toward each joint's
//! limit in turn, closed loop at 1 kHz through the [`WholeArmTeleoperator`]; and the tick
//! log as CSV.

use std::io::Write;

use nalgebra::{Point3, Vector3};

use super::operator::Hand;
use super::sessions::{phase_target, Phase};
use crate::arm::{column_word, Orientation, WholeArm};
use crate::haptics::{ProxyState, TickOutput, WholeArmTeleoperator, WholeTickOutput};
use crate::simulation::TICK_COLUMNS_HEAD;

/// How fast the scripted hand moves, metres per second (robot frame).
const SPEED_M_S: f64 = 0.1;

/// A scripted session of a whole arm.
#[derive(Clone, Debug, PartialEq)]
pub struct WholeScript {
    /// Session name: `reach +x`, or the joint limit it aims at (`panda_joint4:max`).
    pub name: String,
    /// Whether the session aims at the joint limit it is named after (as the active
    /// limits name it); false for the reach sessions.
    pub aims_at_limit: bool,
    /// Where the hand starts, robot frame (the tool's point at home).
    pub start_in_robot: Point3<f64>,
    /// The direction of the push, robot frame, unit.
    pub direction: Vector3<f64>,
    /// The phases, in order.
    pub phases: Vec<Phase>,
}

impl WholeScript {
    /// Total length, seconds.
    pub fn duration_s(&self) -> f64 {
        self.phases.iter().map(|p| p.duration_s).sum()
    }

    /// The target at time `t` (robot frame) and the phase name.
    pub fn target_at(&self, t: f64) -> (Point3<f64>, &'static str) {
        phase_target(&self.start_in_robot, &self.phases, t)
    }
}

/// Out to `to`, hold a second, and back to `start`, at the scripted speed.
fn out_and_back(start: &Point3<f64>, to: Point3<f64>) -> Vec<Phase> {
    let d = (to - start).norm();
    vec![
        Phase {
            name: "push",
            to_in_robot: to,
            duration_s: (d / SPEED_M_S).max(0.5),
        },
        Phase {
            name: "hold",
            to_in_robot: to,
            duration_s: 1.0,
        },
        Phase {
            name: "back out",
            to_in_robot: *start,
            duration_s: (0.5 * d / SPEED_M_S).max(0.5),
        },
    ]
}

/// Out along the path the tool's point takes as one joint turns from home to 20 % past
/// its limit (`along(0)` to `along(1)`, in 16 legs), so that the hand asks for that
/// joint's motion and not a shortcut the other joints can take; hold a second, and back
/// to `start` in a straight line, at the scripted speed.
fn along_the_joint(start: &Point3<f64>, along: impl Fn(f64) -> Point3<f64>) -> Vec<Phase> {
    const LEGS: usize = 16;
    let mut phases = Vec::with_capacity(LEGS + 2);
    let mut from = *start;
    for leg in 1..=LEGS {
        let to = along(leg as f64 / LEGS as f64);
        phases.push(Phase {
            name: "push",
            to_in_robot: to,
            duration_s: ((to - from).norm() / SPEED_M_S).max(0.05),
        });
        from = to;
    }
    let back = out_and_back(start, from);
    phases.extend(back.into_iter().skip(1));
    phases
}

/// The sessions of `arm`: from the tool's point at home, a push 0.8 m along each axis of
/// the robot frame (the reach), then for each joint with a limit within 200 degrees of
/// home (a joint of +-360 degrees is a full turn away), along the path the tool's point
/// takes as that joint turns to 20 % past its limit, the others at home.
pub fn whole_scripts(arm: &WholeArm) -> Vec<WholeScript> {
    let home = *arm.home();
    let start = arm.point_in_root(&home);
    let mut out = Vec::new();
    for (name, d) in [
        ("reach +x", Vector3::x()),
        ("reach -x", -Vector3::x()),
        ("reach +y", Vector3::y()),
        ("reach -y", -Vector3::y()),
        ("reach +z", Vector3::z()),
        ("reach -z", -Vector3::z()),
    ] {
        out.push(WholeScript {
            name: name.to_string(),
            aims_at_limit: false,
            start_in_robot: start,
            direction: d,
            phases: out_and_back(&start, start + d * 0.8),
        });
    }
    for (k, j) in arm.joints().iter().enumerate() {
        if j.held {
            continue;
        }
        for (bound, side) in [(j.lower_rad, "min"), (j.upper_rad, "max")] {
            if !(bound.is_finite() && (bound - home[k]).abs() <= 200f64.to_radians()) {
                continue;
            }
            let along = |s: f64| {
                let mut q = home;
                q[k] = home[k] + s * 1.2 * (bound - home[k]);
                arm.point_in_root(&q)
            };
            let to = along(1.0);
            let d = to - start;
            if d.norm() < 0.01 {
                continue; // the joint barely moves the point (a wrist roll)
            }
            out.push(WholeScript {
                name: format!("{}:{side}", j.name),
                aims_at_limit: true,
                start_in_robot: start,
                direction: d.normalize(),
                phases: along_the_joint(&start, along),
            });
        }
    }
    out
}

/// What one whole-arm session did.
#[derive(Clone, Debug, PartialEq)]
pub struct WholeSummary {
    /// Session name.
    pub name: String,
    /// Ticks run.
    pub ticks: usize,
    /// Ticks in contact.
    pub contact_ticks: usize,
    /// The limits that were active, in the order first seen (`reach` where the arm was
    /// stopped by its reach or the tool's orientation, with no joint at a limit).
    pub active: Vec<String>,
    /// Largest force, newtons.
    pub peak_force_n: f64,
    /// Farthest the proxy went along the session's direction, metres.
    pub reach_m: f64,
    /// Largest angle between the tool's orientation and the held one, radians.
    pub worst_orientation_rad: f64,
    /// Whether every command was within every joint's range, velocity and acceleration
    /// limit.
    pub within_limits: bool,
    /// For a session aimed at a joint limit: whether that limit held the proxy back on
    /// some tick (in contact, named among the active limits). None for the reach
    /// sessions.
    pub limit_reached: Option<bool>,
}

/// The simulated hand on the device and the whole-arm tick, closed loop: the one stepping
/// function of the sessions and the live view.
#[derive(Clone, Debug)]
pub struct WholeClosedLoop {
    hand: Hand,
    force_in_device_n: Vector3<f64>,
}

impl WholeClosedLoop {
    /// The hand at rest at `start_in_robot` (robot frame), the robot at rest at home.
    pub fn start(teleop: &mut WholeArmTeleoperator<'_>, start_in_robot: &Point3<f64>) -> Self {
        teleop.place_robot(teleop.arm().home());
        WholeClosedLoop {
            hand: Hand::at(teleop.config().mapping.device_from_robot(start_in_robot)),
            force_in_device_n: Vector3::zeros(),
        }
    }

    /// One tick: the hand moves toward `target_in_robot` under the last force, then the
    /// teleoperator renders where it is.
    pub fn step(
        &mut self,
        teleop: &mut WholeArmTeleoperator<'_>,
        target_in_robot: &Point3<f64>,
    ) -> WholeTickOutput {
        let c = teleop.config();
        let target = c.mapping.device_from_robot(target_in_robot);
        self.hand.step(&target, &self.force_in_device_n, c.period_s);
        let out = teleop.tick(&self.hand.position());
        self.force_in_device_n = out.force_in_device_n;
        out
    }
}

/// Run `script` closed loop: the hand follows the script's target and is pushed back by
/// the force; the robot starts at rest at home.
pub fn run_whole(
    teleop: &mut WholeArmTeleoperator<'_>,
    script: &WholeScript,
) -> (Vec<WholeTickOutput>, WholeSummary) {
    let arm = teleop.arm();
    let dt = teleop.config().period_s;
    let mut closed_loop = WholeClosedLoop::start(teleop, &script.start_in_robot);
    let ticks = (script.duration_s() / dt).round() as usize;
    let mut log = Vec::with_capacity(ticks);
    let mut summary = WholeSummary {
        name: script.name.clone(),
        ticks,
        contact_ticks: 0,
        active: Vec::new(),
        peak_force_n: 0.0,
        reach_m: 0.0,
        worst_orientation_rad: 0.0,
        within_limits: true,
        limit_reached: None,
    };
    let (mut last, mut last_v) = (*arm.home(), [0.0; crate::arm::MAX_CHAIN_JOINTS]);
    for k in 0..ticks {
        let (target, _) = script.target_at(k as f64 * dt);
        let out = closed_loop.step(teleop, &target);
        summary.peak_force_n = summary.peak_force_n.max(out.force_in_device_n.norm());
        summary.reach_m = summary
            .reach_m
            .max((out.proxy_in_robot - script.start_in_robot).dot(&script.direction));
        summary.worst_orientation_rad =
            summary.worst_orientation_rad.max(out.orientation_error_rad);
        let rates_ok = arm.joints().iter().enumerate().all(|(j, joint)| {
            let v = (out.command_rad[j] - last[j]) / dt;
            let slack = 1.0 + 1e-9;
            v.abs() <= joint.rate.max_velocity_rad_s * slack
                && (v - last_v[j]).abs() <= joint.rate.max_acceleration_rad_s2 * dt * slack + 1e-9
        });
        summary.within_limits &= arm.within_limits(&out.command_rad) && rates_ok;
        last = out.command_rad;
        last_v = out.command_velocity_rad_s;
        if out.state == ProxyState::Contact {
            summary.contact_ticks += 1;
            let label = active_label(arm, &out);
            for name in label.split('+') {
                if !summary.active.iter().any(|a| a == name) {
                    summary.active.push(name.to_string());
                }
            }
        }
        log.push(out);
    }
    summary.limit_reached = script
        .aims_at_limit
        .then(|| summary.active.contains(&script.name));
    (log, summary)
}

/// The limits holding the proxy back, `+`-separated: joints at an end of their range,
/// `orientation` at the edge of its tolerance, `speed` where a joint's velocity or
/// acceleration limit held it back (the stylus outran the arm), else `reach` (the arm at
/// the edge of what it can reach from where it is); `-` when free.
pub fn active_label(arm: &WholeArm, out: &WholeTickOutput) -> String {
    limits_label(arm, &out.to_tick_output())
}

/// The same for a [`TickOutput`] of the arm (as the bridge's ticks come), which carries
/// the joint limits and the orientation and speed flags too.
pub fn limits_label(arm: &WholeArm, out: &TickOutput) -> String {
    if out.state == ProxyState::Free {
        return "-".to_string();
    }
    let mut label = if out.active.is_empty() {
        String::new()
    } else {
        arm.surfaces().set_label(out.active)
    };
    for (on, word) in [
        (out.orientation_limited, "orientation"),
        (out.speed_limited, "speed"),
    ] {
        if on {
            if !label.is_empty() {
                label.push('+');
            }
            label.push_str(word);
        }
    }
    if label.is_empty() {
        label.push_str("reach");
    }
    label
}

/// A limits label ([`active_label`], [`limits_label`]: `a+b`, `-` when free) as its
/// words, as bags, Python and the live view list them.
pub fn label_words(label: &str) -> Vec<String> {
    label
        .split('+')
        .filter(|s| !s.is_empty() && *s != "-")
        .map(str::to_string)
        .collect()
}

/// How far a proxy goes from `start` along `direction` (unit) before the stylus, moving
/// at 0.05 m/s, is 1 mm past it, metres (up to `max_m`): `proxy` takes the stylus's
/// position (robot frame) and gives the proxy's. The reach the operator has before a
/// limit is felt, for any renderer.
pub fn reach_along(
    start: &Point3<f64>,
    direction: &Vector3<f64>,
    max_m: f64,
    mut proxy: impl FnMut(&Point3<f64>) -> Point3<f64>,
) -> f64 {
    let step = 0.05 * 1e-3;
    let mut travelled = 0.0;
    let mut reach: f64 = 0.0;
    while travelled < max_m {
        travelled += step;
        let hip = start + direction * travelled;
        let p = proxy(&hip);
        reach = reach.max((p - start).dot(direction));
        if (hip - p).norm() > 1e-3 {
            break;
        }
    }
    reach
}

/// The header row of a whole arm's tick log.
pub fn whole_tick_columns(arm: &WholeArm) -> String {
    let q: Vec<String> = arm
        .joints()
        .iter()
        .map(|j| format!("q_{}", column_word(&j.name)))
        .collect();
    let dq: Vec<String> = q.iter().map(|c| format!("d{c}")).collect();
    format!(
        "{TICK_COLUMNS_HEAD},{},state,active,penetration_m,{},lag_m,orientation_error_rad",
        q.join(","),
        dq.join(",")
    )
}

/// Write `ticks` of `arm` as CSV with the header row, time from `period_s`.
pub fn write_whole_ticks_csv(
    out: &mut dyn Write,
    arm: &WholeArm,
    ticks: &[WholeTickOutput],
    period_s: f64,
) -> std::io::Result<()> {
    writeln!(out, "{}", whole_tick_columns(arm))?;
    let n = arm.dof();
    for t in ticks {
        super::log::write_head(out, &t.to_tick_output(), period_s)?;
        // Joint values in full (shortest round-trip): a value at an end of a range reads
        // back as that end, not a rounding beyond it.
        for q in &t.command_rad[..n] {
            write!(out, ",{q}")?;
        }
        write!(
            out,
            ",{},{},{:.9}",
            t.state.name(),
            active_label(arm, t),
            t.penetration_m
        )?;
        for w in &t.command_velocity_rad_s[..n] {
            write!(out, ",{w:.9}")?;
        }
        writeln!(out, ",{:.9},{:.9}", t.lag_m, t.orientation_error_rad)?;
    }
    Ok(())
}

/// Whether the arm holds its tool's orientation (for reports).
pub fn orientation_word(arm: &WholeArm) -> String {
    match arm.orientation() {
        Orientation::Held { tolerance_rad } => {
            format!("held within {:.2} degrees", tolerance_rad.to_degrees())
        }
        Orientation::Free => "free".to_string(),
    }
}
