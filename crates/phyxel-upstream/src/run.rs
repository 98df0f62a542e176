//! A scene as a marker source: stepped at simulation time in the caller's
//! thread (deterministic: offline runs), or on its own thread in real time
//! publishing its markers without blocking anyone (the live chain), or
//! streamed to the network as the paper's frames.

use std::net::{ToSocketAddrs, UdpSocket};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering::Relaxed};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use phyxel::pacing::{sleep_until_due, Pacer, Pacing};

use arc_swap::ArcSwapOption;
use phyxel::markers::MarkerSource;
use phyxel::Marker;
use phyxel_io::source::LiveSource;
use phyxel_io::wire::{osc, udp};

use crate::engine::Engine;

/// Where a scene's gesture comes from.
pub enum GestureInput {
    /// A device: the first marker of the newest frame of a live source
    /// (`/phyxel/gesture x y [z]` over OSC, or any frame).
    Device(LiveSource),
    /// A point a front end moves (the app's pointer); `None` leaves the
    /// gesture where it is.
    Point(std::sync::Arc<std::sync::Mutex<Option<V3>>>),
}

type V3 = [f64; 3];

impl GestureInput {
    pub fn apply(&self, engine: &mut Engine) {
        match self {
            GestureInput::Device(source) => {
                if let Some(m) = source.peek().and_then(|p| p.markers.first().copied()) {
                    engine.set_gesture(Some([m.x as f64, m.y as f64, m.z.unwrap_or(0.0) as f64]));
                }
            }
            GestureInput::Point(p) => {
                if let Some(g) = *p.lock().unwrap_or_else(|e| e.into_inner()) {
                    engine.set_gesture(Some(g));
                }
            }
        }
    }
}

/// A scene stepped up to the time asked, in the caller's thread.
pub struct Stepped {
    pub engine: Engine,
    pub gesture: Option<GestureInput>,
    felt: Vec<(u32, f32)>,
}

impl Stepped {
    pub fn new(engine: Engine) -> Stepped {
        Stepped { engine, gesture: None, felt: Vec::new() }
    }
}

impl MarkerSource for Stepped {
    fn markers_at(&mut self, t: f64, out: &mut Vec<Marker>) {
        let dt = self.engine.time_step();
        // the state at the last step time ≤ t
        while (self.engine.steps_done() + 1) as f64 * dt <= t + 1e-9 {
            if let Some(g) = &self.gesture {
                g.apply(&mut self.engine);
            }
            self.engine.step();
        }
        self.engine.markers(out);
    }

    fn feels(&self) -> bool {
        self.engine.is_coupled()
    }

    fn feel(&mut self, felt: &[phyxel::simulation::Reaction]) {
        self.felt.clear();
        self.felt.extend(felt.iter().map(|r| (r.id, r.force)));
        self.engine.feel(&self.felt);
    }
}

/// Counters of a scene running in real time.
#[derive(Debug, Default)]
pub struct Pace {
    pub steps: AtomicU64,
    /// The most a step started after its time (µs).
    pub max_late_us: AtomicU64,
    /// Steps forgiven because the scene fell more than 0.25 s behind.
    pub skipped: AtomicU64,
}

/// Run `step` at `rate` Hz in real time until `stop`, paced by the one
/// policy of every live loop ([`phyxel::pacing`]: a debt of more than
/// 0.25 s is forgiven and counted rather than paid in a burst).
pub fn paced(rate: f64, stop: &AtomicBool, pace: &Pace, mut step: impl FnMut(u64)) {
    let mut pacer = Pacer::new(Pacing::FixedRate { steps_per_s: rate }, 1.0 / rate, 0);
    let mut n = 0u64;
    while !stop.load(Relaxed) {
        let due = pacer.due(n, 1);
        if due == 0 {
            sleep_until_due(pacer.wait(n).min(Duration::from_millis(20)));
            continue;
        }
        step(n);
        n += 1;
        pace.steps.store(n, Relaxed);
        pace.skipped.store(pacer.forgiven(), Relaxed);
        pace.max_late_us.store((pacer.max_late() * 1e6) as u64, Relaxed);
    }
}

