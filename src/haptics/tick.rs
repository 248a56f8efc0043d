//! The teleoperation tick: one call per servo period, from the stylus position to the
//! force for the device and the joint command for the robot.
//!
//! Guarantees, whatever the input (tested with adversarial property tests): the joint
//! command is finite and within every limit (the renderer keeps the proxy in the feasible
//! set, the proxy configuration is projected onto the limits, and the command follows it
//! through the [`CommandLimiter`], which keeps every joint within its velocity and
//! acceleration limits and never leaves the limits); the force is finite and no larger
//! than the device's maximum; forces switch on only after they have stayed small for a
//! few ticks and then ramp in (as CHAI3D does), so the device never kicks on start-up or
//! when input resumes; a tick never allocates.
//!
//! The operator feels what the robot does. The spring pulls the stylus toward the proxy
//! displaced by how far the arm lags behind the proxy's configuration:
//! `felt = proxy + (FK(command) - FK(target))`, with `target` the proxy configuration
//! within the limits. While the arm keeps up (every contact the demo's sessions make) the
//! lag is zero and the force is the renderer's spring alone; when the stylus outruns the
//! arm, the operator feels the arm hanging back, pulling toward where it really is.

use nalgebra::{Point3, Vector3};

use super::device::{DeviceMapping, DevicePreset};
use super::gate::ForceGate;
use super::limiter::{CommandLimiter, CommandStep};
use super::renderer::{Contact, ProxyState, Renderer};
use crate::arm::{
    home_configuration, project_to_limits, Actuated, ArmModel, JointAngles, SurfaceSet,
    MAX_CHAIN_JOINTS,
};
use crate::{Error, Result};

/// How the tick turns the proxy into a force.
#[derive(Clone, Debug, PartialEq)]
pub struct TickConfig {
    /// The device.
    pub device: DevicePreset,
    /// Device frame to robot frame.
    pub mapping: DeviceMapping,
    /// Spring between proxy and HIP, newtons per metre of stylus motion. Default: 0.5 x
    /// the device's maximum stiffness (CHAI3D's examples use 0.2 to 0.5).
    pub stiffness_n_per_m: f64,
    /// Damping on the stylus velocity, newton seconds per metre, applied only in contact.
    /// Default 0.
    pub damping_n_s_per_m: f64,
    /// Servo period, seconds. Default 0.001 (1 kHz).
    pub period_s: f64,
    /// Forces switch on once they have stayed below this for `settle_ticks`. Default 0.2 N.
    pub settle_force_n: f64,
    /// Default 3.
    pub settle_ticks: u32,
    /// Then they ramp from zero to full over this long, seconds. Default 0.25.
    pub ramp_s: f64,
}

impl TickConfig {
    /// Defaults for `device` with the youBot's mapping ([`DeviceMapping::default`]): for the
    /// built-in youBot; an arm file's arm takes [`for_arm`](Self::for_arm).
    pub fn for_device(device: DevicePreset) -> TickConfig {
        TickConfig {
            stiffness_n_per_m: 0.5 * device.max_stiffness_n_per_m,
            device,
            mapping: DeviceMapping::default(),
            damping_n_s_per_m: 0.0,
            period_s: 0.001,
            settle_force_n: 0.2,
            settle_ticks: 3,
            ramp_s: 0.25,
        }
    }

    /// Defaults for `device` with the mapping an arm file proposes (its `[device]` table);
    /// an error for a scale that is not positive and finite.
    pub fn for_arm(
        device: DevicePreset,
        defaults: &crate::arm::DeviceDefaults,
    ) -> Result<TickConfig> {
        Ok(TickConfig {
            mapping: DeviceMapping::from_defaults(defaults)?,
            ..TickConfig::for_device(device)
        })
    }

