//! The wire protocol between a haptic device driver, limen and the robot: fixed-size,
//! versioned, little-endian datagrams. docs/protocol.md is the specification; this file
//! is the reference implementation (decoding never panics and never allocates).
//!
//! Every datagram ends with a trailer: the server's session (u64) and a tag (16 bytes,
//! [`Authenticator`]) over everything before it.

use super::key::{Authenticator, TAG_LEN};
use crate::arm::MAX_CHAIN_JOINTS;

/// `"LIMN"` read as a little-endian u32: the first four bytes of every datagram.
pub const MAGIC: u32 = u32::from_le_bytes(*b"LIMN");
/// The protocol version this implementation speaks.
pub const VERSION: u8 = 4;

/// Joint slots in a reply and a robot command: room for every commanded joint of any arm
/// limen loads (a chain has at most [`MAX_CHAIN_JOINTS`]); `joint_count` says how many are
/// used, and the rest are zero.
pub const JOINT_SLOTS: usize = 8;
const _: () = assert!(JOINT_SLOTS >= MAX_CHAIN_JOINTS);
/// Size of the common header: magic u32, version u8, kind u8, flags u16, seq u32.
pub const HEADER_LEN: usize = 12;
/// Size of the common trailer: session u64, then the tag.
pub const TRAILER_LEN: usize = 8 + TAG_LEN;

/// Datagram kinds.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum Kind {
    /// Driver to limen: the stylus position.
    DeviceState = 1,
    /// limen to driver: the force, the joint command and the limit state.
    Reply = 2,
    /// limen to robot: the joint command in the youbot_driver convention.
    RobotCommand = 3,
    /// Anyone to limen: ask for the statistics.
    StatsRequest = 4,
    /// limen to the asker: the statistics.
    StatsReply = 5,
    /// Anyone to limen: ask for the session (and where the sequences stand).
    Hello = 6,
    /// limen to the asker: the session.
    HelloReply = 7,
}

/// Lengths of each kind, header included.
pub const DEVICE_STATE_LEN: usize = 44 + TRAILER_LEN;
/// Length of a [`Reply`].
pub const REPLY_LEN: usize = 160 + TRAILER_LEN;
/// Length of a [`RobotCommand`].
pub const ROBOT_COMMAND_LEN: usize = 152 + TRAILER_LEN;
/// Length of a statistics request.
pub const STATS_REQUEST_LEN: usize = HEADER_LEN + TRAILER_LEN;
/// Number of u64 counters in a statistics reply.
pub const STATS_FIELDS: usize = 21;
/// Length of a statistics reply.
pub const STATS_REPLY_LEN: usize = HEADER_LEN + 8 * STATS_FIELDS + TRAILER_LEN;
/// Length of a [`Hello`].
pub const HELLO_LEN: usize = HEADER_LEN + 8 + TRAILER_LEN;
/// Length of a [`HelloReply`].
pub const HELLO_REPLY_LEN: usize = HEADER_LEN + 16 + TRAILER_LEN;

/// Hello reply flag: a device state has been accepted in this session, and
/// [`HelloReply::device_seq`] is the last one's `seq`.
pub const FLAG_DEVICE_SEEN: u16 = 1;

/// Reply flag: the watchdog has tripped (no valid device packet for too long).
pub const FLAG_WATCHDOG: u8 = 1;
/// Reply flag: forces are gated or ramping in (scale below 1).
pub const FLAG_RAMPING: u8 = 2;
/// Reply flag: the server is shutting down; this is its last datagram.
pub const FLAG_SHUTDOWN: u8 = 4;
/// Robot command flag: limen is holding (watchdog or shutdown): the positions brake to
/// rest at the acceleration limit and then stay.
pub const FLAG_HOLD: u8 = 1;

