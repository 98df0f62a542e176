//! The marker sources of a session, under stable keys (docs/sources.md#merging-sources).
//!
//! A source is one of a few kinds a user asks for by name — the model's
//! scripted paths, an upstream scene, a network port, a motion file — or
//! any [`MarkerSource`] a program hands in. Each one added gets a key that
//! it keeps until removed: marker `id` of the source under key `k` becomes
//! `k·2²⁴ + (id mod 2²⁴)` in the step's set, so removing a source never
//! renumbers the markers of the others (their previous positions are
//! remembered by id). The source under key 0 keeps its ids as they are,
//! so a lone source's ids are the ones it sent.
//!
//! Every source runs on its own clock, from 0 when it is added: a scene
//! started at t = 288 s starts where a scene starts, it is not
//! fast-forwarded over 288 s of model time.

use std::collections::BTreeSet;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

use phyxel::markers::MarkerSource;
use phyxel::model::Model;
use phyxel::Marker;
use phyxel_io::source::{
    merged_id, Calibrator, Counters, LiveSource, Playback, Shared, SourceSpec, SourceStats, Timing, Transport, Tuning,
};
use serde::{Deserialize, Serialize};

/// A source as a user asks for it (and as a scene file keeps it).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase")]
pub enum SourceKind {
    /// The model's own scripted paths (`[[path]]`).
    Script,
    /// A built-in upstream scene (smoke, boats, …) or a scene file, by name,
    /// on a clock ([`SceneClock`]), its gesture led by a pointer (the
    /// handle's `gesture`) or by a device listened to at `gesture`.
    Upstream {
        scene: String,
        #[serde(default, skip_serializing_if = "SceneClock::is_stepped")]
        clock: SceneClock,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        gesture: Option<SourceSpec>,
    },
    /// A network port: UDP or TCP frames, OSC.
    Network { spec: SourceSpec },
    /// A motion file (.gms, .csv) played on a timeline.
    File {
        path: PathBuf,
        looped: bool,
        /// Hold each frame (the default for a run) or move between frames.
        #[serde(default = "interpolate")]
        timing: Timing,
    },
}

fn interpolate() -> Timing {
    Timing::Interpolate
}

/// How an upstream scene keeps time: one implementation, two clocks.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SceneClock {
    /// Stepped with the simulation, at its times: deterministic (`run`,
    /// `render`, the app, Python), and what a coupled scene needs.
    #[default]
    Stepped,
    /// On its own thread at its own rate, in real time (`listen --upstream`):
    /// the simulation takes its newest markers.
    RealTime,
}

impl SceneClock {
    fn is_stepped(&self) -> bool {
        *self == SceneClock::Stepped
    }
}

impl SourceKind {
    pub fn udp(address: &str) -> SourceKind {
        SourceKind::Network { spec: SourceSpec::new(Transport::Udp, address) }
    }

    /// A scene stepped with the simulation, led by a pointer.
    pub fn upstream(scene: impl Into<String>) -> SourceKind {
        SourceKind::Upstream { scene: scene.into(), clock: SceneClock::Stepped, gesture: None }
    }

    pub fn file(path: impl Into<PathBuf>) -> SourceKind {
        SourceKind::File { path: path.into(), looped: false, timing: Timing::Interpolate }
    }

    pub fn describe(&self) -> String {
        match self {
            SourceKind::Script => "the preset's paths".into(),
            SourceKind::Upstream { scene, clock: SceneClock::Stepped, .. } => format!("scene {scene}"),
            SourceKind::Upstream { scene, clock: SceneClock::RealTime, .. } => format!("scene {scene} (real time)"),
            SourceKind::Network { spec } => spec.display_name(),
            SourceKind::File { path, .. } => format!("file {}", path.display()),
        }
    }

    /// Whether this is a model's own source (its paths, its scene): what a
    /// new preset replaces, where ports and files stay.
    pub fn belongs_to_model(&self) -> bool {
        matches!(self, SourceKind::Script | SourceKind::Upstream { .. })
    }

    /// The sources a front end starts with — the one rule of every front
    /// end (docs/session.md#a-presets-own-markers): those named, else the
    /// model's own (its upstream scene, or its scripted paths), else none.
    pub fn at_start(model: &Model, named: Vec<SourceKind>) -> Vec<SourceKind> {
        if named.is_empty() {
            SourceKind::of_model(model).into_iter().collect()
        } else {
            named
        }
    }

