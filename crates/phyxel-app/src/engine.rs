//! The simulation on its own thread, at its own rate, decoupled from the
//! display: a [`Session`] (the model, backend, sources, pacing, batching
//! and recording every front end shares) driven by commands on a channel,
//! publishing its newest frame through an `ArcSwap`, so the UI never waits
//! on it. With the GPU backend the frame is the simulation's own heights
//! buffer, which the view draws as it is.

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError, Sender};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use arc_swap::ArcSwapOption;
use phyxel::audio::{ListenSpec, Quantity};
use phyxel::markers::MarkerSource;
use phyxel::model::{Model, Origin};
use phyxel::output::FrameFormat;
use phyxel::pacing::Pacing;
use phyxel::{Backend, Coefficients, Marker};
use phyxel_session::outputs::OutputCounters;
use phyxel_session::sources::Opener;
use phyxel_session::{OutputSpec, Placement, Session, SourceHandle, StepError, BATCH};

/// The newest state of the simulation, as published after a batch of steps.
pub struct Snapshot {
    pub steps: u64,
    /// Model time, seconds.
    pub time: f64,
    /// CPU backend: the deformation `u = z − L0`.
    pub deformation: Option<Arc<Vec<f32>>>,
    /// GPU backend: the heights buffer and the offset of this step's heights.
    pub heights: Option<(wgpu::Buffer, u32)>,
    /// The rest length L0 (to draw u from heights).
    pub rest_length: f32,
    /// The markers of the last step.
    pub markers: Vec<Marker>,
    /// The automatic range, once a field moved (the session's, both backends).
    pub auto_range: Option<f32>,
    /// Simulation steps per wall-clock second, lately.
    pub steps_per_s: f64,
    /// Wall time of one step in the last batch, milliseconds.
    pub step_ms: f32,
    /// The backend's own description.
    pub backend: String,
    /// Why the simulation stopped, if it did (a non-finite height).
    pub failure: Option<String>,
    /// The newest thing the simulation thread has to say: a recording that
    /// failed and was stopped (the simulation goes on), a refusal, a file written.
    pub notice: Option<Notice>,
    /// Recording in progress: heights frames and marker frames written.
    pub heights_written: u64,
    pub markers_written: u32,
    /// Each live output: what it is and what it did.
    pub outputs: Vec<(OutputSpec, OutputCounters)>,
    /// The phyxel under the pointer, when one is asked for.
    pub probe: Option<Probe>,
    /// What the listening points hear, while they listen.
    pub heard: Option<Heard>,
}

/// Something the simulation thread says, numbered so that the window shows
/// each one once (as a toast), even when the same words come again.
#[derive(Debug, Clone, PartialEq)]
pub struct Notice {
    pub seq: u64,
    pub text: String,
    /// A refusal or a failure, not a note.
    pub error: bool,
}

/// The listening points at work, for the sound panel and the view.
#[derive(Clone)]
pub struct Heard {
    pub points: Vec<ListenSpec>,
    /// Where each phyxel point lies in the seen coat's world (`None`: a marker's force).
    pub at: Vec<Option<[f32; 2]>>,
    pub channels: usize,
    pub rate: f64,
    /// The newest frames, interleaved: the scope's last [`SCOPE`] frames.
    pub scope: Arc<Vec<f32>>,
    pub gain: f32,
    pub muted: bool,
    /// The WAV file being written and its frames so far.
    pub recording: Option<(PathBuf, u64)>,
    /// The live sound: the device and what it did.
    pub playing: Option<String>,
    /// The coat heard, when it is a sounding coat beside the seen one.
    pub sounding: Option<String>,
}

/// Frames the scope keeps: 50 ms at 48 kHz.
pub const SCOPE: usize = 2400;

