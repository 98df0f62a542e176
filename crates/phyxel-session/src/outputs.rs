//! Live output (docs/output.md#live-output): what the coat does, sent to
//! other programs while it runs. Each output has its own rate, in model
//! time (60 Hz out of a 2 kHz simulation: every 33⅓ steps, rounded tick by
//! tick so that the mean rate is exact); a batch ends at each tick, so
//! what goes out is the state of that step.
//!
//! * `osc` — one OSC bundle a tick over UDP: the frame, each marker's
//!   reaction, optionally the field downsampled ([`phyxel_io::wire::out`]);
//! * `udp` — the forces frame, one datagram a tick (the paper's frame
//!   style, for programs that read the marker frame, and for feedback);
//! * `tcp` — the same frames on a stream, to a program that listens; a
//!   thread of its own connects (again every second after a failure) and
//!   writes, so a slow reader never holds the simulation: what it cannot
//!   take is dropped and counted;
//! * `shm` — the latest field in a file that another process maps
//!   ([`Shm`], a seqlock: a reader never sees a torn frame).
//!
//! Sending never waits and never stops a run: a failure is counted and
//! its message kept for the front end to show.

use std::net::{SocketAddr, ToSocketAddrs, UdpSocket};
use std::path::{Path, PathBuf};

use phyxel::simulation::Reaction;
use phyxel::Coefficients;
use phyxel_io::sink::{Shm, TcpSender};
pub use phyxel_io::sink::{SHM_HEADER, SHM_MAGIC};
use phyxel_io::wire::out::{self, Felt, HeightsBlob, Sample};
use serde::{Deserialize, Serialize};

/// Where an output goes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum OutputKind {
    /// OSC bundles to HOST:PORT over UDP.
    Osc(String),
    /// Forces frames to HOST:PORT over UDP.
    Udp(String),
    /// Forces frames on a TCP stream to HOST:PORT.
    Tcp(String),
    /// The field in a shared-memory file (a bare name goes in /dev/shm).
    Shm(String),
}

/// One output as a front end asks for it (a CLI flag, a scene file's
/// `[[output]]`, the app's panel, Python).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OutputSpec {
    #[serde(flatten)]
    pub kind: OutputKind,
    /// Ticks per second of model time.
    #[serde(default = "default_rate")]
    pub rate: f64,
    /// OSC: send the field downsampled to this size (none by default).
    /// Shared memory: the field's size there (the grid's by default).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub heights: Option<[usize; 2]>,
    /// OSC: how the field's values travel.
    #[serde(default)]
    pub sample: Sample,
    /// OSC, u16 values: the range they span (each frame's own by default).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub range: Option<[f32; 2]>,
}

fn default_rate() -> f64 {
    60.0
}

impl OutputSpec {
    pub fn new(kind: OutputKind) -> OutputSpec {
        OutputSpec { kind, rate: default_rate(), heights: None, sample: Sample::F32, range: None }
    }

    pub fn describe(&self) -> String {
        let what = match &self.kind {
            OutputKind::Osc(a) => match self.heights {
                Some([w, h]) => format!("OSC to {a} with a {w}×{h} field"),
                None => format!("OSC to {a}"),
            },
            OutputKind::Udp(a) => format!("forces over UDP to {a}"),
            OutputKind::Tcp(a) => format!("forces over TCP to {a}"),
            OutputKind::Shm(p) => format!("field in {}", shm_path(p).display()),
        };
        format!("{what} at {} Hz", self.rate)
    }