/// Why a datagram was refused.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum DecodeError {
    /// Shorter than its kind's length (or than the header).
    Short,
    /// Longer than its kind's length.
    Long,
    /// The first four bytes are not [`MAGIC`].
    BadMagic,
    /// A version this implementation does not speak.
    BadVersion,
    /// A kind limen does not accept.
    BadKind,
    /// A coordinate is NaN or infinite.
    NonFinite,
    /// The tag is not the key's for these bytes (forged, corrupted, another key, or none).
    BadTag,
    /// Another session's: an earlier run of the server, or none asked for.
    BadSession,
}

/// A decoded datagram header.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub struct Header {
    /// Kind.
    pub kind: Kind,
    /// Flags (zero in version 1 device states).
    pub flags: u16,
    /// Sender's sequence number.
    pub seq: u32,
}

/// The stylus position from the device driver.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct DeviceState {
    /// Sequence number: increases by one per packet (wrapping), per sender.
    pub seq: u32,
    /// Sender's timestamp, microseconds (echoed in the reply).
    pub t_us: u64,
    /// Stylus position, device frame, metres.
    pub hip_in_device: [f64; 3],
    /// The server's session, as its hello reply gave it.
    pub session: u64,
}

/// A request for the server's session.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub struct Hello {
    /// The asker's counter (echoed).
    pub seq: u32,
    /// A random number of the asker's, echoed: the reply is to this request.
    pub nonce: u64,
}

/// The server's session, and where its sequences stand.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub struct HelloReply {
    /// The hello's `seq`, echoed.
    pub seq: u32,
    /// The hello's nonce, echoed.
    pub nonce: u64,
    /// The session every later datagram carries: random, chosen when the server started.
    pub session: u64,
    /// The last accepted device state's `seq` in this session, if any: a device's next
    /// state must be ahead of it.
    pub device_seq: Option<u32>,
    /// The last robot command's `seq` in this session (0 before the first).
    pub command_seq: u32,
}

/// limen's answer to one device state.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Reply {
    /// The device packet's sequence number, echoed.
    pub seq: u32,
    /// The device packet's timestamp, echoed.
    pub t_us: u64,
    /// Server time, microseconds since the server started.
    pub server_time_us: u64,
    /// Force to apply, device frame, newtons.
    pub force_n: [f64; 3],
    /// Joint command, radians: the youBot's paper convention (theta1..theta4); another
    /// arm's limited joints (the positioning three, then the coupled one or 0).
    pub theta_rad: [f64; 4],
    /// Joint command in the robot controller's convention, radians: the arm's commanded
    /// joints in chain order in the first `joint_count` slots, zero after them.
    pub q_rad: [f64; JOINT_SLOTS],
    /// How many slots of `q_rad` the arm uses (the youBot's 5, the Panda's 7).
    pub joint_count: u8,
    /// Surfaces in contact: bit `code` for each (see the surface table).
    pub active: u16,
    /// 0 free, 1 contact, 2 penetrating, 3 holding (no valid input).
    pub state: u8,
    /// [`FLAG_WATCHDOG`], [`FLAG_RAMPING`], [`FLAG_SHUTDOWN`].
    pub flags: u8,
    /// Start-up gate and ramp, 0 to 1.
    pub force_scale: f32,
    /// The server's session.
    pub session: u64,
}

/// The joint command for the robot.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct RobotCommand {
    /// The server's own command counter.
    pub seq: u32,
    /// Server time, microseconds since start.
    pub server_time_us: u64,
    /// Joint positions in the controller's convention, radians: the arm's commanded joints
    /// in chain order in the first `joint_count` slots (youBot: youbot_driver convention,
    /// A5 at its fixed value), zero after them.
    pub q_rad: [f64; JOINT_SLOTS],
    /// The command's velocity, the same joints, radians per second (held joints: 0).
    pub qd_rad_s: [f64; JOINT_SLOTS],
    /// [`FLAG_HOLD`].
    pub flags: u8,
    /// How many slots of `q_rad` and `qd_rad_s` the arm uses.
    pub joint_count: u8,
    /// The server's session.
    pub session: u64,
}

