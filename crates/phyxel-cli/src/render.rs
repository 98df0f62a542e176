//! `phyxel render`: a preset simulated at its own step and drawn offscreen
//! at the video rate, into an mp4 (through ffmpeg), a GIF or PNG frames.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};

use phyxel::output::{ColorMap, RenderMode, VideoSink};
use phyxel::Backend;
use phyxel_gpu::render::Renderer;
use phyxel_gpu::{AdapterChoice, Gpu};
use phyxel_session::{AutoRange, Look, Palette, Placement, Session, SourceKind};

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
    #[arg(long, value_parser = crate::args::positive_number, value_name = "S", conflicts_with = "frames")]
    seconds: Option<f64>,
    /// Number of frames (instead of --seconds).
    #[arg(long, value_name = "N")]
    frames: Option<u64>,
    /// A time-lapse of N frames spread evenly over the length (--seconds or the preset's), played at --fps.
    #[arg(long, value_name = "N", conflicts_with = "frames")]
    timelapse: Option<u64>,
    /// Video frames per second (the simulation keeps its own step).
    #[arg(long, value_parser = crate::args::positive_number, default_value_t = 60.0)]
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
    colormap: Option<ColorMap>,
    /// A two-colour axis LOW:HIGH, colours as R,G,B (0–255): `255,255,255:0,0,0` is Alexeïeff's pinscreen.
    #[arg(long, value_name = "R,G,B:R,G,B", value_parser = parse_axis, conflicts_with = "colormap")]
    axis: Option<([u8; 3], [u8; 3])>,
    /// Deformation shown over ±A (world units) [default: the preset's, else set by the first moving frame].
    #[arg(long, value_name = "A")]
    range: Option<f32>,
    /// Bump: direction towards the light X,Y,Z.
    #[arg(long, value_name = "X,Y,Z", value_parser = parse_vec3, allow_hyphen_values = true)]
    light: Option<[f32; 3]>,
    /// Displacement: the orbit camera YAW,PITCH,DISTANCE (degrees, degrees, half-diagonals).
    #[arg(long, value_name = "YAW,PITCH,D", value_parser = parse_vec3, allow_hyphen_values = true)]
    camera: Option<[f32; 3]>,
    /// Displacement: pan the camera to look at X,Y (fractions of the half-size from the centre).
    #[arg(long, value_name = "X,Y", value_parser = crate::source_args::parse_pair, allow_hyphen_values = true)]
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
    #[arg(long, value_name = "WxH", value_parser = crate::args::parse_grid)]
    grid: Option<[usize; 2]>,
    /// Simulation backend.
    #[arg(long, value_enum, default_value_t = phyxel_session::BackendChoice::Auto)]
    backend: phyxel_session::BackendChoice,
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
    #[command(flatten)]
    audio: crate::audio_args::AudioArgs,
    /// A volume: how it is seen — its carved surface, a ray-marched cloud of --channel, or a slice.
    #[arg(long, value_enum)]
    view: Option<phyxel::output::VolumeView>,
    /// A volume: what colours it: |u − L0| (magnitude), one component of it, or the density.
    #[arg(long, value_enum)]
    channel: Option<phyxel::output::VolumeChannel>,
    /// A volume's slice: AXIS:AT, the axis x, y or z and where it cuts, 0 to 1 across the block.
    #[arg(long, value_name = "AXIS:AT", value_parser = volume::parse_slice)]
    slice: Option<(u8, f32)>,
    /// A volume: samples along each ray (more: finer, slower).
    #[arg(long, value_name = "N")]
    ray_steps: Option<u32>,
}

mod volume;

