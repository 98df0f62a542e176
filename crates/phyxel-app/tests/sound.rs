//! The app's sound as the sound panel drives it, on the simulation thread
//! (no window): listening at the model's points, a point placed with a
//! click, the gain and mute, a WAV recording that survives the changes.

use std::sync::Arc;
use std::time::{Duration, Instant};

use phyxel::audio::Quantity;
use phyxel::model::{presets, Origin};
use phyxel::pacing::Pacing;
use phyxel::Coefficients;
use phyxel_app::engine::{Command, Simulator, Snapshot};
use phyxel_session::{BackendChoice, Placement};

fn start(name: &str) -> Simulator {
    let m = presets::built_in(name).unwrap();
    let o = Origin::BuiltIn(name.into());
    let c = Coefficients::new(&m, &o).unwrap();
    Simulator::start(m, o, c, Placement::new(BackendChoice::Cpu)).unwrap()
}

fn wait_for(sim: &Simulator, what: &str, ok: impl Fn(&Snapshot) -> bool) -> Arc<Snapshot> {
    let t = Instant::now();
    loop {
        if let Some(f) = sim.frame() {
            if ok(&f) {
                return f;
            }
        }
        assert!(t.elapsed() < Duration::from_secs(60), "{what}: not there after a minute");
        std::thread::sleep(Duration::from_millis(5));
    }
}

#[test]
fn the_sound_panel_listens_places_points_records_and_mutes() {
    let sim = start("struck-membrane");
    sim.send(Command::Pacing(Pacing::AsFastAsPossible));
    sim.send(Command::ListenAsTheModelSays);
    let f = wait_for(&sim, "the model's points", |f| f.heard.as_ref().is_some_and(|h| h.scope.len() >= 2 * 2400));
    let h = f.heard.as_ref().unwrap();
    assert_eq!((h.points.len(), h.channels, h.rate), (2, 2, 48000.0));
    // each point where the view draws it: at its phyxel's centre in the world
    let c = Coefficients::new(&presets::built_in("struck-membrane").unwrap(), &Origin::BuiltIn("x".into())).unwrap();
    assert_eq!(h.at[0], Some([c.calibration.x(20), c.calibration.y(27)]));
    // recording, then a point placed by a click: the same file goes on
    let wav = std::env::temp_dir().join(format!("phyxel-app-sound-{}.wav", std::process::id()));
    sim.send(Command::RecordSound(Some(wav.clone())));
    wait_for(&sim, "recording", |f| f.heard.as_ref().is_some_and(|h| h.recording.as_ref().is_some_and(|r| r.1 > 4800)));
    sim.send(Command::ListenAt([c.calibration.x(32), c.calibration.y(32)], Quantity::Velocity, 0.01));
    let f = wait_for(&sim, "the new point", |f| f.heard.as_ref().is_some_and(|h| h.points.len() == 3));
    let h = f.heard.as_ref().unwrap();
    assert_eq!(h.points[2].phyxel, Some([32, 32]));
    assert_eq!(h.points[2].quantity, Quantity::Velocity);
    assert!(h.recording.is_some(), "the recording goes on with the new point");
    // the master gain scales what is heard; mute silences only the speakers
    sim.send(Command::SoundGain(0.0));
    sim.send(Command::Mute(true));
    let f = wait_for(&sim, "silence", |f| {
        f.heard.as_ref().is_some_and(|h| h.gain == 0.0 && h.muted && h.scope.iter().all(|v| *v == 0.0))
    });
    assert!(f.heard.as_ref().unwrap().recording.is_some());
    sim.send(Command::RecordSound(None));
    wait_for(&sim, "the file closed", |f| f.heard.as_ref().is_some_and(|h| h.recording.is_none()));
    let r = hound::WavReader::open(&wav).unwrap();
    assert_eq!((r.spec().channels, r.spec().sample_rate), (2, 48000));
    assert!(r.duration() > 4800, "{} frames", r.duration());
    // a click off the heard coat is refused, and listening stops on asking
    sim.send(Command::ListenAt([10.0, 10.0], Quantity::Displacement, 1.0));
    let f = wait_for(&sim, "the refusal", |f| f.notice.as_ref().is_some_and(|n| n.text.contains("no phyxel")));
    assert_eq!(f.heard.as_ref().unwrap().points.len(), 3);
    sim.send(Command::Listen(Vec::new(), 1));
    wait_for(&sim, "no listening", |f| f.heard.is_none());
    let _ = std::fs::remove_file(&wav);
}

#[test]
fn a_coupled_model_is_heard_and_placed_on_its_sounding_coat() {
    let sim = start("scrape-seen-and-heard");
    sim.send(Command::Pacing(Pacing::AsFastAsPossible));
    sim.send(Command::ListenAsTheModelSays);
    let f = wait_for(&sim, "listening", |f| f.heard.is_some());
    let h = f.heard.as_ref().unwrap();
    assert_eq!(h.sounding.as_deref(), Some("scraped-relief"));
    assert_eq!(h.rate, 48000.0);
    // a click at 8 cm, 1.6 cm on the seen board: the plate's phyxel there (1 mm phyxels)
    sim.send(Command::ListenAt([0.0805, 0.0165], Quantity::Displacement, 100.0));
    let f = wait_for(&sim, "the plate's point", |f| f.heard.as_ref().is_some_and(|h| h.points.len() == 2));
    let h = f.heard.as_ref().unwrap();
    assert_eq!(h.points[1].phyxel, Some([80, 16]));
    let [x, y] = h.at[1].unwrap();
    assert!((x - 0.0805).abs() < 1e-6 && (y - 0.0165).abs() < 1e-6, "drawn at ({x}, {y})");
}