    /// Refuse what cannot work, naming it: a rate, a size, a field too large for a datagram.
    pub fn check(&self, coef: &Coefficients) -> anyhow::Result<()> {
        if !(self.rate > 0.0 && self.rate.is_finite()) {
            anyhow::bail!("{}: the rate must be a positive number of ticks per second, got {}", self.what(), self.rate);
        }
        if let Some([w, h]) = self.heights {
            if w == 0 || h == 0 || w > coef.width() || h > coef.height() {
                anyhow::bail!(
                    "{}: a heights size of {w}×{h} must be at least 1×1 and at most the grid's {}×{}",
                    self.what(),
                    coef.width(),
                    coef.height()
                );
            }
            if let OutputKind::Osc(_) = self.kind {
                let bytes = out::osc_heights_bytes(w, h, self.sample);
                if bytes > phyxel_io::wire::udp::MAX_DATAGRAM {
                    anyhow::bail!(
                        "{}: a {w}×{h} field of {:?} takes {bytes} bytes, more than one UDP datagram holds ({}); \
                         ask for a smaller size (e.g. 120×120 f32 or 180×180 u16) or use shared memory",
                        self.what(),
                        self.sample,
                        phyxel_io::wire::udp::MAX_DATAGRAM
                    );
                }
            }
        }
        if let Some([lo, hi]) = self.range {
            if !(lo < hi) {
                anyhow::bail!("{}: the range {lo}:{hi} must go from low to high", self.what());
            }
        }
        Ok(())
    }

    fn what(&self) -> String {
        match &self.kind {
            OutputKind::Osc(a) => format!("--osc-out {a}"),
            OutputKind::Udp(a) => format!("--udp-out {a}"),
            OutputKind::Tcp(a) => format!("--tcp-out {a}"),
            OutputKind::Shm(p) => format!("--shm {p}"),
        }
    }
}

/// Where a shared-memory output's name puts its file: a bare name in
/// `/dev/shm` (the temporary folder where there is none), a path as given.
pub fn shm_path(name: &str) -> PathBuf {
    if name.contains('/') {
        PathBuf::from(name)
    } else {
        let shm = Path::new("/dev/shm");
        if shm.is_dir() {
            shm.join(name)
        } else {
            std::env::temp_dir().join(name)
        }
    }
}

/// The steps of an output's ticks: tick k at `start + round(k · steps)`.
#[derive(Debug, Clone, Copy)]
struct Ticks {
    start: u64,
    every: f64,
    k: u64,
}

impl Ticks {
    fn new(start: u64, rate: f64, tech: f64) -> Ticks {
        Ticks { start, every: (1.0 / (rate * tech)).max(1.0), k: 1 }
    }

    fn next(&self) -> u64 {
        self.start + (self.k as f64 * self.every).round() as u64
    }

    /// Past the tick at `done`, if it is one (or was skipped).
    fn take(&mut self, done: u64) -> bool {
        if done < self.next() {
            return false;
        }
        while self.next() <= done {
            self.k += 1;
        }
        true
    }
}

/// What an output did so far.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct OutputCounters {
    /// Ticks sent (frames, datagrams, shared-memory frames).
    pub sent: u64,
    /// Ticks not sent: a full socket or a slow TCP reader.
    pub dropped: u64,
    /// Sends that failed, and the last failure's message.
    pub errors: u64,
    pub last_error: Option<String>,
    /// TCP: whether a reader is connected now.
    pub connected: bool,
}

/// A running output.
pub struct Output {
    spec: OutputSpec,
    sink: Sink,
    ticks: Ticks,
    frame: u32,
    counters: OutputCounters,
    bytes: Vec<u8>,
}

enum Sink {
    Osc(UdpSocket, SocketAddr),
    Udp(UdpSocket, SocketAddr),
    Tcp(TcpSender),
    Shm(Shm),
}

fn resolve(addr: &str, flag: &str) -> anyhow::Result<SocketAddr> {
    addr.to_socket_addrs()
        .map_err(|e| anyhow::anyhow!("{flag} {addr}: not an address (HOST:PORT): {e}"))?
        .next()
        .ok_or_else(|| anyhow::anyhow!("{flag} {addr}: the name resolves to no address"))
}

fn udp_to(addr: &str, flag: &str) -> anyhow::Result<(UdpSocket, SocketAddr)> {
    let to = resolve(addr, flag)?;
    let bind = if to.is_ipv6() { "[::]:0" } else { "0.0.0.0:0" };
    let s = UdpSocket::bind(bind).map_err(|e| anyhow::anyhow!("{flag} {addr}: cannot open a socket: {e}"))?;
    s.set_nonblocking(true)?;
    Ok((s, to))
}

