//! `phyxel`: the command line of the DPCM engine.

mod app;
mod backend;
mod messages;
mod render;
mod sources;
mod upstream;

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use clap::{Args, Parser, Subcommand, ValueEnum};
use indicatif::{ProgressBar, ProgressStyle};

use phyxel::bench::{self, BenchConfig};
use phyxel::markers::MarkerSource;
use phyxel::model::{presets, Coefficients, Model, Source};
use phyxel::output::{ColorMap, FrameFormat, FrameWriter};
use phyxel::pipeline::{marker_source, Run};
use phyxel::{Backend, CpuSimulation};
use phyxel_io::source::{Playback, Timing};

#[derive(Parser)]
#[command(
    name = "phyxel",
    version,
    about = "Real-time Dynamic Particle Coating Method: a screen of physical pins engraved by moving markers",
    long_about = "phyxel simulates the Dynamic Particle Coating Method (Sillam, Evrard, Luciani 2007): a grid of \
                  phyxels (masses tied to the ground and to their neighbours) engraved by moving markers.\n\n\
                  Without a subcommand it opens the app on the default scene (lake-boats); on a machine without \
                  a display it simulates the default preset (ripples) headless instead and writes an animation \
                  into out/ripples/."
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Subcommand)]
enum Command {
    /// The interactive application (what `phyxel` with no arguments opens).
    App(app::AppArgs),
    /// Simulate a preset headless and write deformation frames.
    Run(RunArgs),
    /// List the built-in presets, one line each.
    Presets {
        /// Each preset's whole description, its scene and what it compares.
        #[arg(long)]
        long: bool,
        /// Print the gallery page (Markdown) whose pictures `scripts/gallery` renders into DIR.
        #[arg(long, value_name = "DIR", conflicts_with = "long")]
        markdown: Option<String>,
    },
    /// Print a preset's per-step coefficients and stability margin.
    Check {
        /// A built-in preset name or a TOML file.
        preset: String,
        /// Exit successfully even if the model is unstable.
        #[arg(long)]
        force: bool,
    },
    /// Benchmark the paper's configuration (Table 1) against a bare stencil.
    Bench(BenchArgs),
    /// Replay a motion file (.gms, .csv) to the network: UDP frames, OSC bundles or TCP.
    Send(sources::SendArgs),
    /// Record the markers arriving on the network into a GMS file.
    Record(sources::RecordArgs),
    /// Simulate in real time, fed by network sources, printing stats each second.
    Listen(sources::ListenArgs),
    /// Run an upstream mass-interaction scene (smoke, boats, …) and stream its masses as markers.
    Upstream(upstream::UpstreamArgs),
    /// Render a preset offscreen into a video (mp4 via ffmpeg), a GIF or PNG frames.
    Render(render::RenderArgs),
}

#[derive(Args)]
pub(crate) struct RunArgs {
    /// A built-in preset name (see `phyxel presets`) or a TOML file [default: ripples, or the
    /// paired preset of --upstream's scene].
    #[arg(long)]
    preset: Option<String>,
    /// Number of steps to simulate.
    #[arg(long, default_value_t = 4000)]
    steps: u64,
    /// A motion file (.gms, or .csv `t,id,x,y[,z]`) replacing the preset's scripted markers.
    #[arg(long, value_name = "FILE")]
    markers: Option<PathBuf>,
    /// With --markers: interpolate positions between the file's frames instead of holding each.
    #[arg(long)]
    interpolate: bool,
    /// Take the markers from an upstream scene (smoke, boats, …) stepped with the simulation;
    /// without --preset, the scene's paired preset.
    #[arg(long, value_name = "SCENE", conflicts_with = "markers")]
    upstream: Option<String>,
    /// Output folder (default: out/<preset>).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Write a frame every K steps (default: 100 frames over the run).
    #[arg(long, value_name = "K")]
    every: Option<u64>,
    /// Frame format: png (colour-mapped preview) or the raw deformation as png16, exr or npy.
    #[arg(long, value_enum, default_value_t = Format::Png)]
    format: Format,
    /// Colour map of previews (default: the preset's, else pinscreen).
    #[arg(long, value_enum)]
    colormap: Option<Map>,
    /// Fixed deformation range ±A (world units) for previews and png16; automatic by default.
    #[arg(long, value_name = "A")]
    range: Option<f32>,
    /// Also write the previews as out/<preset>/animation.gif.
    #[arg(long, default_value_t = true, action = clap::ArgAction::Set)]
    gif: bool,
    /// Grid size WxH overriding the preset's (paths and extent scale with it).
    #[arg(long, value_name = "WxH", value_parser = parse_grid)]
    grid: Option<[usize; 2]>,
    /// Worker threads (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
    /// Simulation backend: a hardware GPU if there is one (auto), the CPU, or the GPU (a software one included).
    #[arg(long, value_enum, default_value_t = backend::Choice::Auto)]
    backend: backend::Choice,
    /// Run even if the model is unstable.
    #[arg(long)]
    force: bool,
}

