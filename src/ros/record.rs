//! A session as a ROS 2 bag: an MCAP file (rosbag2's default storage, profile `ros2`)
//! with every message in CDR and its `ros2msg` schema. docs/ROS.md lists the topics.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use mcap::records::MessageHeader;
use nalgebra::{Isometry3, Translation3, UnitQuaternion};

use super::messages::{self, LimitState, MessageType, Stamp};
use crate::arm::Chain;
use crate::haptics::{DeviceMapping, TickOutput};
use crate::{Error, Result};

/// The device's frame in a recording.
pub const DEVICE_FRAME: &str = "haptic_device";

/// `/tf` carries the arm's moving links every this many ticks (100 Hz at 1 kHz).
pub const TF_EVERY_TICKS: u64 = 10;

/// What a recording needs of the arm.
#[derive(Clone, Copy, Debug)]
pub struct BagArm<'a> {
    /// The URDF's text (`/robot_description`).
    pub urdf: &'a str,
    /// The chain from the root link to the tip (`/tf_static`, `/tf`).
    pub chain: &'a Chain,
    /// The stylus's mapping into the robot frame (`/tf_static`: the device frame).
    pub mapping: &'a DeviceMapping,
}

/// The topics, in the order their channels are made.
#[derive(Clone, Copy)]
enum Topic {
    RobotDescription,
    TfStatic,
    Tf,
    Cloud,
    SurfaceLabels,
    Session,
    Stylus,
    StylusInRobot,
    Proxy,
    Force,
    JointStates,
    ProxyJointStates,
    Limits,
}

const TOPICS: [(Topic, &str, MessageType, bool); 13] = [
    (
        Topic::RobotDescription,
        "/robot_description",
        messages::STRING,
        true,
    ),
    (Topic::TfStatic, "/tf_static", messages::TF_MESSAGE, true),
    (Topic::Tf, "/tf", messages::TF_MESSAGE, false),
    (Topic::Cloud, "/limen/cloud", messages::POINT_CLOUD2, true),
    (
        Topic::SurfaceLabels,
        "/limen/surface_labels",
        messages::STRING,
        true,
    ),
    (Topic::Session, "/limen/session", messages::STRING, false),
    (
        Topic::Stylus,
        "/limen/stylus",
        messages::POINT_STAMPED,
        false,
    ),
    (
        Topic::StylusInRobot,
        "/limen/stylus_in_robot",
        messages::POINT_STAMPED,
        false,
    ),
    (Topic::Proxy, "/limen/proxy", messages::POINT_STAMPED, false),
    (
        Topic::Force,
        "/limen/force",
        messages::WRENCH_STAMPED,
        false,
    ),
    (
        Topic::JointStates,
        "/joint_states",
        messages::JOINT_STATE,
        false,
    ),
    (
        Topic::ProxyJointStates,
        "/limen/proxy_joint_states",
        messages::JOINT_STATE,
        false,
    ),
    (
        Topic::Limits,
        "/limen/limits",
        messages::LIMIT_STATE_TYPE,
        false,
    ),
];

/// The QoS rosbag2 records for a latched topic (transient local), so that a replay
/// (`ros2 bag play`) latches it again.
const LATCHED_QOS: &str = "- history: 3\n  depth: 0\n  reliability: 1\n  durability: 1\n  deadline:\n    sec: 2147483647\n    nsec: 4294967295\n  lifespan:\n    sec: 2147483647\n    nsec: 4294967295\n  liveliness: 1\n  liveliness_lease_duration:\n    sec: 2147483647\n    nsec: 4294967295\n  avoid_ros_namespace_conventions: false\n";

/// A session being recorded. Written to a temporary file beside the destination and
/// renamed by [`finish`](Self::finish): a recording is whole or absent.
pub struct SessionBag {
    out: Option<mcap::Writer<BufWriter<File>>>,
    /// Each topic's channel, made at its first message (a bag lists only the topics it
    /// has), and each schema's id.
    channels: [Option<u16>; TOPICS.len()],
    schemas: BTreeMap<&'static str, u16>,
    sequence: u32,
    temp: PathBuf,
    path: PathBuf,
    root: String,
    /// Per moving joint of the chain: its joint (index in the chain), parent and child
    /// frame.
    moving: Vec<(usize, String, String)>,
    chain: Chain,
}

