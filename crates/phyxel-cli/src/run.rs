//! `phyxel run`: a preset simulated headless as fast as the machine goes,
//! deformation frames written every K steps.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Result};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};

use phyxel::output::ColorMap;
use phyxel::Backend;
use phyxel_io::source::Timing;
use phyxel_session::{BackendChoice, Placement, Session, SourceKind, StepError};

use crate::args::parse_grid;
use phyxel::output::FrameFormat;

#[derive(Args)]
pub struct RunArgs {
    /// A built-in preset name (see `phyxel presets`) or a TOML file [default: ripples, or the
    /// paired preset of --upstream's scene].
    #[arg(long)]
    pub preset: Option<String>,
    /// Number of steps to simulate.
    #[arg(long, default_value_t = 4000)]
    pub steps: u64,
    /// A motion file (.gms, or .csv `t,id,x,y[,z]`) replacing the preset's scripted markers.
    #[arg(long, value_name = "FILE")]
    pub markers: Option<PathBuf>,
    /// With --markers: interpolate positions between the file's frames instead of holding each.
    #[arg(long)]
    pub interpolate: bool,
    /// Take the markers from an upstream scene (smoke, boats, …) stepped with the simulation;
    /// without --preset, the scene's paired preset.
    #[arg(long, value_name = "SCENE", conflicts_with = "markers")]
    pub upstream: Option<String>,
    /// Output folder (default: out/<preset>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Write a frame every K steps (default: 100 frames over the run).
    #[arg(long, value_name = "K")]
    pub every: Option<u64>,
    /// Frame format: png (colour-mapped preview) or the raw deformation as png16, exr or npy.
    #[arg(long, value_enum, default_value_t = FrameFormat::Png)]
    pub format: FrameFormat,
    /// Colour map of previews (default: the preset's, else pinscreen).
    #[arg(long, value_enum)]
    pub colormap: Option<ColorMap>,
    /// Fixed deformation range ±A (world units) for previews and png16; automatic by default.
    #[arg(long, value_name = "A")]
    pub range: Option<f32>,
    /// Also write the previews as out/<preset>/animation.gif.
    #[arg(long, default_value_t = true, action = clap::ArgAction::Set)]
    pub gif: bool,
    /// Grid size WxH overriding the preset's (paths and extent scale with it).
    #[arg(long, value_name = "WxH", value_parser = parse_grid)]
    pub grid: Option<[usize; 2]>,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Simulation backend: a hardware GPU if there is one (auto), the CPU, or the GPU (a software one included).
    #[arg(long, value_enum, default_value_t = BackendChoice::Auto)]
    pub backend: BackendChoice,
    /// Run even if the model is unstable.
    #[arg(long)]
    pub force: bool,
    #[command(flatten)]
    pub outputs: crate::output_args::OutputArgs,
    #[command(flatten)]
    pub audio: crate::audio_args::AudioArgs,
    /// A volume's carved surface as a mesh (docs/model.md#the-material-and-its-surface): FILE.ply or
    /// FILE.obj at the end, or a folder DIR/ of mesh_STEP.ply, one a frame.
    #[arg(long, value_name = "FILE.ply|FILE.obj|DIR/")]
    pub mesh: Option<PathBuf>,
}

pub fn default_run() -> RunArgs {
    RunArgs {
        preset: None,
        steps: 6000,
        markers: None,
        interpolate: false,
        upstream: None,
        out: None,
        every: Some(60),
        format: FrameFormat::Png,
        colormap: None,
        range: None,
        gif: true,
        grid: None,
        threads: None,
        backend: BackendChoice::Auto,
        force: false,
        outputs: Default::default(),
        audio: Default::default(),
        mesh: None,
    }
}

/// What a run of a coat and of a volume settle alike from the arguments.
struct Plan {
    every: u64,
    out: PathBuf,
    colormap: ColorMap,
    source: Option<SourceKind>,
    placement: Placement,
}

impl Plan {
    fn of(a: &RunArgs, model: &phyxel::Model) -> Result<Plan> {
        let file = a.markers.as_ref().map(|p| SourceKind::File {
            path: p.clone(),
            looped: false,
            timing: if a.interpolate { Timing::Interpolate } else { Timing::Hold },
        });
        Ok(Plan {
            every: a.every.unwrap_or((a.steps / 100).max(1)).max(1),
            out: a.out.clone().unwrap_or_else(|| Path::new("out").join(&model.name)),
            colormap: a.colormap.or(model.preview.colormap).unwrap_or_default(),
            source: phyxel_session::source_for(file, a.upstream.as_deref(), model)?,
            placement: {
                let p = Placement::new(a.backend).with_threads(a.threads);
                if a.audio.wanted() {
                    p.for_listening()
                } else {
                    p
                }
            },
        })
    }
}

