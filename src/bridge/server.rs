//! The real-time bridge: one thread, one UDP socket, a steady 1 kHz tick of its own.
//!
//! Every valid device state is ticked through the [`Teleoperator`] and answered at once
//! with a reply to the device and a joint command to the robot. Everything else is dropped
//! and counted by kind. When no valid state has arrived for the watchdog period the force
//! sent to the device ramps to zero and the robot's command, flagged hold, brakes to rest
//! at the acceleration limit ([`Teleoperator::hold`]); when states resume the command
//! moves on from where it is and the force ramps in again through the teleoperator's
//! gate. At shutdown the device gets zero force at once and the robot brakes to rest.
//! Per packet nothing allocates.

use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use super::key::{random_bytes, Authenticator, Key};
use super::monitor::Monitor;
use super::protocol::*;
use crate::haptics::{ProxyState, Servo, TickOutput};

/// How the bridge behaves.
#[derive(Clone, Debug, PartialEq)]
pub struct BridgeConfig {
    /// Where joint commands go (youbot_driver convention); none: not sent.
    pub robot_out: Option<SocketAddr>,
    /// No valid device state for this long trips the watchdog. Default 10 ms.
    pub watchdog: Duration,
    /// After the watchdog trips, the force ramps to zero over this long. Default 50 ms.
    pub ramp_down: Duration,
    /// A silent device is detached after this long, so that another may attach. Default 1 s.
    pub release_after: Duration,
    /// The bridge's own tick (the watchdog's clock). Default 1 ms.
    pub period: Duration,
    /// The pre-shared key every datagram is tagged with, both ways; none: zero tags,
    /// unchecked (loopback or an isolated network only).
    pub key: Option<Key>,
}

impl Default for BridgeConfig {
    fn default() -> Self {
        BridgeConfig {
            robot_out: None,
            watchdog: Duration::from_millis(10),
            ramp_down: Duration::from_millis(50),
            release_after: Duration::from_secs(1),
            period: Duration::from_millis(1),
            key: None,
        }
    }
}

/// Names of the statistics counters, in wire order (docs/protocol.md).
pub const STATS_NAMES: [&str; STATS_FIELDS] = [
    "packets",
    "accepted",
    "replies",
    "robot_commands",
    "drop_short",
    "drop_long",
    "drop_bad_magic",
    "drop_bad_version",
    "drop_bad_kind",
    "drop_non_finite",
    "drop_out_of_order",
    "drop_duplicate",
    "drop_other_sender",
    "late_ticks",
    "watchdog_trips",
    "latency_median_ns",
    "latency_p99_ns",
    "latency_max_ns",
    "drop_bad_tag",
    "drop_bad_session",
    "hellos",
];

/// Counters by name: their places in [`STATS_NAMES`].
mod counter {
    pub const PACKETS: usize = 0;
    pub const ACCEPTED: usize = 1;
    pub const REPLIES: usize = 2;
    pub const ROBOT_COMMANDS: usize = 3;
    pub const OUT_OF_ORDER: usize = 10;
    pub const DUPLICATE: usize = 11;
    pub const OTHER_SENDER: usize = 12;
    pub const LATE_TICKS: usize = 13;
    pub const WATCHDOG_TRIPS: usize = 14;
    pub const HELLOS: usize = 20;
}

const BINS: usize = 20_000; // 1 us bins up to 20 ms, then one overflow bin

/// Counters and the reply-latency histogram.
#[derive(Clone, Debug)]
pub struct Stats {
    counters: [u64; STATS_FIELDS],
    histogram: Vec<u32>,
    max_ns: u64,
}

impl Default for Stats {
    fn default() -> Self {
        Stats {
            counters: [0; STATS_FIELDS],
            histogram: vec![0; BINS + 1],
            max_ns: 0,
        }
    }
}

impl Stats {
    fn bump(&mut self, field: usize) {
        self.counters[field] += 1;
    }

    fn record_latency(&mut self, d: Duration) {
        let ns = d.as_nanos().min(u128::from(u64::MAX)) as u64;
        self.max_ns = self.max_ns.max(ns);
        let bin = ((ns / 1000) as usize).min(BINS);
        self.histogram[bin] += 1;
    }