/// What the UI asks of the simulation.
pub enum Command {
    /// A model (an edit, a preset, a scene file), where it came from and its
    /// coefficients: live when the grid keeps its size, else a new run
    /// ([`Session::set_model`]).
    Model(Box<Model>, Origin, Box<Coefficients>),
    /// Back to the rest state (paper §4.2.4), time 0; the sources start over.
    Reset,
    /// Find the automatic range again.
    ResetRange,
    Pause(bool),
    /// One step while paused.
    Step,
    /// Pause, then run exactly this many steps as fast as possible.
    RunFor(u64),
    /// How fast the simulation runs against the wall clock.
    Pacing(Pacing),
    /// A source the UI opened with [`Simulator::opener`], under the key it reserved.
    AddSource(Box<dyn MarkerSource + Send>, Box<SourceHandle>),
    RemoveSource(u32),
    /// Write the deformation every `every` steps into a folder, or stop.
    RecordHeights(Option<(PathBuf, FrameFormat, u64)>),
    /// Write the markers of every step into a GMS file, or stop.
    RecordMarkers(Option<PathBuf>),
    /// Start a live output (docs/output.md#live-output); a failure is the notice.
    AddOutput(Box<OutputSpec>),
    RemoveOutput(usize),
    /// Listen at these points, mixed to this many channels (none: stop;
    /// the model's own points: [`Command::ListenAsTheModelSays`]).
    Listen(Vec<ListenSpec>, usize),
    ListenAsTheModelSays,
    /// Add a listening point at the heard coat's phyxel under this world point of the seen coat.
    ListenAt([f32; 2], Quantity, f64),
    /// The master gain and the mute of the live sound.
    SoundGain(f32),
    Mute(bool),
    /// Write what is heard into a WAV file, or stop (the file is closed).
    RecordSound(Option<PathBuf>),
    /// Play what is heard on a sound device (`default`, a name, `null`), or stop.
    PlaySound(Option<String>),
}

struct Mailbox {
    frame: ArcSwapOption<Snapshot>,
    /// The UI wants a fresh CPU frame (it sets this every repaint).
    wanted: AtomicBool,
    /// The stroke's marker (engraving by hand), while the pointer presses.
    stroke: Mutex<Option<Marker>>,
    /// The phyxel under the pointer, whose height and rest length the view reads out.
    probe: Mutex<Option<[usize; 2]>>,
    /// Live parameters a source changed, for the UI's model ([`Session::take_live_changes`]).
    live_changes: Mutex<Vec<(String, f64)>>,
    stop: AtomicBool,
}

/// One phyxel's state, for the view's readout under the pointer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Probe {
    pub at: [usize; 2],
    /// Its height z and rest length L (world units; L moves under the plastic law).
    pub height: f32,
    pub rest_length: f32,
}

/// The running simulation thread.
pub struct Simulator {
    tx: Sender<Command>,
    shared: Arc<Mailbox>,
    opener: Opener,
    thread: Option<JoinHandle<()>>,
}

impl Simulator {
    pub fn start(model: Model, origin: Origin, coef: Coefficients, placement: Placement) -> anyhow::Result<Simulator> {
        let session = Session::new(model, origin, coef, placement)?;
        let opener = session.opener();
        let (tx, rx) = mpsc::channel();
        let shared = Arc::new(Mailbox {
            frame: ArcSwapOption::empty(),
            wanted: AtomicBool::new(true),
            stroke: Mutex::new(None),
            probe: Mutex::new(None),
            live_changes: Mutex::new(Vec::new()),
            stop: AtomicBool::new(false),
        });
        let sh = shared.clone();
        let thread = std::thread::Builder::new().name("phyxel-sim".into()).spawn(move || {
            Worker::new(session, rx, sh).run();
        })?;
        Ok(Simulator { tx, shared, opener, thread: Some(thread) })
    }

    /// Opens sources for the session off its thread, with its live-parameter
    /// wiring and keys ([`phyxel_session::sources::Opener`]).
    pub fn opener(&self) -> &Opener {
        &self.opener
    }

    /// The live parameters sources changed since the last call, oldest first.
    pub fn take_live_changes(&self) -> Vec<(String, f64)> {
        std::mem::take(&mut *self.shared.live_changes.lock().unwrap_or_else(|e| e.into_inner()))
    }

