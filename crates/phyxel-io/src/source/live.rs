//! Network sources: a receiving thread per source decodes, checks and
//! calibrates frames and publishes the newest one through a lock-free
//! hand-off (`arc_swap`); the simulation takes it at the start of a step and
//! never waits. Bad input only moves counters.

use std::io::{self, Read};
use std::net::{SocketAddr, TcpListener, TcpStream, ToSocketAddrs, UdpSocket};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering::Relaxed};
use std::sync::mpsc::{SyncSender, TrySendError};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use arc_swap::ArcSwapOption;
use phyxel::markers::{MarkerParams, MarkerSource};
use phyxel::Marker;
use serde::{Deserialize, Serialize};

use super::access::{self, AllowList};
use super::calibration::{IdParams, Mapping, MarkerTable};
use super::counters::{Counters, SourceStats};
use super::sequence::{Sequence, Verdict};
use super::socket;
use super::tuning::Tuning;
use super::Timing;
use crate::frame::{Invalid, MarkerFrame, Stream};
use crate::wire::osc::{Area, OscEvent, OscReader};
use crate::wire::stream::{StreamItem, StreamReader};
use crate::wire::udp::{self, ByteOrder};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Transport {
    /// The paper's frames, one per datagram.
    Udp,
    /// The same frames on a byte stream (one sender at a time).
    Tcp,
    /// OSC messages and bundles over UDP (docs/sources.md#osc), TUIO included.
    Osc,
}

/// One source as a user configures it (`[[source]]` in a sources file).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SourceSpec {
    /// A name for stats and logs (default: transport and address).
    #[serde(default)]
    pub name: Option<String>,
    pub transport: Transport,
    /// Where to listen: `HOST:PORT`, or `:PORT` for every interface.
    pub address: String,
    #[serde(default)]
    pub order: ByteOrder,
    #[serde(default)]
    pub timing: Timing,
    #[serde(default)]
    pub mapping: Mapping,
    /// Parameters for every marker of this source that does not send its own
    /// (`[source.markers]`: radius, stiffness, viscosity, flattening).
    #[serde(default, skip_serializing_if = "MarkerParams::is_empty")]
    pub markers: MarkerParams,
    /// Parameters per id (`[[source.marker]]`), before `markers`.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub marker: Vec<IdParams>,
    /// Seconds of silence after which the last frame's markers are let go
    /// (a sender that stopped does not press forever); 0 holds them. A TCP
    /// sender silent this long is also disconnected, to free its place.
    #[serde(default = "default_silence")]
    pub silence: f64,
    /// Who may send: addresses, networks, host names
    /// (docs/sources.md#on-a-show-network); left out, anyone who can reach the port.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub allow: Option<Vec<String>>,
    /// Whether `/phyxel/param/…` from this source changes the model (OSC only; off by default).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub params: bool,
}

/// A second: long past a live sender's frame interval, short enough that a
/// stopped sender's markers leave before the user wonders why.
pub const DEFAULT_SILENCE: f64 = 1.0;

fn default_silence() -> f64 {
    DEFAULT_SILENCE
}

impl SourceSpec {
    pub fn new(transport: Transport, address: &str) -> SourceSpec {
        SourceSpec {
            name: None,
            transport,
            address: address.to_string(),
            order: ByteOrder::Auto,
            timing: Timing::Hold,
            mapping: Mapping::default(),
            markers: MarkerParams::default(),
            marker: Vec::new(),
            silence: DEFAULT_SILENCE,
            allow: None,
            params: false,
        }
    }

    /// The allow list, checked; a live parameter switch where no parameter can come is refused.
    pub fn allow_list(&self) -> Result<AllowList, String> {
        if self.params && self.transport != Transport::Osc {
            return Err(format!(
                "live parameters come only over OSC: `params` cannot be on for a {} source",
                format!("{:?}", self.transport).to_lowercase()
            ));
        }
        match &self.allow {
            None => Ok(AllowList::anyone()),
            Some(list) => AllowList::parse(list),
        }
    }

