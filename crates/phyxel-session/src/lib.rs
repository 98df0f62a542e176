//! # phyxel-session — one running DPCM, as every front end drives it
//!
//! The CLI's `run`, `listen`, `render` and `bench`, the app's simulation
//! thread and the Python package are front ends over one [`Session`]. It
//! owns each decision they share, once:
//!
//! * the model, its coefficients and live edits (from the front end, or
//!   `/phyxel/param/…` from a source through [`Session::tuning`]);
//! * the backend ([`backend::BackendChoice`], one enum; [`backend::Placement`]);
//! * the marker sources under stable keys ([`sources`]), each on its own clock;
//! * pacing ([`phyxel::pacing`]: real time, a fixed rate, or as fast as possible;
//!   a debt of more than 0.25 s is forgiven, not paid in a burst);
//! * batching: markers of up to [`BATCH`] steps read, then simulated together;
//! * recording ([`record`]): heights every K steps exactly, GMS takes, CSV logs;
//! * live output ([`outputs`]): what each marker feels and the field, to
//!   other programs over OSC, UDP, TCP or shared memory, each at its own rate;
//! * the look ([`look`]): the preset's, and the automatic range;
//! * listening ([`audio`]): listening points sampled every step, to WAV or to the front end.
//!
//! A volume (the 3D DPCM) runs in a [`VolumeSession`] under the same rules.
//!
//! Its types are plain (no CLI or window types), so a binding wraps them as they are.

// `!(a < b)` is how this crate says "not less, or NaN": the NaN cases matter.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod audio;
pub mod backend;
pub mod look;
pub mod open;
pub mod outputs;
pub mod playback;
pub mod record;
pub mod sounding;
pub mod sources;
pub mod stroke;
pub mod volume;

use std::sync::Arc;
use std::time::Duration;

use phyxel::coefficients::Coefficients;
use phyxel::markers::MarkerSource;
use phyxel::model::{Model, Origin};
use phyxel::pacing::{Pacer, Pacing};
use phyxel::{Backend, Marker, SimulationError};
use phyxel_io::source::Tuning;

pub use backend::{BackendChoice, Placement, Simulation};
pub use look::{AutoRange, Look, Palette, RenderMode};
pub use open::{load, load_for, preset_for, source_for, Loaded};
pub use outputs::{Output, OutputKind, OutputSpec, Outputs};
pub use record::{HeightsRecording, MarkerLog, Recording, VideoClock, Written};
pub use sources::{SceneClock, SourceHandle, SourceKind, Sources};
pub use stroke::Stroke;
pub use volume::VolumeSession;

pub use phyxel::pipeline::BATCH;

/// Why a step did not happen as asked.
#[derive(Debug, thiserror::Error)]
pub enum StepError {
    /// A height became non-finite; the state is the last finite step's.
    #[error(transparent)]
    Diverged(#[from] SimulationError),
    /// A recording failed and was stopped; the simulation went on.
    #[error("{0}")]
    Recording(String),
}

/// One running model.
pub struct Session {
    model: Model,
    origin: Origin,
    coef: Coefficients,
    /// What of the stability margin one marker may take (the marker rule's bound, per model).
    marker_room: f64,
    placement: Placement,
    sim: Simulation,
    sources: Sources,
    tuning: Arc<Tuning>,
    pacer: Pacer,
    recording: Recording,
    outputs: Outputs,
    /// The front end asked for reactions itself (Python's `track_reactions`).
    reactions_asked: bool,
    look: Look,
    auto_range: AutoRange,
    stroke: Stroke,
    /// The markers of the steps of a batch, and of the last step taken.
    frames: Vec<Vec<Marker>>,
    markers: Vec<Marker>,
    field: Vec<f32>,
    /// Live parameters taken from sources, not yet handed to the front end.
    live_changes: Vec<(String, f64)>,
    /// Listening points, sampled after every step while set (of the
    /// sounding coat's steps, where the model has one).
    listening: Option<audio::Listening>,
    /// The coat that is heard, where the model couples one (`[audio.sounding]`).
    sounding: Option<sounding::Sounding>,
}

impl Session {
    /// A session of `model` (its coefficients already checked, see [`load`])
    /// on `placement`, at rest, paced in real time, with no source.
    pub fn new(model: Model, origin: Origin, coef: Coefficients, placement: Placement) -> anyhow::Result<Session> {
        if model.grid.is_volume() {
            anyhow::bail!(
                "{origin} is a volume (size = [W, H, D]): `phyxel run`, `phyxel listen`, `phyxel check`, \
                 `phyxel bench --3d` and Python take it; drawing it (the app, `phyxel render`) is not there yet"
            );
        }
        let placement = placement.resolve()?;
        let sim = placement.start(coef.clone())?;
        let sounding = Self::open_sounding(&model, &origin, &coef)?;
        let tuning = Arc::new(Tuning::new(model.clone(), origin.clone()));
        let look = Look::for_preview(&model.preview);
        Ok(Session {
            pacer: Pacer::new(Pacing::default(), coef.tech, 0),
            marker_room: coef.marker_room(),
            model,
            origin,
            coef,
            placement,
            sim,
            sources: Sources::default(),
            tuning,
            recording: Recording::default(),
            outputs: Outputs::default(),
            reactions_asked: false,
            look,
            auto_range: AutoRange::default(),
            stroke: Stroke::default(),
            frames: vec![Vec::new(); BATCH],
            markers: Vec::new(),
            field: Vec::new(),
            live_changes: Vec::new(),
            listening: None,
            sounding,
        })
    }