impl Reply {
    /// The joint command's used slots (at most [`JOINT_SLOTS`], whatever `joint_count` says).
    pub fn joints(&self) -> &[f64] {
        &self.q_rad[..usize::from(self.joint_count).min(JOINT_SLOTS)]
    }
}

impl RobotCommand {
    /// The positions' used slots (at most [`JOINT_SLOTS`], whatever `joint_count` says).
    pub fn joints(&self) -> &[f64] {
        &self.q_rad[..usize::from(self.joint_count).min(JOINT_SLOTS)]
    }

    /// The velocities' used slots.
    pub fn velocities(&self) -> &[f64] {
        &self.qd_rad_s[..usize::from(self.joint_count).min(JOINT_SLOTS)]
    }
}

fn u32_at(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes([b[at], b[at + 1], b[at + 2], b[at + 3]])
}

fn u64_at(b: &[u8], at: usize) -> u64 {
    let mut x = [0u8; 8];
    x.copy_from_slice(&b[at..at + 8]);
    u64::from_le_bytes(x)
}

fn f64_at(b: &[u8], at: usize) -> f64 {
    f64::from_bits(u64_at(b, at))
}

/// The session in a datagram's trailer (0 for one shorter than a trailer).
pub fn session_of(b: &[u8]) -> u64 {
    if b.len() < HEADER_LEN + TRAILER_LEN {
        return 0;
    }
    u64_at(b, b.len() - TRAILER_LEN)
}

/// Check magic, version and kind, and the length the kind requires. (Not the tag: that
/// is [`Authenticator::verify`], next in the order of checks.)
pub fn decode_header(b: &[u8]) -> Result<Header, DecodeError> {
    if b.len() < HEADER_LEN {
        return Err(DecodeError::Short);
    }
    if u32_at(b, 0) != MAGIC {
        return Err(DecodeError::BadMagic);
    }
    if b[4] != VERSION {
        return Err(DecodeError::BadVersion);
    }
    let kind = match b[5] {
        1 => Kind::DeviceState,
        2 => Kind::Reply,
        3 => Kind::RobotCommand,
        4 => Kind::StatsRequest,
        5 => Kind::StatsReply,
        6 => Kind::Hello,
        7 => Kind::HelloReply,
        _ => return Err(DecodeError::BadKind),
    };
    let want = match kind {
        Kind::DeviceState => DEVICE_STATE_LEN,
        Kind::Reply => REPLY_LEN,
        Kind::RobotCommand => ROBOT_COMMAND_LEN,
        Kind::StatsRequest => STATS_REQUEST_LEN,
        Kind::StatsReply => STATS_REPLY_LEN,
        Kind::Hello => HELLO_LEN,
        Kind::HelloReply => HELLO_REPLY_LEN,
    };
    if b.len() < want {
        return Err(DecodeError::Short);
    }
    if b.len() > want {
        return Err(DecodeError::Long);
    }
    Ok(Header {
        kind,
        flags: u16::from_le_bytes([b[6], b[7]]),
        seq: u32_at(b, 8),
    })
}

/// Decode the framing of `b` and check that it is of `kind` and that its tag is the
/// key's: what every decoder below does first.
fn open(b: &[u8], kind: Kind, auth: &Authenticator) -> Result<Header, DecodeError> {
    let h = decode_header(b)?;
    if !auth.verify(b) {
        return Err(DecodeError::BadTag);
    }
    if h.kind != kind {
        return Err(DecodeError::BadKind);
    }
    Ok(h)
}

/// Decode a device state whose tag is `auth`'s (any other kind is
/// [`DecodeError::BadKind`]).
pub fn decode_device_state(b: &[u8], auth: &Authenticator) -> Result<DeviceState, DecodeError> {
    let h = open(b, Kind::DeviceState, auth)?;
    let hip = [f64_at(b, 20), f64_at(b, 28), f64_at(b, 36)];
    if !hip.iter().all(|x| x.is_finite()) {
        return Err(DecodeError::NonFinite);
    }
    Ok(DeviceState {
        seq: h.seq,
        t_us: u64_at(b, 12),
        hip_in_device: hip,
        session: session_of(b),
    })
}