    /// What the source says at start, once bound to `local`: who can reach
    /// it, who it takes input from, whether live parameters are on.
    pub fn exposure(&self, local: SocketAddr, allow: &AllowList) -> String {
        let params = match (self.transport, self.params) {
            (Transport::Osc, true) => "live parameters on",
            (Transport::Osc, false) => "live parameters off (--live-params, or `params = true` in a sources file)",
            _ => "no live parameters (OSC carries them)",
        };
        format!("{}; from {}; {params}", access::reach(local), allow.describe())
    }

    pub fn display_name(&self) -> String {
        self.name.clone().unwrap_or_else(|| format!("{:?} {}", self.transport, self.address).to_lowercase())
    }
}

/// `:PORT` means every interface.
pub fn bind_address(a: &str) -> io::Result<SocketAddr> {
    let full = if a.starts_with(':') { format!("0.0.0.0{a}") } else { a.to_string() };
    full.to_socket_addrs()?
        .next()
        .ok_or_else(|| io::Error::new(io::ErrorKind::InvalidInput, format!("no address in `{a}`")))
}

/// A frame as the receiving thread publishes it: calibrated, sorted by id.
#[derive(Debug, Clone)]
pub struct Published {
    /// Count of frames published before this one.
    pub seq: u64,
    pub received_at: Instant,
    /// The sender's frame number, if it sent one.
    pub number: Option<u32>,
    pub markers: Vec<Marker>,
}

/// A source's calibration as its receiving thread applies it: the mapping
/// and the markers' parameter table.
#[derive(Debug, Clone, Default)]
struct Calibration {
    mapping: Mapping,
    table: MarkerTable,
}

/// Changes a running source's calibration in place (the app's sources
/// panel): no restart, so the port, the counters and the frame numbering
/// stay, and no frame is lost.
#[derive(Clone)]
pub struct Calibrator(Arc<arc_swap::ArcSwap<Calibration>>);

impl Calibrator {
    /// Check and apply a spec's mapping and marker tables; the source keeps
    /// its old calibration when they are refused.
    pub fn set(&self, spec: &SourceSpec) -> Result<(), String> {
        spec.mapping.validate()?;
        let table = MarkerTable::new(&spec.markers, &spec.marker)?;
        self.0.store(Arc::new(Calibration { mapping: spec.mapping.clone(), table }));
        Ok(())
    }
}

/// A running network source.
pub struct LiveSource {
    pub name: String,
    /// The local address it listens on (the port is known even when `:0` was asked).
    pub local: SocketAddr,
    /// Who can reach it, who it takes input from, whether live parameters
    /// are on: the line a front end shows at start ([`SourceSpec::exposure`]).
    pub exposure: String,
    calibration: Calibrator,
    counters: Arc<Counters>,
    inbox: Arc<ArcSwapOption<Published>>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
    timing: Timing,
    /// How long a silence lets the last frame's markers go (`None`: never).
    silence: Option<Duration>,
    newest: Option<Arc<Published>>,
    before: Option<Arc<Published>>,
    /// The frame that was the newest at a reset, not to be taken again.
    forgotten: Option<u64>,
}

/// What a source's receiving threads share: the checks before parsing, the
/// calibration, the counters and the inbox. A TCP source runs one thread
/// per connected sender, each with its own [`Sequences`].
struct Receiver {
    name: String,
    allow: AllowList,
    calibration: Calibrator,
    counters: Arc<Counters>,
    inbox: Arc<ArcSwapOption<Published>>,
    /// Where this source's `/phyxel/param` changes go: `None` when the run
    /// takes none, or this source does not enable them.
    tuning: Option<Arc<Tuning>>,
    /// Whether the source enables live parameters (the refusal says how to).
    params_on: bool,
    tap: Option<SyncSender<Arc<Published>>>,
    published: AtomicU64,
}

