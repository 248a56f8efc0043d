//! The teleoperation tick for an arm positioned by all of its joints: the stylus mapped
//! into the robot frame, the [`JointSpaceProxy`] moved toward it (within every joint's
//! range, velocity and acceleration limits), the joint command the proxy's configuration
//! (through the [`BoxLimiter`] as a guard, which a proxy within those limits passes
//! unchanged), and the spring from the stylus to the proxy's point as the force (with the
//! same damping, clamp, start-up gate and ramp as the three-joint
//! [`Teleoperator`](super::Teleoperator)).
//!
//! Guarantees, whatever the input: every joint of the command within its range, velocity
//! and acceleration limits, held joints where the arm file holds them; the commanded
//! tool's orientation within its tolerance when held; the force finite and no larger than
//! the device's maximum; a hold brakes the proxy, and so the command, to rest; no
//! allocation.

use nalgebra::{Point3, Vector3};

use super::box_limiter::BoxLimiter;
use super::gate::ForceGate;
#[cfg(doc)]
use super::joint_space::JointContact;
use super::joint_space::{JointSpaceParams, JointSpaceProxy};
use super::renderer::ProxyState;
use super::tick::{lag, TickConfig};
use crate::arm::{ChainConfiguration, SurfaceSet, WholeArm};
use crate::{Error, Result};

/// Everything one whole-arm tick produced.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct WholeTickOutput {
    /// Tick number since start.
    pub tick: u64,
    /// Whether the input was usable (finite); when not, the command holds and the force
    /// is zero.
    pub input_valid: bool,
    /// The HIP as received, device frame, metres.
    pub hip_in_device: Point3<f64>,
    /// The HIP in the robot frame, metres.
    pub hip_in_robot: Point3<f64>,
    /// The proxy's point, robot frame, metres.
    pub proxy_in_robot: Point3<f64>,
    /// The force to apply, device frame, newtons.
    pub force_in_device_n: Vector3<f64>,
    /// 0 (off) to 1 (full): the start-up gate and ramp.
    pub force_scale: f64,
    /// The proxy's configuration: every moving joint in chain order
    /// ([`WholeArm::joints`]), URDF values, radians; entries past the arm's joints are 0.
    pub proxy_q_rad: ChainConfiguration,
    /// The joint command: the proxy's configuration (which moves within every joint's
    /// range, velocity and acceleration limits; the [`BoxLimiter`] guards them), the same
    /// joints.
    pub command_rad: ChainConfiguration,
    /// The same in the robot controller's convention (`driver_sign`, `driver_offset_deg`).
    pub command_driver_rad: ChainConfiguration,
    /// The command's velocity over the tick, radians per second.
    pub command_velocity_rad_s: ChainConfiguration,
    /// The same in the controller's convention (`driver_sign` applied).
    pub command_driver_velocity_rad_s: ChainConfiguration,
    /// How far the arm at the command lags the proxy's point, robot frame, metres (0 but
    /// for rounding: the command is the proxy's configuration).
    pub lag_m: f64,
    /// Joints at an end of their range holding the proxy back (empty while free), as
    /// [`WholeArm::surfaces`] names them.
    pub active: SurfaceSet,
    /// Whether a joint's velocity or acceleration limit held the proxy back (the stylus
    /// moved faster, or turned harder, than the arm can follow).
    pub speed_limited: bool,
    /// Whether the tool's orientation is at the edge of its tolerance.
    pub orientation_limited: bool,
    /// Angle between the commanded tool's orientation and the held one, radians (0 when
    /// the orientation is free).
    pub orientation_error_rad: f64,
    /// `free` while the proxy reaches the stylus, else `contact`.
    pub state: ProxyState,
    /// How far the stylus is beyond what it feels, robot frame, metres (0 when free): its
    /// distance from the felt point ([`JointContact::felt_in_robot`]), the three-joint
    /// tick's depth along the normal where there is no surface.
    pub penetration_m: f64,
}

/// The whole-arm teleoperation loop's state.
#[derive(Debug)]
pub struct WholeArmTeleoperator<'a> {
    proxy: JointSpaceProxy<'a>,
    limiter: BoxLimiter,
    config: TickConfig,
    tick: u64,
    gate: ForceGate,
    last_hip_in_device: Option<Point3<f64>>,
}

