//! `phyxel render` of a volume (docs/gpu.md#drawing-a-volume): the block
//! stepped to each frame's time, drawn from the GPU kernel's buffer in
//! place, or from the CPU kernel's state in one upload.

use anyhow::{Context, Result};

use phyxel::output::{VideoSink, VolumeView};
use phyxel_gpu::render::volume::{VolumeLook, VolumeRenderer};
use phyxel_gpu::{AdapterChoice, Gpu, GpuVolume};
use phyxel_session::{Placement, SourceKind, VolumeSession};

use super::RenderArgs;

pub(super) fn parse_slice(s: &str) -> Result<(u8, f32), String> {
    let (axis, at) = s.split_once(':').ok_or_else(|| format!("`{s}`: give AXIS:AT, e.g. y:0.5"))?;
    let axis = match axis.trim() {
        "x" => 0,
        "y" => 1,
        "z" => 2,
        other => return Err(format!("`{other}` is not an axis: x, y or z")),
    };
    let at: f32 = at.trim().parse().map_err(|_| format!("`{at}` is not a number from 0 to 1"))?;
    if !(0.0..=1.0).contains(&at) {
        return Err(format!("{at}: where the slice cuts is 0 to 1 across the block"));
    }
    Ok((axis, at))
}

pub(super) fn render_volume(a: RenderArgs, loaded: phyxel_session::Loaded) -> Result<()> {
    let (model, origin) = (loaded.model, loaded.origin);
    let coef = loaded.volume.expect("a volume");
    anyhow::ensure!(!a.audio.wanted(), "{origin}: a volume is not heard yet (--audio is a coat's)");
    anyhow::ensure!(a.mode.is_none(), "--mode draws a coat; a volume is drawn by --view surface|raymarch|slice");
    anyhow::ensure!(a.fps > 0.0 && a.fps.is_finite(), "--fps must be positive");
    let seconds = a.seconds.or(model.preview.seconds).unwrap_or(5.0);
    let still = a.out.extension().is_some_and(|e| e.eq_ignore_ascii_case("png"));
    let frames = a.timelapse.or(a.frames).unwrap_or_else(|| (seconds * a.fps).round() as u64).max(1);
    let frame_dt = match a.timelapse {
        Some(n) => seconds / n.max(1) as f64,
        None => 1.0 / a.fps,
    };
    let size = a.size.unwrap_or([1280, 720]);
    let placement = Placement::new(a.backend).with_threads(a.threads).resolve()?;
    // one device for the kernel and the drawing, so a GPU kernel is drawn in place
    let gpu = match &placement.gpu {
        Some(g) => g.clone(),
        None => Gpu::new(AdapterChoice::Any).context(
            "rendering needs a GPU adapter (Mesa's software one will do); `phyxel run` writes the volume's frames without one",
        )?,
    };
    let source = phyxel_session::source_for(a.markers.as_ref().map(SourceKind::file), a.upstream.as_deref(), &model)?;
    let mut session = VolumeSession::new(model.clone(), origin.clone(), coef.clone(), placement)?;
    if let Some(source) = &source {
        session.add_source(source)?;
    }
    let mut renderer = VolumeRenderer::new(gpu.clone(), &coef, size);
    let mut look = VolumeLook::default();
    if let Some(v) = a.view.or(model.preview.view) {
        look.view = v;
    }
    if let Some(c) = model.preview.camera {
        look.camera = c;
    }
    // the surface is clay-coloured unless a channel colours it
    look.channel = a.channel.or(model.preview.channel).unwrap_or(if look.view == VolumeView::Surface {
        phyxel::output::VolumeChannel::Density
    } else {
        phyxel::output::VolumeChannel::Magnitude
    });
    if let Some(s) = a.slice {
        look.slice = s;
    }
    if let Some(n) = a.ray_steps {
        look.steps = n;
    }
    if let Some(c) = a.camera {
        look.camera = c;
    }
    if let Some(m) = model.preview.colormap {
        look.palette = phyxel_gpu::render::Palette::Named(m);
    }
    if let Some(l) = a.light {
        look.light = l;
    }
    if let Some(m) = a.colormap {
        look.palette = phyxel_gpu::render::Palette::Named(m);
    }
    if let Some((lo, hi)) = a.axis {
        look.palette = phyxel_gpu::render::Palette::Axis(lo, hi);
    }
    look.range = a.range.or(model.preview.range).unwrap_or(0.0);
    let mut sink = if still { VideoSink::still(&a.out, size) } else { VideoSink::open(&a.out, size, a.fps)? };
    println!(
        "phyxel render: {} (a volume of {}×{}×{} phyxels, {}), {} at {} fps ({seconds} s), {}×{} {} drawn on {}, into {}",
        model.name,
        coef.width(),
        coef.height(),
        coef.depth,
        session.simulation().describe(),
        if still { format!("the last of {frames} frames") } else { format!("{frames} frames") },
        a.fps,
        size[0],
        size[1],
        match look.view {
            VolumeView::Surface => "surface".to_string(),
            VolumeView::Raymarch => format!("ray-marched {:?}", look.channel).to_lowercase(),
            VolumeView::Slice => format!("slice of {:?}", look.channel).to_lowercase(),
        },
        gpu.describe(),
        a.out.display()
    );
    let bar = super::frames_bar(frames);
    let tech = coef.layer.tech;
    for k in 0..frames {
        let t = if a.timelapse.is_some() { (k + 1) as f64 * frame_dt } else { k as f64 * frame_dt };
        let due = (t / tech).round() as u64;
        let done = session.steps_done();
        if due > done {
            session.step(due - done).map_err(|e| anyhow::anyhow!("{}: {e}", model.name))?;
        }
        if still && k + 1 < frames {
            bar.inc(1);
            continue;
        }
        renderer.set_markers_of(session.markers(), &coef);
        let sim = session.simulation();
        let img = match sim.as_any().downcast_ref::<GpuVolume>() {
            Some(g) => {
                let (buf, off) = g.displacement_buffer();
                renderer.render_buffer(buf, off, &look)
            }
            None => renderer.render_state(sim.state(), &look),
        };
        sink.push(k, img, a.fps)?;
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