    fn open_sounding(
        model: &Model,
        origin: &Origin,
        coef: &Coefficients,
    ) -> anyhow::Result<Option<sounding::Sounding>> {
        let spec = model.audio.as_ref().and_then(|a| a.sounding.as_ref());
        spec.map(|s| sounding::Sounding::open(s, origin, coef)).transpose()
    }

    /// The sounding coat the model couples, if any.
    pub fn sounding(&self) -> Option<&sounding::Sounding> {
        self.sounding.as_ref()
    }

    /// A preset by name or TOML path, as the CLI takes it (see [`load`]).
    pub fn open(preset: &str, grid: Option<[usize; 2]>, force: bool, placement: Placement) -> anyhow::Result<Session> {
        let l = load(preset, grid, force)?;
        Session::new(l.model, l.origin, l.coef, placement)
    }

    // ── the model ─────────────────────────────────────────────────────

    pub fn model(&self) -> &Model {
        &self.model
    }

    pub fn origin(&self) -> &Origin {
        &self.origin
    }

    pub fn coefficients(&self) -> &Coefficients {
        &self.coef
    }

    /// Where sources send `/phyxel/param/<name> f`; accepted changes apply
    /// between two steps. The session keeps this one for its whole life, so
    /// every source it opened takes part in the model it runs now.
    pub fn tuning(&self) -> &Arc<Tuning> {
        &self.tuning
    }

    /// A model from the front end (an edit, another preset, a scene file)
    /// with its coefficients: live when the grid keeps its size (the state
    /// stays), else a new simulation at rest. Sources opened before take
    /// part in it: their `/phyxel/param` changes are made to this model.
    pub fn set_model(&mut self, model: Model, origin: Origin, coef: Coefficients) -> anyhow::Result<()> {
        let spec = |m: &Model| m.audio.as_ref().and_then(|a| a.sounding.clone());
        let new_sounding = spec(&model) != spec(&self.model);
        self.tuning.replace(model.clone(), origin.clone());
        self.model = model;
        self.origin = origin;
        self.apply_coefficients(coef)?;
        if new_sounding {
            // another coat is heard: listening starts again on it, at the model's points
            self.sounding = Self::open_sounding(&self.model, &self.origin, &self.coef)?;
            if self.listening.is_some() {
                self.listen(&[], 1)?;
                self.listen_as_the_model_says()?;
            }
        }
        Ok(())
    }

    /// Set a live parameter (`phyxel::model::params::LIVE_PARAMS`) as a
    /// source's `/phyxel/param` would: the same checks (range, stability),
    /// the same refusal, applied now.
    pub fn set_param(&mut self, name: &str, value: f64) -> anyhow::Result<()> {
        self.tuning.apply(name, value)?;
        self.take_tuning()?;
        // the front end's own change is not a source's to report back
        self.live_changes.retain(|(n, _)| *n != phyxel::model::params::canonical(name));
        Ok(())
    }

    /// A live parameter's value in the running model.
    pub fn param(&self, name: &str) -> Option<f64> {
        phyxel::model::params::get(&self.model, name).ok()
    }

