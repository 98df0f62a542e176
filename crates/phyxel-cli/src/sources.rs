//! `phyxel send`, `record` and `listen`: the marker sources on the command line.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering::Relaxed};
use std::sync::{mpsc, Arc};
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use clap::{ArgGroup, Args, ValueEnum};
use indicatif::{ProgressBar, ProgressStyle};

use phyxel::markers::MarkerSource;
use phyxel::model::Coefficients;
use phyxel::output::FrameWriter;
use phyxel::pipeline::Run;
use phyxel::{Backend, CpuSimulation, Marker};
use phyxel_io::record::Recorder;
use phyxel_io::send::{self, SendOptions, Wire};
use phyxel_io::source::{
    Counters, LiveSource, Mapping, Merge, Shared, SourceSpec, SourceStats, Timing, Transport, Tuning,
};
use phyxel_io::wire::udp::ByteOrder;

/// Set by Ctrl-C or a termination signal: long commands stop cleanly, files complete.
pub fn stop_flag() -> Arc<AtomicBool> {
    static FLAG: std::sync::OnceLock<Arc<AtomicBool>> = std::sync::OnceLock::new();
    FLAG.get_or_init(|| {
        let f = Arc::new(AtomicBool::new(false));
        let g = f.clone();
        if let Err(e) = ctrlc::set_handler(move || g.store(true, Relaxed)) {
            tracing::warn!("cannot catch Ctrl-C: {e}");
        }
        f
    })
    .clone()
}

#[derive(Clone, Copy, ValueEnum)]
pub enum Order {
    Auto,
    Little,
    Big,
}

impl From<Order> for ByteOrder {
    fn from(o: Order) -> ByteOrder {
        match o {
            Order::Auto => ByteOrder::Auto,
            Order::Little => ByteOrder::Little,
            Order::Big => ByteOrder::Big,
        }
    }
}

#[derive(Args)]
#[command(group(ArgGroup::new("to").required(true).args(["udp", "osc", "tcp"])))]
pub struct SendArgs {
    /// A motion file: .gms or .csv (`t,id,x,y[,z]`).
    file: PathBuf,
    /// Send the paper's UDP frames to HOST:PORT.
    #[arg(long, value_name = "HOST:PORT")]
    udp: Option<String>,
    /// Send OSC bundles (/phyxel/frame + /phyxel/marker) to HOST:PORT.
    #[arg(long, value_name = "HOST:PORT")]
    osc: Option<String>,
    /// Send the frames as a TCP byte stream to HOST:PORT.
    #[arg(long, value_name = "HOST:PORT")]
    tcp: Option<String>,
    /// Frames per second (default: the file's own timing).
    #[arg(long, value_parser = crate::positive_number, value_name = "HZ")]
    rate: Option<f64>,
    /// Start again at the end, until Ctrl-C.
    #[arg(long = "loop")]
    looped: bool,
    /// Send 3D frames (flag 0xFFFFFFFE), even if the file is 2D (z = 0).
    #[arg(long = "3d")]
    three_d: bool,
    /// Big-endian words instead of little-endian.
    #[arg(long)]
    big_endian: bool,
}