    /// Whether a stylus position is usable: finite, and finite once mapped into the robot
    /// frame (a coordinate of 1e308 is finite, and infinite after the mapping's scale).
    pub fn accepts(&self, hip_in_device: &Point3<f64>) -> bool {
        hip_in_device.coords.iter().all(|c| c.is_finite())
            && self
                .mapping
                .robot_from_device(hip_in_device)
                .coords
                .iter()
                .all(|c| c.is_finite())
    }

    /// Check the numbers against the device.
    pub fn validate(&self) -> Result<()> {
        let bad = |name, problem: String| Err(Error::InvalidParameter { name, problem });
        let d = &self.device;
        if !(self.stiffness_n_per_m.is_finite() && self.stiffness_n_per_m > 0.0) {
            return bad(
                "stiffness",
                format!(
                    "must be a positive number of N/m, got {}",
                    self.stiffness_n_per_m
                ),
            );
        }
        if self.stiffness_n_per_m > d.max_stiffness_n_per_m {
            return bad(
                "stiffness",
                format!(
                    "{} N/m is more than the {}'s maximum of {} N/m; it would be unstable",
                    self.stiffness_n_per_m, d.name, d.max_stiffness_n_per_m
                ),
            );
        }
        if !(self.damping_n_s_per_m.is_finite()
            && self.damping_n_s_per_m >= 0.0
            && self.damping_n_s_per_m <= d.max_damping_n_s_per_m)
        {
            return bad(
                "damping",
                format!(
                    "must be between 0 and the {}'s {} N s/m, got {}",
                    d.name, d.max_damping_n_s_per_m, self.damping_n_s_per_m
                ),
            );
        }
        if !(self.period_s.is_finite() && self.period_s > 0.0) {
            return bad(
                "period_s",
                format!("must be positive, got {}", self.period_s),
            );
        }
        if !(self.ramp_s.is_finite() && self.ramp_s >= 0.0) {
            return bad("ramp_s", format!("must be >= 0, got {}", self.ramp_s));
        }
        if !(self.mapping.scale.is_finite() && self.mapping.scale > 0.0) {
            return bad(
                "scale",
                format!("must be positive, got {}", self.mapping.scale),
            );
        }
        Ok(())
    }
}

/// Everything one tick produced.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct TickOutput {
    /// Tick number since start.
    pub tick: u64,
    /// Whether the input was usable (finite); when not, the command holds and the force is zero.
    pub input_valid: bool,
    /// The HIP as received, device frame, metres.
    pub hip_in_device: Point3<f64>,
    /// The HIP in the robot frame, metres.
    pub hip_in_robot: Point3<f64>,
    /// The proxy, robot frame, metres.
    pub proxy_in_robot: Point3<f64>,
    /// The force to apply, device frame, newtons.
    pub force_in_device_n: Vector3<f64>,
    /// 0 (off) to 1 (full): the start-up gate and ramp.
    pub force_scale: f64,
    /// The joint command: the limited joints in the arm's joint space (URDF values; the
    /// paper's convention for [`LevelledArm`](crate::arm::LevelledArm)), radians, within
    /// every limit, and reached from the last one within every joint's velocity and
    /// acceleration limits.
    pub command: JointAngles,
    /// The same for the robot's controller: every joint of
    /// [`ArmModel::command_joints`] in order, in the controller's convention (the youBot's
    /// q1..q5), the rest 0.
    pub command_joints_rad: [f64; MAX_CHAIN_JOINTS],
    /// The command's velocity, `(command - last command) / period`, limited joints,
    /// radians per second.
    pub command_velocity_rad_s: [f64; 4],
    /// The same for the robot's controller (held joints: 0), radians per second.
    pub command_joints_velocity_rad_s: [f64; MAX_CHAIN_JOINTS],
    /// The proxy's configuration: every moving joint of the chain in chain order (a
    /// three-joint arm's [`ArmModel::urdf_columns`], held and coupled joints at their
    /// values; a whole arm's joints), URDF values, radians; the rest 0. For a three-joint
    /// arm it is the renderer's proxy moved into the limits, the configuration the command
    /// follows; on a tick without input, the command.
    pub proxy_q_rad: [f64; MAX_CHAIN_JOINTS],
    /// The joint command the same way: every moving joint, URDF values, radians.
    pub command_rad: [f64; MAX_CHAIN_JOINTS],
    /// Whether a joint's velocity or acceleration limit held back what the robot is told:
    /// for a three-joint arm, the command limiter left the command short of the proxy's
    /// configuration; for a whole arm, the proxy itself could not keep up with the stylus.
    pub speed_limited: bool,
    /// Whether the tool's orientation is at the edge of its tolerance (an arm positioned
    /// by all joints that holds it; never for a three-joint arm, which positions a point).
    pub orientation_limited: bool,
    /// The angle between the commanded tool's orientation and the held one, radians (0
    /// where the orientation is free, and for three-joint arms).
    pub orientation_error_rad: f64,
    /// How far the arm (at the command) lags behind the proxy's configuration within the
    /// limits, robot frame, metres: `|FK(command) - FK(target)|`.
    pub lag_m: f64,
    /// Limits the proxy is in contact with.
    pub active: SurfaceSet,
    /// Renderer state.
    pub state: ProxyState,
    /// How far the HIP is beyond the proxy along the contact normal, metres (0 when free).
    pub penetration_m: f64,
}

