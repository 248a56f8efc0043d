//! The force's last stage, shared by every tick: a force that is not finite becomes zero,
//! it is clamped to the device's maximum, and it switches on only after it has stayed
//! small for a few ticks, then ramps in over `ramp_s` seconds (as CHAI3D does), so that
//! the device never kicks on start-up or when input resumes.

use nalgebra::Vector3;

use super::tick::TickConfig;

/// The start-up gate and ramp.
#[derive(Copy, Clone, Debug, Default, PartialEq)]
pub(crate) struct ForceGate {
    quiet_ticks: u32,
    open: bool,
    ramp: f64,
}

impl ForceGate {
    /// Close the gate: forces ramp in again once they have settled.
    pub(crate) fn hold(&mut self) {
        *self = ForceGate::default();
    }

    /// Open the gate with the ramp at zero: forces ramp in from nothing.
    pub(crate) fn ramp_in(&mut self) {
        *self = ForceGate {
            open: true,
            ..ForceGate::default()
        };
    }

    /// An unusable input: an open gate ramps in again from zero, a closed one stays closed.
    pub(crate) fn refuse(&mut self) {
        if self.open {
            self.ramp_in();
        } else {
            self.hold();
        }
    }

    /// The force to send for `force` (spring and damping, device frame, newtons),
    /// `elapsed_s` after the last tick, and the scale applied (0 to 1).
    pub(crate) fn shape(
        &mut self,
        force: Vector3<f64>,
        elapsed_s: f64,
        config: &TickConfig,
    ) -> (Vector3<f64>, f64) {
        let mut force = if force.iter().all(|f| f.is_finite()) {
            force
        } else {
            Vector3::zeros()
        };
        let magnitude = force.norm();
        let max = config.device.max_force_n;
        if magnitude > max {
            force *= max / magnitude;
        }
        if !self.open {
            if force.norm() < config.settle_force_n {
                self.quiet_ticks += 1;
            } else {
                self.quiet_ticks = 0;
            }
            if self.quiet_ticks >= config.settle_ticks {
                self.open = true;
            }
        } else if self.ramp < 1.0 {
            let elapsed_s = if elapsed_s.is_finite() && elapsed_s > 0.0 {
                elapsed_s
            } else {
                0.0
            };
            let rate = if config.ramp_s > 0.0 {
                elapsed_s / config.ramp_s
            } else {
                1.0
            };
            self.ramp = (self.ramp + rate).min(1.0);
        }
        let scale = if self.open { self.ramp } else { 0.0 };
        (force * scale, scale)
    }
}
