//! `phyxel listen`: a session fed by network sources (and an upstream
//! scene), in real time or as fast as possible, printing stats each second.

use std::fs::File;
use std::io::Write;
use std::path::PathBuf;
use std::sync::atomic::Ordering::Relaxed;
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use clap::Args;

use phyxel::coefficients::Coefficients;
use phyxel::pacing::Pacing;
use phyxel::Backend;
use phyxel_io::source::{LiveSource, Shared, SourceSpec, SourceStats, Transport};
use phyxel_session::{BackendChoice, MarkerLog, Placement, SceneClock, Session, SourceKind, StepError};

use crate::args::stop_flag;
use crate::source_args::{print_source_summary, SourceArgs, Watched};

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
    #[arg(long, value_name = "WxH", value_parser = crate::args::parse_grid)]
    grid: Option<[usize; 2]>,
    /// Stop after S seconds (default: at Ctrl-C).
    #[arg(long, value_parser = crate::args::positive_number, value_name = "S")]
    seconds: Option<f64>,
    /// Write deformation frames into DIR.
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// With --out: a frame every K steps.
    #[arg(long, value_name = "K", default_value_t = 100)]
    every: u64,
    /// With --out: the frame format.
    #[arg(long, value_enum, default_value_t = phyxel::output::FrameFormat::Png)]
    format: phyxel::output::FrameFormat,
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
    #[arg(long, value_enum, default_value_t = phyxel_session::BackendChoice::Auto)]
    backend: phyxel_session::BackendChoice,
    /// Run even if the model is unstable.
    #[arg(long)]
    force: bool,
    #[command(flatten)]
    outputs: crate::output_args::OutputArgs,
    #[command(flatten)]
    audio: crate::audio_args::AudioArgs,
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

impl Tick {
    /// The second's stats line, printed: steps and frames since `last`
    /// (when, steps, frames received), which it moves to now.
    fn print(watched: &[Watched], start: Instant, last: &mut (Instant, u64, u64), steps: u64, markers: usize) -> Tick {
        let s: Vec<SourceStats> = watched.iter().map(Watched::stats).collect();
        let dt = last.0.elapsed().as_secs_f64();
        let received: u64 = s.iter().map(|s| s.received).sum();
        let tick = Tick {
            t: start.elapsed().as_secs_f64(),
            steps_per_s: (steps - last.1) as f64 / dt,
            frames_per_s: (received - last.2) as f64 / dt,
            markers: markers as u64,
            invalid: s.iter().map(|s| s.invalid).sum(),
            lost: s.iter().map(|s| s.lost).sum(),
        };
        println!(
            "[{:>5.1} s] {:>7.0} steps/s  {:>6.1} frames/s  {:>5} markers  invalid {}  lost {}",
            tick.t, tick.steps_per_s, tick.frames_per_s, tick.markers, tick.invalid, tick.lost
        );
        std::io::stdout().flush().ok();
        *last = (Instant::now(), steps, received);
        tick
    }
}