/// The teleoperation loop's state: renderer, gate and last command.
pub struct Teleoperator<'a, A: ArmModel + ?Sized, R: Renderer> {
    arm: &'a A,
    renderer: R,
    config: TickConfig,
    tick: u64,
    gate: ForceGate,
    last_hip_in_device: Option<Point3<f64>>,
    limiter: CommandLimiter,
    started: bool,
}

impl<'a, A: ArmModel + ?Sized, R: Renderer> std::fmt::Debug for Teleoperator<'a, A, R> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Teleoperator")
            .field("renderer", &self.renderer.name())
            .field("config", &self.config)
            .field("tick", &self.tick)
            .finish_non_exhaustive()
    }
}

impl<'a, A: ArmModel + ?Sized, R: Renderer> Teleoperator<'a, A, R> {
    /// A teleoperator for `arm` with `renderer`, after checking `config`. The robot is
    /// taken to be at rest at the home configuration ([`home_configuration`]); say where
    /// it is with [`place_robot`](Self::place_robot) when it is elsewhere.
    pub fn new(arm: &'a A, renderer: R, config: TickConfig) -> Result<Self> {
        config.validate()?;
        let limiter = CommandLimiter::at_rest(arm, &home_configuration(arm), config.period_s);
        Ok(Teleoperator {
            arm,
            renderer,
            config,
            tick: 0,
            gate: ForceGate::default(),
            last_hip_in_device: None,
            limiter,
            started: false,
        })
    }

    /// The robot is at rest at `q` (actuated joints, paper convention; moved onto the
    /// limits if beyond them): the command continues from there.
    pub fn place_robot(&mut self, q: &Actuated) {
        self.limiter.reset(self.arm, q);
    }

    /// The command limiter's state: where the command is and how fast it moves.
    pub fn limiter(&self) -> &CommandLimiter {
        &self.limiter
    }

    /// The configuration.
    pub fn config(&self) -> &TickConfig {
        &self.config
    }

    /// The renderer.
    pub fn renderer(&self) -> &R {
        &self.renderer
    }

    /// Close the force gate: forces ramp in again once they have settled (after a fault
    /// or a pause).
    pub fn hold_forces(&mut self) {
        self.gate.hold();
    }

    /// Open the force gate with the ramp at zero: forces ramp in from nothing over
    /// `ramp_s`, whatever they are (used when a device resumes after a fault, while the
    /// operator may still be pushing into a limit).
    pub fn ramp_in(&mut self) {
        self.gate.ramp_in();
    }