    fn percentile_ns(&self, q: f64) -> u64 {
        let total: u64 = self.histogram.iter().map(|&c| u64::from(c)).sum();
        if total == 0 {
            return 0;
        }
        let want = ((q * total as f64).ceil() as u64).max(1);
        let mut seen = 0u64;
        for (bin, &c) in self.histogram.iter().enumerate() {
            seen += u64::from(c);
            if seen >= want {
                // The upper edge of the bin, never more than the largest seen.
                return ((bin as u64 + 1) * 1000).min(self.max_ns);
            }
        }
        self.max_ns
    }

    /// Every counter, latency percentiles filled in, in wire order.
    pub fn fields(&self) -> [u64; STATS_FIELDS] {
        let mut f = self.counters;
        f[15] = self.percentile_ns(0.5);
        f[16] = self.percentile_ns(0.99);
        f[17] = self.max_ns;
        f
    }

    /// Counter by name (see [`STATS_NAMES`]).
    pub fn get(&self, name: &str) -> u64 {
        STATS_NAMES
            .iter()
            .position(|n| *n == name)
            .map_or(0, |k| self.fields()[k])
    }

    /// A table for people.
    pub fn report(&self) -> String {
        STATS_NAMES
            .iter()
            .zip(self.fields())
            .map(|(n, v)| format!("  {n:<20} {v}"))
            .collect::<Vec<_>>()
            .join("\n")
    }
}

/// At most this many braking commands at shutdown (10 s at 1 kHz; the youBot needs 250).
const SHUTDOWN_TICKS_MAX: usize = 10_000;

/// The device currently attached.
struct Device {
    addr: SocketAddr,
    last_seq: u32,
    last_t_us: u64,
    last_valid: Instant,
}

/// Run the bridge on `socket` until `stop` is set; returns the statistics. The last
/// datagram to the device is a zero-force reply flagged [`FLAG_SHUTDOWN`], and the robot's
/// last command says hold.
pub fn run<S: Servo + ?Sized>(
    socket: &UdpSocket,
    teleop: &mut S,
    config: &BridgeConfig,
    stop: &AtomicBool,
) -> std::io::Result<Stats> {
    run_monitored(socket, teleop, config, stop, None)
}

