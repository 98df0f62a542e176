//! The simulation on its own thread, at its own rate, decoupled from the
//! display: it owns the backend and the marker sources, takes commands on a
//! channel and publishes its newest frame through an `ArcSwap`, so the UI
//! never waits on it. With the GPU backend the frame is the simulation's own
//! heights buffer, which the view draws as it is.

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError, Sender};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use arc_swap::ArcSwapOption;
use phyxel::markers::MarkerSource;
use phyxel::output::{FrameFormat, FrameWriter};
use phyxel::{Backend, Coefficients, CpuSimulation, Marker};
use phyxel_gpu::{Gpu, GpuSimulation};

use crate::state::Speed;

/// Which backend the simulation runs on.
#[derive(Clone)]
pub enum BackendChoice {
    Cpu,
    /// On this device: the app's own, so the view reads the heights in place.
    Gpu(Arc<Gpu>),
}

/// The newest state of the simulation, as published after a batch of steps.
pub struct Frame {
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
    /// Simulation steps per wall-clock second, lately.
    pub steps_per_s: f64,
    /// Wall time of one step in the last batch, milliseconds.
    pub step_ms: f32,
    /// The backend's own description.
    pub backend: String,
    /// Why the simulation stopped, if it did (a non-finite height).
    pub failure: Option<String>,
    /// Recording in progress: heights frames and marker frames written.
    pub heights_written: u64,
    pub markers_written: u32,
}

/// What the UI asks of the simulation.
pub enum Command {
    /// New coefficients: live when the grid keeps its size, else a new run.
    Coefficients(Box<Coefficients>),
    /// Back to the rest state (paper §4.2.4), time 0; the sources start over.
    Reset,
    Pause(bool),
    /// One step while paused.
    Step,
    /// Pause, then run exactly this many steps as fast as possible.
    RunFor(u64),
    Speed(Speed),
    /// A marker source, under a key to remove it by.
    AddSource(u64, Box<dyn MarkerSource + Send>),
    RemoveSource(u64),
    /// Write the deformation every `every` steps into a folder, or stop.
    RecordHeights(Option<(PathBuf, FrameFormat, u64)>),
    /// Write the markers of every step into a GMS file, or stop.
    RecordMarkers(Option<PathBuf>),
}

struct Shared {
    frame: ArcSwapOption<Frame>,
    /// The UI wants a fresh CPU frame (it sets this every repaint).
    wanted: AtomicBool,
    /// The gesture's marker, while the pointer presses.
    gesture: Mutex<Option<Marker>>,
    stop: AtomicBool,
}

/// The running simulation thread.
pub struct Simulator {
    tx: Sender<Command>,
    shared: Arc<Shared>,
    thread: Option<JoinHandle<()>>,
}

/// Steps taken together: enough to amortise a dispatch, few enough that the
/// markers and the display stay fresh.
const BATCH: usize = 64;

impl Simulator {
    pub fn start(coef: Coefficients, backend: BackendChoice) -> anyhow::Result<Simulator> {
        let sim = make_backend(&backend, coef.clone())?;
        let (tx, rx) = mpsc::channel();
        let shared = Arc::new(Shared {
            frame: ArcSwapOption::empty(),
            wanted: AtomicBool::new(true),
            gesture: Mutex::new(None),
            stop: AtomicBool::new(false),
        });
        let sh = shared.clone();
        let thread = std::thread::Builder::new().name("phyxel-sim".into()).spawn(move || {
            Worker::new(sim, coef, backend, rx, sh).run();
        })?;
        Ok(Simulator { tx, shared, thread: Some(thread) })
    }

    pub fn send(&self, c: Command) {
        // a stopped thread has published its failure; nothing more to do
        let _ = self.tx.send(c);
    }

    /// The newest frame, and a request for the next one.
    pub fn frame(&self) -> Option<Arc<Frame>> {
        self.shared.wanted.store(true, Ordering::Relaxed);
        self.shared.frame.load_full()
    }