    /// The model's own source, asked for by name (Python's `"own"`): refused,
    /// saying so, for a model that has none.
    pub fn own(model: &Model) -> anyhow::Result<SourceKind> {
        SourceKind::of_model(model).ok_or_else(|| {
            anyhow::anyhow!(
                "{} has no markers of its own (no [[path]], no upstream scene): give it markers (to a step, a network port, a motion file)",
                model.name
            )
        })
    }

    /// The source a model comes with: its upstream scene, or its scripted paths.
    pub fn of_model(model: &Model) -> Option<SourceKind> {
        match (&model.upstream, model.paths.is_empty()) {
            (Some(scene), _) => Some(SourceKind::upstream(scene.clone())),
            (None, false) => Some(SourceKind::Script),
            (None, true) => None,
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

/// What a front end keeps of a running source: its counters and controls.
#[derive(Clone)]
pub struct SourceHandle {
    pub key: u32,
    pub kind: Option<SourceKind>,
    /// The address it listens on (network sources).
    pub local: Option<String>,
    /// Who can reach it, who it takes input from, whether live parameters
    /// are on, in words (network sources: the line shown at start).
    pub exposure: Option<String>,
    pub counters: Option<Arc<Counters>>,
    /// Changes a network source's mapping and marker parameters in place.
    pub calibrator: Option<Calibrator>,
    pub player: Option<Arc<Player>>,
    /// The upstream scene's gesture point (world), fed by a pointer or a device.
    pub gesture: Option<Arc<Mutex<Option<[f64; 3]>>>>,
}

impl SourceHandle {
    /// What the source is, in words.
    pub fn describe(&self) -> String {
        self.kind.as_ref().map_or_else(|| format!("source {}", self.key), SourceKind::describe)
    }

    /// A network source's counters now (`None` for other kinds).
    pub fn stats(&self) -> Option<SourceStats> {
        Some(self.counters.as_ref()?.snapshot(&self.describe(), self.local.as_deref().unwrap_or("")))
    }

    pub(crate) fn bare(key: u32, kind: Option<SourceKind>) -> SourceHandle {
        SourceHandle {
            key,
            kind,
            local: None,
            exposure: None,
            counters: None,
            calibrator: None,
            player: None,
            gesture: None,
        }
    }
}

/// What opening a source gives: the markers' source and the front end's handle.
pub type Opened = (Box<dyn MarkerSource + Send>, SourceHandle);

/// Opens sources for a session from any thread — a front end that must
/// not wait for a port to bind or a scene to build opens them off its
/// thread, then hands them to [`crate::Session::adopt_source`]. What it
/// opens is wired as [`crate::Session::add_source`] wires it: live
/// parameters go to the session's one [`Tuning`], paths and TUIO areas
/// follow the session's model as it is now, and its key is one the
/// session reserved ([`Opener::reserve`]).
#[derive(Clone)]
pub struct Opener {
    pub(crate) tuning: Arc<Tuning>,
    pub(crate) keys: Keys,
}

impl Opener {
    /// The lowest key that no source holds or is about to: it stays the
    /// source's until [`crate::Session::remove_source`] (which also frees a
    /// key whose start was given up).
    pub fn reserve(&self) -> anyhow::Result<u32> {
        self.keys.reserve()
    }

    /// Give back a reserved key whose source will not come.
    pub fn release(&self, key: u32) {
        self.keys.release(key)
    }

    /// Open a source of `kind` under `key` (one [`Opener::reserve`] gave).
    pub fn open(&self, kind: &SourceKind, key: u32) -> anyhow::Result<Opened> {
        let shared = Shared { tuning: Some(self.tuning.clone()), ..Shared::default() };
        let (src, mut h) = open(kind, &self.tuning.model(), &shared)?;
        h.key = key;
        Ok((src, h))
    }
}

/// The keys held by a session's sources and by the starts under way, shared
/// with its [`Opener`]s.
#[derive(Clone, Default)]
pub(crate) struct Keys(Arc<Mutex<BTreeSet<u32>>>);

impl Keys {
    fn lock(&self) -> std::sync::MutexGuard<'_, BTreeSet<u32>> {
        self.0.lock().unwrap_or_else(|e| e.into_inner())
    }

    fn reserve(&self) -> anyhow::Result<u32> {
        let mut held = self.lock();
        let key = (0..MAX_SOURCES)
            .find(|k| !held.contains(k))
            .ok_or_else(|| anyhow::anyhow!("a session holds at most {MAX_SOURCES} sources; remove one first"))?;
        held.insert(key);
        Ok(key)
    }

    /// Hold `key` if it is free or reserved (false: out of range).
    fn hold(&self, key: u32) -> bool {
        key < MAX_SOURCES && {
            self.lock().insert(key);
            true
        }
    }

    fn release(&self, key: u32) {
        self.lock().remove(&key);
    }

    fn clear(&self) {
        self.lock().clear();
    }
}

/// Open a source of `kind` for `model`: the source for the simulation and
/// the handle for the front end. `shared` carries the TUIO area and where
/// `/phyxel/param` changes go.
pub fn open(
    kind: &SourceKind,
    model: &Model,
    shared: &Shared,
) -> anyhow::Result<(Box<dyn MarkerSource + Send>, SourceHandle)> {
    let mut h = SourceHandle::bare(0, Some(kind.clone()));
    let src: Box<dyn MarkerSource + Send> = match kind {
        SourceKind::Script if model.paths.is_empty() => anyhow::bail!("{}", no_paths(model)),
        SourceKind::Script => phyxel::pipeline::marker_source(model, None)?,
        SourceKind::Upstream { scene, clock, gesture } => {
            use phyxel_upstream::run::{GestureInput, Stepped, Threaded};
            let s = phyxel_upstream::scenes::resolve(scene)?;
            let engine = phyxel_upstream::Engine::new(&s)?;
            let g = Arc::new(Mutex::new(None));
            h.gesture = Some(g.clone());
            let input = match gesture {
                Some(spec) => {
                    let d = LiveSource::start(spec, &Shared::default())
                        .map_err(|e| anyhow::anyhow!("the gesture input {}: {e}", spec.display_name()))?;
                    h.local = Some(d.local.to_string());
                    h.exposure = Some(d.exposure.clone());
                    h.counters = Some(d.counters().clone());
                    GestureInput::Device(d)
                }
                None => GestureInput::Point(g),
            };
            match clock {
                SceneClock::Stepped => {
                    let mut stepped = Stepped::new(engine);
                    stepped.gesture = Some(input);
                    Box::new(stepped)
                }
                SceneClock::RealTime => Box::new(Threaded::start(engine, Some(input))?),
            }
        }
        SourceKind::Network { spec } => {
            let mut shared = shared.clone();
            shared.tuio_area.get_or_insert((model.grid.origin, model.grid.extent()));
            // the error names the address; the caller names the source
            let live = LiveSource::start(spec, &shared).map_err(|e| anyhow::anyhow!("{e}"))?;
            h.local = Some(live.local.to_string());
            h.exposure = Some(live.exposure.clone());
            h.counters = Some(live.counters().clone());
            h.calibrator = Some(live.calibrator());
            Box::new(live)
        }
        SourceKind::File { path, looped, timing } => {
            let store = phyxel_io::open_motion(path)?;
            let playback = Playback::new(store, *timing, false);
            let player = Arc::new(Player {
                playing: AtomicBool::new(true),
                looped: AtomicBool::new(*looped),
                speed: Mutex::new(1.0),
                position: Mutex::new(0.0),
                seek: Mutex::new(None),
                duration: playback.duration(),
            });
            h.player = Some(player.clone());
            Box::new(FilePlayer { playback, player, anchor: None })
        }
    };
    Ok((src, h))
}

/// Why a model's paths give nothing, and what the model has instead (a
/// source that would give no marker is refused, never opened silently).
fn no_paths(model: &Model) -> String {
    match &model.upstream {
        Some(scene) => format!(
            "{} has no scripted paths ([[path]]): its own markers come from the upstream scene `{scene}` (the source \"own\", or the upstream scene {scene})",
            model.name
        ),
        None => format!(
            "{} has no scripted paths ([[path]]) and no upstream scene: its markers come only from what is given to it (markers handed to a step, a network port, a motion file)",
            model.name
        ),
    }
}

/// A motion file on a timeline: the simulation's time advances the file's
/// by `speed` while playing; a seek jumps; past the end it loops or holds.
/// The position is the anchor's plus the time since it, times the speed —
/// not a running sum — so a file played at ×1 from the start is read at
/// exactly the session's times, as `phyxel run --markers` reads it.
struct FilePlayer {
    playback: Playback,
    player: Arc<Player>,
    /// Source time, file position, speed and playing at the last change.
    anchor: Option<(f64, f64, f64, bool)>,
}

impl MarkerSource for FilePlayer {
    fn markers_at(&mut self, t: f64, out: &mut Vec<Marker>) {
        let p = &self.player;
        let speed = *p.speed.lock().unwrap_or_else(|e| e.into_inner());
        let playing = p.playing.load(Ordering::Relaxed);
        let seek = p.seek.lock().unwrap_or_else(|e| e.into_inner()).take();
        let current = *p.position.lock().unwrap_or_else(|e| e.into_inner());
        let pos = match (seek, self.anchor) {
            (Some(s), _) => {
                self.anchor = Some((t, s, speed, playing));
                s
            }
            (None, Some((t0, p0, sp, pl))) if t >= t0 && sp == speed && pl == playing => {
                if playing {
                    p0 + (t - t0) * speed
                } else {
                    p0
                }
            }
            // a new speed, a pause or play, or a reset (the file stays where it is)
            (None, Some(_)) => {
                self.anchor = Some((t, current, speed, playing));
                current
            }
            (None, None) => {
                self.anchor = Some((t, 0.0, speed, playing));
                0.0
            }
        };
        let d = p.duration.max(1e-9);
        let pos = if p.looped.load(Ordering::Relaxed) { pos.rem_euclid(d) } else { pos.clamp(0.0, d) };
        *p.position.lock().unwrap_or_else(|e| e.into_inner()) = pos;
        self.playback.markers_at(pos, out);
    }
}

/// A network source's marker tables (`[source.markers]`, `[[source.marker]]`)
/// held to the marker rule when it starts: values that would make the model
/// unstable refuse the source, in the model's words, before a port opens.
pub fn check_marker_tables(kind: &SourceKind, check: impl Fn(&Marker) -> Result<(), String>) -> anyhow::Result<()> {
    let SourceKind::Network { spec } = kind else { return Ok(()) };
    let mut all = vec![("[source.markers]".to_string(), spec.markers)];
    for p in &spec.marker {
        let params = phyxel::markers::MarkerParams {
            radius: p.radius,
            stiffness: p.stiffness,
            viscosity: p.viscosity,
            flattening: p.flattening,
        };
        all.push((format!("[[source.marker]] id {}", p.id), params));
    }
    for (what, params) in all {
        let mut m = Marker::new_2d(0, 0.0, 0.0);
        params.fill(&mut m);
        check(&m).map_err(|why| anyhow::anyhow!("{}: {what}: {why}", spec.display_name()))?;
    }
    Ok(())
}

/// A source without counters (a file, a scene) says it once a process.
static UNSTABLE_WARNING: std::sync::Once = std::sync::Once::new();

/// The most sources a session holds at once (keys 0–254; 255 is the stroke's).
pub const MAX_SOURCES: u32 = 255;

/// The id range of key 255: a pointer's or device's stroke marker (engraving by hand).
pub const STROKE_KEY: u32 = 255;

/// The id a stroke's marker takes ([`crate::Session::set_stroke`]), in
/// [`STROKE_KEY`]'s range, so no source's marker ever has it.
pub const STROKE_ID: u32 = STROKE_KEY << 24 | 0x00FF_FF00;

struct Entry {
    key: u32,
    kind: Option<SourceKind>,
    source: Box<dyn MarkerSource + Send>,
    /// Session time at which this source's own clock reads 0.
    t0: f64,
    handle: SourceHandle,
}

/// The sources of a session, merged into the markers of each step.
#[derive(Default)]
pub struct Sources {
    entries: Vec<Entry>,
    pub(crate) keys: Keys,
    scratch: Vec<Marker>,
    felt: Vec<phyxel::simulation::Reaction>,
    /// The model's own source while it may still be replaced: another
    /// source named before the first step takes its place
    /// (docs/session.md#a-presets-own-markers), for coats and volumes alike.
    provisional: Option<u32>,
}

impl Sources {
    /// `key` is the model's own source, until another is named or a step is taken.
    pub(crate) fn mark_own(&mut self, key: u32) {
        self.provisional = Some(key);
    }

    /// Another source is named: the model's own goes if no step was taken yet.
    pub(crate) fn another_named(&mut self, steps_done: u64) {
        if let Some(k) = self.provisional.take() {
            if steps_done == 0 {
                self.remove(k);
            }
        }
    }

    /// A step was taken: the model's own source, if it still runs, stays.
    pub(crate) fn own_stays(&mut self) {
        self.provisional = None;
    }

    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// Add a source, its clock starting at session time `t`, under the
    /// lowest free key; its handle with that key.
    pub fn insert(
        &mut self,
        source: Box<dyn MarkerSource + Send>,
        mut handle: SourceHandle,
        t: f64,
    ) -> anyhow::Result<SourceHandle> {
        handle.key = self.keys.reserve()?;
        self.insert_keyed(source, handle, t)
    }

    /// Add a source under the key its handle names: one reserved for it
    /// ([`Opener::reserve`]), or a free one.
    pub fn insert_keyed(
        &mut self,
        source: Box<dyn MarkerSource + Send>,
        handle: SourceHandle,
        t: f64,
    ) -> anyhow::Result<SourceHandle> {
        let key = handle.key;
        anyhow::ensure!(self.entries.iter().all(|e| e.key != key), "source key {key} is taken");
        anyhow::ensure!(self.keys.hold(key), "source key {key} is out of range (0 to {})", MAX_SOURCES - 1);
        let kind = handle.kind.clone();
        self.entries.push(Entry { key, kind, source, t0: t, handle: handle.clone() });
        self.entries.sort_by_key(|e| e.key);
        Ok(handle)
    }

    /// Remove the source under `key`, or give up its reservation; false if
    /// there was neither.
    pub fn remove(&mut self, key: u32) -> bool {
        let n = self.entries.len();
        self.entries.retain(|e| e.key != key);
        let reserved = self.keys.lock().remove(&key);
        n != self.entries.len() || reserved
    }

    pub fn clear(&mut self) {
        self.entries.clear();
        self.keys.clear();
    }

    pub fn handles(&self) -> impl Iterator<Item = &SourceHandle> {
        self.entries.iter().map(|e| &e.handle)
    }

    /// The handle of the source under `key`.
    pub fn handle(&self, key: u32) -> Option<&SourceHandle> {
        self.handles().find(|h| h.key == key)
    }

    /// Back to time 0 (a reset): every clock restarts; the preset's paths and
    /// upstream scenes start over from their beginning (reopened), the
    /// others go on (a port keeps listening, a file stays where it is).
    pub fn restart(&mut self, model: &Model) {
        for e in &mut self.entries {
            e.t0 = 0.0;
            // a network source's last frame does not press on the fresh grid
            e.source.forget();
            let fresh = match &e.kind {
                Some(k @ SourceKind::Script) => open(k, model, &Shared::default()).ok(),
                // a stepped scene starts over; one in real time, or led by a device's port, goes on
                Some(k @ SourceKind::Upstream { clock: SceneClock::Stepped, gesture: None, .. }) => {
                    open(k, model, &Shared::default()).ok()
                }
                _ => None,
            };
            if let Some((src, h)) = fresh {
                e.source = src;
                // the front end's gesture handle stays the one it holds
                if let (Some(old), Some(new)) = (&e.handle.gesture, &h.gesture) {
                    *new.lock().unwrap_or_else(|e| e.into_inner()) = *old.lock().unwrap_or_else(|e| e.into_inner());
                }
                e.handle.gesture = h.gesture;
            }
        }
    }

    /// Whether a source feels the coat (the session then steps one at a time).
    pub fn feel_the_coat(&self) -> bool {
        self.entries.iter().any(|e| e.source.feels())
    }

    /// Hand each coupled source what its own markers felt (`felt` in
    /// merged ids, sorted, as the backend reports them).
    pub fn feel(&mut self, felt: &[phyxel::simulation::Reaction]) {
        for e in &mut self.entries {
            if e.source.feels() {
                let k = e.key;
                self.felt.clear();
                self.felt.extend(felt.iter().filter(|r| r.id >> 24 == k).map(|r| phyxel::simulation::Reaction {
                    id: r.id & (phyxel_io::source::IDS_PER_SOURCE - 1),
                    ..*r
                }));
                e.source.feel(&self.felt);
            }
        }
    }

    /// Leave out of `frame` every marker whose own parameters would make
    /// the model unstable (the one rule: `check` is a coat's
    /// [`phyxel::Coefficients::check_marker`] or a volume's): counted on its
    /// source's counters where it has them, and said in a rate-limited
    /// warning with the model's words.
    pub fn leave_out_unstable(&mut self, frame: &mut Vec<Marker>, check: impl Fn(&Marker) -> Result<(), String>) {
        if !frame.iter().any(Marker::has_params) {
            return;
        }
        let entries = &self.entries;
        frame.retain(|m| match check(m) {
            Ok(()) => true,
            Err(why) => {
                let key = m.id >> 24;
                let at = entries.iter().find(|e| e.key == key);
                let name = at.map_or_else(|| format!("source {key}"), |e| e.handle.describe());
                let id = m.id & (phyxel_io::source::IDS_PER_SOURCE - 1);
                match at.and_then(|e| e.handle.counters.as_ref()) {
                    Some(c) => {
                        c.unstable_markers.fetch_add(1, Ordering::Relaxed);
                        c.warn(&name, format_args!("marker {id} left out: its own parameters: {why}"));
                    }
                    None => UNSTABLE_WARNING.call_once(|| {
                        tracing::warn!("{name}: marker {id} left out: its own parameters: {why}");
                    }),
                }
                false
            }
        });
    }

    /// The merged markers of session time `t` into `out` (cleared first).
    pub fn markers_at(&mut self, t: f64, out: &mut Vec<Marker>) {
        out.clear();
        for e in &mut self.entries {
            e.source.markers_at((t - e.t0).max(0.0), &mut self.scratch);
            let k = e.key;
            out.extend(self.scratch.iter().map(|m| Marker { id: merged_id(k as usize, m.id), ..*m }));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A source of one marker at x = its own time.
    struct Clock(u32);
    impl MarkerSource for Clock {
        fn markers_at(&mut self, t: f64, out: &mut Vec<Marker>) {
            out.clear();
            out.push(Marker::new_2d(self.0, t as f32, 0.0));
        }
    }

    #[test]
    fn a_new_preset_replaces_its_own_sources_only() {
        assert!(SourceKind::Script.belongs_to_model());
        assert!(SourceKind::upstream("smoke").belongs_to_model());
        assert!(!SourceKind::udp(":9000").belongs_to_model());
        assert!(!SourceKind::file("take.gms").belongs_to_model());
        let lake = phyxel::model::presets::built_in("lake-boats").unwrap();
        assert_eq!(SourceKind::of_model(&lake), Some(SourceKind::upstream("boats")));
        let ripples = phyxel::model::presets::built_in("ripples").unwrap();
        assert_eq!(SourceKind::of_model(&ripples), Some(SourceKind::Script));
    }

    #[test]
    fn keys_are_stable_when_another_source_goes() {
        let mut s = Sources::default();
        let a = s.insert(Box::new(Clock(1)), SourceHandle::bare(0, None), 0.0).unwrap();
        let b = s.insert(Box::new(Clock(1)), SourceHandle::bare(0, None), 0.0).unwrap();
        let c = s.insert(Box::new(Clock(1)), SourceHandle::bare(0, None), 0.0).unwrap();
        let mut out = Vec::new();
        s.markers_at(1.0, &mut out);
        let ids: Vec<u32> = out.iter().map(|m| m.id).collect();
        assert_eq!(ids, [1, 1 << 24 | 1, 2 << 24 | 1], "key 0 keeps its ids");
        assert!(s.remove(b.key));
        s.markers_at(1.0, &mut out);
        let ids: Vec<u32> = out.iter().map(|m| m.id).collect();
        assert_eq!(ids, [1, 2 << 24 | 1], "the third source keeps its ids");
        assert_eq!((a.key, c.key), (0, 2));
        // a new source takes the free key
        assert_eq!(s.insert(Box::new(Clock(1)), SourceHandle::bare(0, None), 0.0).unwrap().key, 1);
    }

    #[test]
    fn a_source_starts_on_its_own_clock() {
        let mut s = Sources::default();
        s.insert(Box::new(Clock(1)), SourceHandle::bare(0, None), 288.0).unwrap();
        let mut out = Vec::new();
        s.markers_at(290.0, &mut out);
        assert_eq!(out[0].x, 2.0, "two seconds into its own time, not 290");
        s.restart(&phyxel::model::presets::built_in("ripples").unwrap());
        s.markers_at(3.0, &mut out);
        assert_eq!(out[0].x, 3.0, "a reset restarts every clock");
    }

    #[test]
    fn an_upstream_scene_added_late_starts_at_its_beginning() {
        let m = phyxel::model::presets::built_in("ripples").unwrap();
        let kind = SourceKind::upstream("smoke");
        let (mut fresh, _) = open(&kind, &m, &Shared::default()).unwrap();
        let mut want = Vec::new();
        fresh.markers_at(0.05, &mut want);
        let mut s = Sources::default();
        let (src, h) = open(&kind, &m, &Shared::default()).unwrap();
        s.insert(src, h, 10_000.0).unwrap();
        let mut out = Vec::new();
        s.markers_at(10_000.05, &mut out);
        assert!(!want.is_empty());
        assert_eq!(out, want, "the scene's first 0.05 s, not 10,000 s fast-forwarded");
    }
}