impl Output {
    /// Open `spec` (sockets, the shared file) for a run at step `start`.
    pub fn open(spec: OutputSpec, coef: &Coefficients, start: u64) -> anyhow::Result<Output> {
        spec.check(coef)?;
        let flag = spec.what();
        let sink = match &spec.kind {
            OutputKind::Osc(a) => {
                let (s, to) = udp_to(a, "--osc-out")?;
                Sink::Osc(s, to)
            }
            OutputKind::Udp(a) => {
                let (s, to) = udp_to(a, "--udp-out")?;
                Sink::Udp(s, to)
            }
            OutputKind::Tcp(a) => {
                resolve(a, "--tcp-out")?;
                Sink::Tcp(TcpSender::start(a.clone()))
            }
            OutputKind::Shm(name) => {
                let [w, h] = spec.heights.unwrap_or([coef.width(), coef.height()]);
                let path = shm_path(name);
                Sink::Shm(Shm::create(&path, w, h).map_err(|e| anyhow::anyhow!("{flag}: {e}"))?)
            }
        };
        Ok(Output {
            ticks: Ticks::new(start, spec.rate, coef.tech),
            spec,
            sink,
            frame: 0,
            counters: OutputCounters::default(),
            bytes: Vec::new(),
        })
    }

    pub fn spec(&self) -> &OutputSpec {
        &self.spec
    }

    pub fn counters(&self) -> OutputCounters {
        let mut c = self.counters.clone();
        if let Sink::Tcp(t) = &self.sink {
            c.connected = t.connected();
            c.dropped += t.failed();
        }
        c
    }

    /// Whether the output sends the field (it is read back for it).
    pub fn wants_field(&self) -> bool {
        matches!(self.sink, Sink::Shm(_)) || (matches!(self.sink, Sink::Osc(..)) && self.spec.heights.is_some())
    }

    /// The path of a shared-memory output's file.
    pub fn shm_file(&self) -> Option<&Path> {
        match &self.sink {
            Sink::Shm(s) => Some(s.path()),
            _ => None,
        }
    }

    fn send(&mut self, felt: &[Felt], field: &Field, scratch: &mut Vec<f32>) {
        let frame = self.frame;
        self.frame = self.frame.wrapping_add(1);
        let result = match &mut self.sink {
            Sink::Osc(s, to) => {
                let heights = self.spec.heights.map(|size| {
                    out::downsample(field.values, field.w, field.h, size, scratch);
                    scratch.iter_mut().for_each(|v| *v -= field.offset);
                    HeightsBlob::encode(size[0], size[1], scratch, self.spec.sample, self.spec.range)
                });
                self.bytes = out::encode_osc(frame, felt, heights.as_ref());
                if self.bytes.len() > phyxel_io::wire::udp::MAX_DATAGRAM {
                    // many markers beside the field: the field in a bundle of its own, same frame
                    self.bytes = out::encode_osc(frame, felt, None);
                    datagram(s, *to, &self.bytes)
                        .and_then(|_| datagram(s, *to, &out::encode_osc(frame, &[], heights.as_ref())))
                } else {
                    datagram(s, *to, &self.bytes)
                }
            }
            Sink::Udp(s, to) => {
                out::encode_forces(frame, felt, &mut self.bytes);
                datagram(s, *to, &self.bytes)
            }
            Sink::Tcp(t) => {
                out::encode_forces(frame, felt, &mut self.bytes);
                Ok(t.offer(self.bytes.clone()))
            }
            Sink::Shm(shm) => {
                if shm.size() == [field.w, field.h] {
                    shm.write(field.values, field.offset, field.step, field.time);
                } else {
                    out::downsample(field.values, field.w, field.h, shm.size(), scratch);
                    shm.write(scratch, field.offset, field.step, field.time);
                }
                Ok(true)
            }
        };
        match result {
            Ok(true) => self.counters.sent += 1,
            Ok(false) => self.counters.dropped += 1,
            Err(e) => {
                self.counters.errors += 1;
                if self.counters.last_error.as_deref() != Some(&e) {
                    tracing::warn!("{}: {e}", self.spec.describe());
                }
                self.counters.last_error = Some(e);
            }
        }
    }
}

/// Send one datagram without waiting: `Ok(false)` when the socket is full.
fn datagram(s: &UdpSocket, to: SocketAddr, bytes: &[u8]) -> Result<bool, String> {
    match s.send_to(bytes, to) {
        Ok(_) => Ok(true),
        Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => Ok(false),
        // nobody listens there (yet): not an error of ours, the next tick tries again
        Err(e) if e.kind() == std::io::ErrorKind::ConnectionRefused => Ok(false),
        Err(e) => Err(format!("cannot send to {to}: {e}")),
    }
}

