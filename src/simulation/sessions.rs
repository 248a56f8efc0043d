//! Scripted sessions: for every reachable limit surface, push into it, hold, slide along
//! it, cross the edge onto the neighbouring surface, and back out; run closed loop with a
//! simulated hand at 1 kHz.

use nalgebra::{Point3, Vector3};

use super::operator::Hand;
use crate::arm::{feasible_configuration_near, ArmModel, Surface};
use crate::haptics::{
    command_violation, outward_normals, ProxyState, Renderer, Teleoperator, TickOutput,
};
use crate::retrieval::GlobalKdTree;
use crate::sampling::JointLimitCloud;

/// One phase of a script: move the hand's target linearly to `to` (robot frame) over `duration_s`.
#[derive(Clone, Debug, PartialEq)]
pub struct Phase {
    /// What the phase does (`push`, `hold`, `slide`, `cross edge`, `back out`).
    pub name: &'static str,
    /// Target at the end of the phase, robot frame, metres.
    pub to_in_robot: Point3<f64>,
    /// Seconds.
    pub duration_s: f64,
}

/// A scripted session.
#[derive(Clone, Debug, PartialEq)]
pub struct Script {
    /// Session name, e.g. `A1max`.
    pub name: String,
    /// The surface it pushes into.
    pub surface: Surface,
    /// The surface across the edge it crosses.
    pub neighbour: Surface,
    /// Where the hand starts, robot frame.
    pub start_in_robot: Point3<f64>,
    /// The phases, in order.
    pub phases: Vec<Phase>,
}

impl Script {
    /// Total length, seconds.
    pub fn duration_s(&self) -> f64 {
        self.phases.iter().map(|p| p.duration_s).sum()
    }

    /// The target at time `t` (robot frame) and the phase name.
    pub fn target_at(&self, t: f64) -> (Point3<f64>, &'static str) {
        phase_target(&self.start_in_robot, &self.phases, t)
    }
}

/// The target at time `t` of `phases` from `start` (robot frame), and the phase's name:
/// each phase moves it to its end on a minimum-jerk profile.
pub fn phase_target(start: &Point3<f64>, phases: &[Phase], t: f64) -> (Point3<f64>, &'static str) {
    let mut from = *start;
    let mut t0 = 0.0;
    for p in phases {
        if t <= t0 + p.duration_s {
            let s = if p.duration_s > 0.0 {
                (t - t0) / p.duration_s
            } else {
                1.0
            };
            // Smooth start and stop (minimum jerk profile).
            let s = s * s * s * (10.0 - 15.0 * s + 6.0 * s * s);
            return (from + (p.to_in_robot - from) * s, p.name);
        }
        from = p.to_in_robot;
        t0 += p.duration_s;
    }
    (from, phases.last().map_or("end", |p| p.name))
}

/// One script per reachable surface of `cloud`: a contact point well inside the surface,
/// approached along its normal, held 8 mm deep, slid 25 mm, carried across the nearest
/// edge and backed out.
pub fn scripts<A: ArmModel + ?Sized>(arm: &A, cloud: &JointLimitCloud) -> Vec<Script> {
    let normals = outward_normals(arm, cloud);
    let Some(kd) = GlobalKdTree::build(cloud) else {
        return Vec::new();
    };
    let mut out = Vec::new();
    for face in cloud.faces() {
        let surface = face.surface();
        // The sample of this surface farthest from every other surface, among a spread of
        // candidates, whose inside start is feasible.
        let mut best: Option<(f64, usize)> = None;
        let n = face.points.len();
        for k in 0..64 {
            let i = face.points.start + (k * 7919 + n / 3) % n;
            let p = cloud.position(i);
            let inward = -Vector3::from(normals[i]);
            let start = p + inward * 0.03;
            if !arm.inverse(&start).is_ok_and(|ik| ik.is_reachable()) {
                continue;
            }
            let clearance = kd
                .within(&p, 0.05)
                .into_iter()
                .filter(|&j| cloud.surfaces()[j] != surface)
                .map(|j| (cloud.position(j) - p).norm())
                .fold(0.05, f64::min);
            if best.is_none_or(|(c, _)| clearance > c) {
                best = Some((clearance, i));
            }
        }
        let Some((_, i)) = best else { continue };
        let p = cloud.position(i);
        let n_out = Vector3::from(normals[i]);
        let inward = -n_out;
        let tangent = n_out
            .cross(&Vector3::z())
            .try_normalize(1e-6)
            .unwrap_or_else(|| n_out.cross(&Vector3::x()).normalize());
        // The nearest sample of another surface: the edge to cross.
        let (edge, neighbour) = nearest_other(cloud, &kd, &p, surface);
        let edge_normal = Vector3::from(normals[edge]);
        let e = cloud.position(edge);
        let start = p + inward * 0.03;
        let deep = p + n_out * 0.008;
        let slid = deep + tangent * 0.025;
        let across =
            e + edge_normal * 0.008 + (e - p).try_normalize(1e-9).unwrap_or(tangent) * 0.01;
        out.push(Script {
            name: cloud.surface_table().label(surface).to_string(),
            surface,
            neighbour: cloud.surfaces()[edge],
            start_in_robot: start,
            phases: vec![
                Phase {
                    name: "push",
                    to_in_robot: deep,
                    duration_s: 1.0,
                },
                Phase {
                    name: "hold",
                    to_in_robot: deep,
                    duration_s: 0.5,
                },
                Phase {
                    name: "slide",
                    to_in_robot: slid,
                    duration_s: 1.0,
                },
                Phase {
                    name: "cross edge",
                    to_in_robot: across,
                    duration_s: 1.5,
                },
                Phase {
                    name: "back out",
                    to_in_robot: start,
                    duration_s: 1.0,
                },
            ],
        });
        let _ = neighbour;
    }
    out
}