#[derive(Clone, Copy, ValueEnum)]
pub(crate) enum Format {
    Png,
    Png16,
    Exr,
    Npy,
}

#[derive(Clone, Copy, ValueEnum)]
pub(crate) enum Map {
    Pinscreen,
    Grey,
    Viridis,
    Magma,
    Diverging,
}

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
enum BenchBackend {
    Cpu,
    Gpu,
    All,
}

#[derive(Args)]
struct BenchArgs {
    /// Grid size WxH.
    #[arg(long, default_value = "1100x1100", value_parser = parse_grid)]
    grid: [usize; 2],
    /// Marker counts, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "1,20,50,100,300,1000,10000")]
    markers: Vec<usize>,
    /// Timed steps per row (after a warm-up of a tenth as many).
    #[arg(long, default_value_t = 500)]
    steps: usize,
    /// Worker threads (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
    /// Backend to measure: cpu, gpu (a software one included) or all (side by side).
    #[arg(long, value_enum, default_value_t = BenchBackend::Cpu)]
    backend: BenchBackend,
    /// Also write the results as JSON.
    #[arg(long, value_name = "FILE")]
    json: Option<PathBuf>,
    /// Instead of the table: the simulation's steps/s with a quiet UDP source
    /// and while a flood of datagrams, half malformed, hits it.
    #[arg(long)]
    flood: bool,
    /// With --flood: datagrams to send.
    #[arg(long, default_value_t = 100_000)]
    datagrams: u64,
    /// Instead of the table: the step time of each upstream scene.
    #[arg(long)]
    upstream: bool,
}

impl From<Format> for FrameFormat {
    fn from(f: Format) -> FrameFormat {
        match f {
            Format::Png => FrameFormat::Png,
            Format::Png16 => FrameFormat::Png16,
            Format::Exr => FrameFormat::Exr,
            Format::Npy => FrameFormat::Npy,
        }
    }
}

pub(crate) fn parse_grid(s: &str) -> Result<[usize; 2], String> {
    let (w, h) = s.split_once(['x', 'X']).ok_or_else(|| format!("expected WxH, like 1100x1100, got `{s}`"))?;
    let p = |v: &str| v.trim().parse::<usize>().map_err(|_| format!("`{v}` is not a whole number of phyxels"));
    let g = [p(w)?, p(h)?];
    let sides = phyxel::model::GRID_SIDES;
    if !g.iter().all(|s| sides.contains(s)) {
        return Err(format!(
            "each side of a grid must be {} to {} phyxels, got {}x{}",
            sides.start(),
            sides.end(),
            g[0],
            g[1]
        ));
    }
    Ok(g)
}

/// A positive, finite number (seconds, rates): `nan`, `inf`, 0 and negatives are refused.
pub(crate) fn positive_number(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(v) if v > 0.0 && v.is_finite() => Ok(v),
        Ok(v) => Err(format!("must be a positive, finite number, got {v}")),
        Err(_) => Err(format!("`{s}` is not a number")),
    }
}

/// A finite, non-zero factor (a negative one mirrors).
pub(crate) fn scale_factor(s: &str) -> Result<f32, String> {
    match s.trim().parse::<f32>() {
        Ok(v) if v != 0.0 && v.is_finite() => Ok(v),
        Ok(v) => Err(format!("must be a finite, non-zero factor, got {v}")),
        Err(_) => Err(format!("`{s}` is not a number")),
    }
}