    /// The gesture's marker (None when the pointer is up).
    pub fn set_gesture(&self, m: Option<Marker>) {
        *self.shared.gesture.lock().unwrap() = m;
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

/// The simulation itself, on one backend or the other.
enum Sim {
    Cpu(CpuSimulation),
    Gpu(GpuSimulation),
}

impl Sim {
    fn backend(&mut self) -> &mut dyn Backend {
        match self {
            Sim::Cpu(c) => c,
            Sim::Gpu(g) => g,
        }
    }
    fn steps_done(&self) -> u64 {
        match self {
            Sim::Cpu(c) => c.steps_done(),
            Sim::Gpu(g) => g.steps_done(),
        }
    }
}

fn make_backend(choice: &BackendChoice, coef: Coefficients) -> anyhow::Result<Sim> {
    Ok(match choice {
        BackendChoice::Cpu => Sim::Cpu(CpuSimulation::new(coef)),
        BackendChoice::Gpu(g) => Sim::Gpu(GpuSimulation::new(g.clone(), coef)?),
    })
}

struct Worker {
    sim: Sim,
    coef: Coefficients,
    choice: BackendChoice,
    rx: Receiver<Command>,
    shared: Arc<Shared>,
    sources: Vec<(u64, Box<dyn MarkerSource + Send>)>,
    paused: bool,
    single: u32,
    speed: Speed,
    /// Wall clock and step count the pacing counts from.
    anchor: (Instant, u64),
    heights: Option<(FrameWriter, u64)>,
    heights_written: u64,
    markers_rec: Option<phyxel_io::record::Recorder>,
    failure: Option<String>,
    rate: (Instant, u64, f64),
    step_ms: f32,
    /// The markers of the last step taken, shown while paused too.
    last_markers: Vec<Marker>,
    stroke: Stroke,
}

/// The gesture's marker between two pointer positions: the display samples
/// the pointer a few tens of times a second, the simulation steps a
/// thousand, so the marker glides from one sample to the next over about
/// the steps that separated them, and a drag engraves a line, not dots.
#[derive(Default)]
struct Stroke {
    from: Option<Marker>,
    to: Option<Marker>,
    /// Step the newest target arrived at, and the steps since the one before.
    since: u64,
    span: u64,
}

impl Stroke {
    fn aim(&mut self, target: Option<Marker>, step: u64) {
        let moved = match (&self.to, &target) {
            (Some(a), Some(b)) => (a.x, a.y, a.z, a.radius) != (b.x, b.y, b.z, b.radius),
            (None, None) => false,
            _ => true,
        };
        if !moved {
            return;
        }
        self.from = if target.is_some() { self.at(step).or(target) } else { None };
        self.span = step.saturating_sub(self.since).clamp(1, 1000);
        self.since = step;
        self.to = target;
    }

    fn at(&self, step: u64) -> Option<Marker> {
        let (a, b) = (self.from?, self.to?);
        let k = ((step.saturating_sub(self.since)) as f32 / self.span as f32).min(1.0);
        let lerp = |p: f32, q: f32| p + (q - p) * k;
        let z = match (a.z, b.z) {
            (Some(p), Some(q)) => Some(lerp(p, q)),
            (_, z) => z,
        };
        Some(Marker { x: lerp(a.x, b.x), y: lerp(a.y, b.y), z, ..b })
    }
}

impl Worker {
    fn new(sim: Sim, coef: Coefficients, choice: BackendChoice, rx: Receiver<Command>, shared: Arc<Shared>) -> Worker {
        Worker {
            sim,
            coef,
            choice,
            rx,
            shared,
            sources: Vec::new(),
            paused: false,
            single: 0,
            speed: Speed::RealTime,
            anchor: (Instant::now(), 0),
            heights: None,
            heights_written: 0,
            markers_rec: None,
            failure: None,
            rate: (Instant::now(), 0, 0.0),
            step_ms: 0.0,
            last_markers: Vec::new(),
            stroke: Stroke::default(),
        }
    }

    fn run(mut self) {
        self.publish();
        let mut frames: Vec<Vec<Marker>> = vec![Vec::new(); BATCH];
        let mut tmp = Vec::new();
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
            let n = self.due();
            if n == 0 {
                std::thread::sleep(Duration::from_micros(500));
                self.publish_if_wanted();
                continue;
            }
            let t0 = self.sim.steps_done();
            let target = *self.shared.gesture.lock().unwrap();
            self.stroke.aim(target, self.sim.steps_done());
            for (s, f) in frames[..n].iter_mut().enumerate() {
                let t = (t0 + s as u64) as f64 * self.coef.tech;
                f.clear();
                for (k, (_, src)) in self.sources.iter_mut().enumerate() {
                    src.markers_at(t, &mut tmp);
                    // each source's ids in their own range, as `phyxel listen` merges them
                    f.extend(tmp.iter().map(|m| Marker { id: phyxel_io::source::merged_id(k, m.id), ..*m }));
                }
                f.extend(self.stroke.at(t0 + s as u64));
            }
            let started = Instant::now();
            let refs: Vec<&[Marker]> = frames[..n].iter().map(Vec::as_slice).collect();
            if let Err(e) = self.sim.backend().step_many(&refs) {
                self.failure = Some(e.to_string());
            }
            self.step_ms = (started.elapsed().as_secs_f64() * 1e3 / n as f64) as f32;
            self.record(&frames[..n], t0);
            self.single = self.single.saturating_sub(n as u32);
            self.last_markers.clone_from(&frames[n - 1]);
            self.publish_if_wanted();
        }
    }

    /// Steps due now at the chosen speed (at most a batch).
    fn due(&mut self) -> usize {
        if self.paused {
            return (self.single as usize).min(BATCH);
        }
        let rate = 1.0 / self.coef.tech;
        let k = match self.speed {
            Speed::RealTime => 1.0,
            Speed::Times(k) => k as f64,
            Speed::AsFastAsPossible => return BATCH,
        };
        let (t, s0) = self.anchor;
        let target = s0 + (t.elapsed().as_secs_f64() * rate * k) as u64;
        let done = self.sim.steps_done();
        if target > done + 4 * BATCH as u64 {
            // too far behind (a slow machine, a long pause): follow, do not catch up
            self.anchor = (Instant::now(), done);
        }
        (target.saturating_sub(done) as usize).min(BATCH)
    }

    fn command(&mut self, c: Command) {
        match c {
            Command::Coefficients(c) => {
                let c = *c;
                let same = c.width() == self.coef.width() && c.height() == self.coef.height();
                if same && self.sim.backend().set_coefficients(c.clone()).is_ok() {
                    self.coef = c;
                } else {
                    match make_backend(&self.choice, c.clone()) {
                        Ok(s) => {
                            self.sim = s;
                            self.coef = c;
                            self.restart_clock();
                        }
                        Err(e) => self.failure = Some(format!("cannot start the new model: {e}")),
                    }
                }
            }
            Command::Reset => {
                // a fresh backend is the rest state; the sources' time starts over with it
                match make_backend(&self.choice, self.coef.clone()) {
                    Ok(s) => self.sim = s,
                    Err(e) => self.failure = Some(e.to_string()),
                }
                self.failure = None;
                self.restart_clock();
                self.last_markers.clear();
                self.publish();
            }
            Command::Pause(p) => {
                self.paused = p;
                self.restart_clock();
            }
            Command::Step => self.single += 1,
            Command::RunFor(n) => {
                self.paused = true;
                self.single = n.min(u32::MAX as u64) as u32;
            }
            Command::Speed(s) => {
                self.speed = s;
                self.restart_clock();
            }
            Command::AddSource(k, s) => self.sources.push((k, s)),
            Command::RemoveSource(k) => self.sources.retain(|(key, _)| *key != k),
            Command::RecordHeights(None) => self.heights = None,
            Command::RecordHeights(Some((dir, format, every))) => {
                let name = dir.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
                match FrameWriter::new(&dir, format, self.coef.width(), self.coef.height(), &name) {
                    Ok(w) => {
                        self.heights = Some((w.keep_previews(false), every.max(1)));
                        self.heights_written = 0;
                    }
                    Err(e) => self.failure = Some(format!("cannot record into {}: {e}", dir.display())),
                }
            }
            Command::RecordMarkers(None) => {
                if let Some(r) = self.markers_rec.take() {
                    if let Err(e) = r.finish() {
                        self.failure = Some(format!("the marker recording did not close: {e}"));
                    }
                }
            }
            Command::RecordMarkers(Some(path)) => {
                match phyxel_io::record::Recorder::new(&path, 64, Some(1.0 / self.coef.tech)) {
                    Ok(r) => self.markers_rec = Some(r),
                    Err(e) => self.failure = Some(format!("cannot record the markers: {e}")),
                }
            }
        }
    }

    fn restart_clock(&mut self) {
        self.anchor = (Instant::now(), self.sim.steps_done());
    }

    fn record(&mut self, frames: &[Vec<Marker>], t0: u64) {
        if let Some(rec) = &mut self.markers_rec {
            let now = Instant::now();
            for f in frames {
                if let Err(e) = rec.push(f, now) {
                    self.failure = Some(format!("recording the markers: {e}"));
                    self.markers_rec = None;
                    break;
                }
            }
        }
        if let Some((w, every)) = &mut self.heights {
            let done = self.sim.steps_done();
            // a frame at every multiple of `every` this batch passed
            if (t0 / *every) != (done / *every) || t0 == 0 {
                let mut u = Vec::new();
                self.sim.backend().read_deformation(&mut u);
                match w.write(&u, done, done as f64 * self.coef.tech) {
                    Ok(_) => self.heights_written += 1,
                    Err(e) => {
                        self.failure = Some(format!("recording the heights: {e}"));
                        self.heights = None;
                    }
                }
            }
        }
    }

    fn publish_if_wanted(&mut self) {
        if self.shared.wanted.swap(false, Ordering::Relaxed) {
            self.publish();
        }
    }

    fn publish(&mut self) {
        let steps = self.sim.steps_done();
        let (t, s, r) = self.rate;
        let dt = t.elapsed().as_secs_f64();
        if dt > 0.25 {
            let now = (steps.saturating_sub(s)) as f64 / dt;
            self.rate = (Instant::now(), steps, if r == 0.0 { now } else { 0.5 * (r + now) });
        }
        let (deformation, heights) = match &mut self.sim {
            Sim::Gpu(g) => {
                let (buf, off) = g.heights_buffer();
                (None, Some((buf.clone(), off)))
            }
            Sim::Cpu(c) => {
                let mut u = Vec::new();
                c.read_deformation(&mut u);
                (Some(Arc::new(u)), None)
            }
        };
        let markers_written = self.markers_rec.as_ref().map_or(0, |r| r.frames());
        self.shared.frame.store(Some(Arc::new(Frame {
            steps,
            time: steps as f64 * self.coef.tech,
            deformation,
            heights,
            rest_length: self.coef.ground.rest_length,
            markers: self.last_markers.clone(),
            steps_per_s: self.rate.2,
            step_ms: self.step_ms,
            backend: self.sim.backend().describe(),
            failure: self.failure.clone(),
            heights_written: self.heights_written,
            markers_written,
        })));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use phyxel::model::{presets, Source};

    fn coef(name: &str) -> Coefficients {
        let m = presets::built_in(name).unwrap().resized(48, 48);
        Coefficients::new(&m, &Source::BuiltIn(name.into())).unwrap()
    }

    fn wait_for(sim: &Simulator, ok: impl Fn(&Frame) -> bool) -> Arc<Frame> {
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
        let sim = Simulator::start(coef("ripples"), BackendChoice::Cpu).unwrap();
        sim.send(Command::RunFor(300));
        let f = wait_for(&sim, |f| f.steps >= 300);
        assert_eq!(f.steps, 300);
        std::thread::sleep(Duration::from_millis(100));
        assert_eq!(wait_for(&sim, |_| true).steps, 300, "paused after the steps");
        sim.send(Command::Step);
        assert_eq!(wait_for(&sim, |f| f.steps > 300).steps, 301);
        sim.send(Command::Reset);
        assert_eq!(wait_for(&sim, |f| f.steps == 0).time, 0.0);
    }

    #[test]
    fn the_gesture_engraves_and_sources_come_and_go() {
        let c = coef("loose-soil-tracks");
        let sim = Simulator::start(c.clone(), BackendChoice::Cpu).unwrap();
        sim.send(Command::Pause(true));
        let e = c.placement.pitch[0] * 48.0;
        sim.set_gesture(Some(Marker::new_3d(crate::state::GESTURE_ID, 0.5 * e, 0.5 * e, 0.1).with_radius(0.15)));
        sim.send(Command::RunFor(200));
        let f = wait_for(&sim, |f| f.steps >= 200);
        assert_eq!(f.markers.len(), 1);
        let u = f.deformation.as_ref().unwrap();
        assert!(u.iter().fold(0.0f32, |a, &x| a.min(x)) < -0.01, "the gesture pressed the soil");
        // a scene's markers join, in their own id range; removed, they go
        let scene = phyxel_upstream::scenes::resolve("vehicles").unwrap();
        let engine = phyxel_upstream::Engine::new(&scene).unwrap();
        sim.send(Command::AddSource(7, Box::new(phyxel_upstream::run::Stepped::new(engine))));
        sim.send(Command::RunFor(10));
        let f = wait_for(&sim, |f| f.steps >= 210);
        assert!(f.markers.len() > 1);
        sim.send(Command::RemoveSource(7));
        sim.send(Command::RunFor(10));
        assert_eq!(wait_for(&sim, |f| f.steps >= 220).markers.len(), 1);
    }

    #[test]
    fn a_stroke_glides_between_pointer_samples() {
        let mut s = Stroke::default();
        let a = Marker::new_2d(1, 0.0, 0.0);
        let b = Marker::new_2d(1, 1.0, 0.0);
        s.aim(Some(a), 0);
        assert_eq!(s.at(0).unwrap().x, 0.0);
        s.aim(Some(b), 100); // the pointer moved after 100 steps
        assert_eq!(s.at(150).unwrap().x, 0.5, "half way over as many steps again");
        assert_eq!(s.at(250).unwrap().x, 1.0);
        s.aim(None, 300);
        assert!(s.at(301).is_none(), "pen up: no marker");
    }
}