    /// Whether a stylus position is usable: finite, and finite once mapped into the robot
    /// frame (a coordinate of 1e308 is finite, and infinite after the mapping's scale).
    pub fn accepts(&self, hip_in_device: &Point3<f64>) -> bool {
        self.config.accepts(hip_in_device)
    }

    /// One servo tick for a stylus position (device frame, metres), one period after the
    /// last.
    pub fn tick(&mut self, hip_in_device: &Point3<f64>) -> TickOutput {
        self.tick_after(hip_in_device, self.config.period_s)
    }

    /// One servo tick, `elapsed_s` of wall-clock time after the last one (a driver that
    /// sends at 500 Hz or 2 kHz, or a late packet): the start-up and resume ramps advance
    /// by that time, so that they last `ramp_s` seconds whatever the rate; the command
    /// still steps by one period (docs/protocol.md: a trajectory sampled every period).
    /// An unusable position ([`accepts`](Self::accepts)) gives a held tick with zero
    /// force, and once positions are usable again the force ramps in from zero (it does
    /// not wait for the stylus to leave a limit it is pressed into).
    pub fn tick_after(&mut self, hip_in_device: &Point3<f64>, elapsed_s: f64) -> TickOutput {
        let tick = self.tick;
        self.tick += 1;
        if !self.accepts(hip_in_device) {
            self.gate.refuse();
            return self.held(tick, hip_in_device);
        }
        let hip_in_robot = self.config.mapping.robot_from_device(hip_in_device);
        let m = self.config.mapping.clone(); // stack only: no allocation
        if !self.started {
            // Start with the proxy at the HIP, or the nearest feasible point to it.
            self.renderer.reset(&hip_in_robot);
            self.started = true;
        }
        let contact: Contact = self.renderer.update(&hip_in_robot);
        // The robot follows the proxy's configuration as fast as its joints allow.
        let target = project_to_limits(self.arm, &contact.proxy_angles.actuated());
        let step = self.limiter.step_toward(self.arm, &target);
        let lag_in_robot = lag(&self.arm.forward(&step.q_rad), &self.arm.forward(&target));
        let proxy_in_device = m.device_from_robot(&contact.proxy_in_robot);
        let felt_in_device = m.device_from_robot(&(contact.proxy_in_robot + lag_in_robot));
        let spring = (felt_in_device - hip_in_device) * self.config.stiffness_n_per_m;
        let velocity = match self.last_hip_in_device {
            Some(last) => (hip_in_device - last) / self.config.period_s,
            None => Vector3::zeros(),
        };
        self.last_hip_in_device = Some(*hip_in_device);
        let damping = if contact.state == ProxyState::Free {
            Vector3::zeros()
        } else {
            -velocity * self.config.damping_n_s_per_m
        };
        let (force, scale) = self.gate.shape(spring + damping, elapsed_s, &self.config);

        let normal_in_device = m.device_direction(&contact.normal_in_robot);
        let penetration_m = if contact.state == ProxyState::Free {
            0.0
        } else {
            ((proxy_in_device - hip_in_device).dot(&normal_in_device) * m.scale).max(0.0)
        };
        TickOutput {
            tick,
            input_valid: true,
            hip_in_device: *hip_in_device,
            hip_in_robot,
            proxy_in_robot: contact.proxy_in_robot,
            force_in_device_n: force,
            force_scale: scale,
            active: contact.active,
            state: contact.state,
            penetration_m,
            proxy_q_rad: self.moving_joints(&target),
            speed_limited: step.q_rad != target,
            ..self.command_fields(tick, hip_in_device, &step, lag_in_robot.norm())
        }
    }

    /// A tick without usable input (the watchdog, a shutdown, a non-finite stylus): no
    /// force, and the command brakes to rest at the acceleration limit and stays there.
    pub fn hold(&mut self) -> TickOutput {
        let tick = self.tick;
        self.tick += 1;
        self.hold_forces();
        let hip = self.last_hip_in_device.unwrap_or_else(Point3::origin);
        self.held(tick, &hip)
    }