/// [`run`], leaving every tick (each accepted state's, and each hold's) in `monitor` for
/// another thread to read; the loop never waits for that reader.
pub fn run_monitored<S: Servo + ?Sized>(
    socket: &UdpSocket,
    teleop: &mut S,
    config: &BridgeConfig,
    stop: &AtomicBool,
    monitor: Option<&Monitor>,
) -> std::io::Result<Stats> {
    let mut ticks = 0u64;
    let mut show = |out: &TickOutput| {
        ticks += 1;
        if let Some(m) = monitor {
            m.publish(ticks, out);
        }
    };
    let started = Instant::now();
    let mut stats = Stats::default();
    let mut device: Option<Device> = None;
    let mut last: Option<TickOutput> = None;
    let mut watchdog_since: Option<Instant> = None;
    let mut command_seq = 0u32;
    let mut buf = [0u8; 2048];
    let micros = |t: Instant| t.duration_since(started).as_micros() as u64;
    // This run's session: random, so that no datagram of an earlier run is taken.
    let session = u64::from_le_bytes(random_bytes()?).max(1);
    let wire = Wire {
        socket,
        config,
        joint_count: teleop.command_joint_count(),
        session,
        auth: config
            .key
            .as_ref()
            .map_or_else(Authenticator::none, Authenticator::new),
    };
    // What the decoders are given once a datagram's tag has been checked, with its
    // framing: the check is not made twice.
    let checked = Authenticator::none();
    // The last accepted device state's seq in this session, whichever sender it came
    // from: a device attaching later must be ahead of it, so that no state of this
    // session is taken twice.
    let mut session_seq: Option<u32> = None;
    // The bridge's own 1 kHz tick: a clock thread sends a one-byte datagram to the socket
    // every period, so the loop blocks on one receive for both (socket time-outs are too
    // coarse on Linux, a few milliseconds).
    // (Of the socket's own family: an IPv4 clock cannot reach a socket bound to [::1],
    // and without its ticks neither the watchdog nor a stop would be seen.)
    let bound = socket.local_addr()?;
    let target = super::client::reachable(bound);
    let clock = UdpSocket::bind((super::client::loopback_of(&bound), 0))?;
    let clock_addr = clock.local_addr()?;
    socket.set_read_timeout(None)?;
    std::thread::scope(|scope| -> std::io::Result<Stats> {
        scope.spawn(|| {
            let mut due = Instant::now() + config.period;
            while !stop.load(Ordering::Relaxed) {
                if let Some(wait) = due.checked_duration_since(Instant::now()) {
                    std::thread::sleep(wait);
                }
                // Behind by more than a period (the process was stopped or starved): the
                // missed ticks are skipped, not sent in a burst.
                due = (due + config.period).max(Instant::now());
                let _ = clock.send_to(&[0], target);
            }
            // One more, so that the loop sees the stop.
            let _ = clock.send_to(&[0], target);
        });
        let mut last_clock = Instant::now();
        // A tick of the clock is judged once the datagrams queued behind it are read.
        let mut judge_pending = false;
        while !stop.load(Ordering::Relaxed) {
            let (n, from) = match socket.recv_from(&mut buf) {
                Ok(x) => x,
                // The queue is empty with a clock tick pending: every state that arrived
                // has been read, so silence is silence, and the watchdog judges.
                Err(e) if e.kind() == std::io::ErrorKind::WouldBlock && judge_pending => {
                    judge_pending = false;
                    socket.set_nonblocking(false)?;
                    let now = Instant::now();
                    // The watchdog.
                    if let (Some(d), Some(out)) = (&device, &last) {
                        let silent = now.duration_since(d.last_valid);
                        // Released after a second of silence, once the robot is at
                        // rest (an arm that brakes for longer keeps its holds).
                        let at_rest = teleop.at_rest();
                        if silent > config.release_after && at_rest {
                            device = None;
                        } else if silent > config.watchdog {
                            let since = *watchdog_since.get_or_insert_with(|| {
                                stats.bump(counter::WATCHDOG_TRIPS);
                                teleop.hold_forces();
                                now
                            });
                            let fade = 1.0
                                - now.duration_since(since).as_secs_f64()
                                    / config.ramp_down.as_secs_f64().max(1e-9);
                            // The robot brakes to rest; the device's last force fades out.
                            let mut held = teleop.hold();
                            held.force_in_device_n = out.force_in_device_n;
                            held.force_scale = out.force_scale;
                            show(&held);
                            let reply = reply_of(
                                &*teleop,
                                &held,
                                d.last_seq,
                                d.last_t_us,
                                micros(now),
                                fade.max(0.0),
                                FLAG_WATCHDOG,
                                3,
                            );
                            answer(
                                &wire,
                                &mut stats,
                                &held,
                                Some(d.addr),
                                &reply,
                                &mut command_seq,
                                FLAG_HOLD,
                            );
                        }
                    }
                    continue;
                }
                Err(e)
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::WouldBlock
                            | std::io::ErrorKind::TimedOut
                            | std::io::ErrorKind::Interrupted
                            | std::io::ErrorKind::ConnectionRefused
                    ) =>
                {
                    continue
                }
                Err(e) => return Err(e),
            };
            if from == clock_addr {
                let now = Instant::now();
                if judge_pending || now.duration_since(last_clock) > 2 * config.period {
                    // Late (the loop was held up), or queued behind a tick not yet judged:
                    // counted, and skipped rather than replayed in a burst.
                    stats.bump(counter::LATE_TICKS);
                    if judge_pending {
                        continue;
                    }
                }
                last_clock = now;
                judge_pending = true;
                socket.set_nonblocking(true)?;
                continue;
            }
            let received = Instant::now();
            stats.bump(counter::PACKETS);
            let packet = &buf[..n];
            // The framing, then the tag: nothing unauthenticated gets further.
            let header = match decode_header(packet) {
                Ok(_) if !wire.auth.verify(packet) => Err(DecodeError::BadTag),
                other => other,
            };
            let header = match header {
                Ok(h) => h,
                Err(e) => {
                    count_drop(&mut stats, e);
                    continue;
                }
            };
            match header.kind {
                Kind::StatsRequest => {
                    let fields = stats.fields();
                    let reply = encode_stats_reply(header.seq, &fields, session, &wire.auth);
                    let _ = socket.send_to(&reply, from);
                    continue;
                }
                Kind::Hello => {
                    stats.bump(counter::HELLOS);
                    let hello = HelloReply {
                        seq: header.seq,
                        nonce: decode_hello(packet, &checked).map_or(0, |h| h.nonce),
                        session,
                        device_seq: session_seq,
                        command_seq,
                    };
                    let _ = socket.send_to(&encode_hello_reply(&hello, &wire.auth), from);
                    continue;
                }
                Kind::DeviceState if session_of(packet) != session => {
                    count_drop(&mut stats, DecodeError::BadSession);
                    continue;
                }
                Kind::DeviceState => {}
                _ => {
                    count_drop(&mut stats, DecodeError::BadKind);
                    continue;
                }
            }
            let state = match decode_device_state(packet, &checked) {
                // A position that is finite but not once mapped (y = 1e308 times the
                // scale) is refused like a NaN: it never reaches the tick.
                Ok(s) if !teleop.accepts(&nalgebra::Point3::from(s.hip_in_device)) => {
                    count_drop(&mut stats, DecodeError::NonFinite);
                    continue;
                }
                Ok(s) => s,
                Err(e) => {
                    count_drop(&mut stats, e);
                    continue;
                }
            };
            // Wall-clock time since the last accepted state: the force ramps are timed by it.
            let mut elapsed_s = config.period.as_secs_f64();
            if device.as_ref().is_some_and(|d| d.addr != from) {
                stats.bump(counter::OTHER_SENDER);
                continue;
            }
            if let Some(last) = session_seq {
                let ahead = state.seq.wrapping_sub(last) as i32;
                if ahead == 0 {
                    stats.bump(counter::DUPLICATE);
                    continue;
                }
                if ahead < 0 {
                    stats.bump(counter::OUT_OF_ORDER);
                    continue;
                }
            }
            session_seq = Some(state.seq);
            match &mut device {
                Some(d) => {
                    d.last_seq = state.seq;
                    d.last_t_us = state.t_us;
                    elapsed_s = received.duration_since(d.last_valid).as_secs_f64();
                    d.last_valid = received;
                }
                None => {
                    device = Some(Device {
                        addr: from,
                        last_seq: state.seq,
                        last_t_us: state.t_us,
                        last_valid: received,
                    });
                }
            }
            stats.bump(counter::ACCEPTED);
            if watchdog_since.take().is_some() {
                // Resuming after the watchdog: ramp in from zero, never a jump.
                teleop.ramp_in();
                elapsed_s = config.period.as_secs_f64();
            }
            // (A gap longer than the watchdog's is a resume, above.)
            let elapsed_s = elapsed_s.min(config.watchdog.as_secs_f64());
            let [x, y, z] = state.hip_in_device;
            let out = teleop.tick_after(&nalgebra::Point3::new(x, y, z), elapsed_s);
            show(&out);
            let flags = if out.force_scale < 1.0 {
                FLAG_RAMPING
            } else {
                0
            };
            let reply = reply_of(
                &*teleop,
                &out,
                state.seq,
                state.t_us,
                micros(received),
                1.0,
                flags,
                state_code(out.state),
            );
            answer(
                &wire,
                &mut stats,
                &out,
                Some(from),
                &reply,
                &mut command_seq,
                0,
            );
            stats.record_latency(received.elapsed());
            last = Some(out);
        }
        // Shutdown: zero force to the device at once, then the robot brakes to rest at
        // the acceleration limit (a quarter of a second from the youBot's full speed),
        // one held command per period.
        if last.is_some() {
            let (seq, t_us) = device
                .as_ref()
                .map_or((0, 0), |d| (d.last_seq, d.last_t_us));
            let flags = FLAG_SHUTDOWN | FLAG_WATCHDOG;
            let mut held = teleop.hold();
            let reply = reply_of(
                &*teleop,
                &held,
                seq,
                t_us,
                micros(Instant::now()),
                0.0,
                flags,
                3,
            );
            if let Some(to) = device.as_ref().map(|d| d.addr) {
                wire.send_reply(&mut stats, &reply, to);
            }
            // One command a period, on deadlines (a sleep of one period after the work
            // would space them by the period plus the work).
            let mut due = Instant::now();
            for _ in 0..SHUTDOWN_TICKS_MAX {
                command_seq = command_seq.wrapping_add(1);
                let t = micros(Instant::now());
                show(&held);
                send_robot(&wire, &mut stats, &held, command_seq, t, FLAG_HOLD);
                // At rest once every joint of the command is (a whole arm has more joints
                // than the four limited ones the tick's `command_velocity_rad_s` carries).
                if teleop.at_rest() {
                    break;
                }
                // Behind (the process was starved): the missed periods are skipped, not
                // sent in a burst.
                due = (due + config.period).max(Instant::now());
                if let Some(wait) = due.checked_duration_since(Instant::now()) {
                    std::thread::sleep(wait);
                }
                held = teleop.hold();
            }
        }
        Ok(stats)
    })
}

