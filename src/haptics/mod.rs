//! Stage 3 of the paper: haptic rendering of the local joint-limit cloud, and the
//! teleoperation tick around it.
//!
//! [`CloudRenderer`] is the paper's method, a Ryden-Chizeck proxy on the local cloud;
//! [`ExactRenderer`] needs no samples and is the ground truth it is measured against
//! ([`accuracy`]). [`Teleoperator`] turns either into a force for the device and a safe
//! joint command for the robot, once per servo tick; the [`CommandLimiter`] between the
//! proxy and the robot keeps that command within every joint's velocity and acceleration.

pub mod accuracy;
mod base;
mod box_limiter;
mod choice;
mod device;
mod exact;
mod gate;
mod joint_space;
mod limiter;
mod local_points;
mod offset;
mod planes;
mod proxy;
mod renderer;
mod servo;
mod thin;
mod tick;
mod whole_tick;

pub use base::base_range;
pub use box_limiter::BoxLimiter;
pub use choice::RendererChoice;
pub use device::{DeviceMapping, DevicePreset};
pub use exact::{ExactParams, ExactRenderer};
pub use joint_space::{JointContact, JointSpaceParams, JointSpaceProxy};
pub use limiter::{CommandLimiter, CommandStep};
pub use offset::{base_angles, base_limit, offset_positions, outward_normal_at, outward_normals};
pub use proxy::{CloudRenderer, Neighbourhood, ProxyParams};
pub use renderer::{Contact, ProxyState, Renderer};
pub use servo::Servo;
pub use thin::{thin_by_spacing, SAME_TURN_RAD};
pub use tick::{command_violation, Teleoperator, TickConfig, TickOutput};
pub use whole_tick::{WholeArmTeleoperator, WholeTickOutput};
