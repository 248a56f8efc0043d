//! The other ends of the protocol, for drivers written in Rust, the tests and the load
//! test: a device that asks limen for its session and then streams stylus positions, and
//! a robot side that takes only the session's tagged commands, in order.

use std::net::{SocketAddr, UdpSocket};
use std::time::{Duration, Instant};

use super::key::{random_bytes, Authenticator};
use super::protocol::*;

/// Where a process on this machine reaches a socket bound to `bound`: the address itself,
/// or for an unspecified one (0.0.0.0, `[::]`) the loopback address of its family (an IPv4
/// sender cannot reach a socket bound to `[::1]`, nor the other way round).
pub fn reachable(bound: SocketAddr) -> SocketAddr {
    let mut to = bound;
    if to.ip().is_unspecified() {
        to.set_ip(loopback_of(&bound));
    }
    to
}

/// The loopback address of `addr`'s family.
pub fn loopback_of(addr: &SocketAddr) -> std::net::IpAddr {
    if addr.is_ipv6() {
        std::net::Ipv6Addr::LOCALHOST.into()
    } else {
        std::net::Ipv4Addr::LOCALHOST.into()
    }
}

/// Ask the limen at `server` for its session from `socket`, resending every 50 ms until
/// `timeout`: the reply must carry this hello's random nonce and the key's tag.
pub fn hello(
    socket: &UdpSocket,
    server: SocketAddr,
    auth: &Authenticator,
    timeout: Duration,
) -> std::io::Result<HelloReply> {
    let nonce = u64::from_le_bytes(random_bytes()?);
    let ask = encode_hello(&Hello { seq: 0, nonce }, auth);
    let until = Instant::now() + timeout;
    let mut buf = [0u8; 512];
    let before = socket.read_timeout()?;
    socket.set_read_timeout(Some(Duration::from_millis(50)))?;
    let found = loop {
        if Instant::now() >= until {
            break Err(std::io::Error::new(
                std::io::ErrorKind::TimedOut,
                format!(
                    "no hello reply from limen at {server} (is it running, with the same key?)"
                ),
            ));
        }
        socket.send_to(&ask, server)?;
        let wait = Instant::now() + Duration::from_millis(50);
        while Instant::now() < wait {
            match socket.recv_from(&mut buf) {
                Ok((n, from)) if from == server => {
                    if let Ok(r) = decode_hello_reply(&buf[..n], auth) {
                        if r.nonce == nonce {
                            socket.set_read_timeout(before)?;
                            return Ok(r);
                        }
                    }
                }
                Ok(_) => {}
                Err(_) => break,
            }
        }
    };
    socket.set_read_timeout(before)?;
    found
}

/// A device's end: states out, replies in, in limen's session.
#[derive(Debug)]
pub struct DeviceClient {
    socket: UdpSocket,
    server: SocketAddr,
    auth: Authenticator,
    session: u64,
    next_seq: u32,
}

impl DeviceClient {
    /// Bind a local port (loopback for a loopback server), ask `server` for its session
    /// (within `timeout`) and start the sequence after the session's last accepted state.
    pub fn connect(
        server: SocketAddr,
        auth: Authenticator,
        timeout: Duration,
    ) -> std::io::Result<DeviceClient> {
        let local: SocketAddr = match (server.is_ipv6(), server.ip().is_loopback()) {
            (false, true) => (std::net::Ipv4Addr::LOCALHOST, 0).into(),
            (false, false) => (std::net::Ipv4Addr::UNSPECIFIED, 0).into(),
            (true, true) => (std::net::Ipv6Addr::LOCALHOST, 0).into(),
            (true, false) => (std::net::Ipv6Addr::UNSPECIFIED, 0).into(),
        };
        let socket = UdpSocket::bind(local)?;
        let h = hello(&socket, server, &auth, timeout)?;
        Ok(DeviceClient {
            socket,
            server,
            auth,
            session: h.session,
            next_seq: h.device_seq.map_or(1, |s| s.wrapping_add(1)),
        })
    }

