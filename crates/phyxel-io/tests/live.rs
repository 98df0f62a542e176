//! Network sources over loopback: frames are taken without waiting, bad
//! input only moves counters and keeps the last good markers, sequence
//! gaps and late frames are counted, live parameters are checked.

use std::io::Write;
use std::net::{TcpStream, UdpSocket};
use std::sync::Arc;
use std::time::{Duration, Instant};

use phyxel::markers::MarkerSource;
use phyxel::model::presets;
use phyxel::Marker;
use phyxel_io::frame::Invalid;
use phyxel_io::source::{LiveSource, Mapping, Shared, SourceSpec, Transport, Tuning};
use phyxel_io::wire::{osc, udp};

fn start(t: Transport, shared: &Shared) -> LiveSource {
    LiveSource::start(&SourceSpec::new(t, "127.0.0.1:0"), shared).unwrap()
}

/// Wait (bounded) until the source has seen `n` datagrams' worth of outcomes.
fn settle(src: &LiveSource, n: u64) {
    let t = Instant::now();
    while t.elapsed() < Duration::from_secs(5) {
        let s = src.stats();
        let resync = s.invalid_by_reason.get("resync").copied().unwrap_or(0);
        if s.received + s.invalid - resync.min(s.invalid) + s.out_of_order + s.params_applied + s.params_refused >= n {
            return;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    panic!("the source did not see {n} datagrams: {:?}", src.stats());
}

fn frame(number: u32, ms: &[Marker], three_d: bool, big: bool) -> Vec<u8> {
    let mut b = Vec::new();
    udp::encode(number, ms, three_d, big, &mut b);
    b
}

#[test]
fn udp_frames_counters_and_the_last_good_markers() {
    let mut src = start(Transport::Udp, &Shared::default());
    let tx = UdpSocket::bind("127.0.0.1:0").unwrap();
    tx.connect(src.local).unwrap();
    let mut out = Vec::new();
    src.markers_at(0.0, &mut out);
    assert!(out.is_empty(), "no frame yet: no markers, and no waiting");

    let good = [Marker::new_2d(1, 1.0, 2.0), Marker::new_2d(2, 3.0, 4.0)];
    tx.send(&frame(10, &good, false, false)).unwrap();
    settle(&src, 1);
    src.markers_at(0.0, &mut out);
    assert_eq!(out, good);

    // malformed: each class its own counter; the markers stay
    let mut bad_flag = frame(11, &good, false, false);
    bad_flag[0] = 0x12;
    let mut wrong_n = frame(11, &good, false, false);
    wrong_n[4] = 3;
    let nan = frame(11, &[Marker::new_2d(1, f32::NAN, 0.0)], false, false);
    let dup = frame(11, &[Marker::new_2d(1, 0.0, 0.0), Marker::new_2d(1, 0.0, 0.0)], false, false);
    for b in [&bad_flag[..], &wrong_n[..], &nan[..], &dup[..], &[1, 2, 3][..]] {
        tx.send(b).unwrap();
    }
    settle(&src, 6);
    src.markers_at(0.0, &mut out);
    assert_eq!(out, good, "the last good markers are kept");
    let c = src.counters();
    for (why, n) in [
        (Invalid::BadFlag, 1),
        (Invalid::LengthMismatch, 1),
        (Invalid::NonFinite, 1),
        (Invalid::DuplicateId, 1),
        (Invalid::Truncated, 1),
    ] {
        assert_eq!(c.invalid_count(why), n, "{why:?}");
    }

    // a gap of 3 frames, then a late one; big-endian and 3D, a new N
    let three = [Marker::new_3d(5, 0.0, 0.0, 1.0), Marker::new_3d(6, 1.0, 1.0, 1.0), Marker::new_3d(7, 2.0, 2.0, 1.0)];
    tx.send(&frame(14, &three, true, true)).unwrap();
    tx.send(&frame(12, &good, false, false)).unwrap();
    settle(&src, 8);
    src.markers_at(0.0, &mut out);
    assert_eq!(out, three, "the marker set resized to the new N");
    let s = src.stats();
    assert_eq!((s.received, s.lost, s.out_of_order, s.taken), (2, 3, 1, 2));
    assert_eq!(s.markers, 3);
    assert!(s.last_frame_age_s.is_some());
}

#[test]
fn tcp_stream_resyncs_on_the_flag() {
    let mut src = start(Transport::Tcp, &Shared::default());
    let mut conn = TcpStream::connect(src.local).unwrap();
    let a = [Marker::new_2d(1, 1.0, 1.0)];
    let b = [Marker::new_2d(1, 2.0, 2.0)];
    let mut bytes = frame(0, &a, false, false);
    bytes.extend([0xAB; 7]); // line noise
    bytes.extend(frame(1, &b, false, false));
    // sent in small pieces, as a serial bridge would
    for c in bytes.chunks(5) {
        conn.write_all(c).unwrap();
        conn.flush().unwrap();
    }
    let t = Instant::now();
    while src.stats().received < 2 && t.elapsed() < Duration::from_secs(5) {
        std::thread::sleep(Duration::from_millis(5));
    }
    let mut out = Vec::new();
    src.markers_at(0.0, &mut out);
    assert_eq!(out, b);
    assert_eq!(src.counters().invalid_count(Invalid::Resync), 7);
}

#[test]
fn osc_parameters_are_checked_then_applied() {
    let (model, source) = presets::resolve("ripples").unwrap();
    let model = model.resized(64, 64);
    let tuning = Arc::new(Tuning::new(model.clone(), source));
    let shared = Shared { tuning: Some(tuning.clone()), ..Shared::default() };
    let spec = SourceSpec { params: true, ..SourceSpec::new(Transport::Osc, "127.0.0.1:0") };
    let src = LiveSource::start(&spec, &shared).unwrap();
    let tx = UdpSocket::bind("127.0.0.1:0").unwrap();
    tx.connect(src.local).unwrap();
    let p = |name: &str, v: f32| {
        rosc::encoder::encode(&rosc::OscPacket::Message(rosc::OscMessage {
            addr: format!("/phyxel/param/{name}"),
            args: vec![rosc::OscType::Float(v)],
        }))
        .unwrap()
    };
    tx.send(&p("ground/viscosity", 0.4)).unwrap();
    tx.send(&p("ground/stiffness", 1e12)).unwrap(); // unstable
    tx.send(&p("grid/size", 10.0)).unwrap(); // not live
    tx.send(&p("ground/recovery", -1.0)).unwrap(); // out of range
    settle(&src, 4);
    let s = src.stats();
    assert_eq!((s.params_applied, s.params_refused), (1, 3));
    // the newest refusal, in words, for the source's row in a front end
    let w = s.last_warning.as_deref().unwrap_or_default();
    assert!(w.contains("parameter refused") && w.contains("recovery"), "{w:?}");
    let p = tuning.take().expect("the accepted change is pending");
    let c = p.coefficients;
    assert_eq!(p.model.ground.viscosity, 0.4f32 as f64, "the model with the change comes with it (an OSC float)");
    assert!((c.ground.z0 as f64 - 0.4 * model.time.step / model.time.mass).abs() < 1e-9);
    assert!(tuning.take().is_none(), "taken once");
    assert_eq!(tuning.model().ground.stiffness, model.ground.stiffness, "refused changes left it alone");
    // and a frame over OSC
    tx.send(&osc::encode_frame(0, &[Marker::new_2d(3, 0.5, 0.5)], false)).unwrap();
    settle(&src, 5);
    assert_eq!(src.peek().unwrap().markers, vec![Marker::new_2d(3, 0.5, 0.5)]);
}

#[test]
fn calibration_is_each_sources_own() {
    let mut spec = SourceSpec::new(Transport::Udp, "127.0.0.1:0");
    spec.mapping = Mapping { scale: [2.0, 2.0, 1.0], offset: [1.0, 0.0, 0.0], height: Some(0.3), ..Mapping::default() };
    let a = LiveSource::start(&spec, &Shared::default()).unwrap();
    let b = start(Transport::Udp, &Shared::default());
    let tx = UdpSocket::bind("127.0.0.1:0").unwrap();
    tx.send_to(&frame(0, &[Marker::new_2d(1, 1.0, 1.0)], false, false), a.local).unwrap();
    tx.send_to(&frame(0, &[Marker::new_2d(1, 5.0, 5.0)], false, false), b.local).unwrap();
    settle(&a, 1);
    settle(&b, 1);
    // (merging them under keys is the session's: phyxel-session's sources tests)
    let (mut a, mut b) = (a, b);
    let mut out = Vec::new();
    a.markers_at(0.0, &mut out);
    assert_eq!(out, vec![Marker::new_3d(1, 3.0, 2.0, 0.3)], "source a calibrated");
    b.markers_at(0.0, &mut out);
    assert_eq!(out, vec![Marker::new_2d(1, 5.0, 5.0)], "source b as sent, its id its own");
}

/// TUIO's `fseq` and `/phyxel/frame` on one OSC port are two numberings:
/// a TUIO bundle with fseq 100 does not make the next `/phyxel/frame 2`
/// late, nor count 98 frames lost.
#[test]
fn tuio_and_phyxel_frames_on_one_port_are_counted_apart() {
    use rosc::{OscBundle, OscMessage, OscPacket, OscTime, OscType};
    let src = start(Transport::Osc, &Shared { tuio_area: Some(([0.0, 0.0], [1.0, 1.0])), ..Shared::default() });
    let tx = UdpSocket::bind("127.0.0.1:0").unwrap();
    tx.connect(src.local).unwrap();
    let m = [Marker::new_2d(1, 0.5, 0.5)];
    let s = |v: &str| OscType::String(v.into());
    let tuio = OscPacket::Bundle(OscBundle {
        timetag: OscTime { seconds: 0, fractional: 1 },
        content: vec![
            OscPacket::Message(OscMessage { addr: "/tuio/2Dcur".into(), args: vec![s("alive"), OscType::Int(4)] }),
            OscPacket::Message(OscMessage {
                addr: "/tuio/2Dcur".into(),
                args: vec![s("set"), OscType::Int(4), OscType::Float(0.5), OscType::Float(0.5)],
            }),
            OscPacket::Message(OscMessage { addr: "/tuio/2Dcur".into(), args: vec![s("fseq"), OscType::Int(100)] }),
        ],
    });
    tx.send(&osc::encode_frame(1, &m, false)).unwrap();
    settle(&src, 1);
    tx.send(&rosc::encoder::encode(&tuio).unwrap()).unwrap();
    settle(&src, 2);
    tx.send(&osc::encode_frame(2, &m, false)).unwrap();
    settle(&src, 3);
    let st = src.stats();
    assert_eq!((st.received, st.out_of_order, st.lost), (3, 0, 0), "{st:?}");
}

#[test]
fn a_sources_file_gives_markers_their_parameters() {
    let text = r#"
[[source]]
transport = "osc"
address = "127.0.0.1:0"
[source.mapping]
id_offset = 100
[source.markers]
radius = 0.02
[[source.marker]]
id = 2
stiffness = 500.0
radius = 0.05
"#;
    #[derive(serde::Deserialize)]
    struct File {
        source: Vec<SourceSpec>,
    }
    let f: File = toml::from_str(text).unwrap();
    let mut src = LiveSource::start(&f.source[0], &Shared::default()).unwrap();
    let tx = UdpSocket::bind("127.0.0.1:0").unwrap();
    tx.connect(src.local).unwrap();
    let sent =
        [Marker::new_2d(1, 0.5, 0.5), Marker::new_2d(2, 0.25, 0.5), Marker::new_2d(3, 0.1, 0.1).with_radius(0.5)];
    tx.send(&osc::encode_frame(1, &sent, false)).unwrap();
    // a parameter out of range refuses its frame and is counted
    let bad = [Marker { viscosity: Some(-1.0), ..Marker::new_2d(1, 0.5, 0.5) }];
    tx.send(&osc::encode_frame(2, &bad, false)).unwrap();
    settle(&src, 2);
    let mut out = Vec::new();
    src.markers_at(0.0, &mut out);
    let radii: Vec<_> = out.iter().map(|m| (m.id, m.radius, m.stiffness)).collect();
    assert_eq!(radii, vec![(101, Some(0.02), None), (102, Some(0.05), Some(500.0)), (103, Some(0.5), None)]);
    assert_eq!(src.stats().invalid_by_reason.get("bad_parameter"), Some(&1));

    let mut spec = f.source[0].clone();
    spec.marker.push(spec.marker[0].clone());
    let e = LiveSource::start(&spec, &Shared::default()).err().expect("an id twice is refused").to_string();
    assert!(e.contains("marker id 2 is given twice"), "{e}");
}

#[test]
fn a_calibration_changes_while_the_source_runs() {
    let mut spec = SourceSpec::new(Transport::Udp, "127.0.0.1:0");
    let mut src = LiveSource::start(&spec, &Shared::default()).unwrap();
    let tx = UdpSocket::bind("127.0.0.1:0").unwrap();
    tx.connect(src.local).unwrap();
    tx.send(&frame(1, &[Marker::new_2d(1, 1.0, 2.0)], false, false)).unwrap();
    settle(&src, 1);
    spec.mapping.offset = [10.0, 0.0, 0.0];
    spec.markers.radius = Some(0.5);
    src.calibrator().set(&spec).unwrap();
    tx.send(&frame(2, &[Marker::new_2d(1, 1.0, 2.0)], false, false)).unwrap();
    settle(&src, 2);
    let mut out = Vec::new();
    src.markers_at(0.0, &mut out);
    assert_eq!(out, vec![Marker::new_2d(1, 11.0, 2.0).with_radius(0.5)]);
    // refused: the old calibration stays; the port and its counters too
    spec.markers.radius = Some(-1.0);
    assert!(src.calibrator().set(&spec).unwrap_err().contains("radius"));
    tx.send(&frame(3, &[Marker::new_2d(1, 1.0, 2.0)], false, false)).unwrap();
    settle(&src, 3);
    src.markers_at(0.0, &mut out);
    assert_eq!(out[0].radius, Some(0.5));
    assert_eq!((src.stats().received, src.stats().lost), (3, 0));
}

/// A sender that stops does not press forever: after the source's silence
/// its markers are let go, and a reset passes over the frame it had.
#[test]
fn a_silent_senders_markers_expire_and_a_reset_forgets_them() {
    use phyxel::markers::MarkerSource;
    let mut spec = SourceSpec::new(Transport::Udp, "127.0.0.1:0");
    spec.silence = 0.3;
    let mut src = LiveSource::start(&spec, &Shared::default()).unwrap();
    let tx = UdpSocket::bind("127.0.0.1:0").unwrap();
    let mut out = Vec::new();
    tx.send_to(&frame(0, &[Marker::new_2d(1, 1.0, 1.0)], false, false), src.local).unwrap();
    settle(&src, 1);
    src.markers_at(0.0, &mut out);
    assert_eq!(out.len(), 1, "a fresh frame presses");
    std::thread::sleep(Duration::from_millis(450));
    src.markers_at(0.0, &mut out);
    assert!(out.is_empty(), "0.45 s of silence let the markers go: {out:?}");
    tx.send_to(&frame(1, &[Marker::new_2d(1, 2.0, 1.0)], false, false), src.local).unwrap();
    settle(&src, 2);
    src.markers_at(0.0, &mut out);
    assert_eq!(out.len(), 1, "the sender spoke again");
    src.forget();
    src.markers_at(0.0, &mut out);
    assert!(out.is_empty(), "a reset forgets the last frame");
    tx.send_to(&frame(2, &[Marker::new_2d(1, 3.0, 1.0)], false, false), src.local).unwrap();
    settle(&src, 3);
    src.markers_at(0.0, &mut out);
    assert_eq!(out.first().map(|m| m.x), Some(3.0), "and takes the next");
}
