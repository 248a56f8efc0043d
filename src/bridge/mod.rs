//! The haptic bridge: limen between a device driver and the robot's controller, over UDP.
//!
//! [`protocol`] is the wire format (specified in docs/protocol.md, with a C header in
//! `include/limen_protocol.h`); [`run`] is the real-time loop.

pub mod protocol;
mod server;

pub use protocol::JOINT_SLOTS;
pub use server::{run, BridgeConfig, Stats, STATS_NAMES};
