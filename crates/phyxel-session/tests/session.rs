//! A session as a front end drives it: sources, batches, recordings.

use phyxel::Backend;
use phyxel_session::{BackendChoice, MarkerLog, Placement, Session, SourceKind};

fn session(preset: &str) -> Session {
    Session::open(preset, Some([48, 40]), false, Placement::new(BackendChoice::Cpu)).unwrap()
}

fn temp(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("phyxel-session-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// Heights every K steps land exactly on multiples of K, however the steps
/// are asked for (the app asked for batches of whatever was due, and its
/// "every 10" wrote frames 5 to 16 steps apart), and the index names the model.
#[test]
fn heights_are_recorded_exactly_every_k_steps() {
    let mut s = session("ripples");
    s.add_source(&SourceKind::Script).unwrap();
    let dir = temp("heights");
    let rec = s.open_heights_recording(&dir, phyxel::output::FrameFormat::Npy, 10).unwrap();
    s.record_heights(Some(rec)).unwrap();
    for n in [3, 7, 64, 1, 25, 13] {
        s.step(n).unwrap();
    }
    assert_eq!(s.steps_done(), 113);
    let index: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("index.json")).unwrap()).unwrap();
    assert_eq!(index["preset"], "ripples");
    let steps: Vec<u64> = index["frames"].as_array().unwrap().iter().map(|f| f["step"].as_u64().unwrap()).collect();
    assert_eq!(steps, (0..=110).step_by(10).collect::<Vec<u64>>());
    assert_eq!(s.written().height_frames, 12);
    std::fs::remove_dir_all(&dir).ok();
}

/// The same steps asked for in any batches give the same bits, and the
/// markers each step took are logged as a replay needs them.
#[test]
fn batches_do_not_change_the_result_and_the_log_replays() {
    let mut a = session("loose-soil-tracks");
    let mut b = session("loose-soil-tracks");
    let csv = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/two-markers.csv");
    for s in [&mut a, &mut b] {
        s.add_source(&SourceKind::file(&csv)).unwrap();
    }
    let log = temp("log.csv");
    a.log_markers(Some(MarkerLog::create(&log).unwrap()));
    a.step(300).unwrap();
    for n in [1, 63, 64, 65, 100, 7] {
        b.step(n).unwrap();
    }
    let (mut ua, mut ub) = (Vec::new(), Vec::new());
    a.deformation(&mut ua);
    b.deformation(&mut ub);
    assert_eq!(ua, ub);
    assert!(ua.iter().any(|&u| u < -1e-3), "the markers engraved");
    a.finish_recording().unwrap();
    let text = std::fs::read_to_string(&log).unwrap();
    assert!(text.starts_with(phyxel::markers::csv::FULL_HEADER));
    assert!(text.lines().count() > 100, "a row set whenever the markers moved");
    std::fs::remove_file(&log).ok();
}

/// Reset goes back to rest and the sources start over: the same steps again give the same field.
#[test]
fn a_reset_replays_the_same_run() {
    let mut s = session("smoke-coating");
    s.add_source(&SourceKind::upstream("smoke")).unwrap();
    s.step(200).unwrap();
    let mut first = Vec::new();
    s.deformation(&mut first);
    s.reset();
    assert_eq!(s.steps_done(), 0);
    s.step(200).unwrap();
    let mut again = Vec::new();
    s.deformation(&mut again);
    assert_eq!(first, again);
    assert!(s.simulation().describe().starts_with("cpu"));
}

/// Markers from a sender that stopped do not press after a reset (the app's
/// Reset left them pressing forever): the reset passes over the frame the
/// source holds, and the sender's next frame brings them back.
#[test]
fn a_reset_lets_a_network_sources_last_markers_go() {
    use std::net::UdpSocket;
    let mut s = session("ripples");
    let h = s.add_source(&SourceKind::udp("127.0.0.1:0")).unwrap();
    let to = h.local.clone().unwrap();
    let tx = UdpSocket::bind("127.0.0.1:0").unwrap();
    let send = |n: u32| {
        let mut b = Vec::new();
        phyxel_io::wire::udp::encode(n, &[phyxel::Marker::new_2d(1, 1.0, 1.0)], false, false, &mut b);
        tx.send_to(&b, &to).unwrap();
    };
    let wait_for_markers = |s: &mut Session| {
        let t = std::time::Instant::now();
        while s.markers().is_empty() && t.elapsed().as_secs() < 5 {
            std::thread::sleep(std::time::Duration::from_millis(5));
            s.step(1).unwrap();
        }
        assert_eq!(s.markers().len(), 1, "the frame arrived");
    };
    send(0);
    wait_for_markers(&mut s);
    s.reset();
    s.step(1).unwrap();
    assert!(s.markers().is_empty(), "the reset let the last frame's marker go: {:?}", s.markers());
    send(1);
    wait_for_markers(&mut s);
}

