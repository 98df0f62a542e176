//! `phyxel render`: a preset simulated at its own step and drawn offscreen
//! at the video rate, into an mp4 (through ffmpeg), a GIF or PNG frames.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use anyhow::{bail, Context, Result};
use clap::{Args, ValueEnum};
use indicatif::{ProgressBar, ProgressStyle};

use phyxel::markers::MarkerSource;

use phyxel::output::{robust_amplitude, ColorMap};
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
    /// Length of the video in seconds of simulated time.
    #[arg(long, value_name = "S", conflicts_with = "frames")]
    seconds: Option<f64>,
    /// Number of frames (instead of --seconds).
    #[arg(long, value_name = "N")]
    frames: Option<u64>,
    /// Video frames per second (the simulation keeps its own step).
    #[arg(long, default_value_t = 60.0)]
    fps: f64,
    /// Picture size WxH.
    #[arg(long, value_name = "WxH", default_value = "1280x720", value_parser = parse_size)]
    size: [u32; 2],
    /// Rendering method.
    #[arg(long, value_enum, default_value_t = RenderMode::Colormap)]
    mode: RenderMode,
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
    /// Output: FILE.mp4 (needs ffmpeg on PATH), FILE.gif, or a folder DIR/ of PNG frames.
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

enum Sink {
    Frames(PathBuf),
    Gif(image::codecs::gif::GifEncoder<std::io::BufWriter<std::fs::File>>),
    Mp4(std::process::Child),
}

impl Sink {
    fn open(out: &Path, size: [u32; 2], fps: f64) -> Result<Sink> {
        let ext = out.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
        match ext.as_deref() {
            Some("mp4") | Some("mov") | Some("mkv") | Some("webm") => {
                if Command::new("ffmpeg").arg("-version").stdout(Stdio::null()).stderr(Stdio::null()).status().is_err()
                {
                    bail!(
                        "writing {} needs ffmpeg, which is not on PATH: install it (e.g. `apt-get install ffmpeg`), or render to a GIF (--out {}) or to PNG frames (--out {}/)",
                        out.display(),
                        out.with_extension("gif").display(),
                        out.with_extension("").display()
                    );
                }
                let child = Command::new("ffmpeg")
                    .args(["-loglevel", "error", "-y", "-f", "rawvideo", "-pix_fmt", "rgba", "-s"])
                    .arg(format!("{}x{}", size[0], size[1]))
                    .args(["-r", &format!("{fps}"), "-i", "-", "-pix_fmt", "yuv420p"])
                    .arg(out)
                    .stdin(Stdio::piped())
                    .spawn()
                    .context("cannot start ffmpeg")?;
                Ok(Sink::Mp4(child))
            }
            Some("gif") => {
                let f = std::fs::File::create(out).with_context(|| format!("cannot create {}", out.display()))?;
                let mut g = image::codecs::gif::GifEncoder::new_with_speed(std::io::BufWriter::new(f), 10);
                g.set_repeat(image::codecs::gif::Repeat::Infinite)?;
                Ok(Sink::Gif(g))
            }
            None => {
                std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
                Ok(Sink::Frames(out.to_path_buf()))
            }
            Some(e) => bail!("{}: unknown output kind `.{e}`: use .mp4, .gif or a folder", out.display()),
        }
    }

    fn push(&mut self, k: u64, img: image::RgbaImage, fps: f64) -> Result<()> {
        match self {
            Sink::Frames(dir) => {
                let p = dir.join(format!("frame_{k:05}.png"));
                img.save(&p).with_context(|| format!("cannot write {}", p.display()))?;
            }
            Sink::Gif(g) => {
                let delay = image::Delay::from_numer_denom_ms(1000, fps.round().max(1.0) as u32);
                g.encode_frame(image::Frame::from_parts(img, 0, 0, delay))?;
            }
            Sink::Mp4(child) => {
                child
                    .stdin
                    .as_mut()
                    .expect("ffmpeg's stdin")
                    .write_all(img.as_raw())
                    .context("ffmpeg stopped reading")?;
            }
        }
        Ok(())
    }

    fn finish(self) -> Result<()> {
        if let Sink::Mp4(mut child) = self {
            drop(child.stdin.take());
            let s = child.wait()?;
            if !s.success() {
                bail!("ffmpeg failed ({s})");
            }
        }
        Ok(())
    }
}

