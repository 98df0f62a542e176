//! A source's datagram socket, sized for a busy machine
//! (docs/sources.md#under-load): the kernel's default receive buffer
//! (~208 KiB on Linux) holds about 43 of the paper's frames of 300 markers,
//! 43 ms at 1 kHz — less than a receive thread may wait for a core when
//! both are busy with a build or a software renderer. A second of frames
//! is asked for instead, and the receive thread's priority raised where the
//! system allows it.

use std::io;
use std::net::{SocketAddr, UdpSocket};

use socket2::{Domain, Protocol, Socket, Type};

/// The receive buffer a datagram source asks for: a second of the paper's
/// frames of 300 markers at 1 kHz (3.6 MB), doubled for bursts.
pub const RECEIVE_BUFFER: usize = 8 << 20;

/// A UDP socket bound to `addr` whose receive buffer was asked to be
/// `buffer` bytes (0: the kernel's default); the socket and the size the
/// kernel granted.
pub fn bind_datagrams(addr: SocketAddr, buffer: usize) -> io::Result<(UdpSocket, usize)> {
    let s = Socket::new(Domain::for_address(addr), Type::DGRAM, Some(Protocol::UDP))?;
    if buffer > 0 {
        // beyond net.core.rmem_max the kernel caps the request silently; a
        // privileged process may force it
        let _ = s.set_recv_buffer_size(buffer);
        if s.recv_buffer_size().unwrap_or(0) < buffer {
            force_recv_buffer(&s, buffer);
        }
    }
    s.bind(&addr.into())?;
    let granted = s.recv_buffer_size().unwrap_or(0);
    Ok((s.into(), granted))
}

#[cfg(target_os = "linux")]
fn force_recv_buffer(s: &Socket, buffer: usize) {
    use std::os::fd::AsRawFd;
    let v = buffer.min(i32::MAX as usize) as libc::c_int;
    // SAFETY: a valid socket descriptor and a c_int option value of the given size
    unsafe {
        libc::setsockopt(
            s.as_raw_fd(),
            libc::SOL_SOCKET,
            libc::SO_RCVBUFFORCE,
            &v as *const libc::c_int as *const libc::c_void,
            std::mem::size_of::<libc::c_int>() as libc::socklen_t,
        );
    }
}

#[cfg(not(target_os = "linux"))]
fn force_recv_buffer(_: &Socket, _: usize) {}

/// Let the calling thread (a receive thread) run before ordinary work when
/// cores are scarce: a higher priority where the system grants it (root, or
/// CAP_SYS_NICE), nothing otherwise.
pub fn raise_priority() {
    #[cfg(target_os = "linux")]
    // SAFETY: setpriority on this thread's own id; failure (no privilege) changes nothing
    unsafe {
        let tid = libc::syscall(libc::SYS_gettid) as libc::id_t;
        libc::setpriority(libc::PRIO_PROCESS, tid, -10);
    }
}

/// What a granted size means for a source, in words, where it is less than asked.
pub fn shortfall(asked: usize, granted: usize) -> Option<String> {
    // Linux reports twice what it was given (its own bookkeeping counts)
    (asked > 0 && granted < asked).then(|| {
        format!(
            "the kernel gave its socket {} KiB of the {} KiB asked: frames may be dropped when the machine is busy \
             (raise net.core.rmem_max, e.g. `sysctl -w net.core.rmem_max={asked}`, or run as root)",
            granted / 1024,
            asked / 1024
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The buffer asked for is granted (as root, forced), or its shortfall
    /// is said with the setting that lifts it.
    #[test]
    fn a_second_of_buffer_is_asked_for_and_a_shortfall_said() {
        let (s, granted) = bind_datagrams("127.0.0.1:0".parse().unwrap(), RECEIVE_BUFFER).unwrap();
        assert!(s.local_addr().unwrap().port() > 0);
        let (_, default) = bind_datagrams("127.0.0.1:0".parse().unwrap(), 0).unwrap();
        assert!(granted >= default, "{granted} < the default {default}");
        match shortfall(RECEIVE_BUFFER, granted) {
            None => assert!(granted >= RECEIVE_BUFFER),
            Some(why) => assert!(why.contains("net.core.rmem_max"), "{why}"),
        }
        assert!(shortfall(RECEIVE_BUFFER, 212_992).unwrap().contains("208 KiB of the 8192 KiB"));
    }
}
