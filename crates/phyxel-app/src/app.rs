//! The `App`: one struct, its UI read top to bottom — the top bar
//! (transport, mode, files), the left panel (the mode's controls), the right
//! panel (sources, recording), the central view with its heads-up display.
//! Each panel is its own struct (`panels/`); what they share is the
//! [`Core`]; state lives in [`AppState`], the simulation on its own thread.

use std::path::PathBuf;
use std::sync::atomic::Ordering;
use std::sync::Arc;

use egui::{Color32, Pos2, Rect, Sense, Stroke, Vec2};
use phyxel::output::FrameFormat;
use phyxel_gpu::render::{PictureMap, RenderMode};
use phyxel_gpu::Gpu;
use phyxel_io::source::Transport;
use phyxel_session::{BackendChoice, Placement, SourceKind};

use crate::core::Core;
use crate::engine::{Command, Simulator};
use crate::hud::FrameHistory;
use crate::panels::calibration::CalibrationPanel;
use crate::panels::recording::RecordingPanel;
use crate::panels::simulation::{SimulationPanel, Thumbnails};
use crate::panels::sources::{NewSource, SourcesPanel};
use crate::panels::top_bar::TopBar;
use crate::scene_file::SceneFile;
use crate::state::{AppMode, AppState};
use crate::view::View;

/// How the app starts.
#[derive(Debug, Clone)]
pub struct Options {
    /// The preset (or TOML file) to open.
    pub preset: String,
    /// Where the simulation runs: `gpu` on the window's own device (the
    /// view then draws the simulation's buffer in place), `cpu`, or `auto`
    /// (the window's device if it is a hardware GPU, else the CPU, which is
    /// faster than a software GPU).
    pub backend: BackendChoice,
    /// Start these sources at once (`--upstream smoke`, `--udp :9000`).
    pub sources: Vec<SourceKind>,
    /// A scene file to open instead of the preset.
    pub scene: Option<PathBuf>,
    /// Quit after this many frames, writing a screenshot first (tests, docs).
    pub screenshot: Option<(PathBuf, u32)>,
    /// Open in calibration mode.
    pub calibration: bool,
    /// Run exactly this many steps, as fast as possible, then pause (a
    /// reproducible picture for screenshots and their tests).
    pub stop_after: Option<u64>,
    /// The window's inner size in points.
    pub size: [f32; 2],
}

pub struct PhyxelApp {
    core: Core,
    top_bar: TopBar,
    simulation: SimulationPanel,
    calibration: CalibrationPanel,
    sources: SourcesPanel,
    recording: RecordingPanel,
    history: FrameHistory,
    screenshot: Option<(PathBuf, u32)>,
    screenshot_done: Arc<std::sync::atomic::AtomicBool>,
    stop_after: Option<u64>,
    screenshot_requested: bool,
    frames_shown: u32,
    pointer_down: bool,
}