fn main() -> ExitCode {
    // a closed pipe (`phyxel presets | head`) ends the program quietly, as
    // for any Unix tool, instead of a panic in println!
    #[cfg(unix)]
    // SAFETY: restoring the default disposition of a signal, before any thread starts
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    #[cfg(unix)]
    quiet_wayland_probe();
    messages::init();
    let cli = Cli::parse();
    let result = match cli.command {
        None => {
            // the app on a display; the headless default run without one
            if phyxel_app::display_available() {
                app::app_cmd(app::AppArgs {
                    preset: app::DEFAULT_PRESET.into(),
                    after: 90,
                    size: [1500.0, 900.0],
                    ..Default::default()
                })
            } else {
                println!("phyxel: no display, so no window: simulating the default scene headless instead (`phyxel app` opens the app where there is a display)");
                run(default_run())
            }
        }
        Some(Command::App(a)) => app::app_cmd(a),
        Some(Command::Run(a)) => run(a),
        Some(Command::Presets { long, markdown }) => list_presets(long, markdown.as_deref()),
        Some(Command::Check { preset, force }) => check(&preset, force),
        Some(Command::Bench(a)) => bench_cmd(a),
        Some(Command::Send(a)) => sources::send_cmd(a),
        Some(Command::Record(a)) => sources::record_cmd(a),
        Some(Command::Listen(a)) => sources::listen_cmd(a),
        Some(Command::Upstream(a)) => upstream::upstream_cmd(a),
        Some(Command::Render(a)) => render::render_cmd(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(2)
        }
    }
}

/// What `phyxel` (and so `cargo run --release`) does with no arguments.
/// Without `XDG_RUNTIME_DIR` (a headless machine, a container), the system's
/// Vulkan driver prints "error: XDG_RUNTIME_DIR is invalid" twice each time
/// phyxel looks for a GPU (its window-system part probes for Wayland), which
/// reads like a failure of phyxel's own. With no Wayland display there is
/// nothing to find: the variable is pointed at a private folder of this
/// user's, so that the probe stays quiet. Called before any thread starts.
#[cfg(unix)]
fn quiet_wayland_probe() {
    use std::os::unix::fs::{DirBuilderExt, MetadataExt};
    if std::env::var_os("XDG_RUNTIME_DIR").is_some() || std::env::var_os("WAYLAND_DISPLAY").is_some() {
        return;
    }
    // SAFETY: getuid cannot fail
    let uid = unsafe { libc::getuid() };
    let dir = std::env::temp_dir().join(format!("phyxel-runtime-{uid}"));
    let _ = std::fs::DirBuilder::new().mode(0o700).create(&dir);
    // only a folder of this user's that no one else may enter
    let ours = std::fs::symlink_metadata(&dir).is_ok_and(|m| m.is_dir() && m.uid() == uid && m.mode() & 0o077 == 0);
    if ours {
        std::env::set_var("XDG_RUNTIME_DIR", &dir);
    }
}

pub(crate) fn default_run() -> RunArgs {
    RunArgs {
        preset: None,
        steps: 6000,
        markers: None,
        interpolate: false,
        upstream: None,
        out: None,
        every: Some(60),
        format: Format::Png,
        colormap: None,
        range: None,
        gif: true,
        grid: None,
        threads: None,
        backend: backend::Choice::Auto,
        force: false,
    }
}

/// The preset a command runs: the one asked for, else the upstream scene's
/// pairing, else the default.
pub(crate) fn preset_for(asked: Option<&str>, scene: Option<&phyxel_upstream::Scene>) -> String {
    match (asked, scene) {
        (Some(p), _) => p.to_string(),
        (None, Some(s)) => s.pairing.clone().unwrap_or_else(|| presets::DEFAULT.into()),
        (None, None) => presets::DEFAULT.into(),
    }
}

/// The upstream scene to step: the one asked for, else (when no motion file
/// is given either) the one the preset is made for.
pub(crate) fn scene_for(
    asked: Option<phyxel_upstream::Scene>,
    model: &Model,
    markers_given: bool,
) -> Result<Option<phyxel_upstream::Scene>> {
    match (asked, &model.upstream) {
        (Some(s), _) => Ok(Some(s)),
        (None, Some(name)) if !markers_given => Ok(Some(
            phyxel_upstream::scenes::resolve(name)
                .with_context(|| format!("preset {}: `upstream = \"{name}\"`", model.name))?,
        )),
        _ => Ok(None),
    }
}

