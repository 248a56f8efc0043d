//! `--record FILE.mcap` and `--input FILE.mcap --topic NAME`: sessions as ROS 2 bags
//! (docs/ROS.md), written from the ticks of a run, and a stylus read from one.

use std::path::Path;

use anyhow::{bail, Result};
use limen::arm::{ArmModel, LoadedArm, LoadedWholeArm};
use limen::haptics::{DeviceMapping, TickOutput, WholeTickOutput};
use limen::ros::{BagArm, DeviceFrame, SessionBag};
use limen::sampling::JointLimitCloud;
use nalgebra::Point3;

/// Whether `path` names a bag (`.mcap`).
pub fn is_bag(path: &Path) -> bool {
    path.extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("mcap"))
}

/// The MCAP file of a bag given as a folder holding one `.mcap` file (rosbag2's bag
/// folder), or `None` for a folder with no bag in it; a folder of several, or a sqlite3
/// bag, is an error that says what to do.
pub fn bag_in_folder(path: &Path) -> Result<Option<std::path::PathBuf>> {
    let files: Vec<std::path::PathBuf> = std::fs::read_dir(path)?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .collect();
    let bags: Vec<&std::path::PathBuf> = files.iter().filter(|p| is_bag(p)).collect();
    match bags.as_slice() {
        [one] => Ok(Some((*one).clone())),
        [] if files.iter().any(|p| is_sqlite_bag(p)) => Err(sqlite_bag(path)),
        [] => Ok(None),
        many => bail!(
            "{}: the folder holds {} .mcap files; name the one to replay",
            path.display(),
            many.len()
        ),
    }
}

/// Whether `path` is a sqlite3 bag file (`.db3`).
pub fn is_sqlite_bag(path: &Path) -> bool {
    path.extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("db3"))
}

/// The error for a sqlite3 bag.
pub fn sqlite_bag(path: &Path) -> anyhow::Error {
    anyhow::anyhow!(
        "{}: a sqlite3 bag (rosbag2's storage before Iron); limen reads MCAP bags: convert it with `ros2 bag convert` (storage_id: mcap)",
        path.display()
    )
}

/// The stylus of a bag's `topic` in `frame` (`openhaptics` or `ros`), one per tick.
pub fn stylus_from_bag(
    path: &Path,
    topic: Option<&str>,
    frame: &str,
    period_s: f64,
) -> Result<Vec<Point3<f64>>> {
    let Some(topic) = topic else {
        bail!(
            "{}: name the stylus topic with --topic NAME (a geometry_msgs/msg/PoseStamped or PointStamped topic)",
            path.display()
        );
    };
    let Some(frame) = DeviceFrame::from_name(frame) else {
        bail!("--device-frame `{frame}` is not a frame; choose openhaptics or ros");
    };
    Ok(limen::ros::read_stylus(path, topic, frame, period_s)?)
}

/// Tick `k`'s time on the tick clock of a simulated session: `k` periods after 0.
fn tick_ns(k: usize, period_s: f64) -> u64 {
    (k as f64 * period_s * 1e9).round() as u64
}

/// `--record`'s file, checked before anything runs: it must be named `.mcap`.
pub fn check_record_path(record: Option<&Path>) -> Result<()> {
    match record {
        Some(path) if !is_bag(path) => {
            bail!("--record {}: name the bag FILE.mcap", path.display())
        }
        _ => Ok(()),
    }
}

/// The cloud's positions, codes and label table (for the bag).
fn cloud_parts(cloud: &JointLimitCloud) -> (Vec<u8>, Vec<(u8, String)>) {
    let codes = cloud.surfaces().iter().map(|s| s.code()).collect();
    let table = cloud.surface_table();
    let labels = table
        .surfaces()
        .map(|s| (s.code(), table.label(s).to_string()))
        .collect();
    (codes, labels)
}

