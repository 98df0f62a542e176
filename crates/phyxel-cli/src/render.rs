//! `phyxel render`: a preset simulated at its own step and drawn offscreen
//! at the video rate, into an mp4 (through ffmpeg), a GIF or PNG frames.

use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use clap::{Args, ValueEnum};

use indicatif::{ProgressBar, ProgressStyle};

use phyxel::markers::MarkerSource;

use phyxel::output::{robust_amplitude, ColorMap, VideoSink};
use phyxel::{Backend, CpuSimulation, Marker};
use phyxel_gpu::render::{Look, Mode, Palette, Renderer};
use phyxel_gpu::{AdapterChoice, Gpu, GpuSimulation};

#[derive(Clone, Copy, ValueEnum)]
pub enum RenderMode {
    /// The deformation through a colour map.
    Colormap,
    /// Normals of the deformation, lit by a movable light.
    Bump,
    /// A lake bed refracted and a sky reflected by the surface (the paper's lake).
    Water,
    /// The grid as a lit 3D surface seen by an orbit camera.
    Displacement,
}

#[derive(Args)]
pub struct RenderArgs {
    /// A built-in preset or a TOML file [default: ripples, or the paired preset of --upstream's scene].
    #[arg(long)]
    preset: Option<String>,
    /// Markers from an upstream scene (smoke, boats, …) stepped with the simulation.
    #[arg(long, value_name = "SCENE", conflicts_with = "markers")]
    upstream: Option<String>,
    /// Markers from a motion file (.gms, .csv).
    #[arg(long, value_name = "FILE")]
    markers: Option<PathBuf>,
    /// Length of the video in seconds of simulated time [default: the preset's, else 5].
    #[arg(long, value_parser = crate::positive_number, value_name = "S", conflicts_with = "frames")]
    seconds: Option<f64>,
    /// Number of frames (instead of --seconds).
    #[arg(long, value_name = "N")]
    frames: Option<u64>,
    /// A time-lapse of N frames spread evenly over the length (--seconds or the preset's), played at --fps.
    #[arg(long, value_name = "N", conflicts_with = "frames")]
    timelapse: Option<u64>,
    /// Video frames per second (the simulation keeps its own step).
    #[arg(long, value_parser = crate::positive_number, default_value_t = 60.0)]
    fps: f64,
    /// Picture size WxH [default: 1280x720; for side-by-side variants, 480 pixels high with each
    /// grid whole].
    #[arg(long, value_name = "WxH", value_parser = parse_size)]
    size: Option<[u32; 2]>,
    /// Rendering method [default: the preset's, else colormap].
    #[arg(long, value_enum)]
    mode: Option<RenderMode>,
    /// A named colour map (default: the preset's, else pinscreen).
    #[arg(long, value_enum)]
    colormap: Option<crate::Map>,
    /// A two-colour axis LOW:HIGH, colours as R,G,B (0–255): `255,255,255:0,0,0` is Alexeïeff's pinscreen.
    #[arg(long, value_name = "R,G,B:R,G,B", value_parser = parse_axis, conflicts_with = "colormap")]
    axis: Option<([u8; 3], [u8; 3])>,
    /// Deformation shown over ±A (world units) [default: the preset's, else set by the first moving frame].
    #[arg(long, value_name = "A")]
    range: Option<f32>,
    /// Bump: direction towards the light X,Y,Z.
    #[arg(long, value_name = "X,Y,Z", value_parser = parse_vec3)]
    light: Option<[f32; 3]>,
    /// Displacement: the orbit camera YAW,PITCH,DISTANCE (degrees, degrees, half-diagonals).
    #[arg(long, value_name = "YAW,PITCH,D", value_parser = parse_vec3)]
    camera: Option<[f32; 3]>,
    /// Displacement: pan the camera to look at X,Y (fractions of the half-size from the centre).
    #[arg(long, value_name = "X,Y", value_parser = crate::sources::parse_pair)]
    pan: Option<[f32; 2]>,
    /// Displacement: the height of ±range as a fraction of the surface's half-width.
    #[arg(long, value_name = "H")]
    height: Option<f32>,
    /// Draw the markers as spheres of their radius R, the grid's outline and its axes (2D modes).
    #[arg(long)]
    overlay: bool,
    /// Water: the picture seen through the surface (default: a pebbled lake bed); bump: the
    /// picture lit instead of the base colour.
    #[arg(long, value_name = "IMAGE")]
    background: Option<PathBuf>,
    /// Water: the picture reflected by the surface (default: a sky).
    #[arg(long, value_name = "IMAGE")]
    reflection: Option<PathBuf>,
    /// Grid size WxH overriding the preset's.
    #[arg(long, value_name = "WxH", value_parser = crate::parse_grid)]
    grid: Option<[usize; 2]>,
    /// Simulation backend.
    #[arg(long, value_enum, default_value_t = crate::backend::Choice::Auto)]
    backend: crate::backend::Choice,
    /// Worker threads of the CPU backend.
    #[arg(long)]
    threads: Option<usize>,
    /// Output: FILE.mp4 (needs ffmpeg on PATH), FILE.gif, a folder DIR/ of PNG frames, or FILE.png:
    /// one picture, the last frame.
    #[arg(long, value_name = "FILE|DIR/")]
    out: PathBuf,
    /// Render even if the model is unstable.
    #[arg(long)]
    force: bool,
}