    /// The changes taken from sources' `/phyxel/param` since the last call,
    /// oldest first: a front end that shows the model applies them to its own.
    pub fn take_live_changes(&mut self) -> Vec<(String, f64)> {
        std::mem::take(&mut self.live_changes)
    }

    /// Apply the newest change a source sent, if any (the model with it, its coefficients).
    fn take_tuning(&mut self) -> anyhow::Result<()> {
        if let Some(p) = self.tuning.take() {
            for (name, v) in phyxel::model::params::differences(&self.model, &p.model) {
                self.live_changes.push((name, v));
            }
            self.model = p.model;
            self.apply_coefficients(p.coefficients)?;
        }
        Ok(())
    }

    fn apply_coefficients(&mut self, coef: Coefficients) -> anyhow::Result<()> {
        let same = coef.width() == self.coef.width() && coef.height() == self.coef.height();
        if !(same && self.sim.set_coefficients(coef.clone()).is_ok()) {
            self.sim =
                self.placement.start(coef.clone()).map_err(|e| anyhow::anyhow!("cannot start the new model: {e}"))?;
            self.sync_reactions();
            self.outputs.restart(0, coef.tech);
            self.auto_range.reset();
            self.pacer.restart(0);
        }
        if self.coef.tech != coef.tech {
            self.pacer.set(self.pacer.pacing(), coef.tech, self.sim.steps_done());
        }
        self.marker_room = coef.marker_room();
        self.coef = coef;
        Ok(())
    }

    // ── the simulation ────────────────────────────────────────────────

    pub fn simulation(&self) -> &Simulation {
        &self.sim
    }

    pub fn simulation_mut(&mut self) -> &mut Simulation {
        &mut self.sim
    }

    pub fn steps_done(&self) -> u64 {
        self.sim.steps_done()
    }

    /// Model time of the next step (seconds).
    pub fn time(&self) -> f64 {
        self.sim.steps_done() as f64 * self.coef.tech
    }

    /// The markers of the last step taken.
    pub fn markers(&self) -> &[Marker] {
        &self.markers
    }

    /// Back to the rest state (paper §4.2.4), time 0: the sources' clocks
    /// restart, the automatic range is found again.
    pub fn reset(&mut self) {
        self.sim.reset();
        if let Some(s) = &mut self.sounding {
            s.reset();
        }
        self.sources.restart(&self.model);
        self.stroke = Stroke::default();
        self.markers.clear();
        self.auto_range.reset();
        self.pacer.restart(0);
        self.outputs.restart(0, self.coef.tech);
    }

    // ── the sources ───────────────────────────────────────────────────

    /// Start a source of `kind` under the lowest free key; its handle
    /// (key, counters, controls).
    pub fn add_source(&mut self, kind: &SourceKind) -> anyhow::Result<SourceHandle> {
        sources::check_marker_tables(kind, |m| self.coef.check_marker(m, self.marker_room))?;
        self.named_a_source();
        let opener = self.opener();
        let key = opener.reserve()?;
        match opener.open(kind, key) {
            Ok((src, h)) => self.adopt_source(src, h),
            Err(e) => {
                opener.release(key);
                Err(e)
            }
        }
    }

    /// The model's own source (its upstream scene, or its scripted paths),
    /// for a front end that starts with no source named and may name one
    /// later (Python): it runs unless another source is added before the
    /// first step, which then replaces it — the rule of every front end
    /// ([`SourceKind::at_start`], docs/session.md#a-presets-own-markers).
    pub fn start_own_source(&mut self) -> anyhow::Result<Option<SourceHandle>> {
        let Some(kind) = SourceKind::of_model(&self.model) else { return Ok(None) };
        let h = self.add_source(&kind)?;
        self.sources.mark_own(h.key);
        Ok(Some(h))
    }

    /// Another source named before the first step replaces the model's own one.
    fn named_a_source(&mut self) {
        self.sources.another_named(self.sim.steps_done());
    }

    /// What opens sources for this session on another thread, wired as
    /// [`Session::add_source`] wires them ([`sources::Opener`]).
    pub fn opener(&self) -> sources::Opener {
        sources::Opener { tuning: self.tuning.clone(), keys: self.sources.keys.clone() }
    }

    /// Add a source a program made (a threaded scene, a Python callback).
    pub fn add_marker_source(&mut self, source: Box<dyn MarkerSource + Send>) -> anyhow::Result<SourceHandle> {
        self.named_a_source();
        let h = self.sources.insert(source, SourceHandle::bare(0, None), self.time())?;
        self.sync_reactions();
        Ok(h)
    }