/// A preset at the asked grid size with its coefficients, refused when
/// unstable unless `force` (then with a warning).
pub(crate) fn load_checked(
    preset: &str,
    grid: Option<[usize; 2]>,
    force: bool,
) -> Result<(Model, Source, Coefficients)> {
    let (mut model, source) = load(preset)?;
    if let Some([w, h]) = grid {
        model = model.resized(w, h);
        // the limits on a side hold on every path (a TOML grid is checked as it loads)
        let sides = phyxel::model::GRID_SIDES;
        if ![w, h].iter().all(|s| sides.contains(s)) {
            bail!("{source} with --grid {w}x{h}: each side must be {} to {} phyxels", sides.start(), sides.end());
        }
    }
    let coef = Coefficients::new(&model, &source)?;
    let stab = coef.stability();
    if !stab.is_stable() {
        if force {
            eprintln!("warning: {} — running anyway (--force)", stab.refusal());
        } else {
            bail!("{}: {} (pass --force to run it anyway)", source, stab.refusal());
        }
    }
    Ok((model, source, coef))
}

fn load(preset: &str) -> Result<(Model, Source)> {
    Ok(presets::resolve(preset)?)
}

pub(crate) fn run(a: RunArgs) -> Result<()> {
    let upstream_scene = a.upstream.as_deref().map(phyxel_upstream::scenes::resolve).transpose()?;
    let preset = preset_for(a.preset.as_deref(), upstream_scene.as_ref());
    let (model, _, coef) = load_checked(&preset, a.grid, a.force)?;
    let upstream_scene = scene_for(upstream_scene, &model, a.markers.is_some())?;
    if model.compare.is_some() {
        eprintln!(
            "note: {} compares variants side by side; `phyxel run` writes the model as written, `phyxel render` shows them all",
            model.name
        );
    }
    let every = a.every.unwrap_or((a.steps / 100).max(1)).max(1);
    let out = a.out.clone().unwrap_or_else(|| Path::new("out").join(&model.name));
    let format = a.format.into();
    let colormap = match a.colormap {
        Some(c) => ColorMap::from_name(c.to_possible_value().unwrap().get_name()),
        None => model.preview.colormap.as_deref().and_then(ColorMap::from_name),
    }
    .unwrap_or_default();
    let mut writer = FrameWriter::new(&out, format, coef.width(), coef.height(), &model.name)?
        .with_colormap(colormap)
        .with_range(a.range.or(model.preview.range))
        .keep_previews(a.gif);
    let source_markers: Box<dyn MarkerSource + Send> = match (&a.markers, &upstream_scene) {
        (Some(p), _) => {
            let timing = if a.interpolate { Timing::Interpolate } else { Timing::Hold };
            Box::new(Playback::new(phyxel_io::open_motion(p)?, timing, false))
        }
        (None, Some(scene)) => Box::new(phyxel_upstream::run::Stepped::new(phyxel_upstream::Engine::new(scene)?)),
        (None, None) => marker_source(&model, None)?,
    };
    let sim = backend::make(a.backend, coef, a.threads)?;
    println!(
        "phyxel: {} ({}×{} phyxels, {} steps, {}), frames every {} steps into {}",
        model.name,
        model.grid.width(),
        model.grid.height(),
        a.steps,
        sim.describe(),
        every,
        out.display()
    );
    let mut run = Run::new(sim, source_markers);
    let bar = ProgressBar::new(a.steps);
    bar.set_style(
        ProgressStyle::with_template("{bar:40.cyan/blue} {pos}/{len} steps  {per_sec}  eta {eta}  {msg}")
            .unwrap()
            .progress_chars("█▉▊▋▌▍▎▏ "),
    );
    let mut u = Vec::new();
    let mut frames = 0usize;
    let mut sim_time = 0.0f64;
    let started = Instant::now();
    run.backend.read_deformation(&mut u);
    writer.write(&u, 0, 0.0)?;
    frames += 1;
    let mut failure = None;
    // step from frame to frame in one call, so the backend can block steps in time
    let mut n = 0u64;
    while n < a.steps {
        let chunk = (every - n % every).min(a.steps - n);
        let t0 = Instant::now();
        let r = run.advance_many(chunk as usize);
        sim_time += t0.elapsed().as_secs_f64();
        if let Err(e) = r {
            failure = Some(e);
            break;
        }
        n += chunk;
        run.backend.read_deformation(&mut u);
        writer.write(&u, n, run.time())?;
        frames += 1;
        bar.set_message(format!("{} markers", run.markers().len()));
        bar.set_position(n);
    }
    bar.finish_and_clear();
    if let Some(e) = failure {
        // keep the last finite state on disk too
        run.backend.read_deformation(&mut u);
        let step = run.backend.steps_done();
        writer.write(&u, step, run.time())?;
        if a.gif {
            writer.write_animation("animation.gif", 25)?;
        }
        bail!("{e}; frames up to step {step} are in {}", out.display());
    }
    let gif = if a.gif { writer.write_animation("animation.gif", 25)? } else { None };
    let steps_done = run.backend.steps_done();
    println!(
        "done: {} steps in {:.2} s of simulation ({:.0} steps/s, {:.2} ns per phyxel-step); {} frames in {}{}",
        steps_done,
        sim_time,
        steps_done as f64 / sim_time.max(1e-9),
        sim_time * 1e9 / (steps_done as f64 * (model.grid.width() * model.grid.height()) as f64).max(1.0),
        frames,
        out.display(),
        gif.map(|g| format!("; animation: {}", g.display())).unwrap_or_default()
    );
    tracing::debug!("wall time {:.2} s", started.elapsed().as_secs_f64());
    Ok(())
}