fn count_drop(stats: &mut Stats, e: DecodeError) {
    stats.bump(match e {
        DecodeError::Short => 4,
        DecodeError::Long => 5,
        DecodeError::BadMagic => 6,
        DecodeError::BadVersion => 7,
        DecodeError::BadKind => 8,
        DecodeError::NonFinite => 9,
        DecodeError::BadTag => 18,
        DecodeError::BadSession => 19,
    });
}

fn state_code(s: ProxyState) -> u8 {
    match s {
        ProxyState::Free => 0,
        ProxyState::Contact => 1,
        ProxyState::Penetrating => 2,
    }
}

/// The command's joints in the protocol's slots, and how many there are (every chain fits:
/// [`JOINT_SLOTS`] is at least [`crate::arm::MAX_CHAIN_JOINTS`]).
fn slots(joint_count: usize, q: &[f64]) -> ([f64; JOINT_SLOTS], u8) {
    let n = joint_count.min(JOINT_SLOTS).min(q.len());
    let mut out = [0.0; JOINT_SLOTS];
    out[..n].copy_from_slice(&q[..n]);
    (out, n as u8)
}

#[allow(clippy::too_many_arguments)]
fn reply_of<S: Servo + ?Sized>(
    servo: &S,
    out: &TickOutput,
    seq: u32,
    t_us: u64,
    server_time_us: u64,
    force_factor: f64,
    flags: u8,
    state: u8,
) -> Reply {
    let f = out.force_in_device_n * force_factor;
    let (q_rad, joint_count) = slots(servo.command_joint_count(), &out.command_joints_rad);
    Reply {
        seq,
        t_us,
        server_time_us,
        force_n: [f.x, f.y, f.z],
        theta_rad: servo.reply_angles(out),
        q_rad,
        joint_count,
        active: out.active.bits(),
        state,
        flags,
        force_scale: (out.force_scale * force_factor) as f32,
        session: 0,
    }
}