    /// Take a source an [`Session::opener`] opened (on another thread)
    /// under the key its handle names.
    pub fn adopt_source(
        &mut self,
        source: Box<dyn MarkerSource + Send>,
        handle: SourceHandle,
    ) -> anyhow::Result<SourceHandle> {
        self.named_a_source();
        let h = self.sources.insert_keyed(source, handle, self.time())?;
        self.sync_reactions();
        Ok(h)
    }

    pub fn remove_source(&mut self, key: u32) -> bool {
        let gone = self.sources.remove(key);
        self.sync_reactions();
        gone
    }

    pub fn sources(&self) -> &Sources {
        &self.sources
    }

    /// A pointer's or device's marker (`None`: lifted): it glides between
    /// the samples over the steps that separate them ([`Stroke`]).
    /// Its id is always [`sources::STROKE_ID`].
    pub fn set_stroke(&mut self, target: Option<Marker>) {
        let target = target.map(|m| Marker { id: sources::STROKE_ID, ..m });
        self.stroke.aim(target, self.sim.steps_done());
    }

    // ── pacing and stepping ───────────────────────────────────────────

    pub fn pacing(&self) -> Pacing {
        self.pacer.pacing()
    }

    pub fn set_pacing(&mut self, pacing: Pacing) {
        self.pacer.set(pacing, self.coef.tech, self.sim.steps_done());
    }

    /// Count the pace from now (after a pause).
    pub fn restart_clock(&mut self) {
        self.pacer.restart(self.sim.steps_done());
    }

    /// Steps the pacing owes now, at most a batch.
    pub fn steps_due(&mut self) -> u64 {
        self.pacer.due(self.sim.steps_done(), BATCH as u64)
    }

    /// How long until the next step is due.
    pub fn wait(&self) -> Duration {
        self.pacer.wait(self.sim.steps_done())
    }

    /// The pacer's counters: steps forgiven, the most a step was late (s).
    pub fn lateness(&self) -> (u64, f64) {
        (self.pacer.forgiven(), self.pacer.max_late())
    }

    /// Take the steps due now (see [`Session::steps_due`]); how many.
    pub fn tick(&mut self) -> Result<u64, StepError> {
        let n = self.steps_due();
        if n > 0 {
            self.step(n)?;
        }
        Ok(n)
    }

    /// One turn of a real-time loop, the same for every front end that
    /// drives a session live (`phyxel listen`, the app): take the steps due
    /// now; if none is, sleep until the next one is due — at least 200 µs,
    /// at most `longest`, so that the caller reads its commands and its stop
    /// flag that often. How many steps were taken.
    pub fn tick_or_wait(&mut self, longest: Duration) -> Result<u64, StepError> {
        let n = self.tick()?;
        if n == 0 {
            std::thread::sleep(self.pacer.pause(self.sim.steps_done(), longest));
        }
        Ok(n)
    }