pub fn send_cmd(a: SendArgs) -> Result<()> {
    let mut store = phyxel_io::open_motion(&a.file)?;
    let (wire, target) = match (&a.udp, &a.osc, &a.tcp) {
        (Some(t), _, _) => (Wire::Udp, t),
        (_, Some(t), _) => (Wire::Osc, t),
        (_, _, Some(t)) => (Wire::Tcp, t),
        _ => unreachable!("clap requires one"),
    };
    let n = store.frame_count();
    if n == 0 {
        bail!("{}: the file holds no frames", a.file.display());
    }
    let rate = a.rate.or_else(|| store.rate());
    println!(
        "phyxel send: {} ({n} frames{}) to {target} as {}{}",
        a.file.display(),
        rate.map(|r| format!(" at {r} Hz")).unwrap_or_else(|| " at the file's times".into()),
        match wire {
            Wire::Udp => "UDP frames",
            Wire::Osc => "OSC bundles",
            Wire::Tcp => "a TCP stream",
        },
        if a.looped { ", looping (Ctrl-C stops)" } else { "" }
    );
    let bar = if a.looped { ProgressBar::new_spinner() } else { ProgressBar::new(n) };
    bar.set_style(
        ProgressStyle::with_template("{bar:40.cyan/blue} {pos}/{len} frames  {per_sec}  eta {eta}")
            .unwrap()
            .progress_chars("█▉▊▋▌▍▎▏ "),
    );
    let opts = SendOptions {
        wire,
        rate: a.rate,
        looped: a.looped,
        three_d: a.three_d.then_some(true),
        big_endian: a.big_endian,
    };
    let stop = stop_flag();
    let r = send::send(store.as_mut(), target, &opts, &stop, &mut |k| {
        if k % 16 == 0 {
            bar.set_position(k)
        }
    })?;
    bar.finish_and_clear();
    println!(
        "sent {} frames ({} bytes) in {:.2} s: {:.0} frames/s; latest frame {:.2} ms behind its time",
        r.frames,
        r.bytes,
        r.seconds,
        r.frames as f64 / r.seconds.max(1e-9),
        r.max_late_s * 1e3
    );
    if r.params_dropped > 0 {
        eprintln!(
            "warning: {} frames had markers with their own parameters (radius, stiffness, …), which the paper's \
             frames cannot carry: they were sent as positions only; send with --osc to keep them",
            r.params_dropped
        );
    }
    Ok(())
}

/// The listening side's shared options: where, how, with what calibration.
#[derive(Args)]
pub struct SourceArgs {
    /// Listen for the paper's UDP frames on ADDR (`:PORT` for every interface). Repeatable.
    #[arg(long, value_name = "ADDR")]
    udp: Vec<String>,
    /// Listen for OSC (/phyxel/..., TUIO /tuio/2Dcur) on ADDR. Repeatable.
    #[arg(long, value_name = "ADDR")]
    osc: Vec<String>,
    /// Accept a TCP byte stream of frames on ADDR. Repeatable.
    #[arg(long, value_name = "ADDR")]
    tcp: Vec<String>,
    /// Sources from a TOML file (`[[source]]` tables with per-source calibration; see docs/sources.md).
    #[arg(long, value_name = "FILE.toml")]
    sources: Option<PathBuf>,
    /// Byte order of UDP/TCP frames.
    #[arg(long, value_enum, default_value_t = Order::Auto)]
    order: Order,
    /// Interpolate positions between frames instead of holding the newest.
    #[arg(long)]
    interpolate: bool,
    /// Multiply incoming x and y (and z) by S.
    #[arg(long, value_parser = crate::scale_factor, value_name = "S", default_value_t = 1.0)]
    scale: f32,
    /// Add X,Y to incoming positions (after scaling).
    #[arg(long, value_name = "X,Y", value_parser = parse_pair)]
    offset: Option<[f32; 2]>,
    /// Exchange incoming x and y.
    #[arg(long)]
    swap_xy: bool,
    /// Negate incoming x.
    #[arg(long)]
    flip_x: bool,
    /// Negate incoming y.
    #[arg(long)]
    flip_y: bool,
    /// World height of incoming 2D markers (default: the model's 2D marker height).
    #[arg(long, value_name = "Z")]
    height: Option<f32>,
}

pub(crate) fn parse_pair(s: &str) -> Result<[f32; 2], String> {
    let (a, b) = s.split_once(',').ok_or_else(|| format!("expected X,Y, got `{s}`"))?;
    let p = |v: &str| v.trim().parse::<f32>().map_err(|_| format!("`{v}` is not a number"));
    Ok([p(a)?, p(b)?])
}

#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct SourcesFile {
    source: Vec<SourceSpec>,
}

impl SourceArgs {
    fn is_empty(&self) -> bool {
        self.udp.is_empty() && self.osc.is_empty() && self.tcp.is_empty() && self.sources.is_none()
    }

