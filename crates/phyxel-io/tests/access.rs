//! Who may drive a source, and what one sender may cost
//! (docs/sources.md#on-a-show-network): allow lists on every network kind,
//! tried from two loopback addresses (127.0.0.1 allowed, 127.0.0.2 not);
//! live parameters only where enabled; TCP senders served side by side, a
//! silent one never holding the port; hostile packets refused with a
//! counter while the honest sender keeps being served.

use std::io::{Read, Write};
use std::net::{TcpStream, UdpSocket};
use std::sync::Arc;
use std::time::{Duration, Instant};

use phyxel::markers::MarkerSource;
use phyxel::model::presets;
use phyxel::Marker;
use phyxel_io::frame::Invalid;
use phyxel_io::source::{LiveSource, Shared, SourceSpec, Transport, Tuning, MAX_CONNECTIONS, MAX_PARAMS_PER_PACKET};
use phyxel_io::wire::{osc, udp};
use rosc::{OscBundle, OscMessage, OscPacket, OscTime, OscType};

fn spec(t: Transport) -> SourceSpec {
    SourceSpec::new(t, "127.0.0.1:0")
}

fn allowing_one(t: Transport) -> SourceSpec {
    SourceSpec { allow: Some(vec!["127.0.0.1".into()]), ..spec(t) }
}