impl std::fmt::Debug for SessionBag {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SessionBag")
            .field("path", &self.path)
            .finish_non_exhaustive()
    }
}

fn mcap_error(path: &Path, e: mcap::McapError) -> Error {
    Error::format(path, format!("cannot write the bag: {e}"))
}

impl SessionBag {
    /// Start a recording at `path` of a session of `arm`, with `/robot_description` and
    /// `/tf_static` at `start_ns`.
    pub fn create(path: &Path, arm: &BagArm<'_>, start_ns: u64) -> Result<SessionBag> {
        let name = path
            .file_name()
            .ok_or_else(|| Error::format(path, "a recording needs a file name (FILE.mcap)"))?;
        let temp = path.with_file_name(format!(
            ".{}.{}.partial",
            name.to_string_lossy(),
            std::process::id()
        ));
        let file = File::create(&temp).map_err(|e| Error::io(&temp, e))?;
        let options = mcap::WriteOptions::new()
            .profile("ros2")
            .library(concat!("limen ", env!("CARGO_PKG_VERSION")))
            .compression(None);
        let out = options
            .create(BufWriter::new(file))
            .map_err(|e| mcap_error(path, e))?;
        let chain = arm.chain.clone();
        let mut parent = chain.root_link.clone();
        let mut moving = Vec::new();
        let mut fixed = Vec::new();
        for (k, j) in chain.joints.iter().enumerate() {
            if j.moves() {
                moving.push((k, parent.clone(), j.child_link.clone()));
            } else {
                fixed.push((parent.clone(), j.child_link.clone(), j.origin));
            }
            parent = j.child_link.clone();
        }
        let mut bag = SessionBag {
            out: Some(out),
            channels: [None; TOPICS.len()],
            schemas: BTreeMap::new(),
            sequence: 0,
            temp,
            path: path.to_path_buf(),
            root: chain.root_link.clone(),
            moving,
            chain,
        };
        bag.write(
            Topic::RobotDescription,
            start_ns,
            &messages::string(arm.urdf),
        )?;
        // The device frame: where the device's origin lands, with its axes; the mapping's
        // scale is not a rigid transform, so the stylus is also given in the robot frame.
        let m = arm.mapping;
        let rotation = UnitQuaternion::from_matrix(&m.rotation);
        let device = Isometry3::from_parts(Translation3::from(m.offset_in_robot_m), rotation);
        let root = bag.root.clone();
        let mut statics: Vec<(&str, &str, Isometry3<f64>)> =
            vec![(root.as_str(), DEVICE_FRAME, device)];
        statics.extend(fixed.iter().map(|(p, c, t)| (p.as_str(), c.as_str(), *t)));
        bag.write(
            Topic::TfStatic,
            start_ns,
            &messages::tf_message(start_ns, &statics),
        )?;
        Ok(bag)
    }

    /// The channel of `topic`, made (with its schema) the first time.
    fn channel(&mut self, topic: Topic) -> Result<u16> {
        if let Some(id) = self.channels[topic as usize] {
            return Ok(id);
        }
        let (_, name, ty, latched) = TOPICS[topic as usize];
        let out = self
            .out
            .as_mut()
            .expect("a bag being written has its writer");
        let schema = match self.schemas.get(ty.name) {
            Some(id) => *id,
            None => {
                let id = out
                    .add_schema(ty.name, "ros2msg", ty.schema().as_bytes())
                    .map_err(|e| mcap_error(&self.path, e))?;
                self.schemas.insert(ty.name, id);
                id
            }
        };
        let mut metadata = BTreeMap::new();
        if latched {
            metadata.insert("offered_qos_profiles".to_string(), LATCHED_QOS.to_string());
        }
        let id = out
            .add_channel(schema, name, "cdr", &metadata)
            .map_err(|e| mcap_error(&self.path, e))?;
        self.channels[topic as usize] = Some(id);
        Ok(id)
    }

    fn write(&mut self, topic: Topic, time_ns: u64, data: &[u8]) -> Result<()> {
        let channel_id = self.channel(topic)?;
        self.sequence += 1;
        let header = MessageHeader {
            channel_id,
            sequence: self.sequence,
            log_time: time_ns,
            publish_time: time_ns,
        };
        let path = self.path.clone();
        self.out
            .as_mut()
            .expect("a bag being written has its writer")
            .write_to_known_channel(&header, data)
            .map_err(|e| mcap_error(&path, e))
    }