/// `/phyxel/param/<name> value` to `to`, as Pd or Max sends it.
fn send_param(to: &str, name: &str, value: f32) {
    let b = rosc::encoder::encode(&rosc::OscPacket::Message(rosc::OscMessage {
        addr: format!("/phyxel/param/{name}"),
        args: vec![rosc::OscType::Float(value)],
    }))
    .unwrap();
    std::net::UdpSocket::bind("127.0.0.1:0").unwrap().send_to(&b, to).unwrap();
}

/// Step until the running model's `name` reads `want` (a change arrives between two steps).
fn step_until_param(s: &mut Session, name: &str, want: f64) {
    let t = std::time::Instant::now();
    while s.param(name) != Some(want) && t.elapsed().as_secs() < 10 {
        std::thread::sleep(std::time::Duration::from_millis(2));
        s.step(1).unwrap();
    }
    assert_eq!(s.param(name), Some(want), "{name} over OSC was applied to the running model");
}

/// A source opened off the session's thread (the app's way) is wired to
/// the session's live parameters as `add_source` wires it; its key is one
/// the session reserved. (The app once opened its sources without the
/// session's tuning: every `/phyxel/param` was refused.)
#[test]
fn a_source_opened_on_another_thread_takes_live_parameters() {
    let mut s = session("ripples");
    let opener = s.opener();
    let (key, opened) = std::thread::spawn(move || {
        let key = opener.reserve().unwrap();
        (key, opener.open(&SourceKind::Network { spec: osc_spec() }, key))
    })
    .join()
    .unwrap();
    let (src, h) = opened.unwrap();
    assert_eq!((key, h.key), (0, 0));
    assert_eq!(s.opener().reserve().unwrap(), 1, "a reserved key is not handed out twice");
    let h = s.adopt_source(src, h).unwrap();
    send_param(h.local.as_deref().unwrap(), "ground/viscosity", 0.5);
    step_until_param(&mut s, "ground.viscosity", 0.5);
    assert_eq!(h.counters.as_ref().unwrap().params_applied.load(std::sync::atomic::Ordering::Relaxed), 1);
    assert_eq!(s.take_live_changes(), vec![("ground.viscosity".to_string(), 0.5)], "handed to the front end");
    assert!(s.take_live_changes().is_empty(), "once");
}

/// An OSC source that takes live parameters (they are off unless asked for).
fn osc_spec() -> phyxel_io::source::SourceSpec {
    let mut spec = phyxel_io::source::SourceSpec::new(phyxel_io::source::Transport::Osc, "127.0.0.1:0");
    spec.params = true;
    spec
}

/// A local edit (Python's `set`, the app's edit, a new model) keeps the
/// sources opened before taking part: their parameter changes are made to
/// the new model and taken, not counted as applied and dropped.
#[test]
fn live_parameters_still_apply_after_a_local_edit() {
    let mut s = session("ripples");
    let h = s.add_source(&SourceKind::Network { spec: osc_spec() }).unwrap();
    let to = h.local.clone().unwrap();
    s.set_param("ground.stiffness", 0.002).unwrap();
    send_param(&to, "ground/viscosity", 0.25);
    step_until_param(&mut s, "ground.viscosity", 0.25);
    assert_eq!(s.param("ground.stiffness"), Some(0.002), "the local edit stays");
    // a whole new model from the front end, then the source again
    let mut m = s.model().clone();
    m.neighbours.viscosity = 0.001;
    let c = phyxel::Coefficients::new(&m, s.origin()).unwrap();
    s.set_model(m, s.origin().clone(), c).unwrap();
    send_param(&to, "ground/viscosity", 0.125);
    step_until_param(&mut s, "ground.viscosity", 0.125);
    assert_eq!(s.model().neighbours.viscosity, 0.001, "made to the new model");
    let z0 = s.coefficients().ground.z0 as f64;
    let want = 0.125 * s.model().time.step / s.model().time.mass;
    assert!((z0 - want).abs() < 1e-9, "the coefficients run are the model's: Z0 {z0} vs {want}");
}

/// A local edit is refused by the one rule a source's change meets, with its words.
#[test]
fn an_unstable_local_edit_is_refused_as_a_sources_is() {
    let mut s = session("ripples");
    let e = s.set_param("markers.stiffness", 1e12).unwrap_err().to_string();
    assert!(e.contains("`markers.stiffness` = 1000000000000 would make the model unstable"), "{e}");
    assert_eq!(
        s.param("markers.stiffness"),
        Some(phyxel::model::presets::built_in("ripples").unwrap().markers.stiffness)
    );
}