/// A scene on its own thread at its own rate.
pub struct Threaded {
    inbox: Arc<ArcSwapOption<Vec<Marker>>>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
    pub pace: Arc<Pace>,
}

impl Threaded {
    pub fn start(mut engine: Engine, gesture: Option<GestureInput>) -> std::io::Result<Threaded> {
        let inbox = Arc::new(ArcSwapOption::empty());
        let stop = Arc::new(AtomicBool::new(false));
        let pace = Arc::new(Pace::default());
        let (i, s, p) = (inbox.clone(), stop.clone(), pace.clone());
        let rate = 1.0 / engine.time_step();
        let thread = std::thread::Builder::new().name(format!("phyxel-upstream-{}", engine.name)).spawn(move || {
            let mut out = Vec::new();
            paced(rate, &s, &p, |_| {
                if let Some(g) = &gesture {
                    g.apply(&mut engine);
                }
                engine.step();
                engine.markers(&mut out);
                i.store(Some(Arc::new(out.clone())));
            });
        })?;
        Ok(Threaded { inbox, stop, thread: Some(thread), pace })
    }
}

impl Drop for Threaded {
    fn drop(&mut self) {
        self.stop.store(true, Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

impl MarkerSource for Threaded {
    fn markers_at(&mut self, _t: f64, out: &mut Vec<Marker>) {
        out.clear();
        if let Some(m) = self.inbox.load().as_ref() {
            out.extend_from_slice(m);
        }
    }
}

/// How a streamed scene goes out.
#[derive(Debug, Clone)]
pub struct Stream {
    pub target: String,
    pub osc: bool,
    pub three_d: bool,
    /// Frames per second (default: one per step).
    pub rate: Option<f64>,
}

/// What came back of the feedback (`phyxel listen --feedback`): forces
/// frames taken, refused, older than one already taken, and the longest
/// wait between two (ms); the longest a frame's reactions were applied.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FeedbackCounters {
    pub received: u64,
    pub invalid: u64,
    pub out_of_order: u64,
    /// Datagrams from a sender outside the allow list, dropped unread.
    pub not_allowed: u64,
    pub largest_gap_ms: f64,
}

/// The coat's reactions coming back over UDP (forces frames, docs/output.md)
/// for a coupled scene stepped in another process: read without waiting
/// before each step, the newest frame kept; a lost or late frame leaves
/// the last one applied, so neither side ever stalls.
pub struct Feedback {
    sock: UdpSocket,
    pub local: std::net::SocketAddr,
    /// Who may send the forces (docs/sources.md#on-a-show-network).
    pub allow: phyxel_io::source::AllowList,
    pub counters: FeedbackCounters,
    last_frame: Option<u32>,
    last_at: Option<Instant>,
    buf: Vec<u8>,
    felt: Vec<(u32, f32)>,
}

impl Feedback {
    pub fn bind(addr: &str, allow: phyxel_io::source::AllowList) -> std::io::Result<Feedback> {
        let addr = if addr.starts_with(':') { format!("0.0.0.0{addr}") } else { addr.to_string() };
        let sock = UdpSocket::bind(&addr)
            .map_err(|e| std::io::Error::new(e.kind(), format!("--feedback-listen {addr}: {e}")))?;
        sock.set_nonblocking(true)?;
        let local = sock.local_addr()?;
        Ok(Feedback {
            sock,
            local,
            allow,
            counters: FeedbackCounters::default(),
            last_frame: None,
            last_at: None,
            buf: vec![0; 65536],
            felt: Vec::new(),
        })
    }

    /// Take every datagram waiting; the newest valid forces frame becomes
    /// what the scene's coupled masses feel.
    pub fn apply(&mut self, engine: &mut Engine) {
        let mut newest = None;
        while let Ok((n, peer)) = self.sock.recv_from(&mut self.buf) {
            if !self.allow.admits(peer.ip()) {
                self.counters.not_allowed += 1;
                continue;
            }
            match phyxel_io::wire::out::decode_forces(&self.buf[..n]) {
                Ok(f) => {
                    let newer = self.last_frame.is_none_or(|l| (f.frame.wrapping_sub(l) as i32) > 0);
                    if newer {
                        self.counters.received += 1;
                        self.last_frame = Some(f.frame);
                        newest = Some(f);
                    } else {
                        self.counters.out_of_order += 1;
                    }
                }
                Err(_) => self.counters.invalid += 1,
            }
        }
        if let Some(f) = newest {
            let now = Instant::now();
            if let Some(t) = self.last_at {
                self.counters.largest_gap_ms = self.counters.largest_gap_ms.max((now - t).as_secs_f64() * 1e3);
            }
            self.last_at = Some(now);
            self.felt.clear();
            self.felt.extend(f.felt.iter().map(|r| (r.id, r.force)));
            self.felt.sort_by_key(|r| r.0);
            engine.feel(&self.felt);
        }
    }
}

/// What a streaming run did.
#[derive(Debug, Clone, Default)]
pub struct StreamReport {
    pub steps: u64,
    pub frames: u64,
    pub seconds: f64,
    pub max_late_ms: f64,
    pub skipped: u64,
}

/// Step `engine` in real time and send its markers to `s.target` until
/// `stop` or `seconds`; `tick` hears (steps, frames) now and then.
pub fn stream(
    mut engine: Engine,
    gesture: Option<GestureInput>,
    mut feedback: Option<&mut Feedback>,
    s: &Stream,
    seconds: Option<f64>,
    stop: &AtomicBool,
    tick: &mut dyn FnMut(&Engine, u64, &Pace),
) -> std::io::Result<StreamReport> {
    let addr = s
        .target
        .to_socket_addrs()
        .map_err(|e| std::io::Error::new(e.kind(), format!("cannot resolve `{}`: {e}", s.target)))?
        .next()
        .ok_or_else(|| {
            std::io::Error::new(std::io::ErrorKind::InvalidInput, format!("no address in `{}`", s.target))
        })?;
    let sock = UdpSocket::bind(if addr.is_ipv4() { "0.0.0.0:0" } else { "[::]:0" })?;
    sock.connect(addr)?;
    let rate = 1.0 / engine.time_step();
    let every = s.rate.map_or(1, |r| ((rate / r).round() as u64).max(1));
    let pace = Pace::default();
    let start = Instant::now();
    let mut frames = 0u64;
    let mut out = Vec::new();
    let mut bytes = Vec::new();
    let mut error = None;
    let mut last_tick = Instant::now();
    let done = AtomicBool::new(false);
    paced(rate, &done, &pace, |n| {
        if stop.load(Relaxed) || seconds.is_some_and(|sec| start.elapsed().as_secs_f64() >= sec) {
            done.store(true, Relaxed);
            return;
        }
        if let Some(g) = &gesture {
            g.apply(&mut engine);
        }
        let mut held = false;
        if let Some(f) = feedback.as_deref_mut() {
            f.apply(&mut engine);
            // a coupled scene waits for the coat: its masses would fall
            // through the place where the coat will be before it answers
            held = f.counters.received == 0 && engine.is_coupled();
        }
        if !held {
            engine.step();
        }
        if n % every == 0 {
            engine.markers(&mut out);
            if s.osc {
                bytes = osc::encode_frame(frames as u32, &out, s.three_d);
            } else {
                udp::encode(frames as u32, &out, s.three_d, false, &mut bytes);
            }
            match sock.send(&bytes) {
                Ok(_) => {}
                Err(e) if e.kind() == std::io::ErrorKind::ConnectionRefused => {} // nobody listening yet
                Err(e) => {
                    error = Some(e);
                    done.store(true, Relaxed);
                }
            }
            frames += 1;
        }
        if last_tick.elapsed() >= Duration::from_secs(1) {
            tick(&engine, frames, &pace);
            last_tick = Instant::now();
        }
    });
    if let Some(e) = error {
        return Err(std::io::Error::new(e.kind(), format!("sending to {addr}: {e}")));
    }
    Ok(StreamReport {
        steps: engine.steps_done(),
        frames,
        seconds: start.elapsed().as_secs_f64(),
        max_late_ms: pace.max_late_us.load(Relaxed) as f64 / 1e3,
        skipped: pace.skipped.load(Relaxed),
    })
}
