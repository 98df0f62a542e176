//! A datagram flood for the robustness benchmark (`phyxel bench --flood`):
//! valid frames interleaved with every malformed class, sent as fast as
//! the socket allows.

use std::io;
use std::net::{SocketAddr, UdpSocket};
use std::time::Instant;

use phyxel::Marker;

use crate::wire::udp;

#[derive(Debug, Clone, Default)]
pub struct FloodReport {
    pub sent: u64,
    pub malformed: u64,
    /// Datagrams the socket refused to send (a full buffer).
    pub send_errors: u64,
    pub seconds: f64,
}

/// Send `datagrams` datagrams to `target`: even ones valid frames of
/// `markers` markers inside `area` (`[min, max]` corners), odd ones
/// malformed in turn (bad flag, wrong N, NaN, duplicate id, truncated, noise).
pub fn flood(target: SocketAddr, datagrams: u64, markers: usize, area: [[f32; 2]; 2]) -> io::Result<FloodReport> {
    let sock = UdpSocket::bind(if target.is_ipv4() { "0.0.0.0:0" } else { "[::]:0" })?;
    sock.connect(target)?;
    let mut r = FloodReport::default();
    let mut buf = Vec::new();
    let mut rng = 0x9E37_79B9_7F4A_7C15u64;
    let mut next = move || {
        // splitmix64: reproducible noise without a dependency
        rng = rng.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = rng;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    };
    let mut ms: Vec<Marker> = Vec::with_capacity(markers);
    let start = Instant::now();
    let mut frame = 0u32;
    for i in 0..datagrams {
        ms.clear();
        for k in 0..markers as u32 {
            let u = (next() >> 40) as f32 / (1u64 << 24) as f32;
            let v = (next() >> 40) as f32 / (1u64 << 24) as f32;
            ms.push(Marker::new_2d(
                k,
                area[0][0] + u * (area[1][0] - area[0][0]),
                area[0][1] + v * (area[1][1] - area[0][1]),
            ));
        }
        if i % 2 == 0 {
            udp::encode(frame, &ms, false, false, &mut buf);
            frame = frame.wrapping_add(1);
        } else {
            r.malformed += 1;
            match (i / 2) % 6 {
                0 => {
                    udp::encode(frame, &ms, false, false, &mut buf);
                    buf[0] = 0x42;
                }
                1 => {
                    udp::encode(frame, &ms, false, false, &mut buf);
                    buf.truncate(buf.len() - 4);
                }
                2 => {
                    ms[0].x = f32::NAN;
                    udp::encode(frame, &ms, false, false, &mut buf);
                }
                3 => {
                    if ms.len() > 1 {
                        ms[1].id = ms[0].id;
                    }
                    udp::encode(frame, &ms, false, false, &mut buf);
                }
                4 => {
                    buf.clear();
                    buf.extend([0xFF; 7]);
                }
                _ => {
                    buf.clear();
                    buf.extend((0..64).map(|_| next() as u8));
                }
            }
        }
        match sock.send(&buf) {
            Ok(_) => r.sent += 1,
            Err(_) => r.send_errors += 1,
        }
    }
    r.seconds = start.elapsed().as_secs_f64();
    Ok(r)
}