    /// The joint-limit cloud (root frame) and its label table, once.
    pub fn cloud(
        &mut self,
        time_ns: u64,
        positions: &[[f64; 3]],
        labels: &[u8],
        table: &[(u8, String)],
    ) -> Result<()> {
        let stamp = Stamp {
            time_ns,
            frame_id: &self.root,
        };
        let cloud = messages::point_cloud2(&stamp, positions, labels);
        self.write(Topic::Cloud, time_ns, &cloud)?;
        let entries: Vec<String> = table
            .iter()
            .map(|(code, label)| format!("\"{code}\": \"{label}\""))
            .collect();
        self.write(
            Topic::SurfaceLabels,
            time_ns,
            &messages::string(&format!("{{{}}}", entries.join(", "))),
        )
    }

    /// A session's name, at its first tick.
    pub fn session(&mut self, time_ns: u64, name: &str) -> Result<()> {
        self.write(Topic::Session, time_ns, &messages::string(name))
    }

    /// One tick at `time_ns`: the stylus, the proxy (its point, and its configuration over
    /// the same joints as the command), the force, the joint command (`names`, URDF values
    /// `position` and `velocity`, in chain order of the moving joints), what holds the
    /// proxy back (`active`), and every tenth tick the arm's links on `/tf` at the command.
    pub fn tick(
        &mut self,
        time_ns: u64,
        out: &TickOutput,
        active: &[String],
        names: &[String],
        position: &[f64],
        velocity: &[f64],
    ) -> Result<()> {
        let in_device = Stamp {
            time_ns,
            frame_id: DEVICE_FRAME,
        };
        let in_robot = Stamp {
            time_ns,
            frame_id: &self.root,
        };
        let state = LimitState {
            state: out.state.name(),
            active,
            force_scale: out.force_scale,
            penetration_m: out.penetration_m,
            lag_m: out.lag_m,
            input_valid: out.input_valid,
            orientation_error_rad: out.orientation_error_rad,
        };
        let mut messages = vec![
            (
                Topic::Stylus,
                messages::point_stamped(&in_device, &out.hip_in_device),
            ),
            (
                Topic::StylusInRobot,
                messages::point_stamped(&in_robot, &out.hip_in_robot),
            ),
            (
                Topic::Proxy,
                messages::point_stamped(&in_robot, &out.proxy_in_robot),
            ),
            (
                Topic::Force,
                messages::wrench_stamped(&in_device, &out.force_in_device_n),
            ),
            (
                Topic::JointStates,
                messages::joint_state(&in_robot, names, position, velocity),
            ),
            (
                Topic::ProxyJointStates,
                messages::joint_state(&in_robot, names, &out.proxy_q_rad[..names.len()], &[]),
            ),
            (Topic::Limits, messages::limit_state(&in_robot, &state)),
        ];
        if out.tick % TF_EVERY_TICKS == 0 {
            // The moving joints are the joint command's, in chain order.
            let transforms: Vec<(&str, &str, Isometry3<f64>)> = self
                .moving
                .iter()
                .zip(position)
                .map(|((k, parent, child), q)| {
                    (
                        parent.as_str(),
                        child.as_str(),
                        self.chain.joints[*k].transform(*q),
                    )
                })
                .collect();
            messages.push((Topic::Tf, messages::tf_message(time_ns, &transforms)));
        }
        for (topic, data) in messages {
            self.write(topic, time_ns, &data)?;
        }
        Ok(())
    }

    /// Write the summary and move the file into place.
    pub fn finish(mut self) -> Result<()> {
        let mut out = self.out.take().expect("a bag is finished once");
        out.finish().map_err(|e| mcap_error(&self.path, e))?;
        let file = out
            .into_inner()
            .into_inner()
            .map_err(|e| Error::io(&self.temp, e.into_error()))?;
        file.sync_all().map_err(|e| Error::io(&self.temp, e))?;
        drop(file);
        std::fs::rename(&self.temp, &self.path).map_err(|e| Error::io(&self.path, e))
    }
}

impl Drop for SessionBag {
    /// A recording not finished leaves nothing behind.
    fn drop(&mut self) {
        if self.out.take().is_some() {
            let _ = std::fs::remove_file(&self.temp);
        }
    }
}
