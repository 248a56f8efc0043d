//! ROS 2 sessions in and out, as MCAP bags (rosbag2's default storage): a session recorded
//! with standard messages (docs/ROS.md), and a recorded stylus replayed.

pub mod cdr;
pub mod messages;
mod record;
mod replay;

pub use record::{BagArm, SessionBag, DEVICE_FRAME, TF_EVERY_TICKS};
pub use replay::{read_stylus, DeviceFrame};