    fn specs(&self) -> Result<Vec<SourceSpec>> {
        let mapping = Mapping {
            swap_xy: self.swap_xy,
            flip_x: self.flip_x,
            flip_y: self.flip_y,
            scale: [self.scale; 3],
            offset: self.offset.map_or([0.0; 3], |o| [o[0], o[1], 0.0]),
            height: self.height,
            ..Mapping::default()
        };
        let mut out = Vec::new();
        for (t, list) in [(Transport::Udp, &self.udp), (Transport::Osc, &self.osc), (Transport::Tcp, &self.tcp)] {
            for a in list {
                let mut s = SourceSpec::new(t, a);
                s.order = self.order.into();
                s.timing = if self.interpolate { Timing::Interpolate } else { Timing::Hold };
                s.mapping = mapping.clone();
                out.push(s);
            }
        }
        if let Some(p) = &self.sources {
            let text = std::fs::read_to_string(p).with_context(|| format!("cannot read {}", p.display()))?;
            let f: SourcesFile = toml::from_str(&text).map_err(|e| {
                let line = e.span().map_or(1, |s| text[..s.start].matches('\n').count() + 1);
                anyhow::anyhow!("{}:{line}: {}", p.display(), e.message())
            })?;
            out.extend(f.source);
        }
        if out.is_empty() {
            bail!("no source: give --udp, --osc or --tcp ADDR (or --sources FILE.toml)");
        }
        Ok(out)
    }
}

/// A started source's name, address and counters (kept when the source itself goes into the merge).
struct Watched {
    name: String,
    address: String,
    counters: Arc<Counters>,
}

impl Watched {
    fn stats(&self) -> SourceStats {
        self.counters.snapshot(&self.name, &self.address)
    }
}

fn start_sources(specs: &[SourceSpec], shared: &Shared) -> Result<(Vec<LiveSource>, Vec<Watched>)> {
    let mut live = Vec::new();
    let mut watched = Vec::new();
    for s in specs {
        let l = LiveSource::start(s, shared).with_context(|| format!("source `{}`", s.display_name()))?;
        println!("listening: {} on {}", l.name, l.local);
        watched.push(Watched { name: l.name.clone(), address: l.local.to_string(), counters: l.counters().clone() });
        live.push(l);
    }
    std::io::stdout().flush().ok();
    Ok((live, watched))
}

#[derive(Args)]
pub struct RecordArgs {
    #[command(flatten)]
    sources: SourceArgs,
    /// The GMS file to write.
    #[arg(long, value_name = "FILE.gms")]
    out: PathBuf,
    /// Stop after S seconds (default: at Ctrl-C).
    #[arg(long, value_parser = crate::positive_number, value_name = "S")]
    seconds: Option<f64>,
    /// Channels to reserve for markers that appear after the first frame.
    #[arg(long, default_value_t = 64)]
    slots: usize,
    /// Frequency written in the file (default: measured from the arrivals).
    #[arg(long, value_parser = crate::positive_number, value_name = "HZ")]
    rate: Option<f64>,
    /// Write the markers' own parameters (radius, stiffness, viscosity, flattening) as tracks
    /// even if the first frame carries none (default: when the first frame does).
    #[arg(long)]
    parameters: bool,
}