fn header(out: &mut [u8], kind: Kind, flags: u16, seq: u32) {
    out[0..4].copy_from_slice(&MAGIC.to_le_bytes());
    out[4] = VERSION;
    out[5] = kind as u8;
    out[6..8].copy_from_slice(&flags.to_le_bytes());
    out[8..12].copy_from_slice(&seq.to_le_bytes());
}

/// Write the trailer: `session`, then the tag over everything before it.
fn seal(out: &mut [u8], session: u64, auth: &Authenticator) {
    let at = out.len() - TRAILER_LEN;
    out[at..at + 8].copy_from_slice(&session.to_le_bytes());
    auth.seal(out);
}

fn put_f64s(out: &mut [u8], at: usize, xs: &[f64]) {
    for (k, x) in xs.iter().enumerate() {
        out[at + 8 * k..at + 8 * k + 8].copy_from_slice(&x.to_le_bytes());
    }
}

/// Encode a device state (for clients and tests).
pub fn encode_device_state(s: &DeviceState, auth: &Authenticator) -> [u8; DEVICE_STATE_LEN] {
    let mut out = [0u8; DEVICE_STATE_LEN];
    header(&mut out, Kind::DeviceState, 0, s.seq);
    out[12..20].copy_from_slice(&s.t_us.to_le_bytes());
    put_f64s(&mut out, 20, &s.hip_in_device);
    seal(&mut out, s.session, auth);
    out
}

/// Encode a reply.
pub fn encode_reply(r: &Reply, auth: &Authenticator) -> [u8; REPLY_LEN] {
    let mut out = [0u8; REPLY_LEN];
    header(&mut out, Kind::Reply, 0, r.seq);
    out[12..20].copy_from_slice(&r.t_us.to_le_bytes());
    out[20..28].copy_from_slice(&r.server_time_us.to_le_bytes());
    put_f64s(&mut out, 28, &r.force_n);
    put_f64s(&mut out, 52, &r.theta_rad);
    put_f64s(&mut out, 84, &r.q_rad);
    out[148..150].copy_from_slice(&r.active.to_le_bytes());
    out[150] = r.state;
    out[151] = r.flags;
    out[152..156].copy_from_slice(&r.force_scale.to_le_bytes());
    out[156] = r.joint_count;
    seal(&mut out, r.session, auth);
    out
}

/// Decode a reply whose tag is `auth`'s (for clients and tests).
pub fn decode_reply(b: &[u8], auth: &Authenticator) -> Result<Reply, DecodeError> {
    let h = open(b, Kind::Reply, auth)?;
    let f = |at: usize, n: usize, out: &mut [f64]| {
        for (k, o) in out.iter_mut().enumerate().take(n) {
            *o = f64_at(b, at + 8 * k);
        }
    };
    let (mut force_n, mut theta_rad, mut q_rad) = ([0.0; 3], [0.0; 4], [0.0; JOINT_SLOTS]);
    f(28, 3, &mut force_n);
    f(52, 4, &mut theta_rad);
    f(84, JOINT_SLOTS, &mut q_rad);
    Ok(Reply {
        seq: h.seq,
        t_us: u64_at(b, 12),
        server_time_us: u64_at(b, 20),
        force_n,
        theta_rad,
        q_rad,
        joint_count: b[156],
        active: u16::from_le_bytes([b[148], b[149]]),
        state: b[150],
        flags: b[151],
        force_scale: f32::from_le_bytes([b[152], b[153], b[154], b[155]]),
        session: session_of(b),
    })
}