    /// Take `n` steps: live parameter changes first, then batches of markers
    /// read and simulated together; a batch ends at each heights frame.
    pub fn step(&mut self, n: u64) -> Result<(), StepError> {
        if n > 0 {
            // the first step: the model's own source, if it still runs, stays
            self.sources.own_stays();
        }
        self.take_tuning().map_err(|e| StepError::Recording(e.to_string()))?;
        let mut left = n;
        let mut recording_error = None;
        while left > 0 {
            let t0 = self.sim.steps_done();
            let mut k = left.min(BATCH as u64);
            if let Some(to_frame) = self.recording.steps_to_frame(t0) {
                k = k.min(to_frame);
            }
            if let Some(to_tick) = self.outputs.steps_to_tick(t0) {
                k = k.min(to_tick);
            }
            // the automatic range looks at the field at multiples of its interval
            let every = AutoRange::every(self.coef.tech);
            k = k.min(every - t0 % every);
            let coupled = self.sources.feel_the_coat();
            if coupled || self.listening.is_some() || self.sounding.is_some() {
                // what the markers feel goes back before the next step; every step is heard
                k = 1;
            }
            let k = k as usize;
            let dt = self.coef.tech;
            for (s, f) in self.frames[..k].iter_mut().enumerate() {
                let step = t0 + s as u64;
                self.sources.markers_at(step as f64 * dt, f);
                let (coef, room) = (&self.coef, self.marker_room);
                self.sources.leave_out_unstable(f, |m| coef.check_marker(m, room));
                f.extend(self.stroke.at(step));
            }
            let refs: Vec<&[Marker]> = self.frames[..k].iter().map(Vec::as_slice).collect();
            self.sim.step_many(&refs)?;
            self.markers.clone_from(&self.frames[k - 1]);
            if coupled {
                self.sources.feel(self.sim.reactions());
            }
            match (&mut self.sounding, &mut self.listening) {
                (Some(sd), mut heard) => match sd.follow(&self.markers, |sim, coef| match &mut heard {
                    Some(l) => l.after_step(sim, coef),
                    None => Ok(()),
                }) {
                    Err(sounding::SoundingError::Diverged(e)) => {
                        recording_error = Some(format!("the sounding coat {}: {e}", sd.origin()))
                    }
                    Err(sounding::SoundingError::Heard(e)) => recording_error = Some(e),
                    Ok(()) => {}
                },
                (None, Some(l)) => {
                    if let Err(e) = l.after_step(&self.sim, &self.coef) {
                        recording_error = Some(e);
                    }
                }
                (None, None) => {}
            }
            if let Err(e) = self.recording.markers(&self.frames[..k], t0, dt) {
                recording_error = Some(e);
            }
            let done = self.sim.steps_done();
            let frame_due = self.recording.frame_due(done);
            let field_due = self.outputs.field_due(done);
            let range_due = done % every == 0;
            if frame_due || range_due {
                self.sim.read_deformation(&mut self.field);
            }
            if range_due {
                self.auto_range.look(&self.field);
            }
            if frame_due {
                if let Err(e) = self.recording.write_heights(&self.field, done, done as f64 * dt) {
                    recording_error = Some(e);
                }
            }
            if !self.outputs.is_empty() {
                // the field as it is: the recording's frame, else the CPU's heights in place
                let l0 = self.coef.ground.rest_length;
                let field = match (field_due, frame_due, &self.sim) {
                    (false, _, _) => None,
                    (true, true, _) => Some((self.field.as_slice(), 0.0)),
                    (true, false, Simulation::Cpu(c)) => Some((c.heights(), l0)),
                    (true, false, sim) => {
                        sim.read_heights(&mut self.field);
                        Some((self.field.as_slice(), l0))
                    }
                };
                self.outputs.tick(done, &self.coef, self.sim.reactions(), field);
            }
            left -= k as u64;
        }
        recording_error.map_or(Ok(()), |e| Err(StepError::Recording(e)))
    }

    /// Step until model time `t` (the step nearest it): what a video frame at `t` shows.
    pub fn advance_to(&mut self, t: f64) -> Result<(), StepError> {
        let target = (t / self.coef.tech).round() as u64;
        let done = self.sim.steps_done();
        if target > done {
            self.step(target - done)?;
        }
        Ok(())
    }

    /// The deformation `u = z − L0` now.
    pub fn deformation(&self, out: &mut Vec<f32>) {
        self.sim.read_deformation(out)
    }

    // ── recording ─────────────────────────────────────────────────────

    /// A heights recording of this session's grid and model into `dir`,
    /// every `every` steps, at the preset's range (change it with
    /// [`HeightsRecording::writer`]); start it with [`Session::record_heights`].
    pub fn open_heights_recording(
        &self,
        dir: &std::path::Path,
        format: phyxel::output::FrameFormat,
        every: u64,
    ) -> anyhow::Result<HeightsRecording> {
        let grid = [self.coef.width(), self.coef.height()];
        let range = self.model.preview.range;
        Ok(HeightsRecording::open(dir, format, grid, &self.model.name, every)?.writer(|w| w.with_range(range)))
    }

    /// Write deformation frames every `every` steps (exactly: a batch ends
    /// at each), the present state first; `None` stops.
    pub fn record_heights(&mut self, rec: Option<HeightsRecording>) -> anyhow::Result<()> {
        self.recording.heights = rec;
        let done = self.sim.steps_done();
        if self.recording.heights.is_some() {
            self.sim.read_deformation(&mut self.field);
            self.recording
                .write_heights(&self.field, done, done as f64 * self.coef.tech)
                .map_err(anyhow::Error::msg)?;
        }
        Ok(())
    }

