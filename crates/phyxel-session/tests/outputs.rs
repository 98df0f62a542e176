//! Live output as a program on the other end sees it: every tick arrives,
//! at the rate asked for, holding what the markers felt at that step.

use std::io::Read;
use std::net::{TcpListener, UdpSocket};
use std::time::Duration;

use phyxel_io::wire::out::decode_forces;
use phyxel_session::outputs::{shm_path, SHM_HEADER};
use phyxel_session::{BackendChoice, OutputKind, OutputSpec, Placement, Session, SourceKind};

fn session() -> Session {
    let mut s = Session::open("ripples", Some([48, 40]), false, Placement::new(BackendChoice::Cpu)).unwrap();
    s.add_source(&SourceKind::Script).unwrap();
    s
}

/// 1,000 steps of a 1 kHz model at 60 Hz out: 60 forces frames, numbered
/// from 0, one record per marker, the same reactions the session reports.
#[test]
fn udp_forces_frames_arrive_one_a_tick() {
    let rx = UdpSocket::bind("127.0.0.1:0").unwrap();
    rx.set_read_timeout(Some(Duration::from_millis(500))).unwrap();
    let mut s = session();
    assert_eq!(s.coefficients().tech, 0.001);
    s.add_output(OutputSpec::new(OutputKind::Udp(rx.local_addr().unwrap().to_string()))).unwrap();
    let mut frames = Vec::new();
    let mut buf = vec![0u8; 65536];
    for _ in 0..10 {
        s.step(100).unwrap();
        while let Ok(n) = rx.recv(&mut buf) {
            frames.push(decode_forces(&buf[..n]).unwrap());
            if s.steps_done() % 100 == 0 && frames.len() as u64 >= s.steps_done() * 60 / 1000 {
                break;
            }
        }
    }
    assert_eq!(frames.len(), 60, "one frame per tick");
    assert!(frames.iter().enumerate().all(|(k, f)| f.frame == k as u32));
    let last = frames.last().unwrap();
    let felt = s.reactions();
    assert!(!last.felt.is_empty(), "the preset's markers touch the grid");
    // the last tick was at step 1000 (round(60·16.67)), the session's last step
    assert_eq!(last.felt.len(), felt.len());
    for (a, b) in last.felt.iter().zip(felt) {
        assert_eq!((a.id, a.force, a.depth, a.contacts), (b.id, b.force, b.depth, b.contacts));
    }
    assert_eq!(s.outputs()[0].counters().sent, 60);
}

/// The same frames on a TCP stream, to a program that listens; a reader
/// that comes late misses frames but never holds the simulation.
#[test]
fn tcp_forces_frames_stream_to_a_listener() {
    let l = TcpListener::bind("127.0.0.1:0").unwrap();
    let mut s = session();
    s.add_output(OutputSpec { rate: 100.0, ..OutputSpec::new(OutputKind::Tcp(l.local_addr().unwrap().to_string())) })
        .unwrap();
    s.step(10).unwrap();
    let (mut conn, _) = l.accept().unwrap();
    conn.set_read_timeout(Some(Duration::from_millis(20))).unwrap();
    let mut got = Vec::new();
    let mut buf = [0u8; 4096];
    let mut frames = 0;
    // stepping and reading in turn, as long as a busy machine needs for the
    // output's connection to come up (frames before it are missed by design)
    let start = std::time::Instant::now();
    while frames < 40 && start.elapsed() < Duration::from_secs(20) {
        s.step(50).unwrap();
        loop {
            match conn.read(&mut buf) {
                Ok(0) => panic!("the stream closed"),
                Ok(n) => got.extend_from_slice(&buf[..n]),
                Err(e) if matches!(e.kind(), std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut) => break,
                Err(e) => panic!("{e}"),
            }
        }
        frames = count_forces(&got);
    }
    assert!(frames >= 40, "{frames} frames in {:.1} s", start.elapsed().as_secs_f64());
}

/// Forces frames back to back in a byte stream.
fn count_forces(b: &[u8]) -> usize {
    let (mut at, mut n) = (0, 0);
    while at + 12 <= b.len() {
        let k = u32::from_le_bytes(b[at + 4..at + 8].try_into().unwrap()) as usize;
        let len = 12 + 20 * k;
        if at + len > b.len() {
            break;
        }
        decode_forces(&b[at..at + len]).unwrap();
        at += len;
        n += 1;
    }
    n
}

/// The shared field holds the session's deformation of its last tick,
/// whole (an even sequence), and the file goes with the session.
#[test]
fn the_shared_field_is_the_deformation_of_the_last_tick() {
    let name = format!("phyxel-test-{}", std::process::id());
    let path = shm_path(&name);
    let mut s = session();
    s.add_output(OutputSpec { rate: 50.0, ..OutputSpec::new(OutputKind::Shm(name.clone())) }).unwrap();
    s.step(200).unwrap();
    let b = std::fs::read(&path).unwrap();
    let word = |at: usize| u64::from_le_bytes(b[at..at + 8].try_into().unwrap());
    assert_eq!(word(24), 200, "the step of the frame");
    assert_eq!(word(40), 10, "a frame every 20 steps");
    assert_eq!(word(48) % 2, 0, "whole");
    let field: Vec<f32> = b[SHM_HEADER..].chunks_exact(4).map(|c| f32::from_le_bytes(c.try_into().unwrap())).collect();
    let mut u = Vec::new();
    s.deformation(&mut u);
    assert_eq!(field, u);
    drop(s);
    assert!(!path.exists());
}

/// An output that cannot work is refused when it is asked for, naming it.
#[test]
fn a_bad_output_is_refused_naming_it() {
    let mut s = session();
    let e = s.add_output(OutputSpec::new(OutputKind::Osc("no-such-host.invalid:9".into()))).unwrap_err();
    assert!(e.to_string().contains("--osc-out no-such-host.invalid:9"), "{e}");
    let e = s.add_output(OutputSpec::new(OutputKind::Udp("127.0.0.1".into()))).unwrap_err();
    assert!(e.to_string().contains("HOST:PORT"), "{e}");
    let mut big = OutputSpec::new(OutputKind::Osc("127.0.0.1:9".into()));
    big.heights = Some([100, 100]);
    big.sample = phyxel_io::wire::out::Sample::F32;
    // the grid is 48×40: larger than the grid
    assert!(s.add_output(big).unwrap_err().to_string().contains("at most the grid's 48×40"));
    assert!(s.outputs().is_empty());
}
