//! A session as a front end drives it: sources, batches, recordings.

use phyxel::Backend;
use phyxel_session::{BackendChoice, HeightsRecording, MarkerLog, Placement, Session, SourceKind};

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
    let rec = HeightsRecording::open(&dir, phyxel::output::FrameFormat::Npy, [48, 40], &s.model().name, 10).unwrap();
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
    s.add_source(&SourceKind::Upstream { scene: "smoke".into() }).unwrap();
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
