//! Replaying a motion file to a network peer, as the paper's UDP frames,
//! OSC bundles or a TCP byte stream, at the file's rate or a given one.

use std::io::{self, Write};
use std::net::{TcpStream, ToSocketAddrs, UdpSocket};
use std::sync::atomic::{AtomicBool, Ordering::Relaxed};
use std::time::{Duration, Instant};

use phyxel::Marker;

use crate::source::playback::FrameStore;
use crate::wire::{osc, udp};

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Wire {
    Udp,
    Tcp,
    Osc,
}

#[derive(Debug, Clone)]
pub struct SendOptions {
    pub wire: Wire,
    /// Frames per second; `None`: the file's own timing.
    pub rate: Option<f64>,
    pub looped: bool,
    /// Send 3D frames (default: if the file has heights).
    pub three_d: Option<bool>,
    pub big_endian: bool,
}

#[derive(Debug, Clone, Default)]
pub struct SendReport {
    pub frames: u64,
    pub bytes: u64,
    pub seconds: f64,
    /// The most a frame went out after its time.
    pub max_late_s: f64,
    /// Frames whose markers carried parameters of their own that the wire
    /// could not (UDP and TCP frames carry positions only; OSC carries them).
    pub params_dropped: u64,
}

enum Link {
    Udp(UdpSocket),
    Tcp(TcpStream),
}

/// Send every frame of `store` to `target`, pacing them in real time, until
/// the end (or forever with `looped`) or until `stop` is set. `progress`
/// hears the count of frames sent.
pub fn send(
    store: &mut dyn FrameStore,
    target: &str,
    opts: &SendOptions,
    stop: &AtomicBool,
    progress: &mut dyn FnMut(u64),
) -> io::Result<SendReport> {
    let addr = target
        .to_socket_addrs()
        .map_err(|e| io::Error::new(e.kind(), format!("cannot resolve `{target}`: {e}")))?
        .next()
        .ok_or_else(|| io::Error::new(io::ErrorKind::InvalidInput, format!("no address in `{target}`")))?;
    let mut link = match opts.wire {
        Wire::Udp | Wire::Osc => {
            let s = UdpSocket::bind(if addr.is_ipv4() { "0.0.0.0:0" } else { "[::]:0" })?;
            s.connect(addr)?;
            Link::Udp(s)
        }
        Wire::Tcp => Link::Tcp(
            TcpStream::connect(addr).map_err(|e| io::Error::new(e.kind(), format!("cannot connect to {addr}: {e}")))?,
        ),
    };
    let n = store.frame_count();
    if n == 0 {
        return Ok(SendReport::default());
    }
    if let Some(r) = opts.rate {
        if !(r > 0.0 && r.is_finite()) {
            return Err(io::Error::new(io::ErrorKind::InvalidInput, format!("--rate must be positive, got {r}")));
        }
    }
    let three_d = opts.three_d.unwrap_or_else(|| store.is_3d());
    let t0 = store.frame_time(0);
    let time_of = |store: &dyn FrameStore, i: u64| match opts.rate {
        Some(r) => i as f64 / r,
        None => store.frame_time(i) - t0,
    };
    // one pass lasts one frame interval past its last frame
    let last = time_of(store, n - 1);
    let period = last + if n > 1 { last / (n - 1) as f64 } else { opts.rate.map_or(0.01, |r| 1.0 / r) };
    let mut markers: Vec<Marker> = Vec::new();
    let mut bytes = Vec::new();
    let mut report = SendReport::default();
    let start = Instant::now();
    let mut number: u32 = 0;
    let mut pass = 0u64;
    'outer: loop {
        for i in 0..n {
            if stop.load(Relaxed) {
                break 'outer;
            }
            let due = pass as f64 * period + time_of(store, i);
            let now = start.elapsed().as_secs_f64();
            if due > now {
                std::thread::sleep(Duration::from_secs_f64(due - now));
            } else {
                report.max_late_s = report.max_late_s.max(now - due);
            }
            store.read(i, &mut markers).map_err(|e| io::Error::new(io::ErrorKind::InvalidData, e))?;
            match opts.wire {
                Wire::Osc => bytes = osc::encode_frame(number, &markers, three_d),
                _ => {
                    if markers.iter().any(Marker::has_params) {
                        report.params_dropped += 1;
                    }
                    udp::encode(number, &markers, three_d, opts.big_endian, &mut bytes)
                }
            }
            match &mut link {
                Link::Udp(_) if bytes.len() > udp::MAX_DATAGRAM => {
                    return Err(io::Error::new(
                        io::ErrorKind::InvalidInput,
                        format!(
                            "frame {i} has {} markers: {} bytes, more than the {} bytes one UDP datagram holds \
                             (at most {} 2D or {} 3D markers a frame{}); send it over TCP with --tcp",
                            markers.len(),
                            bytes.len(),
                            udp::MAX_DATAGRAM,
                            udp::max_markers_per_datagram(false),
                            udp::max_markers_per_datagram(true),
                            if opts.wire == Wire::Osc { ", a few less in an OSC bundle" } else { "" }
                        ),
                    ));
                }
                Link::Udp(s) => {
                    if let Err(e) = s.send(&bytes) {
                        // a peer not listening yet (ECONNREFUSED on loopback) is not fatal for UDP
                        if e.kind() != io::ErrorKind::ConnectionRefused {
                            return Err(io::Error::new(e.kind(), format!("sending to {addr}: {e}")));
                        }
                    }
                }
                Link::Tcp(s) => {
                    s.write_all(&bytes).map_err(|e| io::Error::new(e.kind(), format!("sending to {addr}: {e}")))?
                }
            }
            report.frames += 1;
            report.bytes += bytes.len() as u64;
            number = number.wrapping_add(1);
            progress(report.frames);
        }
        pass += 1;
        if !opts.looped {
            break;
        }
    }
    report.seconds = start.elapsed().as_secs_f64();
    Ok(report)
}
