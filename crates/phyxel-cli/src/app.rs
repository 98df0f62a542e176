//! `phyxel app` (and `phyxel` with no arguments): the interactive
//! application; without a display, one line says so and the headless
//! default run takes its place.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use phyxel_io::source::{SourceSpec, Transport};
use phyxel_session::SourceKind;

/// The scene the app opens on: the method at its best, already moving.
pub const DEFAULT_PRESET: &str = phyxel::model::presets::APP_DEFAULT;

#[derive(Args, Default)]
pub struct AppArgs {
    /// A built-in preset or a TOML file.
    #[arg(long, default_value = DEFAULT_PRESET)]
    pub preset: String,
    /// A scene file saved by the app (model, calibration, sources, look).
    #[arg(long, value_name = "FILE.toml")]
    pub scene: Option<PathBuf>,
    /// Start an upstream scene (smoke, boats, …) at once.
    #[arg(long, value_name = "SCENE")]
    pub upstream: Option<String>,
    /// Listen for the paper's UDP frames at once, on HOST:PORT or :PORT.
    #[arg(long, value_name = "ADDR")]
    pub udp: Option<String>,
    /// Listen for OSC at once.
    #[arg(long, value_name = "ADDR")]
    pub osc: Option<String>,
    /// Simulation backend: `gpu` runs it on the window's own device (the view
    /// then draws the simulation's buffer in place); `auto` takes a hardware GPU
    /// if there is one, else the CPU (faster than a software GPU).
    #[arg(long, value_enum, default_value_t = phyxel_session::BackendChoice::Auto)]
    pub backend: phyxel_session::BackendChoice,
    /// Open in calibration mode.
    #[arg(long)]
    pub calibration: bool,
    /// Write a screenshot of the window after N frames and quit (docs, tests).
    #[arg(long, value_name = "FILE.png")]
    pub screenshot: Option<PathBuf>,
    /// Frames before the screenshot.
    #[arg(long, default_value_t = 90)]
    pub after: u32,
    /// Run exactly N steps as fast as possible, then pause (a reproducible picture).
    #[arg(long, value_name = "N")]
    pub steps: Option<u64>,
    /// The window's size in points.
    #[arg(long, value_name = "WxH", default_value = "1500x900", value_parser = parse_window)]
    pub size: [f32; 2],
}

fn parse_window(s: &str) -> Result<[f32; 2], String> {
    let (w, h) = s.split_once(['x', 'X']).ok_or_else(|| format!("expected WxH, like 1500x900, got `{s}`"))?;
    let p = |v: &str| v.trim().parse::<f32>().map_err(|_| format!("`{v}` is not a size"));
    let (w, h) = (p(w)?, p(h)?);
    if !(320.0..=8192.0).contains(&w) || !(240.0..=8192.0).contains(&h) {
        return Err(format!("a window of {w}x{h} is too small or too large"));
    }
    Ok([w, h])
}

pub fn app_cmd(a: AppArgs) -> Result<()> {
    if !phyxel_app::display_available() {
        // a screenshot or a saved scene needs the window itself; anything
        // else falls back to simulating the preset headless, as `phyxel` does
        if a.screenshot.is_some() || a.scene.is_some() {
            anyhow::bail!(
                "no display (neither DISPLAY nor WAYLAND_DISPLAY is set): {} needs the app's window; `phyxel render` and `phyxel run` work headless",
                if a.screenshot.is_some() { "--screenshot" } else { "--scene" }
            );
        }
        println!(
            "phyxel: no display, so no window: simulating {} headless instead (`phyxel run`, into out/)",
            a.preset
        );
        let mut run = crate::run::default_run();
        run.preset = Some(a.preset);
        run.upstream = a.upstream;
        run.backend = a.backend;
        if let Some(n) = a.steps {
            run.steps = n;
            run.every = Some((n / 100).max(1));
        }
        return crate::run::run_cmd(run);
    }
    let mut sources = Vec::new();
    if let Some(s) = a.upstream {
        sources.push(SourceKind::upstream(s));
    }
    if let Some(u) = a.udp {
        sources.push(SourceKind::Network { spec: SourceSpec::new(Transport::Udp, &u) });
    }
    if let Some(o) = a.osc {
        sources.push(SourceKind::Network { spec: SourceSpec::new(Transport::Osc, &o) });
    }
    phyxel_app::run(phyxel_app::Options {
        preset: a.preset,
        backend: a.backend,
        sources,
        scene: a.scene,
        screenshot: a.screenshot.map(|p| (p, a.after.max(2))),
        calibration: a.calibration,
        stop_after: a.steps,
        size: a.size,
    })
}