fn list_presets(long: bool, markdown: Option<&str>) -> Result<()> {
    if let Some(dir) = markdown {
        return gallery_page(dir);
    }
    for (name, _) in presets::BUILT_IN {
        let m = presets::built_in(name)?;
        let size = format!("{}×{}", m.grid.width(), m.grid.height());
        let mut extra = Vec::new();
        if let Some(u) = &m.upstream {
            extra.push(format!("scene {u}"));
        }
        if let Some(c) = &m.compare {
            extra.push(format!("compares {}", c.key));
        }
        let extra = if extra.is_empty() { String::new() } else { format!("  [{}]", extra.join(", ")) };
        println!("{name:<19} {size:<10} {}{extra}", m.title());
        if long {
            println!("{}\n", textwrap(&m.description, 88, "    "));
        }
    }
    Ok(())
}

/// The gallery page: every preset with its picture, description and the
/// command that renders it.
fn gallery_page(dir: &str) -> Result<()> {
    println!("# Gallery\n");
    println!("Every built-in preset, rendered by `scripts/gallery` (which runs `phyxel render` for each and");
    println!("writes this page with `phyxel presets --markdown {dir}`). The picture is the last frame, the");
    println!("animation a time-lapse of the same run. Regenerate everything with `scripts/gallery`.\n");
    for (name, _) in presets::BUILT_IN {
        let m = presets::built_in(name)?;
        if *name == "bench" {
            continue; // the benchmark's configuration: no picture to see
        }
        println!("## `{name}`\n");
        println!("| picture | animation |\n|---|---|");
        println!("| ![{name}]({dir}/{name}.png) | ![{name} animated]({dir}/{name}.gif) |\n");
        println!("{}\n", m.description.split_whitespace().collect::<Vec<_>>().join(" "));
        let mut facts = vec![format!("{}×{} phyxels", m.grid.width(), m.grid.height())];
        if let Some(u) = &m.upstream {
            facts.push(format!("markers from the `{u}` upstream scene"));
        }
        if let Some(c) = &m.compare {
            let labels = m.variants().map_err(|e| anyhow::anyhow!(e))?.into_iter().map(|(l, _)| l);
            facts.push(format!("side by side: {}", labels.collect::<Vec<_>>().join(" | ")));
            facts.push(format!("varies `{}`", c.key));
        }
        if let Some(mode) = &m.preview.mode {
            facts.push(format!("drawn as {mode}"));
        }
        println!("{}.\n", facts.join(", "));
        println!("```sh\nphyxel render --preset {name} --out {name}.mp4\n```\n");
    }
    Ok(())
}