/// Encode a robot command.
pub fn encode_robot_command(c: &RobotCommand, auth: &Authenticator) -> [u8; ROBOT_COMMAND_LEN] {
    let mut out = [0u8; ROBOT_COMMAND_LEN];
    header(&mut out, Kind::RobotCommand, 0, c.seq);
    out[12..20].copy_from_slice(&c.server_time_us.to_le_bytes());
    put_f64s(&mut out, 20, &c.q_rad);
    put_f64s(&mut out, 84, &c.qd_rad_s);
    out[148] = c.flags;
    out[149] = c.joint_count;
    seal(&mut out, c.session, auth);
    out
}

/// Decode a robot command whose tag is `auth`'s (for robot-side clients and tests).
pub fn decode_robot_command(b: &[u8], auth: &Authenticator) -> Result<RobotCommand, DecodeError> {
    let h = open(b, Kind::RobotCommand, auth)?;
    let (mut q_rad, mut qd_rad_s) = ([0.0; JOINT_SLOTS], [0.0; JOINT_SLOTS]);
    for k in 0..JOINT_SLOTS {
        q_rad[k] = f64_at(b, 20 + 8 * k);
        qd_rad_s[k] = f64_at(b, 84 + 8 * k);
    }
    Ok(RobotCommand {
        seq: h.seq,
        server_time_us: u64_at(b, 12),
        q_rad,
        qd_rad_s,
        flags: b[148],
        joint_count: b[149],
        session: session_of(b),
    })
}

/// Encode a statistics request (answered in any session).
pub fn encode_stats_request(
    seq: u32,
    session: u64,
    auth: &Authenticator,
) -> [u8; STATS_REQUEST_LEN] {
    let mut out = [0u8; STATS_REQUEST_LEN];
    header(&mut out, Kind::StatsRequest, 0, seq);
    seal(&mut out, session, auth);
    out
}

/// Encode a statistics reply from its counters (order: docs/protocol.md).
pub fn encode_stats_reply(
    seq: u32,
    fields: &[u64; STATS_FIELDS],
    session: u64,
    auth: &Authenticator,
) -> [u8; STATS_REPLY_LEN] {
    let mut out = [0u8; STATS_REPLY_LEN];
    header(&mut out, Kind::StatsReply, 0, seq);
    for (k, x) in fields.iter().enumerate() {
        out[HEADER_LEN + 8 * k..HEADER_LEN + 8 * k + 8].copy_from_slice(&x.to_le_bytes());
    }
    seal(&mut out, session, auth);
    out
}

/// Decode a statistics reply whose tag is `auth`'s into its counters.
pub fn decode_stats_reply(
    b: &[u8],
    auth: &Authenticator,
) -> Result<[u64; STATS_FIELDS], DecodeError> {
    open(b, Kind::StatsReply, auth)?;
    let mut out = [0u64; STATS_FIELDS];
    for (k, x) in out.iter_mut().enumerate() {
        *x = u64_at(b, HEADER_LEN + 8 * k);
    }
    Ok(out)
}

/// Encode a hello (its trailer's session is 0: the asker has none yet).
pub fn encode_hello(h: &Hello, auth: &Authenticator) -> [u8; HELLO_LEN] {
    let mut out = [0u8; HELLO_LEN];
    header(&mut out, Kind::Hello, 0, h.seq);
    out[12..20].copy_from_slice(&h.nonce.to_le_bytes());
    seal(&mut out, 0, auth);
    out
}

/// Decode a hello whose tag is `auth`'s.
pub fn decode_hello(b: &[u8], auth: &Authenticator) -> Result<Hello, DecodeError> {
    let h = open(b, Kind::Hello, auth)?;
    Ok(Hello {
        seq: h.seq,
        nonce: u64_at(b, 12),
    })
}

