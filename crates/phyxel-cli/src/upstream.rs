//! `phyxel upstream`: the mass-interaction scenes, streamed to the network
//! in real time, soaked offline, or timed.

use std::sync::atomic::Ordering::Relaxed;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use clap::{ArgGroup, Args};

use phyxel_io::source::{AllowList, LiveSource, Shared, SourceSpec, Transport};
use phyxel_upstream::run::{self, GestureInput, Stream};
use phyxel_upstream::{scenes, Engine};

#[derive(Args)]
#[command(group(ArgGroup::new("to").args(["udp", "osc", "soak"])))]
pub struct UpstreamArgs {
    /// A built-in scene (smoke, boats, vehicles, digger, creature, rain) or a TOML file; none lists them.
    scene: Option<String>,
    /// Send the paper's UDP frames to HOST:PORT.
    #[arg(long, value_name = "HOST:PORT")]
    udp: Option<String>,
    /// Send OSC bundles to HOST:PORT.
    #[arg(long, value_name = "HOST:PORT")]
    osc: Option<String>,
    /// Frames sent per second (default: one per step of the model).
    #[arg(long, value_parser = crate::args::positive_number, value_name = "HZ")]
    rate: Option<f64>,
    /// Stop after S seconds (default: at Ctrl-C).
    #[arg(long, value_parser = crate::args::positive_number, value_name = "S")]
    seconds: Option<f64>,
    /// Take the gesture from OSC on ADDR (`/phyxel/gesture x y [z]`, or any marker frame).
    #[arg(long, value_name = "ADDR")]
    gesture_osc: Option<String>,
    /// Take the gesture from the paper's UDP frames on ADDR (the first marker).
    #[arg(long, value_name = "ADDR")]
    gesture_udp: Option<String>,
    /// Send 3D frames (a 2D scene's markers at height 0).
    #[arg(long = "3d")]
    three_d: bool,
    /// Run N steps offline as fast as possible and check that the model stays finite and bounded.
    #[arg(long, value_name = "N")]
    soak: Option<u64>,
    /// Take the coat's reactions back on ADDR (forces frames from `phyxel listen --feedback`):
    /// the scene's coupled masses feel them (a two-way coupling across processes).
    #[arg(long, value_name = "ADDR")]
    feedback_listen: Option<String>,
    /// Take the gesture and the feedback only from these senders: addresses,
    /// networks or host names, comma-separated or repeated (default: anyone).
    #[arg(long, value_name = "ADDR[,ADDR…]", value_delimiter = ',')]
    allow: Vec<String>,
}

pub fn gesture_input(osc: Option<&str>, udp: Option<&str>, allow: &[String]) -> Result<Option<GestureInput>> {
    let mut spec = match (osc, udp) {
        (Some(a), _) => SourceSpec::new(Transport::Osc, a),
        (None, Some(a)) => SourceSpec::new(Transport::Udp, a),
        (None, None) => return Ok(None),
    };
    spec.allow = (!allow.is_empty()).then(|| allow.to_vec());
    let source = LiveSource::start(&spec, &Shared::default()).context("gesture input")?;
    println!("gesture: {} on {}", source.name, source.local);
    println!("  {}", source.exposure);
    Ok(Some(GestureInput::Device(source)))
}

/// Up to the first ". " followed by a capital (so "Fig. 10" does not end it).
fn first_sentence(text: &str) -> &str {
    let b = text.as_bytes();
    let end = (0..b.len().saturating_sub(2))
        .find(|&i| b[i] == b'.' && b[i + 1] == b' ' && b[i + 2].is_ascii_uppercase())
        .unwrap_or(text.len());
    text[..end].trim_end_matches('.')
}

fn list() -> Result<()> {
    for name in scenes::names() {
        let s = scenes::resolve(name)?;
        let first = first_sentence(&s.description).split(": ").next().unwrap_or("");
        println!("{:<10} {}D, coats `{}`  {}.", name, s.dims, s.pairing.as_deref().unwrap_or("—"), first);
    }
    Ok(())
}