    pub fn send(&self, c: Command) {
        // a stopped thread has published its failure; nothing more to do
        let _ = self.tx.send(c);
    }

    /// The newest frame, and a request for the next one.
    pub fn frame(&self) -> Option<Arc<Snapshot>> {
        self.shared.wanted.store(true, Ordering::Relaxed);
        self.shared.frame.load_full()
    }

    /// The phyxel to read out (None when the pointer is off the grid).
    pub fn set_probe(&self, at: Option<[usize; 2]>) {
        *self.shared.probe.lock().unwrap_or_else(|e| e.into_inner()) = at;
    }

    /// The stroke's marker (None when the pointer is up).
    pub fn set_stroke(&self, m: Option<Marker>) {
        *self.shared.stroke.lock().unwrap_or_else(|e| e.into_inner()) = m;
    }
}

impl Drop for Simulator {
    fn drop(&mut self) {
        self.shared.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

fn listening(s: &mut Session) -> anyhow::Result<&mut phyxel_session::audio::Listening> {
    s.listening_mut().ok_or_else(|| anyhow::anyhow!("nothing is listened to"))
}

/// The longest the thread sleeps between two looks at its commands.
const WAKE: Duration = Duration::from_millis(2);

struct Worker {
    session: Session,
    rx: Receiver<Command>,
    shared: Arc<Mailbox>,
    paused: bool,
    single: u64,
    failure: Option<String>,
    notice: Option<Notice>,
    rate: (Instant, u64, f64),
    step_ms: f32,
    /// The last readout under the pointer, and a field's worth of scratch for it.
    last_probe: Option<(Instant, Probe)>,
    scratch: Vec<f32>,
    /// The newest frames heard, for the scope.
    scope: std::collections::VecDeque<f32>,
    taken: Vec<f32>,
}

impl Worker {
    fn new(session: Session, rx: Receiver<Command>, shared: Arc<Mailbox>) -> Worker {
        Worker {
            session,
            rx,
            shared,
            paused: false,
            single: 0,
            failure: None,
            notice: None,
            rate: (Instant::now(), 0, 0.0),
            step_ms: 0.0,
            last_probe: None,
            scratch: Vec::new(),
            scope: std::collections::VecDeque::new(),
            taken: Vec::new(),
        }
    }

    fn run(mut self) {
        self.publish();
        while !self.shared.stop.load(Ordering::Relaxed) {
            // commands first; wait on them while there is nothing to step
            let idle = (self.paused && self.single == 0) || self.failure.is_some();
            let first = if idle {
                match self.rx.recv_timeout(Duration::from_millis(20)) {
                    Ok(c) => Some(c),
                    Err(RecvTimeoutError::Timeout) => {
                        self.publish_if_wanted();
                        continue;
                    }
                    Err(RecvTimeoutError::Disconnected) => return,
                }
            } else {
                None
            };
            let mut next = first;
            while let Some(c) = next.take().or_else(|| self.rx.try_recv().ok()) {
                self.command(c);
            }
            if self.failure.is_some() {
                continue;
            }
            let target = *self.shared.stroke.lock().unwrap_or_else(|e| e.into_inner());
            self.session.set_stroke(target);
            let started = Instant::now();
            let taken = if self.paused {
                // single steps while paused: exactly as many as asked, as fast as possible
                let n = self.single.min(BATCH as u64);
                self.session.step(n).map(|()| n)
            } else {
                // the session's paced loop (the same turn as `phyxel listen`'s)
                self.session.tick_or_wait(WAKE)
            };
            let n = match taken {
                Ok(n) => n,
                Err(StepError::Diverged(e)) => {
                    self.failure = Some(e.to_string());
                    0
                }
                Err(e @ StepError::Recording(_)) => {
                    self.tell(e.to_string(), true);
                    0
                }
            };
            let changed = self.session.take_live_changes();
            if !changed.is_empty() {
                self.shared.live_changes.lock().unwrap_or_else(|e| e.into_inner()).extend(changed);
            }
            if n == 0 {
                self.publish_if_wanted();
                continue;
            }
            self.hear();
            self.step_ms = (started.elapsed().as_secs_f64() * 1e3 / n as f64) as f32;
            self.single = self.single.saturating_sub(n);
            self.publish_if_wanted();
        }
    }

    fn command(&mut self, c: Command) {
        let s = &mut self.session;
        match c {
            Command::Model(m, origin, c) => {
                if let Err(e) = s.set_model(*m, origin, *c) {
                    self.failure = Some(format!("{e:#}"));
                }
            }
            Command::Reset => {
                s.reset();
                self.failure = None;
                self.publish();
            }
            Command::ResetRange => {
                s.reset_auto_range();
            }
            Command::Pause(p) => {
                self.paused = p;
                s.restart_clock();
            }
            Command::Step => self.single += 1,
            Command::RunFor(n) => {
                self.paused = true;
                self.single = n;
            }
            Command::Pacing(p) => s.set_pacing(p),
            Command::AddSource(src, h) => {
                if let Err(e) = s.adopt_source(src, *h) {
                    self.tell(format!("{e:#}"), true);
                }
            }
            Command::RemoveSource(k) => {
                s.remove_source(k);
            }
            Command::RecordHeights(None) => {
                let _ = s.record_heights(None);
            }
            Command::RecordHeights(Some((dir, format, every))) => {
                let r = s.open_heights_recording(&dir, format, every).and_then(|h| s.record_heights(Some(h)));
                if let Err(e) = r {
                    self.tell(format!("{e:#}"), true);
                }
            }
            Command::RecordMarkers(path) => {
                if let Err(e) = s.record_markers(path.as_deref()) {
                    self.tell(format!("{e:#}"), true);
                }
            }
            Command::AddOutput(spec) => {
                let what = spec.describe();
                if let Err(e) = s.add_output(*spec) {
                    self.tell(format!("output {what}: {e:#}"), true);
                }
                self.publish();
            }
            Command::RemoveOutput(i) => {
                s.remove_output(i);
                self.publish();
            }
            c @ (Command::Listen(..)
            | Command::ListenAsTheModelSays
            | Command::ListenAt(..)
            | Command::SoundGain(_)
            | Command::Mute(_)
            | Command::RecordSound(_)
            | Command::PlaySound(_)) => {
                if let Err(e) = self.sound(c) {
                    self.tell(format!("sound: {e:#}"), true);
                }
                self.publish();
            }
        }
    }

    /// The sound panel's commands, through the session (docs/audio.md).
    fn sound(&mut self, c: Command) -> anyhow::Result<()> {
        let s = &mut self.session;
        match c {
            Command::Listen(points, channels) => {
                let closed = s.listen(&points, channels)?;
                self.said_closed(closed);
            }
            Command::ListenAsTheModelSays => s.listen_as_the_model_says()?,
            Command::ListenAt(p, quantity, gain) => {
                let at = s
                    .heard_phyxel_at(p[0], p[1])
                    .ok_or_else(|| anyhow::anyhow!("no phyxel of the heard coat there"))?;
                let new = ListenSpec { gain, ..ListenSpec::phyxel(at[0], at[1], quantity) };
                match s.listening() {
                    // the points so far and the new one: the recording and the device go on
                    Some(l) => {
                        let points: Vec<ListenSpec> = l.listener().specs().cloned().chain([new]).collect();
                        s.change_listening_points(&points)?;
                    }
                    None => {
                        s.listen(&[new], 1)?;
                    }
                }
            }
            Command::SoundGain(g) => listening(s)?.set_gain(g),
            Command::Mute(m) => listening(s)?.set_muted(m),
            Command::RecordSound(Some(path)) => s.record_audio(&path, phyxel::audio::SampleFormat::Pcm16)?,
            Command::RecordSound(None) => {
                let closed = s.finish_audio()?;
                self.said_closed(closed);
            }
            Command::PlaySound(Some(name)) => {
                let device = phyxel_io::sound::open(&name).map_err(anyhow::Error::msg)?;
                s.play_audio(device, 256)?;
            }
            Command::PlaySound(None) => listening(s)?.stop_playing(),
            _ => unreachable!("not a sound command"),
        }
        if let Some(l) = self.session.listening_mut() {
            l.keep(true);
        } else {
            self.scope.clear();
        }
        Ok(())
    }

    fn tell(&mut self, text: String, error: bool) {
        let seq = self.notice.as_ref().map_or(1, |n| n.seq + 1);
        self.notice = Some(Notice { seq, text, error });
    }

    fn said_closed(&mut self, closed: Option<phyxel::audio::wav::WavSummary>) {
        if let Some(w) = closed {
            let text = format!(
                "wrote {}: {} frames ({:.2} s), peak {:.3}{}",
                w.path.display(),
                w.frames,
                w.frames as f64 / w.rate as f64,
                w.peak,
                if w.clipped > 0 { format!(", {} samples clipped", w.clipped) } else { String::new() }
            );
            self.tell(text, false);
        }
    }

    /// Keep the newest frames heard for the scope.
    fn hear(&mut self) {
        let Some(l) = self.session.listening_mut() else { return };
        l.take(&mut self.taken);
        let channels = l.listener().channels();
        self.scope.extend(self.taken.iter().copied());
        let keep = SCOPE * channels;
        if self.scope.len() > keep {
            self.scope.drain(..self.scope.len() - keep);
        }
    }

    fn heard(&self) -> Option<Heard> {
        let s = &self.session;
        let l = s.listening()?;
        let points: Vec<ListenSpec> = l.listener().specs().cloned().collect();
        Some(Heard {
            at: points.iter().map(|p| p.phyxel.map(|[i, j]| s.heard_world(i, j))).collect(),
            points,
            channels: l.listener().channels(),
            rate: l.listener().rate(),
            scope: Arc::new(self.scope.iter().copied().collect()),
            gain: l.gain(),
            muted: l.muted(),
            recording: l.recording().map(|(p, n)| (p.to_path_buf(), n)),
            playing: l.playback().map(|p| p.summary()),
            sounding: s.sounding().map(|sd| sd.model().name.clone()),
        })
    }

    fn publish_if_wanted(&mut self) {
        if self.shared.wanted.swap(false, Ordering::Relaxed) {
            self.publish();
        }
    }

    fn publish(&mut self) {
        let s = &mut self.session;
        let steps = s.steps_done();
        let (t, s0, r) = self.rate;
        let dt = t.elapsed().as_secs_f64();
        if dt > 0.25 {
            let now = (steps.saturating_sub(s0)) as f64 / dt;
            self.rate = (Instant::now(), steps, if r == 0.0 { now } else { 0.5 * (r + now) });
        }
        let (deformation, heights) = match s.simulation().heights_buffer().map(|(b, o)| (b.clone(), o)) {
            Some(h) => (None, Some(h)),
            None => {
                let mut u = Vec::new();
                s.deformation(&mut u);
                (Some(Arc::new(u)), None)
            }
        };
        // the session's range, or the present field's before the session found one
        let auto_range = s.auto_range_now(deformation.as_ref().map(|u| u.as_slice()));
        let written = s.written();
        let probe = self.probe();
        let heard = self.heard();
        let s = &mut self.session;
        self.shared.frame.store(Some(Arc::new(Snapshot {
            steps,
            time: s.time(),
            deformation,
            heights,
            rest_length: s.coefficients().ground.rest_length,
            markers: s.markers().to_vec(),
            auto_range,
            steps_per_s: self.rate.2,
            step_ms: self.step_ms,
            backend: s.simulation().describe(),
            failure: self.failure.clone(),
            notice: self.notice.clone(),
            heights_written: written.height_frames,
            markers_written: written.marker_frames,
            outputs: s.outputs().iter().map(|o| (o.spec().clone(), o.counters())).collect(),
            probe,
            heard,
        })));
    }

    /// The phyxel under the pointer, read from the backend (whole fields are
    /// read, so at most ten times a second).
    fn probe(&mut self) -> Option<Probe> {
        let at = (*self.shared.probe.lock().unwrap_or_else(|e| e.into_inner()))?;
        if let Some((_, p)) = self.last_probe.filter(|(t, p)| p.at == at && t.elapsed().as_secs_f32() < 0.1) {
            return Some(p);
        }
        let sim = self.session.simulation();
        let (w, h) = (self.session.coefficients().width(), self.session.coefficients().height());
        if at[0] >= w || at[1] >= h {
            return None;
        }
        let k = at[1] * w + at[0];
        sim.read_heights(&mut self.scratch);
        let height = *self.scratch.get(k)?;
        sim.read_rest_lengths(&mut self.scratch);
        let rest_length = *self.scratch.get(k)?;
        let p = Probe { at, height, rest_length };
        self.last_probe = Some((Instant::now(), p));
        Some(p)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use phyxel::model::presets;

    fn start(name: &str) -> (Simulator, Coefficients) {
        let m = presets::built_in(name).unwrap().resized(48, 48);
        let o = Origin::BuiltIn(name.into());
        let c = Coefficients::new(&m, &o).unwrap();
        (Simulator::start(m, o, c.clone(), Placement::new(phyxel_session::BackendChoice::Cpu)).unwrap(), c)
    }

    fn wait_for(sim: &Simulator, ok: impl Fn(&Snapshot) -> bool) -> Arc<Snapshot> {
        let t = Instant::now();
        loop {
            if let Some(f) = sim.frame() {
                if ok(&f) {
                    return f;
                }
            }
            assert!(t.elapsed() < Duration::from_secs(60), "the simulation did not get there");
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    #[test]
    fn runs_exactly_the_steps_asked_then_waits() {
        let (sim, _) = start("ripples");
        // as fast as possible: a thread that did not stop would be thousands
        // of steps on by the time the next command is read
        sim.send(Command::Pacing(Pacing::AsFastAsPossible));
        sim.send(Command::RunFor(300));
        let f = wait_for(&sim, |f| f.steps >= 300);
        assert_eq!(f.steps, 300, "exactly the steps asked");
        // commands are taken in order: this step comes after the 300, so 301 shows it waited for it
        sim.send(Command::Step);
        assert_eq!(wait_for(&sim, |f| f.steps > 300).steps, 301, "paused after the steps, then one more");
        sim.send(Command::Reset);
        assert_eq!(wait_for(&sim, |f| f.steps == 0).time, 0.0);
    }

    /// The automatic range is found again when another preset or scene
    /// opens (the app sends its model, then a reset): a shallow dent after
    /// a deep one is drawn in its own range, not the deep one's.
    #[test]
    fn a_new_model_finds_the_automatic_range_again() {
        let (sim, c) = start("loose-soil-tracks");
        sim.send(Command::Pause(true));
        let e = c.calibration.pitch[0] * 48.0;
        let range_of = |z: f32, until: u64| {
            sim.set_stroke(Some(Marker::new_3d(crate::state::STROKE_ID, 0.5 * e, 0.5 * e, z).with_radius(0.15)));
            sim.send(Command::RunFor(until));
            let f = wait_for(&sim, |f| f.steps >= until && f.auto_range.is_some());
            let deepest = f.deformation.as_ref().unwrap().iter().fold(0.0f32, |a, &x| a.min(x));
            (f.auto_range.unwrap(), deepest)
        };
        let (deep, depth) = range_of(0.1, 1000);
        assert!(depth < -0.01, "the stroke pressed the soil: {depth}");
        sim.set_stroke(None);
        // another preset opened: its model, then the reset the app sends with it
        let (m, o) =
            (presets::built_in("sandy-terrain").unwrap().resized(48, 48), Origin::BuiltIn("sandy-terrain".into()));
        let c2 = Coefficients::new(&m, &o).unwrap();
        sim.send(Command::Model(Box::new(m), o, Box::new(c2)));
        sim.send(Command::Reset);
        wait_for(&sim, |f| f.steps == 0);
        let (shallow, d2) = range_of(0.1 - 0.6 * depth, 1000);
        assert!(d2 > 0.6 * depth, "a shallower dent: {d2} against {depth}");
        assert!(shallow < 0.75 * deep, "the range {shallow} kept the former field's {deep}");
    }

    #[test]
    fn the_stroke_engraves_and_sources_come_and_go() {
        let (sim, c) = start("loose-soil-tracks");
        sim.send(Command::Pause(true));
        let e = c.calibration.pitch[0] * 48.0;
        sim.set_stroke(Some(Marker::new_3d(crate::state::STROKE_ID, 0.5 * e, 0.5 * e, 0.1).with_radius(0.15)));
        sim.send(Command::RunFor(200));
        let f = wait_for(&sim, |f| f.steps >= 200);
        assert_eq!(f.markers.len(), 1);
        let u = f.deformation.as_ref().unwrap();
        assert!(u.iter().fold(0.0f32, |a, &x| a.min(x)) < -0.01, "the stroke pressed the soil");
        // a scene's markers join, in their own id range; removed, they go
        let kind = phyxel_session::SourceKind::upstream("vehicles");
        let m = presets::built_in("loose-soil-tracks").unwrap();
        let (src, mut h) = phyxel_session::sources::open(&kind, &m, &Default::default()).unwrap();
        h.key = 7;
        sim.send(Command::AddSource(src, Box::new(h)));
        sim.send(Command::RunFor(10));
        let f = wait_for(&sim, |f| f.steps >= 210);
        assert!(f.markers.len() > 1);
        sim.send(Command::RemoveSource(7));
        sim.send(Command::RunFor(10));
        assert_eq!(wait_for(&sim, |f| f.steps >= 220).markers.len(), 1);
    }

    /// The app's sources are opened the app's way — off the window's thread,
    /// by the simulator's opener — and take `/phyxel/param` as `phyxel
    /// listen` does; the change comes back for the panels. (They were once
    /// opened without the session's tuning: every parameter was refused.)
    #[test]
    fn a_source_the_app_opens_takes_live_parameters() {
        let (sim, _) = start("ripples");
        sim.send(Command::Pause(true));
        let mut spec = phyxel_io::source::SourceSpec::new(phyxel_io::source::Transport::Osc, "127.0.0.1:0");
        spec.params = true;
        let key = sim.opener().reserve().unwrap();
        let (src, h) = sim.opener().open(&phyxel_session::SourceKind::Network { spec }, key).unwrap();
        let to = h.local.clone().unwrap();
        sim.send(Command::AddSource(src, Box::new(h.clone())));
        let b = rosc::encoder::encode(&rosc::OscPacket::Message(rosc::OscMessage {
            addr: "/phyxel/param/ground/viscosity".into(),
            args: vec![rosc::OscType::Float(0.5)],
        }))
        .unwrap();
        std::net::UdpSocket::bind("127.0.0.1:0").unwrap().send_to(&b, &to).unwrap();
        let t = Instant::now();
        let mut heard = Vec::new();
        while heard.is_empty() && t.elapsed() < Duration::from_secs(20) {
            sim.send(Command::Step);
            std::thread::sleep(Duration::from_millis(5));
            heard = sim.take_live_changes();
        }
        assert_eq!(heard, vec![("ground.viscosity".to_string(), 0.5)], "applied, and told to the UI");
        let c = h.counters.as_ref().unwrap();
        assert_eq!(c.params_refused.load(Ordering::Relaxed), 0);
        assert_eq!(c.params_applied.load(Ordering::Relaxed), 1);
    }
}
