//! The haptic bridge: limen between a device driver and the robot's controller, over UDP.
//!
//! [`protocol`] is the wire format (specified in docs/protocol.md, with a C header in
//! `include/limen_protocol.h`); [`Key`] and [`Authenticator`] tag and check every datagram
//! with a pre-shared key; [`run`] is the real-time loop.

pub mod client;
mod key;
mod monitor;
pub mod protocol;
mod server;

pub use key::{random_bytes, Authenticator, Key, KEY_ENV, KEY_LEN, TAG_LEN};
pub use monitor::{Monitor, RecordedTick};
pub use protocol::JOINT_SLOTS;
pub use server::{run, run_monitored, BridgeConfig, Stats, STATS_NAMES};