pub fn record_cmd(a: RecordArgs) -> Result<()> {
    let specs = a.sources.specs()?;
    let (tx, rx) = mpsc::sync_channel(8192);
    let shared = Shared { tuio_area: None, tuning: None, tap: Some(tx) };
    let (live, watched) = start_sources(&specs, &shared)?;
    drop(shared);
    // the file is created (and so checked) before any traffic
    let mut rec = Recorder::new(&a.out, a.slots, a.rate)?.with_parameters(a.parameters);
    let stop = stop_flag();
    let start = Instant::now();
    let bar = ProgressBar::new_spinner();
    bar.set_style(ProgressStyle::with_template("{spinner} recording {msg}").unwrap());
    let mut last_tick = Instant::now();
    println!(
        "recording into {}{} — Ctrl-C stops",
        a.out.display(),
        a.seconds.map(|s| format!(" for {s} s")).unwrap_or_default()
    );
    while !stop.load(Relaxed) && a.seconds.is_none_or(|s| start.elapsed().as_secs_f64() < s) {
        match rx.recv_timeout(Duration::from_millis(50)) {
            Ok(p) => rec.push(&p.markers, p.received_at)?,
            Err(mpsc::RecvTimeoutError::Timeout) => rec.idle()?,
            Err(mpsc::RecvTimeoutError::Disconnected) => break,
        }
        if last_tick.elapsed() > Duration::from_millis(200) {
            let s: Vec<SourceStats> = watched.iter().map(Watched::stats).collect();
            bar.set_message(format!(
                "{} frames, {} markers, invalid {}, lost {}",
                rec.frames(),
                s.iter().map(|s| s.markers).sum::<u64>(),
                s.iter().map(|s| s.invalid).sum::<u64>(),
                s.iter().map(|s| s.lost).sum::<u64>()
            ));
            bar.tick();
            last_tick = Instant::now();
        }
    }
    drop(live);
    // frames still queued when the sources stopped
    while let Ok(p) = rx.try_recv() {
        rec.push(&p.markers, p.received_at)?;
    }
    bar.finish_and_clear();
    let (unrecorded, unrecorded_params) = (rec.unrecorded, rec.unrecorded_params);
    let n = rec.finish()?;
    println!("recorded {n} frames into {}", a.out.display());
    if unrecorded > 0 {
        eprintln!(
            "warning: {unrecorded} marker positions found no free channel and were left out (pass a larger --slots)"
        );
    }
    if unrecorded_params > 0 {
        eprintln!(
            "warning: {unrecorded_params} markers sent their own parameters after a first frame without any; \
             the file has no parameter tracks, so those were left out (their positions are recorded; \
             pass --parameters)"
        );
    }
    for w in &watched {
        print_source_summary(&w.stats());
    }
    Ok(())
}

fn print_source_summary(s: &SourceStats) {
    let reasons: Vec<String> = s.invalid_by_reason.iter().map(|(k, v)| format!("{k} {v}")).collect();
    println!(
        "{} ({}): {} frames received, {} taken, {} invalid{}, {} lost, {} out of order, {} params applied, {} refused",
        s.name,
        s.address,
        s.received,
        s.taken,
        s.invalid,
        if reasons.is_empty() { String::new() } else { format!(" ({})", reasons.join(", ")) },
        s.lost,
        s.out_of_order,
        s.params_applied,
        s.params_refused
    );
}

#[derive(Args)]
pub struct ListenArgs {
    #[command(flatten)]
    sources: SourceArgs,
    /// A built-in preset name or a TOML file [default: ripples, or the paired preset of --upstream's scene].
    #[arg(long)]
    preset: Option<String>,
    /// Also (or only) take markers from an upstream scene (smoke, boats, …) running in this
    /// process on its own thread, in real time.
    #[arg(long, value_name = "SCENE")]
    upstream: Option<String>,
    /// With --upstream: the scene's gesture from OSC on ADDR (`/phyxel/gesture x y [z]`).
    #[arg(long, value_name = "ADDR", requires = "upstream")]
    gesture_osc: Option<String>,
    /// Grid size WxH overriding the preset's.
    #[arg(long, value_name = "WxH", value_parser = crate::parse_grid)]
    grid: Option<[usize; 2]>,
    /// Stop after S seconds (default: at Ctrl-C).
    #[arg(long, value_parser = crate::positive_number, value_name = "S")]
    seconds: Option<f64>,
    /// Write deformation frames into DIR.
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// With --out: a frame every K steps.
    #[arg(long, value_name = "K", default_value_t = 100)]
    every: u64,
    /// With --out: the frame format.
    #[arg(long, value_enum, default_value_t = crate::Format::Png)]
    format: crate::Format,
    /// Write the final stats (and the stats of every second) as JSON.
    #[arg(long, value_name = "FILE")]
    stats_json: Option<PathBuf>,
    /// Log the markers each step took, as CSV `t,id,x,y[,z]` (a row set whenever they change).
    #[arg(long, value_name = "FILE.csv")]
    used_markers: Option<PathBuf>,
    /// Step as fast as possible instead of in real time at the model's time step.
    #[arg(long)]
    fast: bool,
    /// Worker threads (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
    /// Simulation backend: a hardware GPU if there is one (auto), the CPU, or the GPU.
    #[arg(long, value_enum, default_value_t = crate::backend::Choice::Auto)]
    backend: crate::backend::Choice,
    /// Run even if the model is unstable.
    #[arg(long)]
    force: bool,
}