/// Auto never simulates on a software GPU, whichever way the device came:
/// opened by the session or handed in (the app's window device).
#[test]
fn auto_lands_on_the_cpu_beside_a_software_gpu() {
    assert_eq!(Placement::new(BackendChoice::Cpu).lands_on(), BackendChoice::Cpu);
    let Ok(gpu) = phyxel_gpu::Gpu::new(phyxel_gpu::AdapterChoice::Any) else {
        eprintln!("no GPU adapter here: only the CPU choice was checked");
        return;
    };
    let on_device = Placement::on_device(BackendChoice::Auto, gpu.clone());
    let want = if gpu.is_software() { BackendChoice::Cpu } else { BackendChoice::Gpu };
    assert_eq!(on_device.lands_on(), want, "{}", gpu.describe());
    let c = phyxel::Coefficients::new(
        &phyxel::model::presets::built_in("ripples").unwrap().resized(16, 16),
        &phyxel::model::Origin::BuiltIn("ripples".into()),
    )
    .unwrap();
    assert_eq!(on_device.start(c).unwrap().is_gpu(), want == BackendChoice::Gpu);
    assert_eq!(Placement::on_device(BackendChoice::Gpu, gpu).lands_on(), BackendChoice::Gpu);
}

/// Keys are the session's: a removed source's key is free again, the
/// others keep theirs, a reservation given up frees its key.
#[test]
fn keys_are_reserved_and_freed_by_the_session() {
    let mut s = session("ripples");
    let a = s.add_source(&SourceKind::Script).unwrap();
    let b = s.add_source(&SourceKind::Script).unwrap();
    let c = s.add_source(&SourceKind::Script).unwrap();
    assert_eq!((a.key, b.key, c.key), (0, 1, 2));
    assert!(s.remove_source(b.key));
    let k = s.opener().reserve().unwrap();
    assert_eq!(k, 1, "the lowest free key");
    assert!(s.remove_source(k), "a start given up frees its reservation");
    assert_eq!(s.add_source(&SourceKind::Script).unwrap().key, 1);
    assert_eq!(s.sources().handles().map(|h| h.key).collect::<Vec<_>>(), [0, 1, 2]);
}

/// The one rule for a marker's own parameters (docs/model.md#stability):
/// a marker sent over OSC whose stiffness would make the model unstable is
/// left out of every step, counted on its source and said in the model's
/// words, while a marker within the rule beside it presses; a sources
/// file's marker table that breaks the rule refuses the source at start.
#[test]
fn a_marker_too_stiff_for_the_model_is_left_out_and_counted() {
    use phyxel_io::source::{SourceSpec, Transport};
    let mut s = session("loose-soil-tracks");
    let h = s.add_source(&SourceKind::Network { spec: SourceSpec::new(Transport::Osc, "127.0.0.1:0") }).unwrap();
    let c = s.coefficients().calibration;
    let (o, e) = (c.origin, c.extent());
    let mid = |f: f32| [o[0] + f * e[0], o[1] + 0.5 * e[1]];
    let (a, b) = (mid(0.3), mid(0.7));
    let msg = |id: i32, p: [f32; 2], k: f32| {
        rosc::OscPacket::Message(rosc::OscMessage {
            addr: "/phyxel/marker".into(),
            args: vec![
                rosc::OscType::Int(id),
                rosc::OscType::Float(p[0]),
                rosc::OscType::Float(p[1]),
                rosc::OscType::String("stiffness".into()),
                rosc::OscType::Float(k),
            ],
        })
    };
    let bundle = rosc::OscPacket::Bundle(rosc::OscBundle {
        timetag: rosc::OscTime { seconds: 0, fractional: 1 },
        content: vec![
            rosc::OscPacket::Message(rosc::OscMessage {
                addr: "/phyxel/frame".into(),
                args: vec![rosc::OscType::Int(1)],
            }),
            msg(1, a, 1e12),
            msg(2, b, s.param("markers.stiffness").unwrap() as f32),
        ],
    });
    let to = h.local.clone().unwrap();
    std::net::UdpSocket::bind("127.0.0.1:0").unwrap().send_to(&rosc::encoder::encode(&bundle).unwrap(), &to).unwrap();
    let t = std::time::Instant::now();
    while s.markers().is_empty() && t.elapsed().as_secs() < 10 {
        std::thread::sleep(std::time::Duration::from_millis(2));
        s.step(1).unwrap();
    }
    s.step(500).unwrap();
    let ids: Vec<u32> = s.markers().iter().map(|m| m.id).collect();
    assert_eq!(ids, [2], "the stiff marker is left out, the other presses");
    let st = h.stats().unwrap();
    assert!(st.unstable_markers >= 500, "{st:?}");
    let w = st.last_warning.unwrap_or_default();
    assert!(w.contains("marker 1 left out") && w.contains("markers.stiffness"), "{w}");
    let mut u = Vec::new();
    s.deformation(&mut u);
    assert!(u.iter().all(|v| v.is_finite() && v.abs() < 1.0), "the field stayed bounded");

    let mut spec = SourceSpec::new(Transport::Osc, "127.0.0.1:0");
    spec.markers.stiffness = Some(1e12);
    let e = s.add_source(&SourceKind::Network { spec }).err().expect("refused").to_string();
    assert!(e.contains("[source.markers]") && e.contains("the model is unstable"), "{e}");
}