/// The field an output tick sends, as the session has it: the
/// deformation is `values − offset` (heights and L0, read in place).
struct Field<'a> {
    values: &'a [f32],
    offset: f32,
    w: usize,
    h: usize,
    step: u64,
    time: f64,
}

/// Every output of a session.
#[derive(Default)]
pub struct Outputs {
    list: Vec<Output>,
    felt: Vec<Felt>,
    scratch: Vec<f32>,
}

impl Outputs {
    pub fn is_empty(&self) -> bool {
        self.list.is_empty()
    }

    pub fn list(&self) -> &[Output] {
        &self.list
    }

    pub fn push(&mut self, o: Output) {
        self.list.push(o);
    }

    pub fn remove(&mut self, i: usize) -> Option<Output> {
        (i < self.list.len()).then(|| self.list.remove(i))
    }

    /// Steps from `done` to the next tick of any output.
    pub fn steps_to_tick(&self, done: u64) -> Option<u64> {
        self.list.iter().map(|o| o.ticks.next().saturating_sub(done).max(1)).min()
    }

    /// Start every output's ticks again from step `start` (a reset).
    pub fn restart(&mut self, start: u64, tech: f64) {
        for o in &mut self.list {
            o.ticks = Ticks::new(start, o.spec.rate, tech);
        }
    }

    /// Whether an output ticks at `done` and wants the field.
    pub fn field_due(&self, done: u64) -> bool {
        self.list.iter().any(|o| o.ticks.next() <= done && o.wants_field())
    }

    /// Send what is due at step `done`: the reactions of its last step, and
    /// the field if read, as values and what to take from them (heights
    /// and L0, or the deformation and 0).
    pub fn tick(&mut self, done: u64, coef: &Coefficients, reactions: &[Reaction], field: Option<(&[f32], f32)>) {
        let due: Vec<usize> = (0..self.list.len()).filter(|&i| self.list[i].ticks.take(done)).collect();
        if due.is_empty() {
            return;
        }
        self.felt.clear();
        self.felt.extend(reactions.iter().map(|r| Felt {
            id: r.id,
            force: r.force,
            depth: r.depth,
            contacts: r.contacts,
            area: r.area(coef),
        }));
        let (values, offset) = field.unwrap_or((&[], 0.0));
        let field =
            Field { values, offset, w: coef.width(), h: coef.height(), step: done, time: done as f64 * coef.tech };
        for i in due {
            let o = &mut self.list[i];
            if o.wants_field() && field.values.is_empty() {
                continue;
            }
            o.send(&self.felt, &field, &mut self.scratch);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_keep_the_mean_rate_exact() {
        // 60 Hz out of 1 kHz: ticks 17, 33, 50, 67, 83, 100 …
        let mut t = Ticks::new(0, 60.0, 0.001);
        let mut at = Vec::new();
        for done in 1..=1000 {
            if t.take(done) {
                at.push(done);
            }
        }
        assert_eq!(&at[..6], &[17, 33, 50, 67, 83, 100]);
        assert_eq!(at.len(), 60);
        // faster than the steps: every step
        let mut t = Ticks::new(5, 1e6, 0.001);
        assert!(t.take(6) && t.take(7));
    }

    #[test]
    fn a_too_large_osc_field_is_refused_with_a_size_that_fits() {
        let m = phyxel::model::presets::built_in("ripples").unwrap().resized(300, 300);
        let coef = Coefficients::new(&m, &phyxel::model::Origin::BuiltIn("ripples".into())).unwrap();
        let mut s = OutputSpec::new(OutputKind::Osc("127.0.0.1:9".into()));
        s.heights = Some([200, 200]);
        let e = s.check(&coef).unwrap_err().to_string();
        assert!(e.contains("200×200") && e.contains("datagram") && e.contains("120×120"), "{e}");
        s.heights = Some([120, 120]);
        s.check(&coef).unwrap();
        s.rate = 0.0;
        assert!(s.check(&coef).unwrap_err().to_string().contains("rate"));
    }
}