impl<'a> WholeArmTeleoperator<'a> {
    /// A teleoperator for `arm`, the robot at rest at home, after checking `config` and
    /// `params` (their periods must agree).
    pub fn new(
        arm: &'a WholeArm,
        params: JointSpaceParams,
        config: TickConfig,
    ) -> Result<WholeArmTeleoperator<'a>> {
        config.validate()?;
        if (params.period_s - config.period_s).abs() > 1e-12 {
            return Err(Error::InvalidParameter {
                name: "period_s",
                problem: format!(
                    "the proxy's period ({} s) and the tick's ({} s) must be the same",
                    params.period_s, config.period_s
                ),
            });
        }
        Ok(WholeArmTeleoperator {
            limiter: BoxLimiter::at_rest(arm, arm.home(), config.period_s),
            proxy: JointSpaceProxy::new(arm, params)?,
            config,
            tick: 0,
            gate: ForceGate::default(),
            last_hip_in_device: None,
        })
    }

    /// Close the force gate: forces ramp in again once they have settled.
    pub fn hold_forces(&mut self) {
        self.gate.hold();
    }

    /// Open the force gate with the ramp at zero (a device resuming after a fault).
    pub fn ramp_in(&mut self) {
        self.gate.ramp_in();
    }

    /// The robot is at rest at `q` (moved into the limits): the proxy and the command
    /// continue from there.
    pub fn place_robot(&mut self, q: &ChainConfiguration) {
        self.proxy.place(q);
        self.limiter.reset(self.proxy.arm(), q);
    }

    /// The command limiter: where the command is and how fast it moves.
    pub fn limiter(&self) -> &BoxLimiter {
        &self.limiter
    }

    /// The configuration.
    pub fn config(&self) -> &TickConfig {
        &self.config
    }

    /// The proxy.
    pub fn proxy(&self) -> &JointSpaceProxy<'a> {
        &self.proxy
    }

    /// The arm.
    pub fn arm(&self) -> &'a WholeArm {
        self.proxy.arm()
    }

    /// One servo tick for a stylus position (device frame, metres), one period after the
    /// last.
    pub fn tick(&mut self, hip_in_device: &Point3<f64>) -> WholeTickOutput {
        self.tick_after(hip_in_device, self.config.period_s)
    }

    /// One servo tick, `elapsed_s` of wall-clock time after the last (the ramps advance by
    /// it). An unusable position ([`TickConfig::accepts`]) gives a held tick with zero
    /// force, and the force ramps in again once positions are usable.
    pub fn tick_after(&mut self, hip_in_device: &Point3<f64>, elapsed_s: f64) -> WholeTickOutput {
        let tick = self.tick;
        self.tick += 1;
        if !self.config.accepts(hip_in_device) {
            self.gate.refuse();
            return self.held(tick, hip_in_device);
        }
        let m = &self.config.mapping;
        let hip_in_robot = m.robot_from_device(hip_in_device);
        let contact = self.proxy.update(&hip_in_robot);
        // The robot follows the proxy's configuration: the proxy moves within the joints'
        // limits, so the limiter passes it on (to rounding).
        let arm = self.proxy.arm();
        self.limiter.step_toward(arm, &contact.q_rad);
        let command = *self.limiter.q_rad();
        // The proxy's point is FK of its configuration already; where the command keeps up
        // (it equals that configuration) the lag is zero without another FK.
        let lag_in_robot = if command == contact.q_rad {
            Vector3::zeros()
        } else {
            lag(&arm.point_in_root(&command), &contact.proxy_in_robot)
        };
        let felt_in_device = m.device_from_robot(&(contact.felt_in_robot + lag_in_robot));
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
        // As the three-joint tick's: the stylus's depth beyond what it feels, robot frame.
        // With no surface, the depth along the spring: its distance from the felt point.
        let penetration_m = if contact.state == ProxyState::Free {
            0.0
        } else {
            (contact.felt_in_robot - hip_in_robot).norm()
        };
        WholeTickOutput {
            tick,
            input_valid: true,
            hip_in_device: *hip_in_device,
            hip_in_robot,
            proxy_in_robot: contact.proxy_in_robot,
            force_in_device_n: force,
            force_scale: scale,
            proxy_q_rad: contact.q_rad,
            command_rad: command,
            command_driver_rad: arm.driver_values(&command),
            command_velocity_rad_s: *self.limiter.velocity_rad_s(),
            command_driver_velocity_rad_s: arm.driver_rates(self.limiter.velocity_rad_s()),
            lag_m: lag_in_robot.norm(),
            speed_limited: contact.speed_limited,
            // The limits holding the proxy back: none while it reaches the stylus (a joint
            // may rest at an end of its range while the others follow).
            active: if contact.state == ProxyState::Free {
                SurfaceSet::EMPTY
            } else {
                contact.active
            },
            orientation_limited: contact.orientation_limited,
            orientation_error_rad: if command == contact.q_rad {
                contact.orientation_error_rad
            } else {
                self.proxy.orientation_error_at(&command)
            },
            state: contact.state,
            penetration_m,
        }
    }

    /// A tick without usable input (the watchdog, a shutdown): no force, the command
    /// holds where it is.
    pub fn hold(&mut self) -> WholeTickOutput {
        let tick = self.tick;
        self.tick += 1;
        self.gate.hold();
        let hip = self.last_hip_in_device.unwrap_or_else(Point3::origin);
        self.held(tick, &hip)
    }

    fn held(&mut self, tick: u64, hip_in_device: &Point3<f64>) -> WholeTickOutput {
        let arm = self.proxy.arm();
        self.proxy.brake();
        let proxy_q = *self.proxy.configuration();
        self.limiter.step_toward(arm, &proxy_q);
        let q = *self.limiter.q_rad();
        let at = arm.point_in_root(&q);
        WholeTickOutput {
            tick,
            input_valid: false,
            hip_in_device: *hip_in_device,
            hip_in_robot: at,
            proxy_in_robot: at,
            force_in_device_n: Vector3::zeros(),
            force_scale: 0.0,
            proxy_q_rad: proxy_q,
            command_rad: q,
            command_driver_rad: arm.driver_values(&q),
            command_velocity_rad_s: *self.limiter.velocity_rad_s(),
            command_driver_velocity_rad_s: arm.driver_rates(self.limiter.velocity_rad_s()),
            lag_m: 0.0,
            active: SurfaceSet::EMPTY,
            orientation_limited: false,
            speed_limited: false,
            orientation_error_rad: self.proxy.orientation_error_at(&q),
            state: ProxyState::Free,
            penetration_m: 0.0,
        }
    }
}