    /// Write a heights frame of the present state now (the end of a run
    /// that is not a multiple of the frame interval, the last finite state).
    pub fn write_frame_now(&mut self) -> anyhow::Result<()> {
        let done = self.sim.steps_done();
        self.sim.read_deformation(&mut self.field);
        self.recording.write_heights(&self.field, done, done as f64 * self.coef.tech).map_err(anyhow::Error::msg)
    }

    /// The heights recording in progress.
    pub fn heights_recording(&self) -> Option<&HeightsRecording> {
        self.recording.heights.as_ref()
    }

    /// Write the markers of every step into a GMS take at the model's step rate; `None` closes it.
    pub fn record_markers(&mut self, path: Option<&std::path::Path>) -> anyhow::Result<()> {
        if let Some(r) = self.recording.markers.take() {
            r.finish().map_err(|e| anyhow::anyhow!("the marker recording did not close: {e}"))?;
        }
        if let Some(p) = path {
            let r = phyxel_io::record::Recorder::new(p, 64, Some(1.0 / self.coef.tech))
                .map_err(|e| anyhow::anyhow!("cannot record the markers into {}: {e}", p.display()))?;
            self.recording.markers = Some(r);
        }
        Ok(())
    }

    /// Log the markers each step took as CSV rows; `None` stops.
    pub fn log_markers(&mut self, log: Option<MarkerLog>) {
        self.recording.log = log;
    }

    pub fn written(&self) -> Written {
        self.recording.written()
    }

    /// Close every recording (headers completed, buffers flushed).
    pub fn finish_recording(&mut self) -> anyhow::Result<()> {
        self.recording.finish().map_err(anyhow::Error::msg)
    }

    // ── live output ───────────────────────────────────────────────────

    /// Start an output (it ticks from the next step on).
    pub fn add_output(&mut self, spec: OutputSpec) -> anyhow::Result<()> {
        let o = Output::open(spec, &self.coef, self.sim.steps_done())?;
        self.outputs.push(o);
        self.sync_reactions();
        Ok(())
    }

    pub fn remove_output(&mut self, i: usize) -> bool {
        let gone = self.outputs.remove(i).is_some();
        self.sync_reactions();
        gone
    }

    pub fn outputs(&self) -> &[Output] {
        self.outputs.list()
    }

    /// What each marker felt in the last step, when an output or a coupling asks for it.
    pub fn reactions(&self) -> &[phyxel::simulation::Reaction] {
        self.sim.reactions()
    }

    /// Whether the backend computes reactions: an output, a coupled source
    /// or a listening point on a marker needs them.
    fn wants_reactions(&self) -> bool {
        self.reactions_asked
            || !self.outputs.is_empty()
            || self.sources.feel_the_coat()
            || (self.sounding.is_none() && self.listens_to_forces())
    }

    fn listens_to_forces(&self) -> bool {
        self.listening.as_ref().is_some_and(|l| l.listener().needs_reactions())
    }

    // ── the look ──────────────────────────────────────────────────────

    pub fn look(&self) -> &Look {
        &self.look
    }

    pub fn set_look(&mut self, look: Look) {
        self.look = look;
    }

    pub fn auto_range(&self) -> AutoRange {
        self.auto_range
    }

    /// The look to draw now, the automatic range filled in
    /// ([`Session::auto_range_now`]).
    pub fn look_now(&mut self) -> Look {
        let mut look = self.look.clone();
        if AutoRange::is_asked_by(&look) {
            look.range = self.auto_range_now(None).unwrap_or(1.0);
        }
        look
    }

    /// Find the automatic range again (the user asked for it).
    pub fn reset_auto_range(&mut self) {
        self.auto_range.reset();
    }

    /// The automatic range to draw with now: the session's ([`AutoRange`],
    /// kept as it steps), or — before its first look found one — the range
    /// of the present field on its own, for this picture only (`field`: the
    /// deformation the caller already read, else read back from the backend).
    pub fn auto_range_now(&mut self, field: Option<&[f32]>) -> Option<f32> {
        if let Some(r) = self.auto_range.range() {
            return Some(r);
        }
        match field {
            Some(u) => AutoRange::of_field(u),
            None => {
                self.sim.read_deformation(&mut self.field);
                AutoRange::of_field(&self.field)
            }
        }
    }
}

impl Drop for Session {
    fn drop(&mut self) {
        if let Err(e) = self.recording.finish() {
            tracing::warn!("{e}");
        }
    }
}