/// The progress bar of a run's steps.
fn steps_bar(steps: u64) -> ProgressBar {
    let bar = ProgressBar::new(steps);
    bar.set_style(
        ProgressStyle::with_template("{bar:40.cyan/blue} {pos}/{len} steps  {per_sec}  eta {eta}  {msg}")
            .unwrap()
            .progress_chars("█▉▊▋▌▍▎▏ "),
    );
    bar
}

pub fn run_cmd(a: RunArgs) -> Result<()> {
    if let Some(d) = &a.audio.audio_out {
        bail!("--audio-out {d}: `run` steps as fast as it can; `phyxel listen --audio-out {d}` plays in real time");
    }
    let loaded = phyxel_session::load_for(a.preset.as_deref(), a.upstream.as_deref(), a.grid, a.force)?;
    if let Some(w) = &loaded.warning {
        eprintln!("warning: {w}");
    }
    if loaded.volume.is_some() {
        return run_volume(a, loaded);
    }
    if let Some(m) = &a.mesh {
        bail!(
            "--mesh {}: {} is a 2D coat; a mesh is a volume's surface (a coat's is drawn by `phyxel render --mode displacement`)",
            m.display(),
            loaded.origin
        );
    }
    let model = loaded.model.clone();
    if model.compare.is_some() {
        eprintln!(
            "note: {} compares variants side by side; `phyxel run` writes the model as written, `phyxel render` shows them all",
            model.name
        );
    }
    let Plan { every, out, colormap, source, placement } = Plan::of(&a, &model)?;
    let mut session = Session::new(loaded.model, loaded.origin, loaded.coef, placement)?;
    if let Some(source) = &source {
        session.add_source(source)?;
    }
    a.outputs.start(&mut session)?;
    a.audio.start(&mut session)?;
    let (w, h) = (model.grid.width(), model.grid.height());
    let rec = session
        .open_heights_recording(&out, a.format, every)?
        .writer(|wr| wr.with_colormap(colormap).with_range(a.range.or(model.preview.range)).keep_previews(a.gif));
    println!(
        "phyxel: {} ({w}×{h} phyxels, {} steps, {}), frames every {every} steps into {}",
        model.name,
        a.steps,
        session.simulation().describe(),
        out.display()
    );
    if let Some(sd) = session.sounding() {
        let hc = sd.coefficients();
        println!(
            "heard on its sounding coat {} ({}×{} phyxels at {} Hz, {} steps a step, on the calling thread)",
            sd.model().name,
            hc.width(),
            hc.height(),
            1.0 / hc.tech,
            sd.ratio()
        );
    }
    session.record_heights(Some(rec))?;
    let bar = steps_bar(a.steps);
    let mut sim_time = 0.0f64;
    let started = Instant::now();
    let mut failure = None;
    // step from frame to frame in one call, so the backend can block steps in time
    let mut n = 0u64;
    while n < a.steps {
        let chunk = (every - n % every).min(a.steps - n);
        let t0 = Instant::now();
        let r = session.step(chunk);
        sim_time += t0.elapsed().as_secs_f64();
        match r {
            Ok(()) => {}
            Err(StepError::Diverged(e)) => {
                failure = Some(e);
                break;
            }
            Err(e) => bail!("{e}"),
        }
        n += chunk;
        bar.set_message(format!("{} markers", session.markers().len()));
        bar.set_position(n);
    }
    bar.finish_and_clear();
    let step = session.steps_done();
    if failure.is_some() || step % every != 0 {
        // the end of the run, or the last finite state, is on disk too
        session.write_frame_now()?;
    }
    // what was heard up to here is kept, a diverged run's too
    a.audio.finish(&mut session)?;
    let rec = session.heights_recording().expect("recording since the start");
    let gif = if a.gif { rec.write_animation("animation.gif", 25)? } else { None };
    let frames = rec.written();
    if let Some(e) = failure {
        bail!("{e}; frames up to step {step} are in {}", out.display());
    }
    println!(
        "done: {} steps in {:.2} s of simulation ({:.0} steps/s, {:.2} ns per phyxel-step); {} frames in {}{}",
        step,
        sim_time,
        step as f64 / sim_time.max(1e-9),
        sim_time * 1e9 / (step as f64 * (w * h) as f64).max(1.0),
        frames,
        out.display(),
        gif.map(|g| format!("; animation: {}", g.display())).unwrap_or_default()
    );
    crate::output_args::OutputArgs::report(&session);
    tracing::debug!("wall time {:.2} s", started.elapsed().as_secs_f64());
    Ok(())
}

/// The volume's surface now, as a mesh file (docs/model.md#the-material-and-its-surface).
fn write_mesh(session: &phyxel_session::VolumeSession, path: &std::path::Path, say: bool) -> Result<()> {
    let sim = session.simulation();
    let grid = phyxel::volume::surface::density(sim.coefficients(), sim.state());
    let mesh = phyxel::volume::surface::surface(&grid, 0.5);
    phyxel::volume::surface::write_mesh(&mesh, path).map_err(anyhow::Error::msg)?;
    if say {
        println!(
            "mesh: {} — {} vertices, {} triangles (the surface at density ½)",
            path.display(),
            mesh.positions.len(),
            mesh.triangles.len()
        );
    }
    Ok(())
}