pub fn render_cmd(a: RenderArgs) -> Result<()> {
    let scene = a.upstream.as_deref().map(phyxel_upstream::scenes::resolve).transpose()?;
    let preset = crate::preset_for(a.preset.as_deref(), scene.as_ref());
    let (model, _, coef) = crate::load_checked(&preset, a.grid, a.force)?;
    anyhow::ensure!(a.fps > 0.0 && a.fps.is_finite(), "--fps must be positive");
    let frames = a.frames.unwrap_or_else(|| (a.seconds.unwrap_or(5.0) * a.fps).round() as u64).max(1);
    let mut src: Box<dyn MarkerSource + Send> = match (&a.markers, &scene) {
        (Some(p), _) => Box::new(phyxel_io::source::Playback::new(
            phyxel_io::open_motion(p)?,
            phyxel_io::source::Timing::Interpolate,
            false,
        )),
        (None, Some(s)) => Box::new(phyxel_upstream::run::Stepped::new(phyxel_upstream::Engine::new(s)?)),
        (None, None) => phyxel::pipeline::marker_source(&model, None)?,
    };
    // the simulation: on the GPU its buffer is drawn as it is; on the CPU one upload a frame
    let sim_gpu = crate::backend::gpu_for(a.backend)?;
    let (mut gpu_sim, mut cpu_sim) = match &sim_gpu {
        Some(g) => (Some(GpuSimulation::new(g.clone(), coef.clone())?), None),
        None => (None, Some(CpuSimulation::with_threads(coef.clone(), a.threads))),
    };
    let draw_gpu = match &sim_gpu {
        Some(g) => g.clone(),
        None => Gpu::new(AdapterChoice::Any).context(
            "rendering needs a GPU adapter (Mesa's software one will do); `phyxel run` writes PNG previews without one",
        )?,
    };
    let mut renderer = Renderer::new(draw_gpu.clone(), [coef.width(), coef.height()], a.size);
    let palette = match (a.axis, a.colormap) {
        (Some((lo, hi)), _) => Palette::Axis(lo, hi),
        (None, Some(m)) => {
            Palette::Named(ColorMap::from_name(m.to_possible_value().unwrap().get_name()).unwrap_or_default())
        }
        (None, None) => {
            Palette::Named(model.preview.colormap.as_deref().and_then(ColorMap::from_name).unwrap_or_default())
        }
    };
    let mut look = Look {
        mode: match a.mode {
            RenderMode::Colormap => Mode::Colormap,
            RenderMode::Bump => Mode::Bump,
            RenderMode::Water => Mode::Water,
            RenderMode::Displacement => Mode::Displacement,
        },
        palette,
        range: a.range.or(model.preview.range).unwrap_or(0.0),
        overlay: a.overlay,
        ..Look::default()
    };
    if look.mode == Mode::Water {
        look.base = [0.78, 0.88, 0.92];
        look.relief = 6.0;
    }
    if let Some(l) = a.light {
        look.light = l;
    }
    if let Some(c) = a.camera {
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
        renderer.set_water_images(&bg, &sky);
    }
    let mut sink = Sink::open(&a.out, a.size, a.fps)?;
    let backend_name = gpu_sim.as_ref().map(|s| s.describe()).or(cpu_sim.as_ref().map(|s| s.describe())).unwrap();
    println!(
        "phyxel render: {} ({}×{} phyxels, {}), {} frames at {} fps, {}×{} {} drawn on {}, into {}",
        model.name,
        coef.width(),
        coef.height(),
        backend_name,
        frames,
        a.fps,
        a.size[0],
        a.size[1],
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
    let tech = coef.tech;
    let mut batch: Vec<Vec<Marker>> = vec![Vec::new(); 64];
    let mut u = Vec::new();
    let mut last_markers: Vec<Marker> = Vec::new();
    let on_gpu = gpu_sim.is_some();
    for k in 0..frames {
        // frame k shows the simulation at k/fps
        let target = ((k as f64 / a.fps) / tech).round() as u64;
        let sim: &mut dyn Backend = match (&mut gpu_sim, &mut cpu_sim) {
            (Some(g), _) => g,
            (_, Some(c)) => c,
            _ => unreachable!(),
        };
        while sim.steps_done() < target {
            let n = ((target - sim.steps_done()) as usize).min(batch.len());
            let t0 = sim.steps_done();
            for (s, f) in batch[..n].iter_mut().enumerate() {
                src.markers_at((t0 + s as u64) as f64 * tech, f);
            }
            let refs: Vec<&[Marker]> = batch[..n].iter().map(Vec::as_slice).collect();
            sim.step_many(&refs)?;
            last_markers.clone_from(&batch[n - 1]);
        }
        if look.range <= 0.0 || !on_gpu {
            sim.read_deformation(&mut u);
            if look.range <= 0.0 {
                // automatic: fixed by the first frame that moves, with headroom
                let amp = robust_amplitude(&u);
                if amp > 0.0 {
                    look.range = 1.5 * amp;
                }
            }
        }
        if look.overlay {
            // the markers of the step shown, in phyxels
            let p = &coef.placement;
            let marks: Vec<[f32; 3]> = last_markers
                .iter()
                .map(|m| {
                    let r = m.radius.unwrap_or(coef.markers.radius);
                    [(m.x - p.origin[0]) / p.pitch[0] - 0.5, (m.y - p.origin[1]) / p.pitch[1] - 0.5, r / p.pitch[0]]
                })
                .collect();
            renderer.set_overlay(&marks);
        }
        let img = match &gpu_sim {
            Some(g) => {
                let (buf, off) = g.heights_buffer();
                renderer.render_buffer(buf, off, coef.ground.rest_length, &look)
            }
            None => renderer.render_field(&u, &look),
        };
        sink.push(k, img, a.fps)?;
        bar.inc(1);
    }
    bar.finish_and_clear();
    sink.finish()?;
    println!("done: {frames} frames in {}", a.out.display());
    Ok(())
}