/// Encode a hello reply.
pub fn encode_hello_reply(r: &HelloReply, auth: &Authenticator) -> [u8; HELLO_REPLY_LEN] {
    let mut out = [0u8; HELLO_REPLY_LEN];
    let flags = if r.device_seq.is_some() {
        FLAG_DEVICE_SEEN
    } else {
        0
    };
    header(&mut out, Kind::HelloReply, flags, r.seq);
    out[12..20].copy_from_slice(&r.nonce.to_le_bytes());
    out[20..24].copy_from_slice(&r.device_seq.unwrap_or(0).to_le_bytes());
    out[24..28].copy_from_slice(&r.command_seq.to_le_bytes());
    seal(&mut out, r.session, auth);
    out
}

/// Decode a hello reply whose tag is `auth`'s.
pub fn decode_hello_reply(b: &[u8], auth: &Authenticator) -> Result<HelloReply, DecodeError> {
    let h = open(b, Kind::HelloReply, auth)?;
    Ok(HelloReply {
        seq: h.seq,
        nonce: u64_at(b, 12),
        session: session_of(b),
        device_seq: (h.flags & FLAG_DEVICE_SEEN != 0).then(|| u32_at(b, 20)),
        command_seq: u32_at(b, 24),
    })
}

#[cfg(test)]
mod tests {
    use super::super::key::Key;
    use super::*;

    fn keyed() -> Authenticator {
        Authenticator::new(&Key::from_hex(&"5a".repeat(32)).unwrap())
    }

    #[test]
    fn round_trips_and_refusals() {
        for auth in [Authenticator::none(), keyed()] {
            let s = DeviceState {
                seq: 7,
                t_us: 123_456,
                hip_in_device: [0.01, -0.02, 0.03],
                session: 0x1234_5678_9abc_def0,
            };
            let b = encode_device_state(&s, &auth);
            assert_eq!(&b[0..4], b"LIMN");
            assert_eq!(session_of(&b), s.session);
            assert_eq!(decode_device_state(&b, &auth), Ok(s));
            assert_eq!(
                decode_device_state(&b[..43], &auth),
                Err(DecodeError::Short)
            );
            let mut long = b.to_vec();
            long.push(0);
            assert_eq!(decode_device_state(&long, &auth), Err(DecodeError::Long));
            let mut bad = b;
            bad[0] = b'X';
            assert_eq!(decode_device_state(&bad, &auth), Err(DecodeError::BadMagic));
            for old_or_new in [1, 2, 3, VERSION + 1] {
                let mut bad = b;
                bad[4] = old_or_new;
                assert_eq!(
                    decode_device_state(&bad, &auth),
                    Err(DecodeError::BadVersion)
                );
            }
            let mut bad = b;
            bad[5] = 9;
            assert_eq!(decode_device_state(&bad, &auth), Err(DecodeError::BadKind));
            let mut nan = s;
            nan.hip_in_device[1] = f64::NAN;
            assert_eq!(
                decode_device_state(&encode_device_state(&nan, &auth), &auth),
                Err(DecodeError::NonFinite)
            );
            let r = Reply {
                seq: 9,
                t_us: 5,
                server_time_us: 6,
                force_n: [1.0, 2.0, 3.0],
                theta_rad: [0.1, 0.2, 0.3, 0.4],
                q_rad: [1.0, 1.1, 1.2, 1.3, 1.4, 1.5, 1.6, 0.0],
                joint_count: 7,
                active: 0b1000,
                state: 1,
                flags: FLAG_RAMPING,
                force_scale: 0.5,
                session: 3,
            };
            assert_eq!(decode_reply(&encode_reply(&r, &auth), &auth), Ok(r));
            assert_eq!(r.joints().len(), 7);
            let c = RobotCommand {
                seq: 3,
                server_time_us: 8,
                q_rad: [0.5, 0.5, 0.5, 0.5, 0.5, 0.0, 0.0, 0.0],
                qd_rad_s: [-0.25, 0.125, 0.0, 1.5, 0.0, 0.0, 0.0, 0.0],
                flags: FLAG_HOLD,
                joint_count: 5,
                session: 3,
            };
            assert_eq!(c.joints(), &[0.5; 5]);
            assert_eq!(c.velocities().len(), 5);
            assert_eq!(
                decode_robot_command(&encode_robot_command(&c, &auth), &auth),
                Ok(c)
            );
            let fields = [42u64; STATS_FIELDS];
            assert_eq!(
                decode_stats_reply(&encode_stats_reply(1, &fields, 3, &auth), &auth),
                Ok(fields)
            );
            let hello = Hello { seq: 4, nonce: 99 };
            assert_eq!(decode_hello(&encode_hello(&hello, &auth), &auth), Ok(hello));
            for device_seq in [None, Some(0), Some(u32::MAX)] {
                let h = HelloReply {
                    seq: 4,
                    nonce: 99,
                    session: 77,
                    device_seq,
                    command_seq: 12,
                };
                assert_eq!(
                    decode_hello_reply(&encode_hello_reply(&h, &auth), &auth),
                    Ok(h)
                );
            }
        }
    }