    fn held(&mut self, tick: u64, hip_in_device: &Point3<f64>) -> TickOutput {
        let step = self.limiter.brake(self.arm);
        self.command_fields(tick, hip_in_device, &step, 0.0)
    }

    /// A free tick's output for `step`: the arm's position as HIP and proxy, no force.
    fn command_fields(
        &self,
        tick: u64,
        hip_in_device: &Point3<f64>,
        step: &CommandStep,
        lag_m: f64,
    ) -> TickOutput {
        let command = self.arm.angles(&step.q_rad);
        // Every limited joint's velocity: its affine row times the actuated velocities.
        let mut command_velocity_rad_s = [0.0; 4];
        let joints = self.arm.joint_count();
        for (j, w) in command_velocity_rad_s.iter_mut().enumerate().take(joints) {
            let c = self.arm.joint_affine(j).coefficients;
            let v = &step.velocity_rad_s;
            *w = c[0] * v[0] + c[1] * v[1] + c[2] * v[2];
        }
        let (mut command_joints_rad, mut command_joints_velocity_rad_s) =
            ([0.0; MAX_CHAIN_JOINTS], [0.0; MAX_CHAIN_JOINTS]);
        for ((q, w), joint) in command_joints_rad
            .iter_mut()
            .zip(command_joints_velocity_rad_s.iter_mut())
            .zip(self.arm.command_joints())
        {
            let c = joint.value.coefficients;
            let v = &step.velocity_rad_s;
            *q = joint.value.eval(&step.q_rad);
            *w = c[0] * v[0] + c[1] * v[1] + c[2] * v[2];
        }
        let at = self.arm.forward(&step.q_rad);
        let command_rad = self.moving_joints(&step.q_rad);
        TickOutput {
            tick,
            input_valid: false,
            hip_in_device: *hip_in_device,
            hip_in_robot: at,
            proxy_in_robot: at,
            force_in_device_n: Vector3::zeros(),
            force_scale: 0.0,
            command,
            command_joints_rad,
            command_velocity_rad_s,
            command_joints_velocity_rad_s,
            lag_m,
            active: SurfaceSet::EMPTY,
            state: ProxyState::Free,
            penetration_m: 0.0,
            proxy_q_rad: command_rad,
            command_rad,
            speed_limited: false,
            orientation_limited: false,
            orientation_error_rad: 0.0,
        }
    }

    /// Every moving joint of the chain at `q` ([`ArmModel::urdf_columns`]), URDF values,
    /// radians; the rest 0.
    fn moving_joints(&self, q: &Actuated) -> [f64; MAX_CHAIN_JOINTS] {
        let mut out = [0.0; MAX_CHAIN_JOINTS];
        for (v, column) in out.iter_mut().zip(self.arm.urdf_columns()) {
            *v = column.value.eval(q);
        }
        out
    }
}

/// How far the arm at the command (`at_command`) lags the point it is to reach
/// (`at_target`), robot frame, metres; zero where either is not finite.
pub(crate) fn lag(at_command: &Point3<f64>, at_target: &Point3<f64>) -> Vector3<f64> {
    let lag = at_command - at_target;
    if lag.iter().all(|x| x.is_finite()) {
        lag
    } else {
        Vector3::zeros()
    }
}

/// Check a command against every limit (for tests and logs): the largest violation, radians.
pub fn command_violation<A: ArmModel + ?Sized>(arm: &A, command: &JointAngles) -> f64 {
    let q = command.actuated();
    arm.limits()
        .iter()
        .map(|l| -arm.slack(l, &q))
        .fold(0.0, f64::max)
}

impl<'a, A: ArmModel + ?Sized, R: Renderer> Teleoperator<'a, A, R> {
    /// The arm.
    pub fn arm(&self) -> &'a A {
        self.arm
    }
}