pub fn listen_cmd(a: ListenArgs) -> Result<()> {
    phyxel_session::Placement::check_threads(a.threads).map_err(|e| anyhow::anyhow!("--threads: {e}"))?;
    let scene = a.upstream.as_deref().map(phyxel_upstream::scenes::resolve).transpose()?;
    let preset = phyxel_session::preset_for(a.preset.as_deref(), scene.as_ref());
    let loaded = phyxel_session::load(&preset, a.grid, a.force)?;
    if let Some(w) = &loaded.warning {
        eprintln!("warning: {w}");
    }
    let model = loaded.model.clone();
    let specs = if scene.is_some() && a.sources.is_empty() { Vec::new() } else { a.sources.specs()? };
    if loaded.volume.is_some() {
        return listen_volume(a, loaded, specs);
    }
    let placement = Placement::new(a.backend).with_threads(a.threads);
    let placement = if a.audio.wanted() { placement.for_listening() } else { placement };
    let mut session = Session::new(loaded.model, loaded.origin, loaded.coef, placement)?;
    let tech = session.coefficients().tech;
    // every source and output is opened (and so checked) before the first step
    let mut watched = Vec::new();
    for spec in &specs {
        let kind = SourceKind::Network { spec: spec.clone() };
        let h = session.add_source(&kind).with_context(|| format!("source `{}`", spec.display_name()))?;
        watched.push(Watched::listening(spec, &h));
    }
    std::io::stdout().flush().ok();
    if let (Some(sc), Some(name)) = (&scene, &a.upstream) {
        // the session's scene source: on its own thread in real time, or, when it
        // feels the coat, stepped with the paced simulation (one step at a
        // time, what its markers felt handed back); its gesture from OSC if asked
        let gesture = a.gesture_osc.as_deref().map(|addr| SourceSpec::new(Transport::Osc, addr));
        let clock = if sc.coupling.is_some() { SceneClock::Stepped } else { SceneClock::RealTime };
        let kind = SourceKind::Upstream { scene: name.clone(), clock, gesture };
        let h = session.add_source(&kind).with_context(|| format!("scene `{name}`"))?;
        let rate = 1.0 / phyxel_upstream::Engine::new(sc)?.time_step();
        match clock {
            SceneClock::RealTime => println!("upstream: {} on its own thread at {rate:.0} steps/s", sc.name),
            SceneClock::Stepped => println!("upstream: {} (coupled) stepped with the simulation", sc.name),
        }
        if let Some(l) = &h.local {
            println!("gesture: osc on {l}");
        }
    }
    a.outputs.start(&mut session)?;
    a.audio.start(&mut session)?;
    if let Some(dir) = &a.out {
        let rec = session.open_heights_recording(dir, a.format, a.every)?;
        session.record_heights(Some(rec))?;
    }
    if let Some(p) = &a.used_markers {
        session.log_markers(Some(MarkerLog::create(p)?));
    }
    let stats_file = match &a.stats_json {
        Some(p) => Some((p, File::create(p).with_context(|| format!("cannot create {}", p.display()))?)),
        None => None,
    };
    session.set_pacing(if a.fast { Pacing::AsFastAsPossible } else { Pacing::RealTime { speed: 1.0 } });
    println!(
        "phyxel listen: {} ({}×{} phyxels, {}), {} at {} steps/s{}",
        model.name,
        model.grid.width(),
        model.grid.height(),
        session.simulation().describe(),
        if a.fast { "as fast as possible" } else { "real time" },
        (1.0 / tech).round(),
        a.seconds.map(|s| format!(", for {s} s")).unwrap_or_else(|| ", until Ctrl-C".into())
    );
    let stop = stop_flag();
    let start = Instant::now();
    let mut ticks: Vec<Tick> = Vec::new();
    let mut last = (Instant::now(), 0u64, 0u64);
    let mut failure = None;
    loop {
        let elapsed = start.elapsed().as_secs_f64();
        if stop.load(Relaxed) || a.seconds.is_some_and(|s| elapsed >= s) {
            break;
        }
        match session.tick_or_wait(WAKE) {
            Ok(_) => {}
            Err(StepError::Diverged(e)) => {
                failure = Some(e);
                break;
            }
            Err(e) => bail!("{e}"),
        }
        if last.0.elapsed() >= Duration::from_secs(1) {
            ticks.push(Tick::print(&watched, start, &mut last, session.steps_done(), session.markers().len()));
            if let Some(line) = crate::audio_args::AudioArgs::live_line(&session) {
                println!("  {line}");
            }
        }
    }
    a.audio.finish(&mut session)?;
    session.finish_recording()?;
    let seconds = start.elapsed().as_secs_f64();
    let steps = session.steps_done();
    let stats: Vec<SourceStats> = watched.iter().map(Watched::stats).collect();
    println!("done: {steps} steps in {seconds:.2} s ({:.0} steps/s)", steps as f64 / seconds.max(1e-9));
    for s in &stats {
        print_source_summary(s);
    }
    crate::output_args::OutputArgs::report(&session);
    if let Some((p, mut file)) = stats_file {
        let json = serde_json::json!({
            "preset": model.name,
            "grid": [model.grid.width(), model.grid.height()],
            "seconds": seconds,
            "steps": steps,
            "steps_per_s": steps as f64 / seconds.max(1e-9),
            "backend": session.simulation().describe(),
            // the running model's live parameters at the end, the sources' changes included
            "parameters": phyxel::model::params::LIVE_PARAMS
                .iter()
                .filter_map(|p| Some((p.name, session.param(p.name)?)))
                .collect::<std::collections::BTreeMap<_, _>>(),
            "sources": stats,
            "outputs": session.outputs().iter().map(|o| {
                let c = o.counters();
                serde_json::json!({
                    "output": o.spec().describe(),
                    "sent": c.sent,
                    "dropped": c.dropped,
                    "errors": c.errors,
                    "last_error": c.last_error,
                })
            }).collect::<Vec<_>>(),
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

/// `phyxel listen` on a volume (docs/model.md#volumes-the-3d-dpcm): the
/// same network sources, upstream scene and pace as a coat's, through a
/// `VolumeSession`; with `--out` a frame of the top surface (or, with
/// `--format npy`, the whole block) at the first step past each K.
fn listen_volume(a: ListenArgs, loaded: phyxel_session::Loaded, specs: Vec<SourceSpec>) -> Result<()> {
    let origin = loaded.origin.clone();
    anyhow::ensure!(
        a.outputs.is_empty(),
        "{origin}: live outputs (--osc-out, --field-out, …) send a 2D coat; a volume writes its frames with --out"
    );
    anyhow::ensure!(
        !a.audio.wanted() && a.audio.listen.is_empty(),
        "{origin}: a volume is not heard yet: listening points (--audio, --audio-out, --listen) are a coat's"
    );
    anyhow::ensure!(
        a.used_markers.is_none(),
        "{origin}: --used-markers logs a coat's session; a volume's markers are its sources' (--stats-json counts them)"
    );
    let model = loaded.model.clone();
    let coef = loaded.volume.expect("a volume");
    let (w, h, d) = (coef.width(), coef.height(), coef.depth);
    let placement = Placement::new(a.backend).with_threads(a.threads);
    let mut session = phyxel_session::VolumeSession::new(model.clone(), origin.clone(), coef, placement)?;
    let tech = session.coefficients().layer.tech;
    let mut watched = Vec::new();
    for spec in &specs {
        let kind = SourceKind::Network { spec: spec.clone() };
        let h = session.add_source(&kind).with_context(|| format!("source `{}`", spec.display_name()))?;
        watched.push(Watched::listening(spec, &h));
    }
    if let Some(name) = &a.upstream {
        let gesture = a.gesture_osc.as_deref().map(|addr| SourceSpec::new(Transport::Osc, addr));
        let kind = SourceKind::Upstream { scene: name.clone(), clock: SceneClock::RealTime, gesture };
        session.add_source(&kind).with_context(|| format!("scene `{name}`"))?;
        println!("upstream: {name} on its own thread");
    }
    let mut writer = match &a.out {
        Some(dir) => Some(
            phyxel::output::FrameWriter::new(dir, a.format, w, h, &model.name)?
                .with_colormap(model.preview.colormap.unwrap_or_default())
                .with_range(model.preview.range),
        ),
        None => None,
    };
    let every = a.every.max(1);
    let (mut top, mut block) = (Vec::new(), Vec::new());
    let mut write = |session: &phyxel_session::VolumeSession| -> Result<()> {
        if let Some(writer) = writer.as_mut() {
            session.top_surface(&mut top);
            if a.format == phyxel::output::FrameFormat::Npy {
                session.displacement(&mut block);
            }
            let step = session.steps_done();
            writer.write_volume(&top, &block, d, step, step as f64 * tech)?;
        }
        Ok(())
    };
    write(&session)?;
    session.set_pacing(if a.fast { Pacing::AsFastAsPossible } else { Pacing::RealTime { speed: 1.0 } });
    println!(
        "phyxel listen: {} (a volume of {w}×{h}×{d} phyxels, {}), {} at {} steps/s{}",
        model.name,
        session.simulation().describe(),
        if a.fast { "as fast as possible" } else { "real time" },
        (1.0 / tech).round(),
        a.seconds.map(|s| format!(", for {s} s")).unwrap_or_else(|| ", until Ctrl-C".into())
    );
    std::io::stdout().flush().ok();
    let stop = stop_flag();
    let start = Instant::now();
    let mut ticks: Vec<Tick> = Vec::new();
    let mut last = (Instant::now(), 0u64, 0u64);
    let mut failure = None;
    let mut frames = 1u64;
    loop {
        if stop.load(Relaxed) || a.seconds.is_some_and(|s| start.elapsed().as_secs_f64() >= s) {
            break;
        }
        let before = session.steps_done();
        if let Err(e) = session.tick_or_wait(WAKE) {
            failure = Some(e);
            break;
        }
        if session.steps_done() / every > before / every {
            write(&session)?;
            frames += 1;
        }
        if last.0.elapsed() >= Duration::from_secs(1) {
            ticks.push(Tick::print(&watched, start, &mut last, session.steps_done(), session.markers().len()));
        }
    }
    let seconds = start.elapsed().as_secs_f64();
    let steps = session.steps_done();
    let stats: Vec<SourceStats> = watched.iter().map(Watched::stats).collect();
    println!("done: {steps} steps in {seconds:.2} s ({:.0} steps/s)", steps as f64 / seconds.max(1e-9));
    for s in &stats {
        print_source_summary(s);
    }
    if let Some(dir) = &a.out {
        println!("{frames} frames in {}", dir.display());
    }
    if let Some(p) = &a.stats_json {
        let json = serde_json::json!({
            "preset": model.name,
            "grid": [w, h, d],
            "seconds": seconds,
            "steps": steps,
            "steps_per_s": steps as f64 / seconds.max(1e-9),
            "backend": session.simulation().describe(),
            "sources": stats,
            "ticks": ticks,
        });
        std::fs::write(p, serde_json::to_string_pretty(&json)?)
            .with_context(|| format!("cannot write {}", p.display()))?;
        println!("stats written to {}", p.display());
    }
    if let Some(e) = failure {
        bail!("{e}");
    }
    Ok(())
}

/// The longest the loop sleeps between two looks at the stop flag and the clock.
const WAKE: Duration = Duration::from_millis(5);

/// `phyxel bench --flood`: the simulation's steps/s with a quiet source and
/// while a flood of datagrams, half of them malformed, hits it.
pub fn flood_bench(grid: [usize; 2], threads: Option<usize>, datagrams: u64, markers: usize) -> Result<()> {
    let mut model = phyxel::bench::model(grid);
    model.paths.clear();
    let coef = Coefficients::new(&model, &phyxel::model::Origin::BuiltIn("bench".into()))?;
    let src = LiveSource::start(&SourceSpec::new(Transport::Udp, "127.0.0.1:0"), &Shared::default())?;
    let (local, counters) = (src.local, src.counters().clone());
    let o = coef.calibration.origin;
    let e = coef.calibration.extent();
    let area = [o, [o[0] + e[0], o[1] + e[1]]];
    let origin = phyxel::model::Origin::BuiltIn("bench".into());
    let mut run = Session::new(model, origin, coef, Placement::new(BackendChoice::Cpu).with_threads(threads))?;
    run.add_marker_source(Box::new(src))?;
    println!(
        "phyxel bench --flood — {}×{} phyxels, {}; a UDP source on {local}, frames of {markers} markers",
        grid[0],
        grid[1],
        run.simulation().describe()
    );
    // the same markers in both phases: one valid frame first
    phyxel_io::flood::flood(local, 1, markers, area)?;
    let t = Instant::now();
    while counters.received.load(Relaxed) == 0 && t.elapsed() < Duration::from_secs(2) {
        std::thread::sleep(Duration::from_millis(1));
    }
    let phase = |run: &mut Session, until: &mut dyn FnMut() -> bool| -> Result<(f64, f64)> {
        let t0 = Instant::now();
        let s0 = run.steps_done();
        let mut longest = 0.0f64;
        while !until() {
            let t = Instant::now();
            run.step(1)?;
            longest = longest.max(t.elapsed().as_secs_f64());
        }
        Ok(((run.steps_done() - s0) as f64 / t0.elapsed().as_secs_f64(), longest))
    };
    for _ in 0..20 {
        run.step(1)?;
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

/// `phyxel bench --under-load`: frames of `markers` markers at `rate` Hz for
/// `seconds` into a UDP source read by a session stepping the `ripples`
/// preset in real time (what `phyxel listen` does), every core kept busy by
/// spinning threads meanwhile; once with the socket and receive thread as the
/// kernel makes them, once as phyxel makes them — a second of buffer, a
/// raised priority where allowed (docs/sources.md#under-load). The frames each lost.
pub fn under_load_bench(seconds: f64, markers: usize, rate: f64) -> Result<()> {
    use std::sync::atomic::AtomicBool;
    use std::sync::Arc;
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    println!(
        "phyxel bench --under-load — frames of {markers} markers at {rate:.0} Hz for {seconds:.1} s into a UDP source, \
         ripples stepped in real time, {} spinning threads keeping every core busy",
        4 * cores
    );
    println!(
        "{:>26} {:>8} {:>9} {:>7} {:>10} {:>12}",
        "socket and thread", "sent", "received", "lost", "lost %", "buffer"
    );
    for (label, kernel_defaults) in [("the kernel's defaults", true), ("phyxel's", false)] {
        let shared = Shared { kernel_defaults, ..Shared::default() };
        let src = LiveSource::start(&SourceSpec::new(Transport::Udp, "127.0.0.1:0"), &shared)?;
        let (local, counters) = (src.local, src.counters().clone());
        let granted = {
            // what the kernel reports for a socket asked alike (the source's own is inside it)
            let asked = if kernel_defaults { 0 } else { phyxel_io::source::socket::RECEIVE_BUFFER };
            phyxel_io::source::socket::bind_datagrams("127.0.0.1:0".parse()?, asked)?.1
        };
        let loaded = phyxel_session::load("ripples", None, false)?;
        let mut run = Session::new(loaded.model, loaded.origin, loaded.coef, Placement::new(BackendChoice::Cpu))?;
        run.add_marker_source(Box::new(src))?;
        run.set_pacing(Pacing::RealTime { speed: 1.0 });
        let stop = Arc::new(AtomicBool::new(false));
        let spinners: Vec<_> = (0..4 * cores)
            .map(|_| {
                let stop = stop.clone();
                std::thread::spawn(move || {
                    let mut x = 0u64;
                    while !stop.load(Relaxed) {
                        x = x.wrapping_mul(6364136223846793005).wrapping_add(1);
                    }
                    x
                })
            })
            .collect();
        let sender = std::thread::spawn(move || -> std::io::Result<u64> {
            let tx = std::net::UdpSocket::bind("127.0.0.1:0")?;
            let mut frame = Vec::new();
            let ms: Vec<phyxel::Marker> =
                (0..markers as u32).map(|i| phyxel::Marker::new_2d(i, 0.5 + 0.001 * i as f32, 0.5)).collect();
            let t0 = Instant::now();
            let n = (seconds * rate) as u64;
            for k in 0..n {
                phyxel_io::wire::udp::encode(k as u32, &ms, false, false, &mut frame);
                let _ = tx.send_to(&frame, local);
                let due = t0 + Duration::from_secs_f64((k + 1) as f64 / rate);
                if let Some(wait) = due.checked_duration_since(Instant::now()) {
                    std::thread::sleep(wait);
                }
            }
            Ok(n)
        });
        while !sender.is_finished() {
            run.tick_or_wait(Duration::from_millis(5))?;
        }
        let sent = sender.join().expect("the sender thread")?;
        std::thread::sleep(Duration::from_millis(300)); // the receiver drains its socket
        stop.store(true, Relaxed);
        for s in spinners {
            let _ = s.join();
        }
        let received = counters.received.load(Relaxed);
        let lost = sent.saturating_sub(received);
        println!(
            "{label:>26} {sent:>8} {received:>9} {lost:>7} {:>9.2}% {:>9} KiB",
            100.0 * lost as f64 / sent.max(1) as f64,
            granted / 1024
        );
    }
    Ok(())
}
