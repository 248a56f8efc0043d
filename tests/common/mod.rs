//! Helpers shared by the integration tests.

#[allow(dead_code)]
pub mod adversarial;
#[allow(dead_code)]
pub mod arm_oracle;
#[allow(dead_code)]
pub mod oracle;
#[allow(dead_code)]
pub mod youbot;

use std::path::PathBuf;

#[allow(dead_code)] // not every test binary that shares this module needs one
/// A fresh, empty temporary directory for one test (named after the test process and
/// `name`, so that parallel tests and test binaries never share one).
pub fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("limen-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A running `limen serve` (the exact renderer, a free port on loopback), killed when
/// dropped so that a failed test leaves nothing running.
#[allow(dead_code)] // not every test binary that shares this module starts a server
pub struct Server {
    /// The process.
    pub child: std::process::Child,
    /// Where it listens.
    pub addr: std::net::SocketAddr,
    /// Its standard output after the first line (the statistics at shutdown).
    pub out: std::io::BufReader<std::process::ChildStdout>,
    /// Its standard error, when captured.
    pub err: Option<std::process::ChildStderr>,
    /// Its session (from a hello; 0 when `--key-file` or LIMEN_KEY is among the
    /// arguments and the test asks itself).
    pub session: u64,
}

#[allow(dead_code)]
impl Server {
    /// Send it SIGTERM, as Ctrl-C or a service manager would.
    pub fn terminate(&self) {
        let status = std::process::Command::new("kill")
            .args(["-TERM", &self.child.id().to_string()])
            .status()
            .unwrap();
        assert!(status.success());
    }

    /// [`terminate`](Self::terminate) it and wait for it to exit cleanly.
    pub fn stop(&mut self) {
        self.terminate();
        assert!(self.child.wait().unwrap().success());
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.child.kill();
    }
}

/// Wait up to half a second on `socket` for the reply to state `seq` (skipping watchdog
/// replies), calling `check` on every reply that arrives meanwhile; `None` on time-out.
#[allow(dead_code)]
pub fn wait_reply(
    socket: &std::net::UdpSocket,
    seq: u32,
    mut check: impl FnMut(&limen::bridge::protocol::Reply),
) -> Option<limen::bridge::protocol::Reply> {
    use limen::bridge::protocol::{decode_reply, FLAG_WATCHDOG};
    let mut buf = [0u8; 512];
    let deadline = std::time::Instant::now() + std::time::Duration::from_millis(500);
    while std::time::Instant::now() < deadline {
        if let Ok((n, _)) = socket.recv_from(&mut buf) {
            let r = decode_reply(&buf[..n], &limen::bridge::Authenticator::none())
                .expect("every datagram limen sends decodes");
            check(&r);
            if r.seq == seq && r.flags & FLAG_WATCHDOG == 0 {
                return Some(r);
            }
        }
    }
    None
}

/// Start `limen serve --bind 127.0.0.1:0 --renderer exact` with `extra` arguments, and
/// read the address it prints.
#[allow(dead_code)]
pub fn start_server(extra: &[&str]) -> Server {
    start_server_under(&[], extra, false)
}

/// [`start_server`] run under `wrapper` (a command that runs the rest of its arguments,
/// such as `prlimit ... --`), with standard error piped into `err` when `capture_stderr`.
#[allow(dead_code)]
pub fn start_server_under(wrapper: &[&str], extra: &[&str], capture_stderr: bool) -> Server {
    use std::io::BufRead;
    let exe = env!("CARGO_BIN_EXE_limen");
    let mut command = match wrapper.split_first() {
        Some((program, args)) => {
            let mut c = std::process::Command::new(program);
            c.args(args).arg(exe);
            c
        }
        None => std::process::Command::new(exe),
    };
    let mut child = command
        .args(["serve", "--bind", "127.0.0.1:0", "--renderer", "exact"])
        .args(extra)
        .env_remove(limen::bridge::KEY_ENV)
        .stdout(std::process::Stdio::piped())
        .stderr(if capture_stderr {
            std::process::Stdio::piped()
        } else {
            std::process::Stdio::inherit()
        })
        .spawn()
        .unwrap();
    let err = child.stderr.take();
    let mut out = std::io::BufReader::new(child.stdout.take().unwrap());
    let mut line = String::new();
    out.read_line(&mut line).unwrap();
    let addr = line
        .split("udp://")
        .nth(1)
        .and_then(|s| s.split(',').next())
        .and_then(|s| s.trim().parse().ok())
        .unwrap_or_else(|| panic!("limen serve printed no address: {line:?}"));
    let session = if extra.contains(&"--key-file") {
        0
    } else {
        ask_session(addr)
    };
    Server {
        child,
        addr,
        out,
        err,
        session,
    }
}

/// A new key file in `dir`, made as a user would: `limen key new`.
#[allow(dead_code)]
pub fn new_key_file(dir: &std::path::Path) -> PathBuf {
    let path = dir.join("limen.key");
    let made = std::process::Command::new(env!("CARGO_BIN_EXE_limen"))
        .args(["key", "new", path.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(
        made.status.success(),
        "{}",
        String::from_utf8_lossy(&made.stderr)
    );
    path
}

/// The session of the keyless limen at `addr`, from a hello (waits up to 20 s for it to
/// start answering).
#[allow(dead_code)]
pub fn ask_session(addr: std::net::SocketAddr) -> u64 {
    let socket = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    limen::bridge::client::hello(
        &socket,
        addr,
        &limen::bridge::Authenticator::none(),
        std::time::Duration::from_secs(20),
    )
    .expect("limen serve answers a hello")
    .session
}

/// A keyless device state in `session`.
#[allow(dead_code)]
pub fn device_state(
    seq: u32,
    hip: [f64; 3],
    session: u64,
) -> [u8; limen::bridge::protocol::DEVICE_STATE_LEN] {
    use limen::bridge::protocol::{encode_device_state, DeviceState};
    encode_device_state(
        &DeviceState {
            seq,
            t_us: u64::from(seq) * 1000,
            hip_in_device: hip,
            session,
        },
        &limen::bridge::Authenticator::none(),
    )
}