    /// The session limen gave.
    pub fn session(&self) -> u64 {
        self.session
    }

    /// The socket (to set its time-out, or to send something else from it).
    pub fn socket(&self) -> &UdpSocket {
        &self.socket
    }

    /// The sequence number the next state gets.
    pub fn next_seq(&self) -> u32 {
        self.next_seq
    }

    /// Send the stylus at `hip_in_device` (metres) stamped `t_us`; returns its `seq`.
    pub fn send(&mut self, hip_in_device: [f64; 3], t_us: u64) -> std::io::Result<u32> {
        let seq = self.next_seq;
        let state = DeviceState {
            seq,
            t_us,
            hip_in_device,
            session: self.session,
        };
        self.socket
            .send_to(&encode_device_state(&state, &self.auth), self.server)?;
        self.next_seq = seq.wrapping_add(1);
        Ok(seq)
    }

    /// The next reply from limen in this session with the key's tag, waiting up to the
    /// socket's read time-out; anything else that arrives is skipped. None on time-out.
    pub fn recv_reply(&self) -> Option<Reply> {
        let mut buf = [0u8; 512];
        loop {
            let (n, from) = self.socket.recv_from(&mut buf).ok()?;
            if from != self.server {
                continue;
            }
            match decode_reply(&buf[..n], &self.auth) {
                Ok(r) if r.session == self.session => return Some(r),
                _ => continue,
            }
        }
    }

    /// limen's statistics: asked up to 5 times, a second apart (replies queued on the
    /// socket, watchdog replies say, are read past).
    pub fn stats(&self) -> Option<[u64; STATS_FIELDS]> {
        let before = self.socket.read_timeout().ok()?;
        self.socket
            .set_read_timeout(Some(Duration::from_millis(200)))
            .ok()?;
        let mut buf = [0u8; 512];
        let mut found = None;
        for attempt in 0..5 {
            let ask = encode_stats_request(attempt, self.session, &self.auth);
            if self.socket.send_to(&ask, self.server).is_err() {
                break;
            }
            let until = Instant::now() + Duration::from_secs(1);
            while found.is_none() && Instant::now() < until {
                let Ok((n, _)) = self.socket.recv_from(&mut buf) else {
                    break;
                };
                found = decode_stats_reply(&buf[..n], &self.auth)
                    .ok()
                    .filter(|_| buf[8..12] == attempt.to_le_bytes());
            }
            if found.is_some() {
                break;
            }
        }
        self.socket.set_read_timeout(before).ok()?;
        found
    }
}

/// A robot's end: takes a robot command only if it has the key's tag, carries the
/// session limen gave this robot's hello, and is ahead of the last one taken.
#[derive(Debug)]
pub struct RobotReceiver {
    auth: Authenticator,
    session: u64,
    last_seq: u32,
}

impl RobotReceiver {
    /// Ask the limen at `server` for its session from `socket` (the one limen sends robot
    /// commands to), within `timeout`.
    pub fn connect(
        socket: &UdpSocket,
        server: SocketAddr,
        auth: Authenticator,
        timeout: Duration,
    ) -> std::io::Result<RobotReceiver> {
        let h = hello(socket, server, &auth, timeout)?;
        Ok(RobotReceiver {
            auth,
            session: h.session,
            last_seq: h.command_seq,
        })
    }

    /// The command in `datagram`, if it is one to take: tagged, this session's, ahead of
    /// the last one taken (serial-number arithmetic). Anything else: None.
    pub fn accept(&mut self, datagram: &[u8]) -> Option<RobotCommand> {
        let c = decode_robot_command(datagram, &self.auth).ok()?;
        if c.session != self.session || (c.seq.wrapping_sub(self.last_seq) as i32) <= 0 {
            return None;
        }
        self.last_seq = c.seq;
        Some(c)
    }
}
