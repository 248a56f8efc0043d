//! `limen serve --realtime`: real-time practice for the bridge's thread, as ros2_control
//! and the dVRK use it. Memory locked (no page faults in the loop), the thread under
//! SCHED_FIFO and pinned to a core of its own, and a receive buffer sized for a burst of
//! device states. Whatever the system refuses is a warning that says how to allow it,
//! and the bridge runs on as a normal thread.

use std::net::UdpSocket;

/// SCHED_FIFO priority of the real-time thread (1 to 99; the kernel's own threads run
/// at 50, ros2_control's default).
pub const PRIORITY: i32 = 80;

/// The receive buffer asked for: a second of device states at 1 kHz, with the kernel's
/// per-datagram overhead (about 1 KiB each).
pub const RECEIVE_BUFFER_BYTES: usize = 1 << 20;

/// What was set up, and what the system refused (with what to do).
#[derive(Debug, Default)]
pub struct Setup {
    /// Done, in words.
    pub applied: Vec<String>,
    /// Refused, each with the reason and how to allow it.
    pub refused: Vec<String>,
}

impl Setup {
    /// Add what `other` did and what it was refused.
    pub fn merge(&mut self, other: Setup) {
        self.applied.extend(other.applied);
        self.refused.extend(other.refused);
    }
}

/// Lock memory and size the socket's receive buffer (for the whole process).
pub fn prepare_process(socket: &UdpSocket) -> Setup {
    let mut setup = Setup::default();
    imp::lock_memory(&mut setup);
    imp::receive_buffer(socket, &mut setup);
    setup
}

/// Make the calling thread real-time: SCHED_FIFO at [`PRIORITY`], pinned to the last
/// core.
pub fn prepare_thread() -> Setup {
    let mut setup = Setup::default();
    imp::fifo(&mut setup);
    imp::pin(&mut setup);
    setup
}

#[cfg(target_os = "linux")]
mod imp {
    use super::{Setup, PRIORITY, RECEIVE_BUFFER_BYTES};
    use std::os::fd::AsRawFd;

    fn os_error() -> String {
        std::io::Error::last_os_error().to_string()
    }

    pub fn lock_memory(setup: &mut Setup) {
        // SAFETY: mlockall takes flags only.
        if unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } == 0 {
            setup.applied.push("memory locked".into());
        } else {
            setup.refused.push(format!(
                "mlockall refused ({}): raise the memlock limit (`ulimit -l unlimited`, or \
                 `memlock` in /etc/security/limits.conf) or grant CAP_IPC_LOCK",
                os_error()
            ));
        }
    }

    pub fn receive_buffer(socket: &std::net::UdpSocket, setup: &mut Setup) {
        let fd = socket.as_raw_fd();
        let want = RECEIVE_BUFFER_BYTES as libc::c_int;
        let size = std::mem::size_of::<libc::c_int>() as libc::socklen_t;
        // SAFETY: a valid socket and a pointer to an int of the given size.
        let set = |opt| unsafe {
            libc::setsockopt(
                fd,
                libc::SOL_SOCKET,
                opt,
                (&want as *const libc::c_int).cast(),
                size,
            )
        };
        // SO_RCVBUFFORCE passes rmem_max with CAP_NET_ADMIN; SO_RCVBUF is capped by it.
        let forced = set(libc::SO_RCVBUFFORCE) == 0;
        if !forced {
            set(libc::SO_RCVBUF);
        }
        let mut got: libc::c_int = 0;
        let mut len = size;
        // SAFETY: as above, with room for the answer.
        unsafe {
            libc::getsockopt(
                fd,
                libc::SOL_SOCKET,
                libc::SO_RCVBUF,
                (&mut got as *mut libc::c_int).cast(),
                &mut len,
            )
        };
        // Linux reports twice what it books for data.
        if got as usize >= RECEIVE_BUFFER_BYTES {
            setup.applied.push(format!("receive buffer {got} bytes"));
        } else {
            setup.refused.push(format!(
                "the receive buffer is {got} bytes, not {RECEIVE_BUFFER_BYTES}: raise \
                 net.core.rmem_max (`sysctl -w net.core.rmem_max={}`) or grant CAP_NET_ADMIN",
                2 * RECEIVE_BUFFER_BYTES
            ));
        }
    }

    pub fn fifo(setup: &mut Setup) {
        let param = libc::sched_param {
            sched_priority: PRIORITY,
        };
        // SAFETY: the calling thread and a valid parameter.
        let rc =
            unsafe { libc::pthread_setschedparam(libc::pthread_self(), libc::SCHED_FIFO, &param) };
        if rc == 0 {
            setup
                .applied
                .push(format!("SCHED_FIFO priority {PRIORITY}"));
        } else {
            setup.refused.push(format!(
                "SCHED_FIFO refused ({}): allow real-time priorities (`ulimit -r 99`, or \
                 `rtprio` in /etc/security/limits.conf) or grant CAP_SYS_NICE",
                std::io::Error::from_raw_os_error(rc)
            ));
        }
    }

    pub fn pin(setup: &mut Setup) {
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        let core = cores - 1;
        // SAFETY: a zeroed cpu_set_t is empty; CPU_SET writes within it.
        let rc = unsafe {
            let mut set: libc::cpu_set_t = std::mem::zeroed();
            libc::CPU_SET(core, &mut set);
            libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set)
        };
        if rc == 0 {
            setup
                .applied
                .push(format!("pinned to core {core} of {cores}"));
        } else {
            setup.refused.push(format!(
                "pinning to core {core} refused ({}): the bridge runs on any core",
                os_error()
            ));
        }
    }
}

#[cfg(not(target_os = "linux"))]
mod imp {
    use super::Setup;

    fn unsupported(setup: &mut Setup, what: &str) {
        setup
            .refused
            .push(format!("{what}: not supported on this system (Linux only)"));
    }

    pub fn lock_memory(setup: &mut Setup) {
        unsupported(setup, "locking memory");
    }

    pub fn receive_buffer(_: &std::net::UdpSocket, setup: &mut Setup) {
        unsupported(setup, "sizing the receive buffer");
    }

    pub fn fifo(setup: &mut Setup) {
        unsupported(setup, "SCHED_FIFO");
    }

    pub fn pin(setup: &mut Setup) {
        unsupported(setup, "pinning to a core");
    }
}