/// Words wrapped at `width`, each line indented.
fn textwrap(text: &str, width: usize, indent: &str) -> String {
    let mut lines = vec![String::from(indent)];
    for w in text.split_whitespace() {
        let cur = lines.last_mut().unwrap();
        if cur.len() > indent.len() && cur.len() + 1 + w.len() > width {
            lines.push(format!("{indent}{w}"));
        } else {
            if cur.len() > indent.len() {
                cur.push(' ');
            }
            cur.push_str(w);
        }
    }
    lines.join("\n")
}

fn check(preset: &str, force: bool) -> Result<()> {
    let (model, source) = load(preset)?;
    let c = Coefficients::new(&model, &source)?;
    let s = c.stability();
    println!("{} — {}", model.name, source);
    println!(
        "grid        {}×{} phyxels, pitch {:?}, origin {:?}, plane {}",
        c.width(),
        c.height(),
        c.placement.pitch,
        c.placement.origin,
        c.placement.plane
    );
    println!("time step   {} s, mass {} kg", model.time.step, model.time.mass);
    println!("per-step coefficients (K = k·Tech²/m, Z = b·Tech/m):");
    println!(
        "  ground     {:?}: K0 = {:.6}  Z0 = {:.6}  L0 = {}  S = {}  recovery = {}",
        c.ground.law, c.ground.k0, c.ground.z0, c.ground.rest_length, c.ground.threshold, c.ground.recovery
    );
    println!(
        "  neighbours {:?}, {} links (reach {}): Kn = {:.6}  Zn = {:.6}  slope = {}",
        model.neighbours.topology,
        c.links.stencil.links.len(),
        c.links.stencil.reach(),
        c.links.kn,
        c.links.zn,
        c.links.slope
    );
    println!(
        "  markers    R = {}  Km = {:.6}  Zm = {:.6}  f = {}  2D height = {}",
        c.markers.radius, c.markers.km, c.markers.zm, c.markers.flattening, c.markers.height_2d
    );
    println!("  boundary   {:?}", c.edge);
    println!("stability (stable when λK + 2·λZ < 4):");
    for (k, v) in &s.terms {
        if *v > 0.0 {
            println!("  {:<24} adds {:.6}", k, v);
        }
    }
    println!(
        "  λK = {:.6}  λZ = {:.6}  λK + 2·λZ = {:.6}  margin = {:.6}",
        s.lambda_k,
        s.lambda_z,
        s.lambda_k + 2.0 * s.lambda_z,
        s.margin
    );
    if s.is_stable() {
        println!("stable: {:.1}% of the limit used", 100.0 * (4.0 - s.margin) / 4.0);
        Ok(())
    } else if force {
        println!("UNSTABLE: {} (accepted with --force)", s.refusal());
        Ok(())
    } else {
        bail!("{}: {}", source, s.refusal())
    }
}

