//! The sources a user starts and stops from the sources panel: the built-in
//! upstream scenes (stepped with the simulation, their gesture fed by the
//! pointer), UDP/OSC/TCP ports, a motion-file player with a timeline. Each
//! becomes a `MarkerSource` handed to the simulation thread; what the UI
//! keeps is a handle with its counters and controls.

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

use phyxel::markers::MarkerSource;
use phyxel::model::Model;
use phyxel::Marker;
use phyxel_io::source::{Calibrator, Counters, LiveSource, Playback, Shared, SourceSpec, Timing, Transport};
use serde::{Deserialize, Serialize};

/// A source as a user asks for it (and as a scene file keeps it).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase")]
pub enum SourceKind {
    /// The model's own scripted paths (`[[path]]`).
    Script,
    /// A built-in upstream scene (smoke, boats, …), by name.
    Upstream { scene: String },
    /// A network port: UDP or TCP frames, OSC.
    Network { spec: SourceSpec },
    /// A motion file (.gms, .csv) played on a timeline.
    File { path: PathBuf, looped: bool },
}

impl SourceKind {
    pub fn udp(address: &str) -> SourceKind {
        SourceKind::Network { spec: SourceSpec::new(Transport::Udp, address) }
    }
    pub fn describe(&self) -> String {
        match self {
            SourceKind::Script => "the preset's paths".into(),
            SourceKind::Upstream { scene } => format!("scene {scene}"),
            SourceKind::Network { spec } => spec.display_name(),
            SourceKind::File { path, .. } => format!("file {}", path.display()),
        }
    }
}

/// The controls of a file player, shared with its source on the simulation thread.
#[derive(Debug)]
pub struct Player {
    pub playing: AtomicBool,
    pub looped: AtomicBool,
    /// Speed ×, position and a pending seek, in the file's seconds.
    pub speed: Mutex<f64>,
    pub position: Mutex<f64>,
    pub seek: Mutex<Option<f64>>,
    pub duration: f64,
}

/// A running source, as the sources panel shows it.
pub struct Running {
    pub key: u64,
    pub kind: SourceKind,
    /// The address it listens on (network sources).
    pub local: Option<String>,
    pub counters: Option<Arc<Counters>>,
    /// Changes a network source's mapping and marker parameters in place.
    pub calibrator: Option<Calibrator>,
    pub player: Option<Arc<Player>>,
    /// The upstream scene's gesture point (world), fed by the pointer.
    pub gesture: Option<Arc<Mutex<Option<[f64; 3]>>>>,
}

/// The source a model comes with: its upstream scene, or its scripted paths.
pub fn own_source(model: &Model) -> Option<SourceKind> {
    match (&model.upstream, model.paths.is_empty()) {
        (Some(scene), _) => Some(SourceKind::Upstream { scene: scene.clone() }),
        (None, false) => Some(SourceKind::Script),
        (None, true) => None,
    }
}

/// Start a source: the handle for the UI and the source for the simulation.
pub fn start(key: u64, kind: &SourceKind, model: &Model) -> anyhow::Result<(Running, Box<dyn MarkerSource + Send>)> {
    let mut run =
        Running { key, kind: kind.clone(), local: None, counters: None, calibrator: None, player: None, gesture: None };
    let src: Box<dyn MarkerSource + Send> = match kind {
        SourceKind::Script => phyxel::pipeline::marker_source(model, None)?,
        SourceKind::Upstream { scene } => {
            let s = phyxel_upstream::scenes::resolve(scene)?;
            let engine = phyxel_upstream::Engine::new(&s)?;
            let g = Arc::new(Mutex::new(None));
            run.gesture = Some(g.clone());
            Box::new(SceneSource { stepped: phyxel_upstream::run::Stepped::new(engine), gesture: g })
        }
        SourceKind::Network { spec } => {
            let shared = Shared { tuio_area: Some((model.grid.origin, model.grid.extent())), tuning: None, tap: None };
            // the error names the address; the caller names the source
            let live = LiveSource::start(spec, &shared).map_err(|e| anyhow::anyhow!("{e}"))?;
            run.local = Some(live.local.to_string());
            run.counters = Some(live.counters().clone());
            run.calibrator = Some(live.calibrator());
            Box::new(live)
        }
        SourceKind::File { path, looped } => {
            let store = phyxel_io::open_motion(path)?;
            let playback = Playback::new(store, Timing::Interpolate, false);
            let player = Arc::new(Player {
                playing: AtomicBool::new(true),
                looped: AtomicBool::new(*looped),
                speed: Mutex::new(1.0),
                position: Mutex::new(0.0),
                seek: Mutex::new(None),
                duration: playback.duration(),
            });
            run.player = Some(player.clone());
            Box::new(FilePlayer { playback, player, last: None })
        }
    };
    Ok((run, src))
}

/// An upstream scene stepped with the simulation; the pointer drives its gesture.
struct SceneSource {
    stepped: phyxel_upstream::run::Stepped,
    gesture: Arc<Mutex<Option<[f64; 3]>>>,
}

impl MarkerSource for SceneSource {
    fn markers_at(&mut self, t: f64, out: &mut Vec<Marker>) {
        if let Some(g) = *self.gesture.lock().unwrap() {
            self.stepped.engine.set_gesture(Some(g));
        }
        self.stepped.markers_at(t, out);
    }
}

/// A motion file on a timeline: the simulation's time advances the file's
/// by `speed` while playing; a seek jumps; past the end it loops or holds.
struct FilePlayer {
    playback: Playback,
    player: Arc<Player>,
    last: Option<f64>,
}

impl MarkerSource for FilePlayer {
    fn markers_at(&mut self, t: f64, out: &mut Vec<Marker>) {
        let p = &self.player;
        let dt = match self.last {
            Some(l) if t >= l => t - l,
            _ => 0.0, // the simulation was reset: the file stays where it is
        };
        self.last = Some(t);
        let mut pos = *p.position.lock().unwrap();
        if let Some(s) = p.seek.lock().unwrap().take() {
            pos = s;
        } else if p.playing.load(Ordering::Relaxed) {
            pos += dt * *p.speed.lock().unwrap();
        }
        let d = p.duration.max(1e-9);
        pos = if p.looped.load(Ordering::Relaxed) { pos.rem_euclid(d) } else { pos.clamp(0.0, d) };
        *p.position.lock().unwrap() = pos;
        self.playback.markers_at(pos, out);
    }
}