/// One numbering per stream of a sender (docs/sources.md#frame-numbers).
type Sequences = [Sequence; Stream::COUNT];

/// Options shared by every source of a run.
#[derive(Clone, Default)]
pub struct Shared {
    /// Where TUIO's unit square lands (the grid's extent).
    pub tuio_area: Option<Area>,
    /// Where `/phyxel/param/...` changes go, from the sources that enable
    /// them (`params`); without it they are refused.
    pub tuning: Option<Arc<Tuning>>,
    /// Every published frame is also offered here (a recorder); a full channel drops it, counted.
    pub tap: Option<SyncSender<Arc<Published>>>,
    /// A datagram source's socket and receive thread as the kernel makes
    /// them — its default buffer, an ordinary priority — instead of sized for
    /// a busy machine (docs/sources.md#under-load): what `phyxel bench
    /// --under-load` compares with.
    pub kernel_defaults: bool,
}

const POLL: Duration = Duration::from_millis(50);

/// The most TCP senders one source serves at once; the next is refused at
/// once, with a log line (never queued behind a silent one).
pub const MAX_CONNECTIONS: usize = 16;

/// How long a TCP sender may go without a complete frame when `silence` is 0
/// (hold forever): its markers stay, its place is freed.
pub const IDLE_CONNECTION: Duration = Duration::from_secs(60);

/// The most `/phyxel/param` changes one OSC packet may carry; the rest are refused, counted.
pub const MAX_PARAMS_PER_PACKET: usize = 64;

impl LiveSource {
    pub fn start(spec: &SourceSpec, shared: &Shared) -> io::Result<LiveSource> {
        let invalid = |e: String| io::Error::new(io::ErrorKind::InvalidInput, e);
        let calibration = Calibrator(Arc::new(arc_swap::ArcSwap::from_pointee(Calibration::default())));
        calibration.set(spec).map_err(invalid)?;
        let allow = spec.allow_list().map_err(invalid)?;
        let addr = bind_address(&spec.address)?;
        let name = spec.display_name();
        let counters = Arc::new(Counters::default());
        let inbox = Arc::new(ArcSwapOption::empty());
        let stop = Arc::new(AtomicBool::new(false));
        let rx = Arc::new(Receiver {
            name: name.clone(),
            allow: allow.clone(),
            calibration: calibration.clone(),
            counters: counters.clone(),
            inbox: inbox.clone(),
            tuning: shared.tuning.clone().filter(|_| spec.params),
            params_on: spec.params,
            tap: shared.tap.clone(),
            published: AtomicU64::new(0),
        });
        let s = stop.clone();
        let order = spec.order;
        let silence = (spec.silence > 0.0).then(|| Duration::from_secs_f64(spec.silence));
        let err = |e: io::Error| {
            // the resolved address only where it says more than the one given
            let resolved = if addr.to_string() == spec.address { String::new() } else { format!(" ({addr})") };
            io::Error::new(e.kind(), format!("cannot listen on {}{resolved}: {e}", spec.address))
        };
        let (local, thread) = match spec.transport {
            Transport::Udp | Transport::Osc => {
                let asked = if shared.kernel_defaults { 0 } else { socket::RECEIVE_BUFFER };
                let raise = !shared.kernel_defaults;
                let (sock, granted) = socket::bind_datagrams(addr, asked).map_err(err)?;
                sock.set_read_timeout(Some(POLL))?;
                let local = sock.local_addr()?;
                if let Some(why) = socket::shortfall(asked, granted) {
                    tracing::warn!("{name}: {why}");
                }
                let osc = spec.transport == Transport::Osc;
                let area = shared.tuio_area.unwrap_or(([0.0, 0.0], [1.0, 1.0]));
                let t = std::thread::Builder::new().name(format!("phyxel-source-{local}")).spawn(move || {
                    if raise {
                        socket::raise_priority();
                    }
                    rx.run_datagrams(sock, order, osc.then(|| OscReader::new(area)), &s)
                })?;
                (local, t)
            }
            Transport::Tcp => {
                let l = TcpListener::bind(addr).map_err(err)?;
                l.set_nonblocking(true)?;
                let local = l.local_addr()?;
                let t = std::thread::Builder::new()
                    .name(format!("phyxel-source-{local}"))
                    .spawn(move || rx.run_stream(l, order, silence.unwrap_or(IDLE_CONNECTION), &s))?;
                (local, t)
            }
        };
        Ok(LiveSource {
            name,
            local,
            exposure: spec.exposure(local, &allow),
            calibration,
            counters,
            inbox,
            stop,
            thread: Some(thread),
            timing: spec.timing,
            silence,
            newest: None,
            before: None,
            forgotten: None,
        })
    }