#[derive(serde::Serialize)]
struct Tick {
    t: f64,
    steps_per_s: f64,
    frames_per_s: f64,
    markers: u64,
    invalid: u64,
    lost: u64,
}

pub fn listen_cmd(a: ListenArgs) -> Result<()> {
    let scene = a.upstream.as_deref().map(phyxel_upstream::scenes::resolve).transpose()?;
    let preset = crate::preset_for(a.preset.as_deref(), scene.as_ref());
    let (model, source, coef) = crate::load_checked(&preset, a.grid, a.force)?;
    let specs = if scene.is_some() && a.sources.is_empty() { Vec::new() } else { a.sources.specs()? };
    let tuning = Arc::new(Tuning::new(model.clone(), source.clone()));
    let extent = model.grid.extent();
    let shared = Shared { tuio_area: Some((model.grid.origin, extent)), tuning: Some(tuning.clone()), tap: None };
    let (live, watched) = start_sources(&specs, &shared)?;
    let mut boxed: Vec<Box<dyn MarkerSource + Send>> =
        live.into_iter().map(|l| Box::new(l) as Box<dyn MarkerSource + Send>).collect();
    if let Some(sc) = &scene {
        let gesture = crate::upstream::gesture_input(a.gesture_osc.as_deref(), None)?;
        let engine = phyxel_upstream::Engine::new(sc)?;
        println!("upstream: {} on its own thread at {:.0} steps/s", sc.name, 1.0 / engine.time_step());
        boxed.push(Box::new(phyxel_upstream::run::Threaded::start(engine, gesture)?));
    }
    let tech = coef.tech;
    let mut writer = match &a.out {
        Some(dir) => Some(
            FrameWriter::new(dir, a.format.into(), coef.width(), coef.height(), &model.name)?
                .with_range(model.preview.range)
                .keep_previews(false),
        ),
        None => None,
    };
    // every output is opened (and so checked) before the first step
    let mut used = match &a.used_markers {
        Some(p) => {
            let mut w = BufWriter::new(File::create(p).with_context(|| format!("cannot create {}", p.display()))?);
            writeln!(w, "{}", phyxel::markers::csv::FULL_HEADER)?;
            Some(w)
        }
        None => None,
    };
    let stats_file = match &a.stats_json {
        Some(p) => Some((p, File::create(p).with_context(|| format!("cannot create {}", p.display()))?)),
        None => None,
    };
    let sim = crate::backend::make(a.backend, coef, a.threads)?;
    println!(
        "phyxel listen: {} ({}×{} phyxels, {}), {} at {} steps/s{}",
        model.name,
        model.grid.width(),
        model.grid.height(),
        sim.describe(),
        if a.fast { "as fast as possible" } else { "real time" },
        (1.0 / tech).round(),
        a.seconds.map(|s| format!(", for {s} s")).unwrap_or_else(|| ", until Ctrl-C".into())
    );
    let mut run = Run::new(sim, Box::new(Merge::new(boxed)));
    let stop = stop_flag();
    let start = Instant::now();
    let mut epoch = (Instant::now(), 0u64);
    let mut logged: Vec<Marker> = Vec::new();
    let mut u = Vec::new();
    let mut ticks: Vec<Tick> = Vec::new();
    let mut last = (Instant::now(), 0u64, 0u64);
    let mut failure = None;
    loop {
        let elapsed = start.elapsed().as_secs_f64();
        if stop.load(Relaxed) || a.seconds.is_some_and(|s| elapsed >= s) {
            break;
        }
        if let Some(c) = tuning.take() {
            run.backend.set_coefficients(c)?;
        }
        // real time: step n is due at n·Tech after the epoch; a debt of more
        // than a quarter second is forgiven rather than paid in a burst
        let done = run.backend.steps_done();
        let due = epoch.1 + (epoch.0.elapsed().as_secs_f64() / tech) as u64;
        if !a.fast && done >= due {
            std::thread::sleep(Duration::from_secs_f64((tech * 0.5).min(0.001)));
        } else {
            if !a.fast && due - done > (0.25 / tech) as u64 {
                epoch = (Instant::now(), done);
            }
            if let Err(e) = run.advance() {
                failure = Some(e);
                break;
            }
            let n = run.backend.steps_done();
            if let Some(w) = &mut used {
                // every change, an emptied set and 2D/3D mixes included, with
                // every per-marker parameter: a replay takes what the run took
                if run.markers() != logged.as_slice() {
                    let t = (n - 1) as f64 * tech;
                    if run.markers().is_empty() {
                        writeln!(w, "{}", phyxel::markers::csv::empty_row(t))?;
                    }
                    for m in run.markers() {
                        writeln!(w, "{}", phyxel::markers::csv::full_row(t, m))?;
                    }
                    logged.clear();
                    logged.extend_from_slice(run.markers());
                }
            }
            if let Some(w) = &mut writer {
                if n % a.every.max(1) == 0 {
                    run.backend.read_deformation(&mut u);
                    w.write(&u, n, n as f64 * tech)?;
                }
            }
        }
        if last.0.elapsed() >= Duration::from_secs(1) {
            let s: Vec<SourceStats> = watched.iter().map(Watched::stats).collect();
            let dt = last.0.elapsed().as_secs_f64();
            let steps = run.backend.steps_done();
            let received: u64 = s.iter().map(|s| s.received).sum();
            let tick = Tick {
                t: start.elapsed().as_secs_f64(),
                steps_per_s: (steps - last.1) as f64 / dt,
                frames_per_s: (received - last.2) as f64 / dt,
                markers: run.markers().len() as u64,
                invalid: s.iter().map(|s| s.invalid).sum(),
                lost: s.iter().map(|s| s.lost).sum(),
            };
            println!(
                "[{:>5.1} s] {:>7.0} steps/s  {:>6.1} frames/s  {:>5} markers  invalid {}  lost {}",
                tick.t, tick.steps_per_s, tick.frames_per_s, tick.markers, tick.invalid, tick.lost
            );
            std::io::stdout().flush().ok();
            ticks.push(tick);
            last = (Instant::now(), steps, received);
        }
    }
    if let Some(w) = &mut used {
        w.flush()?;
    }
    let seconds = start.elapsed().as_secs_f64();
    let steps = run.backend.steps_done();
    let stats: Vec<SourceStats> = watched.iter().map(Watched::stats).collect();
    println!("done: {steps} steps in {seconds:.2} s ({:.0} steps/s)", steps as f64 / seconds.max(1e-9));
    for s in &stats {
        print_source_summary(s);
    }
    if let Some((p, mut file)) = stats_file {
        let json = serde_json::json!({
            "preset": model.name,
            "grid": [model.grid.width(), model.grid.height()],
            "seconds": seconds,
            "steps": steps,
            "steps_per_s": steps as f64 / seconds.max(1e-9),
            "sources": stats,
            "ticks": ticks,
        });
        file.write_all(serde_json::to_string_pretty(&json)?.as_bytes())
            .with_context(|| format!("cannot write {}", p.display()))?;
        println!("stats written to {}", p.display());
    }
    if let Some(e) = failure {
        bail!("{e}");
    }
    Ok(())
}