impl PhyxelApp {
    pub fn new(cc: &eframe::CreationContext<'_>, opts: Options) -> anyhow::Result<PhyxelApp> {
        let rs =
            cc.wgpu_render_state.as_ref().ok_or_else(|| anyhow::anyhow!("the app needs eframe's wgpu renderer"))?;
        let gpu = Arc::new(Gpu {
            device: rs.device.clone(),
            queue: rs.queue.clone(),
            info: rs.adapter.get_info(),
            limits: rs.device.limits(),
        });
        // the GPU choice runs on the window's own device, so the view reads the heights in place
        let on_gpu = match opts.backend {
            BackendChoice::Cpu => false,
            BackendChoice::Gpu => true,
            BackendChoice::Auto => !gpu.is_software(),
        };
        let placement = match on_gpu {
            true => Placement { choice: BackendChoice::Gpu, threads: None, gpu: Some(gpu.clone()) },
            false => Placement::new(BackendChoice::Cpu),
        };
        let mut state = AppState::new(&opts.preset)?;
        let mut start_sources = opts.sources.clone();
        let mut start_outputs = Vec::new();
        if let Some(p) = &opts.scene {
            let (scene, source) = SceneFile::open(p)?;
            state.load_model(&scene.preset, scene.model, source)?;
            state.look = scene.look;
            state.speed = scene.speed;
            state.gesture = scene.gesture;
            start_sources.extend(scene.sources);
            start_outputs = scene.outputs;
        }
        if opts.calibration {
            state.set_mode(AppMode::Calibration);
        }
        let sim = Simulator::start(state.model.clone(), state.source.clone(), state.coefficients()?, placement)?;
        sim.send(Command::Speed(state.speed));
        for o in start_outputs {
            sim.send(Command::AddOutput(Box::new(o)));
        }
        if opts.stop_after.is_some() {
            // held still until its sources are in (below), so that the picture
            // after N steps does not depend on how fast this thread gets there
            state.paused = true;
            sim.send(Command::Pause(true));
        }
        let mut app = PhyxelApp {
            core: Core {
                state,
                sim,
                view: View::new(gpu),
                sources: Vec::new(),
                frame: None,
                message: None,
                coef_cache: None,
            },
            top_bar: TopBar { scene_path: "out/scene.toml".into() },
            simulation: SimulationPanel { thumbs: Thumbnails::start() },
            calibration: CalibrationPanel { camera: [-30.0, 35.0] },
            sources: SourcesPanel {
                new_source: NewSource {
                    scene: "smoke".into(),
                    transport: Transport::Udp,
                    address: ":9000".into(),
                    file: "data/two-markers.csv".into(),
                },
                new_output: Default::default(),
            },
            recording: RecordingPanel {
                video_path: "out/phyxel.mp4".into(),
                video_fps: 30.0,
                video_seconds: 10.0,
                video: None,
                heights_dir: "out/heights".into(),
                heights_format: FrameFormat::Exr,
                heights_every: 10,
                heights_on: false,
                markers_path: "out/markers.gms".into(),
                markers_on: false,
                shots: 0,
            },
            history: FrameHistory::default(),
            screenshot: opts.screenshot,
            screenshot_done: Arc::new(std::sync::atomic::AtomicBool::new(false)),
            stop_after: opts.stop_after,
            screenshot_requested: false,
            frames_shown: 0,
            pointer_down: false,
        };
        // the preset's own scene or paths, unless sources were named
        if start_sources.is_empty() {
            start_sources.extend(SourceKind::of_model(&app.core.state.model));
        }
        for s in start_sources {
            app.core.add_source(s);
        }
        if let Some(n) = opts.stop_after {
            app.core.sim.send(Command::RunFor(n));
        }
        Ok(app)
    }
}

impl eframe::App for PhyxelApp {
    fn ui(&mut self, ui: &mut egui::Ui, frame: &mut eframe::Frame) {
        let core = &mut self.core;
        core.frame = core.sim.frame();
        self.history.on_paint(core.frame.as_deref());
        self.simulation.thumbs.poll(ui.ctx());

        egui::Panel::top("top").show(ui, |ui| self.top_bar.ui(ui, &mut self.core));
        egui::Panel::left("controls").resizable(true).default_size(330.0).show(ui, |ui| {
            egui::ScrollArea::vertical().show(ui, |ui| match self.core.state.mode {
                AppMode::Simulation => self.simulation.ui(ui, &mut self.core),
                AppMode::Calibration => self.calibration.ui(ui, &mut self.core),
            });
        });
        egui::Panel::right("io").resizable(true).default_size(300.0).show(ui, |ui| {
            egui::ScrollArea::vertical().show(ui, |ui| {
                self.sources.ui(ui, &mut self.core);
                ui.separator();
                self.recording.ui(ui, &mut self.core);
            });
        });
        egui::CentralPanel::default().show(ui, |ui| match self.core.state.mode {
            AppMode::Simulation => self.simulation_view(ui, frame),
            AppMode::Calibration => self.calibration.view(ui, &mut self.core),
        });

        self.frames_shown += 1;
        // a screenshot once the picture is settled: the frames, the thumbnails, the steps
        let settled = self.simulation.thumbs.done
            && self.stop_after.is_none_or(|n| self.core.frame.as_ref().is_some_and(|f| f.steps >= n));
        if let Some((path, after)) = self.screenshot.clone() {
            if self.frames_shown >= after && settled && !self.screenshot_requested {
                self.screenshot_requested = true;
                // the window as painted, read back by the integration; then close
                let done = self.screenshot_done.clone();
                ui.ctx().request_screenshot(move |img| {
                    let [w, h] = img.size;
                    let rgba: Vec<u8> = img.pixels.iter().flat_map(|c| c.to_array()).collect();
                    match image::RgbaImage::from_raw(w as u32, h as u32, rgba).map(|b| b.save(&path)) {
                        Some(Ok(())) => println!("screenshot: {}", path.display()),
                        Some(Err(e)) => eprintln!("cannot write {}: {e}", path.display()),
                        None => eprintln!("the screenshot had no pixels"),
                    }
                    done.store(true, Ordering::Relaxed);
                });
            }
            if self.screenshot_done.load(Ordering::Relaxed) {
                self.screenshot = None;
                ui.ctx().send_viewport_cmd(egui::ViewportCommand::Close);
            }
        }
        ui.ctx().request_repaint();
    }
}