/// Wait (bounded) until `done` holds of the source's counters.
fn until(src: &LiveSource, what: &str, done: impl Fn(&phyxel_io::source::SourceStats) -> bool) {
    let t = Instant::now();
    while t.elapsed() < Duration::from_secs(10) {
        if done(&src.stats()) {
            return;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    panic!("{what}: {:?}", src.stats());
}

fn udp_frame(number: u32, ms: &[Marker]) -> Vec<u8> {
    let mut b = Vec::new();
    udp::encode(number, ms, false, false, &mut b);
    b
}

fn msg(addr: &str, args: Vec<OscType>) -> OscPacket {
    OscPacket::Message(OscMessage { addr: addr.into(), args })
}

fn tuio(alive: Option<&[i32]>, set: &[(i32, f32, f32)], fseq: i32) -> Vec<u8> {
    let s = |v: &str| OscType::String(v.into());
    let mut content = Vec::new();
    if let Some(alive) = alive {
        content.push(msg(
            "/tuio/2Dcur",
            std::iter::once(s("alive")).chain(alive.iter().map(|&i| OscType::Int(i))).collect(),
        ));
    }
    for &(id, x, y) in set {
        content.push(msg("/tuio/2Dcur", vec![s("set"), OscType::Int(id), OscType::Float(x), OscType::Float(y)]));
    }
    content.push(msg("/tuio/2Dcur", vec![s("fseq"), OscType::Int(fseq)]));
    rosc::encoder::encode(&OscPacket::Bundle(OscBundle { timetag: OscTime { seconds: 0, fractional: 1 }, content }))
        .unwrap()
}

/// A datagram from `from` (an address of the loopback network) to the source.
fn send_from(from: &str, src: &LiveSource, bytes: &[u8]) {
    let tx = UdpSocket::bind((from, 0)).unwrap();
    tx.send_to(bytes, src.local).unwrap();
}

#[test]
fn every_network_kind_drops_a_sender_outside_its_allow_list_unread() {
    let one = [Marker::new_2d(7, 0.25, 0.5)];
    let datagram_kinds: [(Transport, Vec<u8>); 3] = [
        (Transport::Udp, udp_frame(1, &one)),
        (Transport::Osc, osc::encode_frame(1, &one, false)),
        (Transport::Osc, tuio(Some(&[7]), &[(7, 0.25, 0.5)], 1)),
    ];
    for (t, bytes) in datagram_kinds {
        let src = LiveSource::start(&allowing_one(t), &Shared::default()).unwrap();
        send_from("127.0.0.2", &src, &bytes);
        until(&src, "the refused sender is counted", |s| s.not_allowed == 1);
        let s = src.stats();
        assert_eq!((s.received, s.invalid), (0, 0), "{t:?}: nothing of it was read");
        let w = s.last_warning.unwrap_or_default();
        assert!(w.contains("127.0.0.2") && w.contains("allow list"), "{t:?}: the sender named: {w:?}");
        send_from("127.0.0.1", &src, &bytes);
        until(&src, "the allowed sender's frame", |s| s.received == 1);
        assert_eq!(src.stats().not_allowed, 1);
    }

    let src = LiveSource::start(&allowing_one(Transport::Tcp), &Shared::default()).unwrap();
    // a connection from 127.0.0.2: accepted by the kernel, closed by the source unread
    let mut c = socket_from("127.0.0.2", &src).unwrap();
    let _ = c.write_all(&udp_frame(1, &one));
    c.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
    let mut b = [0u8; 1];
    assert!(matches!(c.read(&mut b), Ok(0) | Err(_)), "the source closes the refused connection");
    until(&src, "the refused connection is counted", |s| s.not_allowed == 1);
    assert_eq!(src.stats().received, 0);
    let mut ok = socket_from("127.0.0.1", &src).unwrap();
    ok.write_all(&udp_frame(1, &one)).unwrap();
    until(&src, "the allowed connection's frame", |s| s.received == 1);
}

/// A TCP connection to the source from the local address `from` (std
/// cannot bind a stream before connecting; socket2 can).
fn socket_from(from: &str, src: &LiveSource) -> std::io::Result<TcpStream> {
    use socket2::{Domain, Socket, Type};
    let s = Socket::new(Domain::IPV4, Type::STREAM, None)?;
    s.bind(&std::net::SocketAddr::new(from.parse().unwrap(), 0).into())?;
    s.connect_timeout(&src.local.into(), Duration::from_secs(5))?;
    Ok(s.into())
}

#[test]
fn live_parameters_are_taken_only_from_a_source_that_enables_them() {
    let (model, origin) = presets::resolve("ripples").unwrap();
    let tuning = Arc::new(Tuning::new(model.resized(32, 32), origin));
    let shared = Shared { tuning: Some(tuning.clone()), ..Shared::default() };
    let change = rosc::encoder::encode(&msg("/phyxel/param/ground/viscosity", vec![OscType::Float(0.4)])).unwrap();
    let off = LiveSource::start(&spec(Transport::Osc), &shared).unwrap();
    assert!(off.exposure.contains("live parameters off"), "{}", off.exposure);
    send_from("127.0.0.1", &off, &change);
    until(&off, "the change is refused", |s| s.params_refused == 1);
    let w = off.stats().last_warning.unwrap_or_default();
    assert!(w.contains("off for this source") && w.contains("--live-params"), "{w}");
    assert!(tuning.take().is_none(), "nothing changed");

    let on = LiveSource::start(&SourceSpec { params: true, ..spec(Transport::Osc) }, &shared).unwrap();
    assert!(on.exposure.contains("live parameters on"), "{}", on.exposure);
    send_from("127.0.0.1", &on, &change);
    until(&on, "the change is applied", |s| s.params_applied == 1);
    assert_eq!(tuning.take().unwrap().model.ground.viscosity, 0.4f32 as f64);

    // only OSC carries them: asking for them on UDP is an error, not a silent no
    let e = LiveSource::start(&SourceSpec { params: true, ..spec(Transport::Udp) }, &shared).err().unwrap();
    assert!(e.to_string().contains("only over OSC"), "{e}");
}

#[test]
fn a_source_says_who_can_reach_it() {
    let every = LiveSource::start(&SourceSpec::new(Transport::Udp, ":0"), &Shared::default()).unwrap();
    assert!(every.exposure.starts_with("every interface"), "{}", every.exposure);
    assert!(every.exposure.contains(&format!("127.0.0.1:{}", every.local.port())), "{}", every.exposure);
    assert!(every.exposure.contains("from anyone"), "{}", every.exposure);
    let one = LiveSource::start(&allowing_one(Transport::Udp), &Shared::default()).unwrap();
    assert!(
        one.exposure.starts_with("this machine only") && one.exposure.contains("from 127.0.0.1"),
        "{}",
        one.exposure
    );
    let bad = SourceSpec { allow: Some(vec!["192.168.10.0/33".into()]), ..spec(Transport::Udp) };
    let e = LiveSource::start(&bad, &Shared::default()).err().unwrap().to_string();
    assert!(e.contains("192.168.10.0/33"), "{e}");
}

/// The finding of the network issue: client A connects and sends nothing;
/// client B sends frames at 250 Hz. Before, B waited in the accept backlog
/// until A closed, then all but its newest frame were superseded at once.
#[test]
fn a_silent_tcp_sender_does_not_hold_the_port() {
    let mut src = LiveSource::start(&SourceSpec { silence: 0.5, ..spec(Transport::Tcp) }, &Shared::default()).unwrap();
    let mut silent = TcpStream::connect(src.local).unwrap();
    std::thread::sleep(Duration::from_millis(100));
    let to = src.local;
    let sender = std::thread::spawn(move || {
        let mut b = TcpStream::connect(to).unwrap();
        b.set_nodelay(true).unwrap();
        for n in 0..250u32 {
            b.write_all(&udp_frame(n, &[Marker::new_2d(1, n as f32, 0.0)])).unwrap();
            std::thread::sleep(Duration::from_millis(4));
        }
        b
    });
    // the simulation's side: a step about every millisecond, as `listen` takes them
    let mut out = Vec::new();
    let mut seen = std::collections::BTreeSet::new();
    while !sender.is_finished() {
        src.markers_at(0.0, &mut out);
        if let Some(m) = out.first() {
            seen.insert(m.x as u32);
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    let _b = sender.join().unwrap();
    until(&src, "all of B's frames", |s| s.received == 250);
    let s = src.stats();
    assert!(s.taken >= 150 && seen.len() >= 150, "B is served as it sends: {} taken, {} seen", s.taken, seen.len());
    // A, silent past `silence`, was let go: its end reads as closed
    silent.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
    let mut b = [0u8; 1];
    assert!(matches!(silent.read(&mut b), Ok(0) | Err(_)), "the silent sender is disconnected");
}

#[test]
fn a_sender_past_the_most_served_is_refused_at_once() {
    // silence 0: connections are held (up to a minute without a frame)
    let src = LiveSource::start(&SourceSpec { silence: 0.0, ..spec(Transport::Tcp) }, &Shared::default()).unwrap();
    let held: Vec<TcpStream> = (0..MAX_CONNECTIONS).map(|_| TcpStream::connect(src.local).unwrap()).collect();
    std::thread::sleep(Duration::from_millis(300));
    let mut extra = TcpStream::connect(src.local).unwrap();
    extra.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
    let t = Instant::now();
    let mut b = [0u8; 1];
    assert!(matches!(extra.read(&mut b), Ok(0) | Err(_)));
    assert!(t.elapsed() < Duration::from_secs(2), "refused at once, not queued");
    until(&src, "the refusal is counted", |s| s.connections_refused == 1);
    let w = src.stats().last_warning.unwrap_or_default();
    assert!(w.contains(&format!("{MAX_CONNECTIONS} senders are connected")), "{w}");
    // one goes: its place is free for the next
    drop(held);
    std::thread::sleep(Duration::from_millis(300));
    let mut next = TcpStream::connect(src.local).unwrap();
    next.write_all(&udp_frame(1, &[Marker::new_2d(1, 1.0, 1.0)])).unwrap();
    until(&src, "the next sender is served", |s| s.received == 1);
}

/// Packets built to cost: each is refused or truncated with a counter, and
/// the honest sender's frames after them are taken.
#[test]
fn hostile_packets_are_refused_with_a_counter() {
    let (model, origin) = presets::resolve("ripples").unwrap();
    let tuning = Arc::new(Tuning::new(model.resized(32, 32), origin));
    let shared = Shared { tuning: Some(tuning), ..Shared::default() };
    let src = LiveSource::start(&SourceSpec { params: true, ..spec(Transport::Osc) }, &shared).unwrap();

    // bundles nested 3,000 deep (a recursive decoder's stack): refused unread
    let mut nested = rosc::encoder::encode(&msg("/phyxel/frame", vec![OscType::Int(1)])).unwrap();
    for _ in 0..3000 {
        let mut b = b"#bundle\0".to_vec();
        b.extend([0, 0, 0, 0, 0, 0, 0, 1]);
        b.extend((nested.len() as u32).to_be_bytes());
        b.extend(&nested);
        nested = b;
    }
    assert!(nested.len() < 65_507);
    send_from("127.0.0.1", &src, &nested);
    until(&src, "too deep", |s| s.invalid_by_reason.get("too_deep") == Some(&1));

    // a bundle of 1,200 parameter changes: the first few are taken, the rest refused
    let content =
        (0..1200).map(|k| msg("/phyxel/param/ground/viscosity", vec![OscType::Float(0.1 + k as f32 * 1e-4)])).collect();
    let many = rosc::encoder::encode(&OscPacket::Bundle(OscBundle {
        timetag: OscTime { seconds: 0, fractional: 1 },
        content,
    }))
    .unwrap();
    assert!(many.len() < 65_507, "{}", many.len());
    send_from("127.0.0.1", &src, &many);
    until(&src, "the parameters past the bound", |s| s.params_applied + s.params_refused == 1200);
    let s = src.stats();
    assert_eq!(s.params_applied, MAX_PARAMS_PER_PACKET as u64);

    // TUIO: an alive list of 12,000 ids (what fits a datagram), then 70,000
    // cursors set and never said alive: bounded
    let ids: Vec<i32> = (0..12_000).collect();
    send_from("127.0.0.1", &src, &tuio(Some(&ids), &[], 1));
    for chunk in (0..70_000).collect::<Vec<i32>>().chunks(1000) {
        let set: Vec<(i32, f32, f32)> = chunk.iter().map(|&i| (100_000 + i, 0.5, 0.5)).collect();
        send_from("127.0.0.1", &src, &tuio(None, &set, -1));
        std::thread::sleep(Duration::from_millis(1));
    }
    until(&src, "too many cursors", |s| s.invalid_by_reason.get("too_many").copied().unwrap_or(0) > 0);

    // and an honest frame is still taken
    let before = src.stats().received;
    send_from("127.0.0.1", &src, &osc::encode_frame(9, &[Marker::new_2d(3, 0.5, 0.5)], false));
    until(&src, "the honest frame", |s| s.received > before);

    // the paper's frame declaring 10⁹ markers
    let udp_src = LiveSource::start(&spec(Transport::Udp), &Shared::default()).unwrap();
    let mut huge = udp_frame(1, &[Marker::new_2d(1, 1.0, 1.0)]);
    huge[4..8].copy_from_slice(&1_000_000_000u32.to_le_bytes());
    send_from("127.0.0.1", &udp_src, &huge);
    until(&udp_src, "refused by length", |s| s.invalid == 1);
    assert_eq!(udp_src.counters().invalid_count(Invalid::LengthMismatch), 1);
}