/// `phyxel run` on a volume (docs/model.md#volumes-the-3d-dpcm): frames of
/// the top surface as images, or with `--format npy` the whole block's
/// displacement, (D, H, W, 3) float32, every K steps.
fn run_volume(a: RunArgs, loaded: phyxel_session::Loaded) -> Result<()> {
    let model = loaded.model.clone();
    let coef = loaded.volume.expect("a volume");
    anyhow::ensure!(
        a.outputs.is_empty(),
        "{}: live outputs (--osc-out, --field-out, …) send a 2D coat; a volume writes its frames to files",
        loaded.origin
    );
    anyhow::ensure!(
        !a.audio.wanted() && a.audio.listen.is_empty(),
        "{}: a volume is not heard yet: listening points (--audio, --listen) are a coat's",
        loaded.origin
    );
    let Plan { every, out, colormap, source, placement } = Plan::of(&a, &model)?;
    let (w, h, d) = (coef.width(), coef.height(), coef.depth);
    // a folder of meshes, one a frame, or one mesh at the end
    let mesh_dir = a.mesh.as_ref().filter(|p| p.is_dir() || p.to_string_lossy().ends_with(std::path::MAIN_SEPARATOR));
    if let Some(dir) = mesh_dir {
        std::fs::create_dir_all(dir).map_err(|e| anyhow::anyhow!("cannot create {}: {e}", dir.display()))?;
    } else if let Some(m) = &a.mesh {
        let ext = m.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
        anyhow::ensure!(
            matches!(ext.as_deref(), Some("ply" | "obj")),
            "--mesh {}: a mesh is written as FILE.ply or FILE.obj, or into a folder DIR/",
            m.display()
        );
    }
    let mut session = phyxel_session::VolumeSession::new(model.clone(), loaded.origin, coef, placement)?;
    if let Some(source) = &source {
        session.add_source(source)?;
    }
    let mut writer = phyxel::output::FrameWriter::new(&out, a.format, w, h, &model.name)?
        .with_colormap(colormap)
        .with_range(a.range.or(model.preview.range))
        .keep_previews(a.gif);
    println!(
        "phyxel: {} (a volume of {w}×{h}×{d} phyxels, {} steps, {}), frames every {every} steps into {}",
        model.name,
        a.steps,
        session.simulation().describe(),
        out.display()
    );
    let bar = steps_bar(a.steps);
    let (mut top, mut volume) = (Vec::new(), Vec::new());
    let mut write = |session: &phyxel_session::VolumeSession, writer: &mut phyxel::output::FrameWriter| -> Result<()> {
        session.top_surface(&mut top);
        if a.format == FrameFormat::Npy {
            session.displacement(&mut volume);
        }
        let step = session.steps_done();
        writer.write_volume(&top, &volume, d, step, step as f64 * model.time.step)?;
        if let Some(dir) = mesh_dir {
            write_mesh(session, &dir.join(format!("mesh_{step:06}.ply")), false)?;
        }
        Ok(())
    };
    write(&session, &mut writer)?;
    let started = Instant::now();
    let mut failure = None;
    let mut n = 0u64;
    while n < a.steps {
        let chunk = (every - n % every).min(a.steps - n);
        if let Err(e) = session.step(chunk) {
            failure = Some(e);
            break;
        }
        n += chunk;
        write(&session, &mut writer)?;
        bar.set_message(format!("{} markers", session.markers().len()));
        bar.set_position(n);
    }
    bar.finish_and_clear();
    let sim_time = started.elapsed().as_secs_f64();
    let step = session.steps_done();
    if failure.is_some() && step % every != 0 {
        write(&session, &mut writer)?;
    }
    let gif = if a.gif { writer.write_animation("animation.gif", 25)? } else { None };
    match (&a.mesh, mesh_dir) {
        (Some(path), None) => write_mesh(&session, path, true)?,
        (Some(dir), Some(_)) => println!("meshes: {} ({} of them)", dir.display(), step / every + 1),
        _ => {}
    }
    if let Some(e) = failure {
        bail!("{e}; frames up to step {step} are in {}", out.display());
    }
    println!(
        "done: {} steps in {:.2} s ({:.0} steps/s, {:.2} ns per phyxel-step, frames included); {} frames in {}{}",
        step,
        sim_time,
        step as f64 / sim_time.max(1e-9),
        sim_time * 1e9 / (step as f64 * (w * h * d) as f64).max(1.0),
        step / every + 1,
        out.display(),
        gif.map(|g| format!("; animation: {}", g.display())).unwrap_or_default()
    );
    Ok(())
}
