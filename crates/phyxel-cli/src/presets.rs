//! `phyxel presets` and `phyxel check`: the built-in presets, the gallery
//! page, and a model's per-step coefficients with its stability margin.

use anyhow::{bail, Result};
use phyxel::coefficients::Coefficients;
use phyxel::model::presets;

pub fn list_presets(long: bool, markdown: Option<&str>) -> Result<()> {
    if let Some(dir) = markdown {
        return gallery_page(dir);
    }
    // the coats, then the volumes (docs/model.md#volumes-the-3d-dpcm)
    let all = || presets::BUILT_IN.iter().chain(presets::VOLUMES);
    let widest = all().map(|(n, _)| n.len()).max().unwrap_or(0);
    for (name, _) in all() {
        let m = presets::built_in(name)?;
        let size = match m.grid.depth {
            Some(d) => format!("{}×{}×{d}", m.grid.width(), m.grid.height()),
            None => format!("{}×{}", m.grid.width(), m.grid.height()),
        };
        let mut extra = Vec::new();
        if let Some(u) = &m.upstream {
            extra.push(format!("scene {u}"));
        }
        if let Some(c) = &m.compare {
            extra.push(format!("compares {}", c.key));
        }
        let extra = if extra.is_empty() { String::new() } else { format!("  [{}]", extra.join(", ")) };
        println!("{name:<widest$} {size:<10} {}{extra}", m.title());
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
    for (name, _) in presets::BUILT_IN.iter().chain(presets::VOLUMES) {
        let m = presets::built_in(name)?;
        if *name == "bench" {
            continue; // the benchmark's configuration: no picture to see
        }
        println!("## `{name}`\n");
        println!("| picture | animation |\n|---|---|");
        println!("| ![{name}]({dir}/{name}.png) | ![{name} animated]({dir}/{name}.gif) |\n");
        println!("{}\n", m.description.split_whitespace().collect::<Vec<_>>().join(" "));
        let mut facts = vec![match m.grid.depth {
            Some(d) => format!(
                "a volume of {}×{}×{d} phyxels, drawn as {}",
                m.grid.width(),
                m.grid.height(),
                match m.preview.view.unwrap_or_default() {
                    phyxel::output::VolumeView::Surface => "its surface",
                    phyxel::output::VolumeView::Raymarch => "a ray-marched cloud",
                    phyxel::output::VolumeView::Slice => "a slice",
                }
            ),
            None => format!("{}×{} phyxels", m.grid.width(), m.grid.height()),
        }];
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
        if let Some(sd) = m.audio.as_ref().and_then(|a| a.sounding.as_ref()) {
            facts.push(format!("heard through its sounding coat `{}`", sd.model));
        } else if let Some(a) = &m.audio {
            facts.push(format!(
                "heard at {} point{} ({} channel{}) at {:.0} Hz",
                a.listen.len(),
                plural(a.listen.len()),
                a.channels,
                plural(a.channels),
                1.0 / m.time.step
            ));
        }
        println!("{}.\n", facts.join(", "));
        if m.audio.is_some() {
            // its sound, and what the sound is made of (docs/audio.md)
            println!("Sound: [{name}.wav]({dir}/{name}.wav).\n\n![{name} spectrogram]({dir}/{name}-spectrogram.png)\n");
            println!(
                "```sh\nphyxel run --preset {name} --steps {} --audio {name}.wav\n```\n",
                (1.0 / m.time.step).round()
            );
        }
        println!("```sh\nphyxel render --preset {name} --out {name}.mp4\n```\n");
        if m.grid.is_volume() {
            println!("```sh\nphyxel run --preset {name} --mesh {name}.ply\n```\n");
        }
    }
    Ok(())
}

fn plural(n: usize) -> &'static str {
    if n == 1 {
        ""
    } else {
        "s"
    }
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

/// The lattice's lowest modes in Hz and their decay (docs/audio.md#modes).
fn print_modes(c: &Coefficients) {
    match phyxel::audio::lowest_modes(c, 5) {
        Ok(modes) if !modes.is_empty() => {
            println!("lowest modes ({} Hz steps; mode (p, q), frequency, decay to 1/e):", 1.0 / c.tech);
            for m in modes {
                let tau = if m.tau.is_finite() { format!("{:.4} s", m.tau) } else { "none (undamped)".into() };
                println!("  ({}, {})  {:>10.3} Hz  {tau}", m.p, m.q, m.hz);
            }
        }
        Ok(_) => println!("lowest modes: none rings (every mode overdamped)"),
        Err(why) => println!("lowest modes: not computed: {why}"),
    }
}

pub fn check(preset: &str, force: bool) -> Result<()> {
    let (model, source) = presets::resolve(preset)?;
    let volume =
        if model.grid.is_volume() { Some(phyxel::volume::VolumeCoefficients::new(&model, &source)?) } else { None };
    let c = match &volume {
        Some(v) => v.layer.clone(),
        None => Coefficients::new(&model, &source)?,
    };
    let s = volume.as_ref().map_or_else(|| c.stability(), |v| v.stability());
    println!("{} — {}", model.name, source);
    println!(
        "grid        {}×{} phyxels, pitch {:?}, origin {:?}, plane {}",
        c.width(),
        c.height(),
        c.calibration.pitch,
        c.calibration.origin,
        c.calibration.plane
    );
    if let Some(v) = &volume {
        println!(
            "volume      {} layers, pitch {} (top layer at the plane), {:?} motion, faces W/E/S/N/bottom/top {:?}",
            v.depth, v.dz, v.motion, v.faces
        );
        println!(
            "            links summed {}, about {} of memory",
            if v.grouped.is_some() { "in the grouped form" } else { "link by link" },
            phyxel::model::human_bytes(phyxel::volume::VolumeCoefficients::memory_estimate(&model))
        );
    }
    println!("time step   {} s, mass {} kg", model.time.step, model.time.mass);
    println!("per-step coefficients (K = k·Tech²/m, Z = b·Tech/m):");
    println!(
        "  ground     {:?}: K0 = {:.6}  Z0 = {:.6}  L0 = {}  S = {}  recovery = {}",
        c.ground.law, c.ground.k0, c.ground.z0, c.ground.rest_length, c.ground.threshold, c.ground.recovery
    );
    println!(
        "  neighbours {:?}, {} links (reach {}): Kn = {:.6}  Zn = {:.6}  slope = {}",
        model.neighbours.topology,
        volume.as_ref().map_or(c.links.stencil.links.len(), |v| v.links.len()),
        c.links.stencil.reach(),
        c.links.kn,
        c.links.zn,
        c.links.slope
    );
    println!(
        "  markers    R = {}  Km = {:.6}  Zm = {:.6}  f = {}  2D height = {}",
        c.markers.radius, c.markers.km, c.markers.zm, c.markers.flattening, c.markers.height_2d
    );
    if volume.is_none() {
        println!("  boundary   {:?}", c.edge);
    }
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
    if volume.is_none() {
        print_modes(&c);
    }
    if let Some(sd) = model.audio.as_ref().and_then(|a| a.sounding.as_ref()) {
        // the coat that is heard (docs/audio.md#a-seen-coat-and-a-heard-one)
        let spec = sd.clone();
        let seen = c.clone();
        let heard = phyxel_session::sounding::Sounding::open(&spec, &source, &seen)?;
        let hc = heard.coefficients();
        println!(
            "sounding coat {} — {}×{} phyxels at {} Hz, {} of its steps a step, offset {:?}; {}",
            heard.model().name,
            hc.width(),
            hc.height(),
            1.0 / hc.tech,
            heard.ratio(),
            spec.offset,
            if hc.stability().is_stable() { "stable" } else { "UNSTABLE" }
        );
        print_modes(hc);
    }
    let coupling = coupling_check(&model, &c)?;
    if let Some(cs) = &coupling {
        println!(
            "coupling (stable when gain·contacts·km·T²/M < 1): gain {} on masses of {} kg at the lightest, \
             up to {} contacts of {} N/m: {:.3}",
            cs.gain, cs.lightest, cs.contacts, cs.km, cs.value
        );
        if !cs.is_stable() && !force {
            bail!(
                "{source}: the two-way coupling is unstable ({:.3} ≥ 1): lower the scene's `coupling.gain`, \
                 make its coupled masses heavier or the markers smaller",
                cs.value
            );
        }
    }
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

/// The coupling's stability, when the preset's upstream scene is coupled.
fn coupling_check(model: &phyxel::Model, c: &Coefficients) -> Result<Option<phyxel_upstream::CouplingStability>> {
    let Some(scene) = &model.upstream else { return Ok(None) };
    let engine = phyxel_upstream::Engine::new(&phyxel_upstream::scenes::resolve(scene)?)?;
    let pitch = [c.calibration.pitch[0] as f64, c.calibration.pitch[1] as f64];
    Ok(engine.coupling_stability(model.markers.stiffness, c.markers.radius as f64, pitch))
}