/// Where and how the bridge sends: its socket, the robot's address, and how many joint
/// slots the arm's command fills.
struct Wire<'a> {
    socket: &'a UdpSocket,
    config: &'a BridgeConfig,
    joint_count: usize,
    /// This run's session, and the key's tags.
    session: u64,
    auth: Authenticator,
}

impl Wire<'_> {
    /// Send `reply` (in this session) to `to`; counted when it went.
    fn send_reply(&self, stats: &mut Stats, reply: &Reply, to: SocketAddr) {
        let reply = Reply {
            session: self.session,
            ..*reply
        };
        if self
            .socket
            .send_to(&encode_reply(&reply, &self.auth), to)
            .is_ok()
        {
            stats.bump(counter::REPLIES);
        }
    }
}

/// Send `reply` to the device at `to` (when there is one) and the matching robot command.
fn answer(
    wire: &Wire<'_>,
    stats: &mut Stats,
    out: &TickOutput,
    to: Option<SocketAddr>,
    reply: &Reply,
    command_seq: &mut u32,
    robot_flags: u8,
) {
    if let Some(to) = to {
        wire.send_reply(stats, reply, to);
    }
    *command_seq = command_seq.wrapping_add(1);
    send_robot(
        wire,
        stats,
        out,
        *command_seq,
        reply.server_time_us,
        robot_flags,
    );
}

fn send_robot(wire: &Wire<'_>, stats: &mut Stats, out: &TickOutput, seq: u32, t: u64, flags: u8) {
    if let Some(robot) = wire.config.robot_out {
        let (q_rad, joint_count) = slots(wire.joint_count, &out.command_joints_rad);
        let (qd_rad_s, _) = slots(wire.joint_count, &out.command_joints_velocity_rad_s);
        let c = RobotCommand {
            seq,
            server_time_us: t,
            q_rad,
            qd_rad_s,
            flags,
            joint_count,
            session: wire.session,
        };
        if wire
            .socket
            .send_to(&encode_robot_command(&c, &wire.auth), robot)
            .is_ok()
        {
            stats.bump(counter::ROBOT_COMMANDS);
        }
    }
}
