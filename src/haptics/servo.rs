//! What the bridge's real-time loop drives: a teleoperation tick of either kind, the
//! three-joint [`Teleoperator`] (any renderer) or the [`WholeArmTeleoperator`], seen
//! through one [`TickOutput`].

use nalgebra::Point3;

use super::renderer::Renderer;
use super::tick::{Teleoperator, TickOutput};
use super::whole_tick::{WholeArmTeleoperator, WholeTickOutput};
use crate::arm::{ArmModel, JointAngles, MAX_CHAIN_JOINTS};

/// A teleoperation tick as the bridge uses it. Never allocates.
pub trait Servo {
    /// Whether a stylus position is usable ([`TickConfig::accepts`](super::TickConfig::accepts)).
    fn accepts(&self, hip_in_device: &Point3<f64>) -> bool;
    /// One tick, `elapsed_s` after the last.
    fn tick_after(&mut self, hip_in_device: &Point3<f64>, elapsed_s: f64) -> TickOutput;
    /// A tick without input: no force, the command brakes or holds.
    fn hold(&mut self) -> TickOutput;
    /// Close the force gate.
    fn hold_forces(&mut self);
    /// Open the force gate with the ramp at zero.
    fn ramp_in(&mut self);
    /// Whether the command is at rest.
    fn at_rest(&self) -> bool;
    /// How many joints the robot's command carries (the protocol's `joint_count`).
    fn command_joint_count(&self) -> usize;
    /// The reply's four `theta_rad`: the youBot's paper angles, another three-joint arm's
    /// limited joints, a whole arm's first four joints (URDF values).
    fn reply_angles(&self, out: &TickOutput) -> [f64; 4];
}

impl<A: ArmModel + ?Sized, R: Renderer> Servo for Teleoperator<'_, A, R> {
    fn accepts(&self, hip_in_device: &Point3<f64>) -> bool {
        Teleoperator::accepts(self, hip_in_device)
    }

    fn tick_after(&mut self, hip_in_device: &Point3<f64>, elapsed_s: f64) -> TickOutput {
        Teleoperator::tick_after(self, hip_in_device, elapsed_s)
    }

    fn hold(&mut self) -> TickOutput {
        Teleoperator::hold(self)
    }

    fn hold_forces(&mut self) {
        Teleoperator::hold_forces(self)
    }

    fn ramp_in(&mut self) {
        Teleoperator::ramp_in(self)
    }

    fn at_rest(&self) -> bool {
        self.limiter().velocity_rad_s().iter().all(|v| *v == 0.0)
    }

    fn command_joint_count(&self) -> usize {
        self.arm().command_joints().len()
    }

    fn reply_angles(&self, out: &TickOutput) -> [f64; 4] {
        self.arm().paper_angles(&out.command.actuated()).theta_rad
    }
}

impl WholeTickOutput {
    /// The same tick as a [`TickOutput`], nothing dropped: `command` holds the first four
    /// joints (URDF values), `command_rad` and `proxy_q_rad` every joint, `command_joints_rad`
    /// every joint in the controller's convention, `active` the joint limits as
    /// [`WholeArm::surfaces`](crate::arm::WholeArm::surfaces) numbers them (joint k's lower
    /// end code 2k, its upper end 2k + 1).
    pub fn to_tick_output(&self) -> TickOutput {
        let mut theta_rad = [0.0; 4];
        theta_rad.copy_from_slice(&self.command_rad[..4]);
        let mut velocity = [0.0; 4];
        velocity.copy_from_slice(&self.command_velocity_rad_s[..4]);
        TickOutput {
            tick: self.tick,
            input_valid: self.input_valid,
            hip_in_device: self.hip_in_device,
            hip_in_robot: self.hip_in_robot,
            proxy_in_robot: self.proxy_in_robot,
            force_in_device_n: self.force_in_device_n,
            force_scale: self.force_scale,
            command: JointAngles { theta_rad },
            command_joints_rad: self.command_driver_rad,
            command_velocity_rad_s: velocity,
            command_joints_velocity_rad_s: self.command_driver_velocity_rad_s,
            lag_m: self.lag_m,
            active: self.active,
            state: self.state,
            penetration_m: self.penetration_m,
            proxy_q_rad: self.proxy_q_rad,
            command_rad: self.command_rad,
            speed_limited: self.speed_limited,
            orientation_limited: self.orientation_limited,
            orientation_error_rad: self.orientation_error_rad,
        }
    }
}

impl Servo for WholeArmTeleoperator<'_> {
    fn accepts(&self, hip_in_device: &Point3<f64>) -> bool {
        self.config().accepts(hip_in_device)
    }

    fn tick_after(&mut self, hip_in_device: &Point3<f64>, elapsed_s: f64) -> TickOutput {
        WholeArmTeleoperator::tick_after(self, hip_in_device, elapsed_s).to_tick_output()
    }

    fn hold(&mut self) -> TickOutput {
        WholeArmTeleoperator::hold(self).to_tick_output()
    }

    fn hold_forces(&mut self) {
        WholeArmTeleoperator::hold_forces(self)
    }

    fn ramp_in(&mut self) {
        WholeArmTeleoperator::ramp_in(self)
    }

    fn at_rest(&self) -> bool {
        self.limiter().at_rest_now()
    }

    fn command_joint_count(&self) -> usize {
        self.arm().dof().min(MAX_CHAIN_JOINTS)
    }

    fn reply_angles(&self, out: &TickOutput) -> [f64; 4] {
        out.command.theta_rad
    }
}