// ——— the simulation's view: the picture, the gesture on it, the HUD ———
impl PhyxelApp {
    /// The simulation's picture, the gesture on it, and the HUD.
    fn simulation_view(&mut self, ui: &mut egui::Ui, eframe_frame: &eframe::Frame) {
        let rect = ui.available_rect_before_wrap();
        let response = ui.allocate_rect(rect, Sense::click_and_drag());
        let look = self.core.state.look.look();
        let (Some(f), Some(rs)) = (self.core.frame.clone(), eframe_frame.wgpu_render_state()) else {
            ui.centered_and_justified(|ui| ui.spinner());
            return;
        };
        let coef = match self.core.coefficients() {
            Ok(c) => c,
            Err(e) => return self.core.say(format!("{e:#}"), true),
        };
        let ppp = ui.ctx().pixels_per_point();
        let px = [(rect.width() * ppp) as u32, (rect.height() * ppp) as u32];
        if let Some(tex) = self.core.view.draw(rs, &f, &coef, px, &look) {
            // the texture is drawn at its rounded size, centred
            let s = self.core.view.size();
            let size = Vec2::new(s[0] as f32 / ppp, s[1] as f32 / ppp);
            let shown = Rect::from_center_size(rect.center(), size);
            ui.painter().image(tex, shown, Rect::from_min_max(Pos2::ZERO, Pos2::new(1.0, 1.0)), Color32::WHITE);
            self.gesture(ui, &response, shown, &coef, look.mode);
        }
        self.recording.record_video_frame(&f, &mut self.core);
        self.history.ui(ui, rect, &f, &self.core);
    }

    /// Drag to engrave: the pointer's grid position, the pen's pressure.
    fn gesture(
        &mut self,
        ui: &egui::Ui,
        response: &egui::Response,
        shown: Rect,
        coef: &phyxel::Coefficients,
        mode: RenderMode,
    ) {
        let usable = self.core.state.gesture.enabled && mode != RenderMode::Displacement;
        if response.hovered() {
            let (scroll, shift) = ui.input(|i| (i.smooth_scroll_delta.y, i.modifiers.shift));
            if scroll != 0.0 {
                self.core.state.scale_gesture(scroll / 40.0, shift);
            }
        }
        let pressed = usable && (response.dragged() || response.is_pointer_button_down_on());
        let pos = response.interact_pointer_pos().or(response.hover_pos());
        let pressure = ui.input(|i| {
            i.raw.events.iter().rev().find_map(|e| match e {
                egui::Event::Touch { force: Some(f), .. } => Some(*f),
                _ => None,
            })
        });
        let marker = match (pressed, pos) {
            (true, Some(p)) => {
                // the renderer's own mapping (phyxel_gpu::render::PictureMap), in points
                let map = PictureMap::new([shown.width(), shown.height()], [coef.width(), coef.height()]);
                let [gi, gj] = map.grid_at([p.x - shown.left(), p.y - shown.top()]);
                let (gw, gh) = (coef.width() as f32, coef.height() as f32);
                // as fractions of the extent (phyxel i covers [i, i + 1) of W)
                let (gx, gy) = (gi + 0.5, gj + 0.5);
                let m = self.core.state.gesture_marker(gx / gw, gy / gh, pressure.unwrap_or(1.0));
                // the pointer also leads the upstream scenes' gesture (the digger's handle)
                for s in &self.core.sources {
                    if let Some(g) = &s.gesture {
                        *g.lock().unwrap() = Some([m.x as f64, m.y as f64, m.z.unwrap_or(0.0) as f64]);
                    }
                }
                Some(m)
            }
            _ => None,
        };
        if marker.is_some() != self.pointer_down || marker.is_some() {
            self.core.sim.set_gesture(marker);
        }
        self.pointer_down = marker.is_some();
        if let (Some(p), true) = (pos, usable && response.hovered()) {
            // the gesture's reach, as a ring under the pointer
            let s = shown.width() / (coef.width() as f32 * coef.placement.pitch[0]);
            let r = (self.core.state.gesture.radius * s).max(2.0);
            ui.painter().circle_stroke(p, r, Stroke::new(1.0, Color32::from_white_alpha(140)));
        }
    }
}