/// What one tick puts in a bag: the tick, the limits holding the proxy back, and the
/// joint command (names, URDF values, velocities).
type BagTick = (TickOutput, Vec<String>, Vec<String>, Vec<f64>, Vec<f64>);

/// Write `sessions` to a bag at `path`: the arm's URDF and frames, the cloud if any, then
/// each session named on `/limen/session`, its ticks one period apart from 0, a second
/// between sessions. `tick` says what each tick puts in the bag.
fn record_sessions<T>(
    path: &Path,
    arm: &BagArm<'_>,
    cloud: Option<&JointLimitCloud>,
    sessions: &[(&str, &[T])],
    period_s: f64,
    tick: impl Fn(&T) -> BagTick,
) -> Result<()> {
    let mut bag = SessionBag::create(path, arm, 0)?;
    if let Some(cloud) = cloud {
        let (codes, table) = cloud_parts(cloud);
        bag.cloud(0, cloud.positions(), &codes, &table)?;
    }
    let mut start = 0;
    for (session, ticks) in sessions {
        bag.session(tick_ns(start, period_s), session)?;
        for (k, t) in ticks.iter().enumerate() {
            let (out, active, names, position, velocity) = tick(t);
            let time = tick_ns(start + k, period_s);
            bag.tick(time, &out, &active, &names, &position, &velocity)?;
        }
        start += ticks.len() + (1.0 / period_s).round() as usize;
    }
    bag.finish()?;
    Ok(())
}

/// Write a three-joint arm's sessions (`limen simulate`, `demo`) to `path`, with the
/// cloud it ran against, if any.
pub fn record_positioned(
    path: &Path,
    loaded: &LoadedArm,
    mapping: &DeviceMapping,
    cloud: Option<&JointLimitCloud>,
    sessions: &[(&str, &[TickOutput])],
    period_s: f64,
) -> Result<()> {
    let live = LiveArm::Positioned {
        arm: &loaded.arm,
        urdf: &loaded.urdf,
        cloud,
        mapping,
    };
    let arm = BagArm {
        urdf: &loaded.urdf,
        chain: loaded.arm.chain(),
        mapping,
    };
    record_sessions(path, &arm, cloud, sessions, period_s, |out| {
        let (names, position, velocity, active) = live.joint_state(out);
        (*out, active, names, position, velocity)
    })
}

/// Write a whole arm's sessions to `path` (their `active` as the tick log's: joint
/// limits, then the orientation, speed and reach words).
pub fn record_whole(
    path: &Path,
    loaded: &LoadedWholeArm,
    mapping: &DeviceMapping,
    sessions: &[(&str, &[WholeTickOutput])],
    period_s: f64,
) -> Result<()> {
    let whole = &loaded.arm;
    let names: Vec<String> = whole.joints().iter().map(|j| j.name.clone()).collect();
    let n = whole.dof();
    let arm = BagArm {
        urdf: &loaded.urdf,
        chain: whole.chain(),
        mapping,
    };
    record_sessions(path, &arm, None, sessions, period_s, |out| {
        (
            out.to_tick_output(),
            limen::simulation::label_words(&limen::simulation::active_label(whole, out)),
            names.clone(),
            out.command_rad[..n].to_vec(),
            out.command_velocity_rad_s[..n].to_vec(),
        )
    })
}

/// The arm of a live recording (`limen serve --record`): its ticks come through the
/// bridge's monitor, in the controller's convention.
#[derive(Clone, Copy)]
pub enum LiveArm<'a> {
    /// A three-joint arm, with the cloud its renderer runs against.
    Positioned {
        arm: &'a limen::arm::UrdfArm,
        urdf: &'a str,
        cloud: Option<&'a JointLimitCloud>,
        mapping: &'a DeviceMapping,
    },
    /// An arm positioned by all its joints.
    Whole {
        arm: &'a limen::arm::WholeArm,
        urdf: &'a str,
        mapping: &'a DeviceMapping,
    },
}