    #[test]
    fn a_keyed_reader_refuses_what_another_key_or_none_tagged() {
        let s = DeviceState {
            seq: 1,
            t_us: 2,
            hip_in_device: [0.0; 3],
            session: 5,
        };
        let untagged = encode_device_state(&s, &Authenticator::none());
        assert_eq!(
            decode_device_state(&untagged, &keyed()),
            Err(DecodeError::BadTag)
        );
        let other = Authenticator::new(&Key::from_hex(&"a5".repeat(32)).unwrap());
        let wrong = encode_device_state(&s, &other);
        assert_eq!(
            decode_device_state(&wrong, &keyed()),
            Err(DecodeError::BadTag)
        );
        // A reader without a key takes any tag.
        assert_eq!(decode_device_state(&wrong, &Authenticator::none()), Ok(s));
    }
}

#[cfg(test)]
mod robustness {
    use super::super::key::Key;
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(4000))]

        /// Arbitrary bytes never panic a decoder, and whatever decodes re-encodes alike.
        #[test]
        fn decoders_take_any_bytes(data in prop::collection::vec(any::<u8>(), 0..240)) {
            let auth = Authenticator::none();
            let _ = decode_header(&data);
            let _ = session_of(&data);
            if let Ok(s) = decode_device_state(&data, &auth) {
                prop_assert!(s.hip_in_device.iter().all(|x| x.is_finite()));
                let again = encode_device_state(&s, &auth);
                prop_assert_eq!(&again[8..DEVICE_STATE_LEN - TAG_LEN], &data[8..DEVICE_STATE_LEN - TAG_LEN]);
            }
            let _ = decode_reply(&data, &auth);
            let _ = decode_robot_command(&data, &auth);
            let _ = decode_stats_reply(&data, &auth);
            let _ = decode_hello(&data, &auth);
            let _ = decode_hello_reply(&data, &auth);
        }

        /// Keyed device states with one bit changed anywhere: never accepted; refused for
        /// the framing if the flip is in it, else for the tag.
        #[test]
        fn one_flipped_bit(seq in any::<u32>(), x in -1.0f64..1.0, at in 0usize..DEVICE_STATE_LEN, bit in 0u8..8) {
            let auth = Authenticator::new(&Key::from_hex(&"17".repeat(32)).unwrap());
            let mut b = encode_device_state(&DeviceState { seq, t_us: 1, hip_in_device: [x, -x, 0.5 * x], session: 9 }, &auth);
            b[at] ^= 1 << bit;
            match decode_device_state(&b, &auth) {
                Ok(s) => prop_assert!(false, "a corrupted datagram was accepted: {:?}", s),
                Err(DecodeError::BadMagic) => prop_assert!(at < 4),
                Err(DecodeError::BadVersion) => prop_assert_eq!(at, 4),
                Err(DecodeError::BadKind) | Err(DecodeError::Short) | Err(DecodeError::Long) => prop_assert_eq!(at, 5),
                Err(DecodeError::BadTag) => prop_assert!(at >= 6),
                Err(e) => prop_assert!(false, "refused for {:?}", e),
            }
        }
    }
}