fn nearest_other(
    cloud: &JointLimitCloud,
    kd: &GlobalKdTree,
    p: &Point3<f64>,
    surface: Surface,
) -> (usize, Surface) {
    for radius in [0.02, 0.05, 0.1, 0.2, 0.5, 1.0] {
        let best = kd
            .within(p, radius)
            .into_iter()
            .filter(|&j| cloud.surfaces()[j] != surface)
            .min_by(|&a, &b| {
                (cloud.position(a) - p)
                    .norm()
                    .total_cmp(&(cloud.position(b) - p).norm())
            });
        if let Some(j) = best {
            return (j, cloud.surfaces()[j]);
        }
    }
    (0, cloud.surfaces().first().copied().unwrap_or(surface))
}

/// A session's figures.
#[derive(Clone, Debug, PartialEq)]
pub struct SessionSummary {
    /// Script name.
    pub name: String,
    /// Renderer name.
    pub renderer: &'static str,
    /// Deepest the HIP went beyond the proxy, metres (robot frame).
    pub peak_penetration_m: f64,
    /// Largest force, newtons.
    pub peak_force_n: f64,
    /// Time in contact with a limit, seconds.
    pub time_at_limit_s: f64,
    /// Largest violation of any limit by the joint command, radians (0: never left them).
    pub worst_command_violation_rad: f64,
    /// Times contact was lost and regained while the script pushed into the surface.
    pub contact_losses: u32,
    /// Oscillation after contact: how far the force overshot its settled value while
    /// pushing in and holding, as a fraction of the settled force (end of the hold).
    pub overshoot: f64,
    /// Whether the surface pushed into was felt.
    pub felt_surface: bool,
    /// How hard the joint command drove the arm.
    pub motion: CommandMotion,
}

/// The joint command's motion over a run, against the arm's velocity and acceleration
/// limits; fold every tick in with [`observe`](CommandMotion::observe).
#[derive(Copy, Clone, Debug, Default, PartialEq)]
pub struct CommandMotion {
    /// Largest `|velocity| / max_velocity` of any joint at any tick (1 = at the limit).
    pub peak_velocity_ratio: f64,
    /// Largest `|change of velocity| / (max_acceleration dt)` of any joint between two
    /// consecutive ticks (1 = at the limit).
    pub peak_acceleration_ratio: f64,
    /// Largest single-tick step of any joint, radians.
    pub peak_step_rad: f64,
    /// Farthest the arm lagged behind the proxy's configuration, metres (robot frame).
    pub peak_lag_m: f64,
    last_velocity_rad_s: Option<[f64; 4]>,
}

impl CommandMotion {
    /// Fold in one tick of `arm`'s command, `period_s` after the previous one.
    pub fn observe<A: ArmModel + ?Sized>(&mut self, arm: &A, out: &TickOutput, period_s: f64) {
        let v = out.command_velocity_rad_s;
        for (j, &w) in v.iter().enumerate().take(arm.joint_count()) {
            let rate = arm.rate_limit(j);
            self.peak_velocity_ratio = self
                .peak_velocity_ratio
                .max(w.abs() / rate.max_velocity_rad_s);
            self.peak_step_rad = self.peak_step_rad.max((w * period_s).abs());
            if let Some(last) = self.last_velocity_rad_s {
                self.peak_acceleration_ratio = self
                    .peak_acceleration_ratio
                    .max((w - last[j]).abs() / (rate.max_acceleration_rad_s2 * period_s));
            }
        }
        self.peak_lag_m = self.peak_lag_m.max(out.lag_m);
        self.last_velocity_rad_s = Some(v);
    }
}

/// A simulated hand on the device, closed loop with a teleoperator: the hand is pulled
/// toward a target and pushed back by the force the device renders. The one stepping
/// function of the scripted sessions and the live view.
#[derive(Clone, Debug, PartialEq)]
pub struct ClosedLoop {
    hand: Hand,
    force_in_device_n: Vector3<f64>,
}