pub fn upstream_cmd(a: UpstreamArgs) -> Result<()> {
    let Some(name) = &a.scene else { return list() };
    let scene = scenes::resolve(name)?;
    let mut engine = Engine::new(&scene)?;
    if let Some(n) = a.soak {
        return soak(engine, n);
    }
    let (target, osc) = match (&a.udp, &a.osc) {
        (Some(t), _) => (t.clone(), false),
        (_, Some(t)) => (t.clone(), true),
        _ => bail!("say where to send the markers: --udp HOST:PORT or --osc HOST:PORT (or --soak N to run offline)"),
    };
    let gesture = gesture_input(a.gesture_osc.as_deref(), a.gesture_udp.as_deref(), &a.allow)?;
    let allow = if a.allow.is_empty() {
        AllowList::anyone()
    } else {
        AllowList::parse(&a.allow).map_err(|e| anyhow::anyhow!("--allow: {e}"))?
    };
    let mut feedback = a.feedback_listen.as_deref().map(|f| run::Feedback::bind(f, allow.clone())).transpose()?;
    if let Some(f) = &feedback {
        println!("feedback: forces frames on {}", f.local);
        println!("  {}; from {}", phyxel_io::source::access::reach(f.local), f.allow.describe());
        if !engine.is_coupled() {
            eprintln!("warning: `{}` has no [coupling]: the feedback is counted, but no mass feels it", scene.name);
        }
    }
    let rate = 1.0 / engine.time_step();
    println!(
        "phyxel upstream: {} ({}D, {} masses at start), {:.0} steps/s in real time, {} to {target}{}",
        scene.name,
        scene.dims,
        engine.mass_count(),
        rate,
        if osc { "OSC bundles" } else { "UDP frames" },
        scene.pairing.as_ref().map(|p| format!(" — coat it with `phyxel listen --preset {p}`")).unwrap_or_default()
    );
    // the report of the model before it runs
    engine.step();
    let s = Stream { target, osc, three_d: a.three_d || scene.dims == 3, rate: a.rate };
    let stop = crate::args::stop_flag();
    let mut last = (Instant::now(), 0u64);
    let r = run::stream(engine, gesture, feedback.as_mut(), &s, a.seconds, &stop, &mut |e, frames, pace| {
        let steps = pace.steps.load(Relaxed);
        let dt = last.0.elapsed().as_secs_f64();
        let st = e.stability();
        println!(
            "[{:>6.1} s] {:>6.0} steps/s  {:>6} frames  {:>4} masses  {:>5} interactions  late ≤ {:.2} ms  stability {:.1}% of the limit",
            e.time(),
            (steps - last.1) as f64 / dt,
            frames,
            e.mass_count(),
            e.interaction_count(),
            pace.max_late_us.load(Relaxed) as f64 / 1e3,
            100.0 * st.peak_used
        );
        if let Some((z, f)) = e.coupling_report() {
            if e.steps_done() <= 1 {
                println!("           waiting for the coat's first feedback before stepping the coupled masses");
            } else {
                println!("           coupled: lowest mass at z = {z:.4} m, feeling up to {f:.1} N");
            }
        }
        last = (Instant::now(), steps);
    })?;
    println!(
        "done: {} steps and {} frames in {:.2} s ({:.0} steps/s); the latest step ran {:.2} ms behind its time; {} steps skipped",
        r.steps,
        r.frames,
        r.seconds,
        r.steps as f64 / r.seconds.max(1e-9),
        r.max_late_ms,
        r.skipped
    );
    if let Some(f) = &feedback {
        let c = &f.counters;
        println!(
            "feedback: {} frames taken, {} invalid, {} out of order (dropped), {} not allowed; the longest wait between two {:.1} ms",
            c.received, c.invalid, c.out_of_order, c.not_allowed, c.largest_gap_ms
        );
    }
    Ok(())
}

fn soak(mut e: Engine, n: u64) -> Result<()> {
    let bar = indicatif::ProgressBar::new(n);
    bar.set_style(
        indicatif::ProgressStyle::with_template("soak {bar:40.cyan/blue} {pos}/{len} steps  {per_sec}  eta {eta}")
            .unwrap(),
    );
    let t0 = Instant::now();
    let mut far = 0.0f64;
    for k in 0..n {
        e.step();
        if k % 1000 == 999 {
            bar.set_position(k + 1);
            for p in e.positions() {
                if !p.iter().all(|v| v.is_finite()) {
                    bail!("step {}: a position became {p:?}: the model is unstable", e.steps_done());
                }
                far = far.max(p.iter().fold(0.0, |m, v| m.max(v.abs())));
            }
        }
    }
    bar.finish_and_clear();
    let s = t0.elapsed().as_secs_f64();
    let st = e.stability();
    println!(
        "soak: {} steps of `{}` in {:.1} s ({:.1} µs per step): finite throughout, farthest coordinate {:.3} m, {} masses, {} interactions at the end, stability used {:.1}% of the limit at most",
        n,
        e.name,
        s,
        s * 1e6 / n as f64,
        far,
        e.mass_count(),
        e.interaction_count(),
        100.0 * st.peak_used
    );
    if !st.is_stable() {
        bail!("the model went past its stability limit during the soak");
    }
    Ok(())
}