fn parse_size(s: &str) -> Result<[u32; 2], String> {
    let (w, h) = s.split_once(['x', 'X']).ok_or_else(|| format!("expected WxH, like 1280x720, got `{s}`"))?;
    let p = |v: &str| v.trim().parse::<u32>().map_err(|_| format!("`{v}` is not a whole number of pixels"));
    let sz = [p(w)?, p(h)?];
    if sz[0] < 8 || sz[1] < 8 || sz[0] > 8192 || sz[1] > 8192 {
        return Err(format!("a picture must be between 8 and 8192 pixels a side, got {}x{}", sz[0], sz[1]));
    }
    Ok(sz)
}

fn parse_rgb(s: &str) -> Result<[u8; 3], String> {
    let v: Vec<&str> = s.split(',').collect();
    let p = |x: &str| x.trim().parse::<u8>().map_err(|_| format!("`{x}` is not a colour value 0–255"));
    match v.as_slice() {
        [r, g, b] => Ok([p(r)?, p(g)?, p(b)?]),
        _ => Err(format!("expected R,G,B, got `{s}`")),
    }
}

fn parse_axis(s: &str) -> Result<([u8; 3], [u8; 3]), String> {
    let (a, b) = s.split_once(':').ok_or_else(|| format!("expected LOW:HIGH as R,G,B:R,G,B, got `{s}`"))?;
    Ok((parse_rgb(a)?, parse_rgb(b)?))
}

fn parse_vec3(s: &str) -> Result<[f32; 3], String> {
    let v: Vec<&str> = s.split(',').collect();
    let p = |x: &str| x.trim().parse::<f32>().map_err(|_| format!("`{x}` is not a number"));
    match v.as_slice() {
        [x, y, z] => Ok([p(x)?, p(y)?, p(z)?]),
        _ => Err(format!("expected X,Y,Z, got `{s}`")),
    }
}

/// One model drawn: its simulation (on the GPU, drawn from its own buffer;
/// on the CPU, uploaded once a frame) and its renderer.
struct Panel {
    caption: String,
    coef: phyxel::Coefficients,
    gpu_sim: Option<GpuSimulation>,
    cpu_sim: Option<CpuSimulation>,
    renderer: Renderer,
}

impl Panel {
    fn sim(&mut self) -> &mut dyn Backend {
        match (&mut self.gpu_sim, &mut self.cpu_sim) {
            (Some(g), _) => g,
            (_, Some(c)) => c,
            _ => unreachable!("a panel has one simulation"),
        }
    }
}

/// The mode a preset asks for, by its name there.
fn mode_named(name: &str) -> Option<RenderMode> {
    RenderMode::from_str(name, true).ok()
}

