//! A recorded stylus from a ROS 2 bag: `geometry_msgs/msg/PoseStamped` or `PointStamped`
//! on one topic of an MCAP file, resampled onto the servo ticks.

use std::path::Path;

use nalgebra::Point3;

use super::messages;
use crate::{Error, Result};

/// How the recorded stylus's axes are laid out.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Default)]
pub enum DeviceFrame {
    /// OpenHaptics' (limen's device frame): x to the operator's right, y up, z towards the
    /// operator; metres.
    #[default]
    OpenHaptics,
    /// REP 103 on the device's base: x forward (towards the operator), y left (the
    /// operator's right), z up; metres. Read as OpenHaptics' `(y, z, x)`.
    Ros,
}

impl DeviceFrame {
    /// The frame of a name (`openhaptics`, `ros`).
    pub fn from_name(name: &str) -> Option<DeviceFrame> {
        match name {
            "openhaptics" => Some(DeviceFrame::OpenHaptics),
            "ros" => Some(DeviceFrame::Ros),
            _ => None,
        }
    }

    /// A position in this frame, in limen's device frame.
    pub fn to_device(self, p: Point3<f64>) -> Point3<f64> {
        match self {
            DeviceFrame::OpenHaptics => p,
            DeviceFrame::Ros => Point3::new(p.y, p.z, p.x),
        }
    }
}

/// The bytes every MCAP file begins (and ends) with.
const MAGIC: &[u8] = b"\x89MCAP0\r\n";

/// The types a stylus topic may carry.
const STYLUS_TYPES: [&str; 2] = [messages::POSE_STAMPED.name, messages::POINT_STAMPED.name];

/// The stylus positions on `topic` of the bag at `path`, one per servo tick of
/// `period_s`: the ticks start at the first message's log time, and each takes the latest
/// message at or before it. Every problem (not an MCAP file, truncated, no such topic,
/// another type or encoding on it, a message that does not decode) is an error naming the
/// topic and what was found.
pub fn read_stylus(
    path: &Path,
    topic: &str,
    frame: DeviceFrame,
    period_s: f64,
) -> Result<Vec<Point3<f64>>> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    let bad = |problem: String| Error::format(path, problem);
    if !bytes.starts_with(MAGIC) {
        return Err(bad(
            "not an MCAP file (it does not begin with MCAP's magic bytes); a ROS 2 bag's .mcap file is expected".into(),
        ));
    }
    let stream = mcap::MessageStream::new(&bytes).map_err(|e| {
        bad(format!(
            "not an MCAP file ({e}); a ROS 2 bag's .mcap file is expected"
        ))
    })?;
    let mut topics: Vec<(String, String)> = Vec::new();
    let mut samples: Vec<(u64, Point3<f64>)> = Vec::new();
    for (n, message) in stream.enumerate() {
        let message = message.map_err(|e| match e {
            mcap::McapError::UnsupportedCompression(c) => bad(format!(
                "its chunks are compressed with `{c}`, which this build of limen does not read; convert the bag to uncompressed chunks first (`ros2 bag convert`, or `mcap convert --compression none`)"
            )),
            e => bad(format!(
                "the bag is truncated or damaged after {n} messages ({e}); was the recording stopped before it was closed?"
            )),
        })?;
        let channel = &message.channel;
        let schema = channel.schema.as_deref();
        let type_name = schema.map_or("(no schema)", |s| s.name.as_str());
        if !topics.iter().any(|(t, _)| *t == channel.topic) {
            topics.push((channel.topic.clone(), type_name.to_string()));
        }
        if channel.topic != topic {
            continue;
        }
        let schema_encoding = schema.map_or("(none)", |s| s.encoding.as_str());
        if channel.message_encoding != "cdr" || schema_encoding != "ros2msg" {
            return Err(bad(format!(
                "topic `{topic}` is encoded as `{}` with schema encoding `{schema_encoding}`: limen reads ROS 2 messages (`cdr` with `ros2msg` schemas)",
                channel.message_encoding
            )));
        }
        let known = STYLUS_TYPES
            .iter()
            .any(|t| *t == type_name || t.replace("/msg/", "/") == type_name);
        if !known {
            return Err(bad(format!(
                "topic `{topic}` carries `{type_name}`; a stylus topic carries {} or {}",
                STYLUS_TYPES[0], STYLUS_TYPES[1]
            )));
        }
        let p = messages::stamped_position(&message.data).map_err(|e| {
            bad(format!(
                "topic `{topic}`: message {} ({type_name}) does not decode: {e}",
                samples.len()
            ))
        })?;
        samples.push((message.log_time, frame.to_device(p)));
    }
    if samples.is_empty() {
        let found: Vec<String> = topics.iter().map(|(t, ty)| format!("{t} ({ty})")).collect();
        return Err(bad(format!(
            "no messages on topic `{topic}`; the bag has {}",
            if found.is_empty() {
                "no messages".to_string()
            } else {
                found.join(", ")
            }
        )));
    }
    samples.sort_by_key(|(t, _)| *t);
    let period_ns = (period_s * 1e9).round().max(1.0) as u64;
    let (first, last) = (samples[0].0, samples[samples.len() - 1].0);
    let ticks = (last - first) / period_ns + 1;
    let mut out = Vec::with_capacity(ticks as usize);
    let mut next = 0;
    for k in 0..ticks {
        let t = first + k * period_ns;
        while next + 1 < samples.len() && samples[next + 1].0 <= t {
            next += 1;
        }
        out.push(samples[next].1);
    }
    Ok(out)
}