/// `phyxel bench --upstream`: the step time of each scene once it has filled up.
pub fn bench_upstream() -> Result<()> {
    println!("phyxel bench --upstream — one core, each scene after 4 s of warm-up, 5000 timed steps");
    println!("{:<10} {:>7} {:>13} {:>12} {:>18}", "scene", "masses", "interactions", "µs/step", "core at 1 kHz");
    for name in scenes::names() {
        let mut e = Engine::new(&scenes::resolve(name)?)?;
        for _ in 0..4000 {
            e.step();
        }
        let t0 = Instant::now();
        let n = 5000;
        for _ in 0..n {
            e.step();
        }
        let us = t0.elapsed().as_secs_f64() * 1e6 / n as f64;
        println!(
            "{:<10} {:>7} {:>13} {:>12.1} {:>17.1}%",
            name,
            e.mass_count(),
            e.interaction_count(),
            us,
            us / 1000.0 * 100.0
        );
    }
    Ok(())
}

/// `phyxel bench --upstream SCENE,…`: the whole chain a user pays for, at
/// `grid`: each step the scene moves its bodies and its markers reach the
/// simulation through the session (the reading pass and placement
/// included), on the CPU backend, after the scene has filled up (4 s of its
/// time, when emitters reach their steady count).
pub fn bench_coated(names: &[String], grid: [usize; 2], threads: Option<usize>, steps: u64) -> Result<()> {
    use phyxel_session::{BackendChoice, Placement, Session, SourceKind, BATCH};
    println!(
        "phyxel bench --upstream — {}×{} phyxels, the scene's markers read by the session each step, {steps} timed steps after 4 s of the scene",
        grid[0], grid[1]
    );
    println!("{:<10} {:<16} {:>8} {:>10} {:>14}", "scene", "preset", "markers", "steps/s", "of replayed");
    for name in names {
        let scene = scenes::resolve(name)?;
        let preset = phyxel_session::preset_for(None, Some(&scene));
        let placement = Placement { threads, ..Placement::new(BackendChoice::Cpu) };
        let mut s = Session::open(&preset, Some(grid), true, placement)?;
        s.set_pacing(phyxel::pacing::Pacing::AsFastAsPossible);
        s.add_source(&SourceKind::upstream(name))?;
        let warm = (4.0 / s.coefficients().tech).round() as u64;
        let bar = indicatif::ProgressBar::new(warm + steps);
        bar.set_message(name.clone());
        let mut done = 0;
        while done < warm {
            let n = (BATCH as u64).min(warm - done);
            s.step(n).map_err(|e| anyhow::anyhow!("{name}: {e}"))?;
            done += n;
            bar.set_position(done);
        }
        let (mut markers, mut taken) = (0usize, 0u64);
        let t0 = Instant::now();
        while taken < steps {
            let n = (BATCH as u64).min(steps - taken);
            s.step(n).map_err(|e| anyhow::anyhow!("{name}: {e}"))?;
            phyxel::Backend::finish(s.simulation());
            markers += s.markers().len();
            taken += n;
            bar.set_position(done + taken);
        }
        let sps = steps as f64 / t0.elapsed().as_secs_f64();
        bar.finish_and_clear();
        let mean = markers as f64 / steps.div_ceil(BATCH as u64) as f64;
        // the same scene's markers, taken ahead and replayed into the simulation alone
        let coef = s.coefficients().clone();
        let mut src = run::Stepped::new(Engine::new(&scene)?);
        let mut frames = Vec::with_capacity(steps as usize);
        let mut f = Vec::new();
        for k in 0..warm + steps {
            phyxel::markers::MarkerSource::markers_at(&mut src, k as f64 * coef.tech, &mut f);
            if k >= warm {
                frames.push(f.clone());
            }
        }
        let replayed = replay_steps_per_s(&coef, &frames, threads);
        println!("{:<10} {:<16} {:>8.0} {:>10.0} {:>13.0}%", name, preset, mean, sps, 100.0 * sps / replayed);
    }
    println!(
        "(of replayed: against the simulation alone stepping the same markers, taken ahead; the rest is the scene's \
         own step, the session reading its markers and placing them)"
    );
    Ok(())
}

/// Steps/s of the simulation alone on `frames` (one marker set a step), in
/// `coef`'s model, batched as a session batches them: what remains of a
/// chain's cost once its source is taken away.
fn replay_steps_per_s(
    coef: &phyxel::coefficients::Coefficients,
    frames: &[Vec<phyxel::Marker>],
    threads: Option<usize>,
) -> f64 {
    use phyxel::Backend;
    use phyxel_session::BATCH;
    let mut sim = phyxel::CpuSimulation::with_threads(coef.clone(), threads);
    let t0 = std::time::Instant::now();
    for chunk in frames.chunks(BATCH) {
        let refs: Vec<&[phyxel::Marker]> = chunk.iter().map(|f| f.as_slice()).collect();
        let _ = sim.step_many(&refs);
    }
    sim.finish();
    frames.len() as f64 / t0.elapsed().as_secs_f64()
}