/// `phyxel bench --flood`: the simulation's steps/s with a quiet source and
/// while a flood of datagrams, half of them malformed, hits it.
pub fn flood_bench(grid: [usize; 2], threads: Option<usize>, datagrams: u64, markers: usize) -> Result<()> {
    let mut model = phyxel::bench::model(grid);
    model.paths.clear();
    let coef = Coefficients::new(&model, &phyxel::model::Source::BuiltIn("bench".into()))?;
    let src = LiveSource::start(&SourceSpec::new(Transport::Udp, "127.0.0.1:0"), &Shared::default())?;
    let (local, counters) = (src.local, src.counters().clone());
    let o = coef.placement.origin;
    let e = coef.placement.extent();
    let area = [o, [o[0] + e[0], o[1] + e[1]]];
    let sim = CpuSimulation::with_threads(coef, threads);
    println!(
        "phyxel bench --flood — {}×{} phyxels, {}; a UDP source on {local}, frames of {markers} markers",
        grid[0],
        grid[1],
        sim.describe()
    );
    let mut run = Run::new(sim, Box::new(src));
    // the same markers in both phases: one valid frame first
    phyxel_io::flood::flood(local, 1, markers, area)?;
    let t = Instant::now();
    while counters.received.load(Relaxed) == 0 && t.elapsed() < Duration::from_secs(2) {
        std::thread::sleep(Duration::from_millis(1));
    }
    let phase = |run: &mut Run<CpuSimulation>, until: &mut dyn FnMut() -> bool| -> Result<(f64, f64)> {
        let t0 = Instant::now();
        let s0 = run.backend.steps_done();
        let mut longest = 0.0f64;
        while !until() {
            let t = Instant::now();
            run.advance()?;
            longest = longest.max(t.elapsed().as_secs_f64());
        }
        Ok(((run.backend.steps_done() - s0) as f64 / t0.elapsed().as_secs_f64(), longest))
    };
    for _ in 0..20 {
        run.advance()?;
    }
    let t = Instant::now();
    let quiet = phase(&mut run, &mut || t.elapsed() > Duration::from_secs(2))?;
    let flooder = std::thread::spawn(move || phyxel_io::flood::flood(local, datagrams, markers, area));
    let t = Instant::now();
    let loud = phase(&mut run, &mut || flooder.is_finished() && t.elapsed() > Duration::from_millis(500))?;
    let report = flooder.join().expect("the flood thread")?;
    std::thread::sleep(Duration::from_millis(300)); // let the receiver drain its socket
    let s = counters.snapshot("udp", &local.to_string());
    let counted = s.received - 1 + s.invalid + s.out_of_order;
    println!(
        "flood: {} datagrams ({} malformed) sent in {:.2} s ({:.0}/s); {} not sent (socket full)",
        report.sent,
        report.malformed,
        report.seconds,
        report.sent as f64 / report.seconds.max(1e-9),
        report.send_errors
    );
    let reasons: Vec<String> = s.invalid_by_reason.iter().map(|(k, v)| format!("{k} {v}")).collect();
    println!(
        "source: {} valid frames, {} out of order (dropped), {} invalid ({}), {} dropped before reading (kernel buffer); {} lost in sequence",
        s.received - 1,
        s.out_of_order,
        s.invalid,
        reasons.join(", "),
        report.sent.saturating_sub(counted),
        s.lost
    );
    println!("(valid + out of order + invalid + dropped = the {} datagrams sent)", report.sent);
    println!("{:>12} {:>12} {:>16}", "", "steps/s", "longest step");
    println!("{:>12} {:>12.0} {:>13.2} ms", "quiet", quiet.0, quiet.1 * 1e3);
    println!("{:>12} {:>12.0} {:>13.2} ms", "flood", loud.0, loud.1 * 1e3);
    println!("the flood costs the simulation {:.0}% of its steps/s", 100.0 * (1.0 - loud.0 / quiet.0));
    Ok(())
}