fn bench_cmd(a: BenchArgs) -> Result<()> {
    if a.flood {
        return sources::flood_bench(a.grid, a.threads, a.datagrams, 100);
    }
    if a.upstream {
        return upstream::bench_upstream();
    }
    anyhow::ensure!(a.steps > 0, "--steps must be at least 1");
    let cfg = BenchConfig {
        grid: a.grid,
        markers: a.markers.clone(),
        steps: a.steps,
        warmup: (a.steps / 10).max(5),
        threads: a.threads,
    };
    let mut reports = Vec::new();
    if a.backend != BenchBackend::Gpu {
        let threads = a.threads;
        let mut make = |c: Coefficients| -> Box<dyn Backend> { Box::new(CpuSimulation::with_threads(c, threads)) };
        reports.push(bench_one(&cfg, "cpu", &mut make));
    }
    if a.backend != BenchBackend::Cpu {
        let gpu = phyxel_gpu::Gpu::new(phyxel_gpu::AdapterChoice::Any)?;
        if gpu.is_software() {
            eprintln!("note: {} is a software rasteriser: its figures say nothing of a real GPU", gpu.describe());
        }
        // fail here, with the reason, rather than inside the timing loop
        let probe = Coefficients::new(&bench::model(cfg.grid), &phyxel::model::Source::BuiltIn("bench".into()))?;
        drop(phyxel_gpu::GpuSimulation::new(gpu.clone(), probe)?);
        let mut make = |c: Coefficients| -> Box<dyn Backend> {
            Box::new(phyxel_gpu::GpuSimulation::new(gpu.clone(), c).expect("the GPU took this grid a moment ago"))
        };
        reports.push(bench_one(&cfg, "gpu", &mut make));
    }
    for r in &reports {
        print_report(r, &cfg);
    }
    if reports.len() == 2 {
        println!("\nside by side (steps/s)");
        println!("{:>8} {:>12} {:>12} {:>12}", "markers", "cpu", "gpu", "paper (Hz)");
        println!(
            "{:>8} {:>12.0} {:>12.0} {:>12}",
            "bare", reports[0].bare_steps_per_s, reports[1].bare_steps_per_s, "—"
        );
        for (c, g) in reports[0].results.iter().zip(&reports[1].results) {
            let paper = bench::paper_figure(c.markers).map(|p| format!("{p:.0}")).unwrap_or_else(|| "—".into());
            println!("{:>8} {:>12.0} {:>12.0} {:>12}", c.markers, c.steps_per_s, g.steps_per_s, paper);
        }
    }
    if let Some(path) = &a.json {
        let one = |r: &bench::BenchReport| {
            serde_json::json!({
                "grid": r.grid,
                "backend": r.backend,
                "threads": if r.backend == "cpu" { serde_json::json!(a.threads.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))) } else { serde_json::Value::Null },
                "describe": r.describe,
                "bare_steps_per_s": r.bare_steps_per_s,
                "results": r.results,
            })
        };
        let json = if reports.len() == 1 {
            one(&reports[0])
        } else {
            serde_json::json!(reports.iter().map(one).collect::<Vec<_>>())
        };
        std::fs::write(path, serde_json::to_string_pretty(&json)?)
            .with_context(|| format!("cannot write {}", path.display()))?;
        println!("results written to {}", path.display());
    }
    Ok(())
}

fn bench_one(cfg: &BenchConfig, name: &str, make: &mut bench::MakeBackend) -> bench::BenchReport {
    let total = (cfg.steps * (cfg.markers.len() + 1)) as u64;
    let bar = ProgressBar::new(total);
    bar.set_style(
        ProgressStyle::with_template(&format!("bench {name} {{bar:40.cyan/blue}} {{pos}}/{{len}} steps  eta {{eta}}"))
            .unwrap(),
    );
    let report = bench::run(cfg, name, make, &mut || bar.inc(1));
    bar.finish_and_clear();
    report
}

fn print_report(report: &bench::BenchReport, cfg: &BenchConfig) {
    println!(
        "phyxel bench — {}×{} phyxels, {}, {} steps per row; moore topology, visco-elastic links, plastic ground, markers R = 10 phyxels on random paths",
        report.grid[0], report.grid[1], report.describe, cfg.steps
    );
    println!(
        "bare stencil (8-neighbour visco-elastic, no plastic, no markers): {:.0} steps/s, {:.3} ns per phyxel-step",
        report.bare_steps_per_s,
        1e9 / (report.bare_steps_per_s * (report.grid[0] * report.grid[1]) as f64)
    );
    println!(
        "{:>8} {:>12} {:>16} {:>14} {:>14} {:>14}",
        "markers", "steps/s", "ns/phyxel-step", "of bare", "paper (Hz)", "vs paper"
    );
    let one = report.results.iter().find(|r| r.markers == 1).map(|r| r.steps_per_s);
    for r in &report.results {
        let paper = bench::paper_figure(r.markers);
        println!(
            "{:>8} {:>12.0} {:>16.3} {:>13.2}× {:>14} {:>14}",
            r.markers,
            r.steps_per_s,
            r.ns_per_phyxel_step,
            report.bare_steps_per_s / r.steps_per_s,
            paper.map(|p| format!("{p:.0}")).unwrap_or_else(|| "—".into()),
            paper.map(|p| format!("{:.0}×", r.steps_per_s / p)).unwrap_or_else(|| "—".into()),
        );
    }
    if let (Some(one), Some(big)) = (one, report.results.iter().max_by_key(|r| r.markers)) {
        if big.markers > 1 {
            println!("{} markers cost {:.2}× one marker", big.markers, one / big.steps_per_s);
        }
    }
}