impl LiveArm<'_> {
    /// The joint names, URDF values and velocities of a tick's command, and the limits
    /// holding the proxy back.
    fn joint_state(&self, out: &TickOutput) -> (Vec<String>, Vec<f64>, Vec<f64>, Vec<String>) {
        match self {
            LiveArm::Positioned { arm, .. } => {
                let q = out.command.actuated();
                let position = arm.chain_configuration(&q);
                let v = &out.command_velocity_rad_s;
                let ahead = arm.chain_configuration(&[q[0] + v[0], q[1] + v[1], q[2] + v[2]]);
                let names = arm.moving_joint_names().to_vec();
                let m = names.len();
                let labels = arm.surfaces();
                (
                    names,
                    position[..m].to_vec(),
                    (0..m).map(|j| ahead[j] - position[j]).collect(),
                    out.active
                        .iter()
                        .map(|s| labels.label(s).to_string())
                        .collect(),
                )
            }
            LiveArm::Whole { arm, .. } => {
                let n = arm.dof();
                let position = arm.from_driver_values(&out.command_joints_rad);
                // driver_sign is +1 or -1: its own inverse.
                let velocity = arm.driver_rates(&out.command_joints_velocity_rad_s);
                let limits = limen::simulation::limits_label(arm, out);
                (
                    arm.joints().iter().map(|j| j.name.clone()).collect(),
                    position[..n].to_vec(),
                    velocity[..n].to_vec(),
                    limen::simulation::label_words(&limits),
                )
            }
        }
    }
}

/// A recording being written by a thread of its own, from the monitor's queue.
pub struct LiveRecording {
    done: std::sync::Arc<std::sync::atomic::AtomicBool>,
    thread: std::thread::JoinHandle<Result<u64>>,
}

/// Start recording the ticks of `ticks` into a bag at `path` (created now, so that a bad
/// path fails before the session starts).
pub fn start_recording(
    path: &Path,
    arm: LiveArm<'static>,
    ticks: std::sync::mpsc::Receiver<limen::bridge::RecordedTick>,
) -> Result<LiveRecording> {
    use std::sync::atomic::Ordering;
    let start_ns = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64);
    let (urdf, chain, mapping) = match arm {
        LiveArm::Positioned {
            arm, urdf, mapping, ..
        } => (urdf, arm.chain(), mapping),
        LiveArm::Whole { arm, urdf, mapping } => (urdf, arm.chain(), mapping),
    };
    let mut bag = SessionBag::create(
        path,
        &BagArm {
            urdf,
            chain,
            mapping,
        },
        start_ns,
    )?;
    if let LiveArm::Positioned {
        cloud: Some(cloud), ..
    } = arm
    {
        let (codes, table) = cloud_parts(cloud);
        bag.cloud(start_ns, cloud.positions(), &codes, &table)?;
    }
    bag.session(start_ns, "serve")?;
    let done = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let finished = std::sync::Arc::clone(&done);
    let thread = std::thread::Builder::new()
        .name("limen-record".into())
        .spawn(move || -> Result<u64> {
            let mut written = 0u64;
            loop {
                match ticks.recv_timeout(std::time::Duration::from_millis(100)) {
                    Ok(t) => {
                        let (names, position, velocity, active) = arm.joint_state(&t.out);
                        bag.tick(t.unix_ns, &t.out, &active, &names, &position, &velocity)?;
                        written += 1;
                    }
                    Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {
                        if finished.load(Ordering::Acquire) {
                            break;
                        }
                    }
                    Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => break,
                }
            }
            bag.finish()?;
            Ok(written)
        })?;
    Ok(LiveRecording { done, thread })
}

impl LiveRecording {
    /// Once the session has stopped: write what is queued, close the bag, and say how
    /// many ticks it holds.
    pub fn finish(self) -> Result<u64> {
        self.done.store(true, std::sync::atomic::Ordering::Release);
        self.thread
            .join()
            .map_err(|_| anyhow::anyhow!("the recording thread panicked"))?
    }
}