    pub fn counters(&self) -> &Arc<Counters> {
        &self.counters
    }

    /// A handle that changes this source's calibration while it runs.
    pub fn calibrator(&self) -> Calibrator {
        self.calibration.clone()
    }

    pub fn stats(&self) -> SourceStats {
        self.counters.snapshot(&self.name, &self.local.to_string())
    }

    /// The newest frame published, if any (without taking it).
    pub fn peek(&self) -> Option<Arc<Published>> {
        self.inbox.load_full()
    }
}

impl Drop for LiveSource {
    fn drop(&mut self) {
        self.stop.store(true, Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

impl MarkerSource for LiveSource {
    /// The newest complete frame, never waiting; `t` is not used: a live
    /// source is in wall-clock time.
    fn markers_at(&mut self, _t: f64, out: &mut Vec<Marker>) {
        out.clear();
        let current = self.inbox.load();
        if let Some(p) = current.as_ref().filter(|p| Some(p.seq) != self.forgotten) {
            if self.newest.as_ref().is_none_or(|n| n.seq != p.seq) {
                self.counters.taken.fetch_add(1, Relaxed);
                self.before = self.newest.replace(p.clone());
            }
        }
        let Some(newest) = &self.newest else { return };
        if self.silence.is_some_and(|s| newest.received_at.elapsed() > s) {
            return; // the sender went quiet: its markers are let go
        }
        match (self.timing, &self.before) {
            (Timing::Interpolate, Some(before)) => {
                let span = newest.received_at.duration_since(before.received_at).as_secs_f32();
                let alpha = if span > 0.0 { newest.received_at.elapsed().as_secs_f32() / span } else { 1.0 };
                super::interpolate(&before.markers, &newest.markers, alpha.clamp(0.0, 1.0), out);
            }
            _ => out.extend_from_slice(&newest.markers),
        }
    }

    fn forget(&mut self) {
        // the frame in the inbox now is passed over: only a newer one presses
        self.forgotten = self.inbox.load().as_ref().map(|p| p.seq);
        self.newest = None;
        self.before = None;
    }
}

/// Gives a TCP connection's place back when its thread ends, however it ends.
struct Place(Arc<AtomicUsize>);

impl Drop for Place {
    fn drop(&mut self) {
        self.0.fetch_sub(1, Relaxed);
    }
}

impl Receiver {
    /// Whether `peer` may send; if not, the input is counted and named in a
    /// (rate-limited) warning, and nothing of it is read.
    fn admits(&self, peer: &SocketAddr, what: &str) -> bool {
        if self.allow.admits(peer.ip()) {
            return true;
        }
        self.counters.not_allowed.fetch_add(1, Relaxed);
        self.counters.warn(
            &self.name,
            format_args!("dropped {what} from {}: not in the allow list ({})", peer.ip(), self.allow.describe()),
        );
        false
    }

    fn run_datagrams(&self, sock: UdpSocket, order: ByteOrder, mut osc: Option<OscReader>, stop: &AtomicBool) {
        let mut buf = vec![0u8; 65_536];
        let mut events = Vec::new();
        let mut seqs = Sequences::default();
        let what = if osc.is_some() { "an OSC packet" } else { "a datagram" };
        while !stop.load(Relaxed) {
            let (n, peer) = match sock.recv_from(&mut buf) {
                Ok(r) => r,
                Err(e) if matches!(e.kind(), io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut) => continue,
                Err(e) => {
                    self.counters.warn(&self.name, format_args!("receive error: {e}"));
                    std::thread::sleep(POLL);
                    continue;
                }
            };
            if !self.admits(&peer, what) {
                continue;
            }
            let bytes = &buf[..n];
            match &mut osc {
                None => match udp::decode(bytes, order) {
                    Ok(f) => self.frame(&mut seqs, f),
                    Err(why) => self.refuse(why, 1, &peer.to_string()),
                },
                Some(reader) => {
                    events.clear();
                    reader.datagram(bytes, &mut events);
                    let mut params = 0;
                    for e in events.drain(..) {
                        match e {
                            Ok(OscEvent::Frame(f)) => self.frame(&mut seqs, f),
                            Ok(OscEvent::Param { name, value }) => {
                                params += 1;
                                if params <= MAX_PARAMS_PER_PACKET {
                                    self.param(&name, value)
                                } else {
                                    self.refuse_param(format_args!(
                                        "more than {MAX_PARAMS_PER_PACKET} parameter changes in one packet from {peer}"
                                    ))
                                }
                            }
                            Err(why) => self.refuse(why, 1, &peer.to_string()),
                        }
                    }
                }
            }
        }
    }

    /// Accept senders, each served on its own thread with its own frame
    /// numbering, at most [`MAX_CONNECTIONS`] at once; one that sends no
    /// complete frame for `idle` is disconnected.
    fn run_stream(self: Arc<Self>, l: TcpListener, order: ByteOrder, idle: Duration, stop: &Arc<AtomicBool>) {
        let connected = Arc::new(AtomicUsize::new(0));
        let mut served = Vec::new();
        while !stop.load(Relaxed) {
            let (conn, peer) = match l.accept() {
                Ok(c) => c,
                Err(e) if e.kind() == io::ErrorKind::WouldBlock => {
                    std::thread::sleep(POLL);
                    continue;
                }
                Err(e) => {
                    self.counters.warn(&self.name, format_args!("accept error: {e}"));
                    std::thread::sleep(POLL);
                    continue;
                }
            };
            if !self.admits(&peer, "a connection") {
                continue; // dropped: the connection closes
            }
            if connected.load(Relaxed) >= MAX_CONNECTIONS {
                self.counters.connections_refused.fetch_add(1, Relaxed);
                self.counters.warn(
                    &self.name,
                    format_args!("refused a connection from {peer}: {MAX_CONNECTIONS} senders are connected, the most a source serves"),
                );
                continue;
            }
            connected.fetch_add(1, Relaxed);
            let place = Place(connected.clone());
            let (rx, stop) = (self.clone(), stop.clone());
            let spawned = std::thread::Builder::new()
                .name(format!("phyxel-source-{peer}"))
                .spawn(move || rx.serve(conn, peer, order, idle, &stop, place));
            match spawned {
                Ok(t) => served.push(t),
                Err(e) => self.counters.warn(&self.name, format_args!("cannot serve {peer}: {e}")),
            }
            served.retain(|t: &JoinHandle<()>| !t.is_finished());
        }
        for t in served {
            let _ = t.join();
        }
    }

    /// One TCP sender: its bytes through its own reader, until it closes,
    /// fails, goes silent past `idle` or the source stops.
    fn serve(
        &self,
        mut conn: TcpStream,
        peer: SocketAddr,
        order: ByteOrder,
        idle: Duration,
        stop: &AtomicBool,
        _place: Place,
    ) {
        tracing::info!("{}: connection from {peer}", self.name);
        let _ = conn.set_nonblocking(false);
        let _ = conn.set_read_timeout(Some(POLL));
        let mut buf = vec![0u8; 65_536];
        let mut reader = StreamReader::new(order);
        // a new connection is a new sender: its frame numbers start afresh
        let mut seqs = Sequences::default();
        let mut last_frame = Instant::now();
        while !stop.load(Relaxed) {
            match conn.read(&mut buf) {
                Ok(0) => break,
                Ok(n) => {
                    reader.push(&buf[..n]);
                    while let Some(item) = reader.next_item() {
                        match item {
                            StreamItem::Frame(f) => {
                                last_frame = Instant::now();
                                self.frame(&mut seqs, f)
                            }
                            StreamItem::Invalid(why, n) => self.refuse(why, n as u64, &peer.to_string()),
                        }
                    }
                }
                Err(e) if matches!(e.kind(), io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut) => {}
                Err(e) => {
                    self.counters.warn(&self.name, format_args!("connection from {peer} lost: {e}"));
                    break;
                }
            }
            if last_frame.elapsed() > idle {
                tracing::info!(
                    "{}: disconnected {peer}: no complete frame for {:.1} s, its place is free",
                    self.name,
                    idle.as_secs_f64()
                );
                break;
            }
        }
    }

    fn refuse(&self, why: Invalid, n: u64, peer: &str) {
        self.counters.invalid(why, n);
        self.counters.warn(&self.name, format_args!("refused input from {peer}: {why}"));
    }

    fn refuse_param(&self, why: std::fmt::Arguments) {
        self.counters.params_refused.fetch_add(1, Relaxed);
        self.counters.warn(&self.name, format_args!("parameter refused: {why}"));
    }

    fn param(&self, name: &str, value: f64) {
        let r = match &self.tuning {
            Some(t) => t.apply(name, value).map_err(|e| e.to_string()),
            None if !self.params_on => Err(format!(
                "{name}: live parameters are off for this source (--live-params, or `params = true` in its sources file, turns them on)"
            )),
            None => Err("this run takes no live parameters".to_string()),
        };
        match r {
            Ok(()) => {
                self.counters.params_applied.fetch_add(1, Relaxed);
                tracing::info!("{}: {name} = {value}", self.name);
            }
            Err(e) => self.refuse_param(format_args!("{e}")),
        }
    }

    fn frame(&self, seqs: &mut Sequences, mut f: MarkerFrame) {
        if let Some(n) = f.number {
            match seqs[f.stream.index()].judge(n) {
                Verdict::Late => {
                    self.counters.out_of_order.fetch_add(1, Relaxed);
                    return;
                }
                Verdict::Take { lost } => {
                    self.counters.lost.fetch_add(lost as u64, Relaxed);
                }
                Verdict::Restart => {
                    tracing::info!("{}: the sender restarted its frame numbers at {n}", self.name);
                }
            }
        }
        let cal = self.calibration.0.load();
        if !cal.table.is_empty() {
            // by the ids as sent, before the mapping renumbers them
            f.markers.iter_mut().for_each(|m| cal.table.apply(m));
        }
        let mut markers: Vec<Marker> = if cal.mapping.is_identity() {
            f.markers
        } else {
            f.markers.iter().map(|m| cal.mapping.apply(m)).collect()
        };
        markers.sort_by_key(|m| m.id);
        if markers.windows(2).any(|w| w[0].id == w[1].id) {
            // only a remapping can get here: two ids mapped onto one
            self.counters.invalid(Invalid::DuplicateId, 1);
            self.counters.warn(&self.name, format_args!("the id mapping sends two markers of one frame to one id"));
            return;
        }
        self.counters.frame_arrived(markers.len());
        let seq = self.published.fetch_add(1, Relaxed);
        let p = Arc::new(Published { seq, received_at: Instant::now(), number: f.number, markers });
        if let Some(tap) = &self.tap {
            if let Err(TrySendError::Full(_)) = tap.try_send(p.clone()) {
                self.counters.dropped_by_recorder.fetch_add(1, Relaxed);
            }
        }
        self.inbox.store(Some(p));
    }
}
