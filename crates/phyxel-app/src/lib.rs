//! The interactive phyxel application (paper §7, Fig. 9): calibration and
//! simulation modes, live tuning, a preset library, sources, recording,
//! on eframe/egui with wgpu. The data's path, as everywhere in phyxel:
//! sources (`phyxel_session::sources`) → the simulation thread ([`engine`],
//! a `phyxel_session::Session`) → the view ([`view`]) → the window
//! ([`app`]); what the user edits lives in [`state`], apart from any drawing.

pub mod app;
pub mod core;
pub mod engine;
pub mod file_dialog;
pub mod history;
mod hud;
mod legend;
pub mod messages;
mod panels;
mod paths;
pub mod scene_file;
pub mod starting;
pub mod state;
mod thumbnails;
mod view;
pub mod viewport;
mod widgets;

pub use app::{Options, PhyxelApp};

use std::sync::Arc;

/// Whether a window can open here: an X11 or Wayland display is named.
pub fn display_available() -> bool {
    ["DISPLAY", "WAYLAND_DISPLAY"].iter().any(|v| std::env::var_os(v).is_some_and(|s| !s.is_empty()))
}

/// Open the window and run until it closes.
pub fn run(opts: Options) -> anyhow::Result<()> {
    let mut wgpu = eframe::egui_wgpu::WgpuConfiguration::default();
    if let eframe::egui_wgpu::WgpuSetup::CreateNew(c) = &mut wgpu.wgpu_setup {
        // the simulation shares the window's device: ask for what the adapter has
        c.device_descriptor = Arc::new(|adapter| {
            let mut limits = adapter.limits();
            limits.max_texture_dimension_2d = limits.max_texture_dimension_2d.max(8192);
            eframe::wgpu::DeviceDescriptor { label: Some("phyxel app"), required_limits: limits, ..Default::default() }
        });
    }
    let native = eframe::NativeOptions {
        viewport: egui::ViewportBuilder::default().with_inner_size(opts.size).with_title("phyxel"),
        renderer: eframe::Renderer::Wgpu,
        wgpu_options: wgpu,
        // dithering shades every pixel of every frame (over a quarter of a paused
        // frame on a software renderer) against banding the app's flat panels do not have
        dithering: false,
        ..Default::default()
    };
    eframe::run_native(
        "phyxel",
        native,
        Box::new(move |cc| {
            let app = PhyxelApp::new(cc, opts).map_err(|e| -> Box<dyn std::error::Error + Send + Sync> { e.into() })?;
            Ok(Box::new(app))
        }),
    )
    .map_err(|e| anyhow::anyhow!("the window could not run: {e}"))
}