impl ClosedLoop {
    /// The hand at rest at `start_in_robot` (robot frame), and the robot at rest at the
    /// configuration there (the operator has lined the arm up with the stylus).
    pub fn start<A: ArmModel + ?Sized, R: Renderer>(
        teleop: &mut Teleoperator<'_, A, R>,
        start_in_robot: &Point3<f64>,
    ) -> ClosedLoop {
        teleop.place_robot(&feasible_configuration_near(teleop.arm(), start_in_robot));
        ClosedLoop {
            hand: Hand::at(teleop.config().mapping.device_from_robot(start_in_robot)),
            force_in_device_n: Vector3::zeros(),
        }
    }

    /// One tick: the hand moves toward `target_in_robot` under the last force, then the
    /// teleoperator renders where it is.
    pub fn step<A: ArmModel + ?Sized, R: Renderer>(
        &mut self,
        teleop: &mut Teleoperator<'_, A, R>,
        target_in_robot: &Point3<f64>,
    ) -> TickOutput {
        let m = &teleop.config().mapping;
        let target = m.device_from_robot(target_in_robot);
        let dt = teleop.config().period_s;
        self.hand.step(&target, &self.force_in_device_n, dt);
        let out = teleop.tick(&self.hand.position());
        self.force_in_device_n = out.force_in_device_n;
        out
    }
}

/// Run `script` closed loop ([`ClosedLoop`]): the hand follows the script's target, the
/// teleoperator renders, and the force pushes back on the hand. The robot starts at rest
/// at the configuration of the script's start.
pub fn run<A: ArmModel + ?Sized, R: Renderer>(
    teleop: &mut Teleoperator<'_, A, R>,
    script: &Script,
) -> (Vec<TickOutput>, SessionSummary) {
    let dt = teleop.config().period_s;
    let mut closed_loop = ClosedLoop::start(teleop, &script.start_in_robot);
    let mut motion = CommandMotion::default();
    let ticks = (script.duration_s() / dt).round() as usize;
    let mut log = Vec::with_capacity(ticks);
    let (mut peak_pen, mut peak_force, mut at_limit, mut worst) = (0.0f64, 0.0f64, 0usize, 0.0f64);
    let (mut losses, mut was_contact, mut felt) = (0u32, false, false);
    let mut hold = Vec::new();
    let mut pushing_peak = 0.0f64;
    for k in 0..ticks {
        let t = k as f64 * dt;
        let (target, phase) = script.target_at(t);
        let out = closed_loop.step(teleop, &target);
        let force = out.force_in_device_n;
        let contact = out.state != ProxyState::Free;
        peak_pen = peak_pen.max(out.penetration_m);
        peak_force = peak_force.max(force.norm());
        at_limit += usize::from(contact);
        worst = worst.max(command_violation(teleop.arm(), &out.command));
        motion.observe(teleop.arm(), &out, dt);
        felt |= out.active.contains(script.surface);
        if was_contact && !contact && (phase == "hold" || phase == "slide") {
            losses += 1;
        }
        was_contact = contact;
        if phase == "hold" {
            hold.push(force.norm());
        }
        if phase == "hold" || phase == "push" {
            pushing_peak = pushing_peak.max(force.norm());
        }
        log.push(out);
    }
    // The settled force: the mean over the last fifth of the hold.
    let tail = &hold[hold.len() - hold.len() / 5..];
    let settled = tail.iter().sum::<f64>() / tail.len().max(1) as f64;
    let overshoot = if settled > 1e-9 {
        (pushing_peak - settled).max(0.0) / settled
    } else {
        0.0
    };
    let summary = SessionSummary {
        name: script.name.clone(),
        renderer: teleop.renderer().name(),
        peak_penetration_m: peak_pen,
        peak_force_n: peak_force,
        time_at_limit_s: at_limit as f64 * dt,
        worst_command_violation_rad: worst,
        contact_losses: losses,
        overshoot,
        felt_surface: felt,
        motion,
    };
    (log, summary)
}

/// The stylus path of every scripted session back to back (device frame, one sample per
/// tick), recorded closed loop with the exact renderer: the HIP stream `limen bench` and
/// the benchmarks replay. Between sessions the stylus jumps to the next start.
pub fn session_stream<A: ArmModel + ?Sized>(
    arm: &A,
    cloud: &JointLimitCloud,
    config: &crate::haptics::TickConfig,
) -> crate::Result<Vec<Point3<f64>>> {
    let mut exact = crate::haptics::ExactRenderer::new(arm, crate::haptics::ExactParams::default());
    let mut stream = Vec::new();
    for script in scripts(arm, cloud) {
        let (log, _) = run(
            &mut Teleoperator::new(arm, &mut exact, config.clone())?,
            &script,
        );
        stream.extend(log.iter().map(|t| t.hip_in_device));
    }
    Ok(stream)
}