pub fn render_cmd(a: RenderArgs) -> Result<()> {
    let flag_scene = a.upstream.as_deref().map(phyxel_upstream::scenes::resolve).transpose()?;
    let preset = crate::preset_for(a.preset.as_deref(), flag_scene.as_ref());
    let (model, source, _) = crate::load_checked(&preset, a.grid, a.force)?;
    let scene = crate::scene_for(flag_scene, &model, a.markers.is_some())?;
    anyhow::ensure!(a.fps > 0.0 && a.fps.is_finite(), "--fps must be positive");
    let seconds = a.seconds.or(model.preview.seconds).unwrap_or(5.0);
    let still = a.out.extension().is_some_and(|e| e.eq_ignore_ascii_case("png"));
    let frames = a.timelapse.or(a.frames).unwrap_or_else(|| (seconds * a.fps).round() as u64).max(1);
    // simulated seconds between two frames: the video's rate, or the time-lapse's
    let frame_dt = match a.timelapse {
        Some(n) => seconds / n.max(1) as f64,
        None => 1.0 / a.fps,
    };
    let mut src: Box<dyn MarkerSource + Send> = match (&a.markers, &scene) {
        (Some(p), _) => Box::new(phyxel_io::source::Playback::new(
            phyxel_io::open_motion(p)?,
            phyxel_io::source::Timing::Interpolate,
            false,
        )),
        (None, Some(s)) => Box::new(phyxel_upstream::run::Stepped::new(phyxel_upstream::Engine::new(s)?)),
        (None, None) => phyxel::pipeline::marker_source(&model, None)?,
    };
    // the variants of `[compare]` side by side, each in its own panel
    let variants = model.variants().map_err(|e| anyhow::anyhow!("{source}: {e}"))?;
    let n = variants.len() as u32;
    const GAP: u32 = 4;
    let size = a.size.unwrap_or_else(|| {
        if n == 1 {
            [1280, 720]
        } else {
            // each panel shows its whole grid (the renderer covers a panel, keeping the aspect)
            let pw = (480.0 * model.grid.width() as f32 / model.grid.height() as f32).round() as u32;
            [n * pw + GAP * (n - 1), 480]
        }
    });
    let panel_w = (size[0].saturating_sub(GAP * (n - 1))) / n;
    anyhow::ensure!(panel_w >= 8, "--size {}x{} is too narrow for {n} panels side by side", size[0], size[1]);
    let sim_gpu = crate::backend::gpu_for(a.backend)?;
    let draw_gpu = match &sim_gpu {
        Some(g) => g.clone(),
        None => Gpu::new(AdapterChoice::Any).context(
            "rendering needs a GPU adapter (Mesa's software one will do); `phyxel run` writes PNG previews without one",
        )?,
    };
    let mut panels = Vec::with_capacity(variants.len());
    for (caption, vm) in &variants {
        let coef = phyxel::Coefficients::new(vm, &source)?;
        let stab = coef.stability();
        if !stab.is_stable() && !a.force {
            bail!("{source} ({caption}): {} (pass --force to render it anyway)", stab.refusal());
        }
        let (gpu_sim, cpu_sim) = match &sim_gpu {
            Some(g) => (Some(GpuSimulation::new(g.clone(), coef.clone())?), None),
            None => (None, Some(CpuSimulation::with_threads(coef.clone(), a.threads))),
        };
        let mut renderer = Renderer::new(draw_gpu.clone(), [coef.width(), coef.height()], [panel_w, size[1]]);
        renderer.set_solid(coef.fields.mobile.as_deref());
        panels.push(Panel { caption: caption.clone(), coef, gpu_sim, cpu_sim, renderer });
    }
    let palette = match (a.axis, a.colormap) {
        (Some((lo, hi)), _) => Palette::Axis(lo, hi),
        (None, Some(m)) => {
            Palette::Named(ColorMap::from_name(m.to_possible_value().unwrap().get_name()).unwrap_or_default())
        }
        (None, None) => {
            Palette::Named(model.preview.colormap.as_deref().and_then(ColorMap::from_name).unwrap_or_default())
        }
    };
    let mode = match (a.mode, model.preview.mode.as_deref().and_then(mode_named)) {
        (Some(m), _) | (None, Some(m)) => m,
        (None, None) => RenderMode::Colormap,
    };
    let mut look = Look {
        mode: match mode {
            RenderMode::Colormap => Mode::Colormap,
            RenderMode::Bump => Mode::Bump,
            RenderMode::Water => Mode::Water,
            RenderMode::Displacement => Mode::Displacement,
        },
        palette,
        range: a.range.or(model.preview.range).unwrap_or(0.0),
        overlay: a.overlay || model.preview.overlay,
        ..Look::default()
    };
    if look.mode == Mode::Water {
        look.base = [0.78, 0.88, 0.92];
        look.relief = 6.0;
    }
    if let Some(l) = a.light.or(model.preview.light) {
        look.light = l;
    }
    if let Some(c) = a.camera.or(model.preview.camera) {
        look.camera = c;
    }
    if let Some(h) = a.height {
        look.height = h;
    }
    if let Some(p) = a.pan {
        look.target = p;
    }
    look.base_image = look.mode == Mode::Bump && a.background.is_some();
    if a.background.is_some() || a.reflection.is_some() {
        let open = |p: &Option<PathBuf>, default: fn(u32) -> image::RgbaImage| -> Result<image::RgbaImage> {
            match p {
                Some(p) => {
                    Ok(image::open(p).with_context(|| format!("cannot read the image {}", p.display()))?.to_rgba8())
                }
                None => Ok(default(256)),
            }
        };
        let bg = open(&a.background, phyxel_gpu::render::default_background)?;
        let sky = open(&a.reflection, phyxel_gpu::render::default_sky)?;
        for p in &mut panels {
            p.renderer.set_water_images(&bg, &sky);
        }
    }
    let mut sink = if still { VideoSink::Still(a.out.clone(), None) } else { VideoSink::open(&a.out, size, a.fps)? };
    let backend_name = panels[0].sim().describe();
    let (gw, gh) = (panels[0].coef.width(), panels[0].coef.height());
    println!(
        "phyxel render: {}{} ({gw}×{gh} phyxels, {backend_name}), {} at {} fps ({seconds} s), {}×{} {} drawn on {}, into {}",
        model.name,
        if n > 1 {
            format!(" [{}]", panels.iter().map(|p| p.caption.as_str()).collect::<Vec<_>>().join(" | "))
        } else {
            String::new()
        },
        if still { format!("the last of {frames} frames") } else { format!("{frames} frames") },
        a.fps,
        size[0],
        size[1],
        match look.mode {
            Mode::Colormap => "colour-mapped",
            Mode::Bump => "bump-mapped",
            Mode::Water => "water",
            Mode::Displacement => "displaced-surface",
        },
        draw_gpu.describe(),
        a.out.display()
    );
    let bar = ProgressBar::new(frames);
    bar.set_style(
        ProgressStyle::with_template("{bar:40.cyan/blue} {pos}/{len} frames  {per_sec}  eta {eta}")
            .unwrap()
            .progress_chars("█▉▊▋▌▍▎▏ "),
    );
    let tech = panels[0].coef.tech;
    let mut batch: Vec<Vec<Marker>> = vec![Vec::new(); 64];
    let mut u = Vec::new();
    let mut last_markers: Vec<Marker> = Vec::new();
    let mut done = 0u64;
    for k in 0..frames {
        // frame k shows the simulation at k·frame_dt (a time-lapse ends on the
        // length itself); every panel takes the same markers
        let t = if a.timelapse.is_some() { (k + 1) as f64 * frame_dt } else { k as f64 * frame_dt };
        let target = (t / tech).round() as u64;
        while done < target {
            let m = ((target - done) as usize).min(batch.len());
            for (s, f) in batch[..m].iter_mut().enumerate() {
                src.markers_at((done + s as u64) as f64 * tech, f);
            }
            let refs: Vec<&[Marker]> = batch[..m].iter().map(Vec::as_slice).collect();
            for p in &mut panels {
                p.sim().step_many(&refs).with_context(|| format!("{} ({})", model.name, p.caption))?;
            }
            last_markers.clone_from(&batch[m - 1]);
            done += m as u64;
        }
        if still && k + 1 < frames {
            bar.inc(1);
            continue;
        }
        let mut picture = image::RgbaImage::from_pixel(size[0], size[1], image::Rgba([24, 24, 24, 255]));
        for (pi, p) in panels.iter_mut().enumerate() {
            let on_gpu = p.gpu_sim.is_some();
            if look.range <= 0.0 || !on_gpu {
                p.sim().read_deformation(&mut u);
                if look.range <= 0.0 {
                    // automatic: fixed by the first frame that moves, with headroom
                    let amp = robust_amplitude(&u);
                    if amp > 0.0 {
                        look.range = 1.5 * amp;
                    }
                }
            }
            if look.overlay {
                // the markers of the step shown
                p.renderer.set_overlay_markers(&last_markers, &p.coef);
            }
            let img = match &p.gpu_sim {
                Some(g) => {
                    let (buf, off) = g.heights_buffer();
                    p.renderer.render_buffer(buf, off, p.coef.ground.rest_length, &look)
                }
                None => p.renderer.render_field(&u, &look),
            };
            image::imageops::replace(&mut picture, &img, (pi as u32 * (panel_w + GAP)) as i64, 0);
        }
        sink.push(k, picture, a.fps)?;
        bar.inc(1);
    }
    bar.finish_and_clear();
    sink.finish()?;
    if still {
        println!("done: the picture at {seconds} s in {}", a.out.display());
    } else {
        println!("done: {frames} frames in {}", a.out.display());
    }
    Ok(())
}