/// The progress of a render, a frame at a time.
fn frames_bar(frames: u64) -> ProgressBar {
    let bar = ProgressBar::new(frames);
    bar.set_style(
        ProgressStyle::with_template("{bar:40.cyan/blue} {pos}/{len} frames  {per_sec}  eta {eta}")
            .unwrap()
            .progress_chars("█▉▊▋▌▍▎▏ "),
    );
    bar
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

/// One model drawn: its session (on the GPU, drawn from its own buffer;
/// on the CPU, uploaded once a frame) and its renderer.
struct Panel {
    caption: String,
    session: Session,
    renderer: Renderer,
}

pub fn render_cmd(a: RenderArgs) -> Result<()> {
    let loaded = phyxel_session::load_for(a.preset.as_deref(), a.upstream.as_deref(), a.grid, a.force)?;
    if let Some(w) = &loaded.warning {
        eprintln!("warning: {w}");
    }
    if loaded.volume.is_some() {
        return volume::render_volume(a, loaded);
    }
    if let Some(v) = a.view {
        anyhow::ensure!(
            a.channel.is_none() && a.slice.is_none() && a.ray_steps.is_none(),
            "--view, --channel, --slice and --ray-steps draw a volume: {} is a 2D coat (its modes: --mode)",
            loaded.origin
        );
        anyhow::bail!("--view {}: {} is a 2D coat; a coat is drawn by --mode", v.name(), loaded.origin);
    }
    let (model, origin) = (loaded.model, loaded.origin);
    anyhow::ensure!(a.fps > 0.0 && a.fps.is_finite(), "--fps must be positive");
    let seconds = a.seconds.or(model.preview.seconds).unwrap_or(5.0);
    let still = a.out.extension().is_some_and(|e| e.eq_ignore_ascii_case("png"));
    let frames = a.timelapse.or(a.frames).unwrap_or_else(|| (seconds * a.fps).round() as u64).max(1);
    // simulated seconds between two frames: the video's rate, or the time-lapse's
    let frame_dt = match a.timelapse {
        Some(n) => seconds / n.max(1) as f64,
        None => 1.0 / a.fps,
    };
    // every panel takes the same markers: its own copy of one source
    let source = phyxel_session::source_for(a.markers.as_ref().map(SourceKind::file), a.upstream.as_deref(), &model)?;
    // the variants of `[compare]` side by side, each in its own panel
    let variants = model.variants().map_err(|e| anyhow::anyhow!("{origin}: {e}"))?;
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
    if a.audio.wanted() {
        // the sound of the run the video shows, sample for sample (docs/audio.md#with-a-video)
        anyhow::ensure!(
            a.audio.audio_out.is_none(),
            "--audio-out plays live: `phyxel listen` does that; render takes --audio FILE.wav"
        );
        anyhow::ensure!(n == 1, "--audio hears one coat: {origin} shows {n} variants side by side");
        anyhow::ensure!(
            a.timelapse.is_none(),
            "--audio with --timelapse: a time-lapse skips the time between its frames, so no sound fits it"
        );
    }
    // one device for the simulation and the drawing, so a GPU panel is drawn in place
    let mut placement = Placement::new(a.backend).with_threads(a.threads);
    if a.audio.wanted() {
        placement = placement.for_listening();
    }
    let placement = placement.resolve()?;
    let draw_gpu = match &placement.gpu {
        Some(g) => g.clone(),
        None => Gpu::new(AdapterChoice::Any).context(
            "rendering needs a GPU adapter (Mesa's software one will do); `phyxel run` writes PNG previews without one",
        )?,
    };
    let mut panels = Vec::with_capacity(variants.len());
    for (caption, vm) in &variants {
        let (coef, warning) = phyxel_session::open::checked(vm, &origin, phyxel_session::open::Force::cli(a.force))
            .with_context(|| format!("variant {caption}"))?;
        if let Some(w) = warning {
            tracing::warn!("{caption}: {w}");
        }
        let renderer = Renderer::for_model(draw_gpu.clone(), &coef, [panel_w, size[1]]);
        let mut session = Session::new(vm.clone(), origin.clone(), coef, placement.clone())?;
        if let Some(source) = &source {
            session.add_source(source)?;
        }
        a.audio.start(&mut session)?;
        panels.push(Panel { caption: caption.clone(), session, renderer });
    }
    // the preset's look, with what the command line asks over it
    let mut look = Look::for_preview(&model.preview);
    if let Some(m) = a.mode {
        look.set_mode(m);
    }
    match (a.axis, a.colormap) {
        (Some((lo, hi)), _) => look.palette = Palette::Axis(lo, hi),
        (None, Some(m)) => look.palette = Palette::Named(m),
        (None, None) => {}
    }
    if let Some(r) = a.range {
        look.range = r;
    }
    look.overlay |= a.overlay;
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
    look.base_image = look.mode == RenderMode::Bump && a.background.is_some();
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
    let mut sink = if still { VideoSink::still(&a.out, size) } else { VideoSink::open(&a.out, size, a.fps)? };
    let backend_name = panels[0].session.simulation().describe();
    let (gw, gh) = (model.grid.width(), model.grid.height());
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
        look.mode.describe(),
        draw_gpu.describe(),
        a.out.display()
    );
    let bar = frames_bar(frames);

    let mut u = Vec::new();
    for k in 0..frames {
        // frame k shows the simulation at k·frame_dt (a time-lapse ends on the length itself)
        let t = if a.timelapse.is_some() { (k + 1) as f64 * frame_dt } else { k as f64 * frame_dt };
        for p in &mut panels {
            p.session.advance_to(t).with_context(|| format!("{} ({})", model.name, p.caption))?;
        }
        if still && k + 1 < frames {
            bar.inc(1);
            continue;
        }
        let mut picture = image::RgbaImage::from_pixel(size[0], size[1], image::Rgba([24, 24, 24, 255]));
        // the sessions' automatic range (one policy, docs/session.md#the-automatic-range), the
        // largest of the panels', so that they compare
        let auto = AutoRange::is_asked_by(&look).then(|| {
            let ranges = panels.iter_mut().filter_map(|p| p.session.auto_range_now(None));
            AutoRange::from_range(ranges.reduce(f32::max))
        });
        for (pi, p) in panels.iter_mut().enumerate() {
            if !p.session.simulation().is_gpu() {
                p.session.deformation(&mut u);
            }
            let look = auto.map_or_else(|| look.clone(), |a| a.apply(&look));
            if look.overlay {
                // the markers of the step shown
                p.renderer.set_overlay_markers(p.session.markers(), p.session.coefficients());
            }
            let l0 = p.session.coefficients().ground.rest_length;
            let img = match p.session.simulation().heights_buffer() {
                Some((buf, off)) => p.renderer.render_buffer(buf, off, l0, &look),
                None => p.renderer.render_field(&u, &look),
            };
            image::imageops::replace(&mut picture, &img, (pi as u32 * (panel_w + GAP)) as i64, 0);
        }
        sink.push(k, picture, a.fps)?;
        bar.inc(1);
    }
    bar.finish_and_clear();
    sink.finish()?;
    if a.audio.wanted() && !still {
        // the last frame shows for 1/fps: its sound lasts as long, so the two end together
        let end = frames as f64 * frame_dt;
        panels[0].session.advance_to(end).with_context(|| format!("{} at its end", model.name))?;
    }
    a.audio.finish(&mut panels[0].session)?;
    if let (Some(wav), false) = (&a.audio.audio, still) {
        if phyxel::output::video::carries_sound(&a.out) {
            phyxel::output::video::add_sound(&a.out, wav)?;
            println!("sound: {} carries {} from its first frame", a.out.display(), wav.display());
        }
    }
    if still {
        println!("done: the picture at {seconds} s in {}", a.out.display());
    } else {
        println!("done: {frames} frames in {}", a.out.display());
    }
    Ok(())
}
