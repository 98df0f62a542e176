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
use crate::file_dialog::{FileDialog, Purpose, Recent};
use crate::hud::FrameHistory;
use crate::messages::Messages;
use crate::panels::calibration::CalibrationPanel;
use crate::panels::recording::RecordingPanel;
use crate::panels::simulation::{SimulationPanel, Thumbnails};
use crate::panels::sound::SoundPanel;
use crate::panels::sources::{NewSource, SourcesPanel};
use crate::panels::top_bar::TopBar;
use crate::scene_file::SceneFile;
use crate::state::{AppMode, AppState};
use crate::view::View;
use crate::viewport::Viewport;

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
    sound: SoundPanel,
    history: FrameHistory,
    screenshot: Option<(PathBuf, u32)>,
    screenshot_done: Arc<std::sync::atomic::AtomicBool>,
    stop_after: Option<u64>,
    screenshot_requested: bool,
    frames_shown: u32,
    pointer_down: bool,
    /// The 2D view's zoom and pan, for the grid of this size.
    viewport: Viewport,
    viewport_grid: [usize; 2],
    /// The grid the displacement mode's camera was last fitted to (`None`:
    /// fit it when that mode shows next — on entering it, on a new grid).
    camera_fitted: Option<[usize; 2]>,
    /// The user has engraved once: the view's hint has done its job.
    engraved: bool,
    /// `--steps N`: run N steps once the sources have started.
    run_for: Option<u64>,
    /// The file dialog, while one is open.
    dialog: Option<FileDialog>,
    /// The phyxel under the pointer whose readout was asked for.
    probe_wanted: Option<[usize; 2]>,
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
        // a GPU runs on the window's own device, so the view reads the heights in place
        let placement = Placement::on_device(opts.backend, gpu.clone());
        let mut state = AppState::new(&opts.preset)?;
        let mut start_sources = opts.sources.clone();
        let mut start_outputs = Vec::new();
        if let Some(p) = &opts.scene {
            let (scene, source) = SceneFile::open(p)?;
            state.load_model(&scene.preset, scene.model, source)?;
            state.look = scene.look;
            state.speed = scene.speed;
            state.stroke = scene.stroke;
            start_sources.extend(scene.sources);
            start_outputs = scene.outputs;
        }
        if opts.calibration {
            state.set_mode(AppMode::Calibration);
        }
        let sim = Simulator::start(state.running_model(), state.source.clone(), state.coefficients()?, placement)?;
        sim.send(Command::Pacing(state.speed));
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
                // notes come and go with timing; a screenshot (a test's) shows the same every time
                messages: Messages::quiet(opts.screenshot.is_some()),
                starting: Default::default(),
                ask_file: None,
                applied: Default::default(),
                coef_cache: None,
                file_view: None,
                refusals_told: Default::default(),
                notice_told: 0,
            },
            // a narrow window starts with the right panel folded, so the view keeps room
            top_bar: TopBar {
                scene_path: "out/scene.toml".into(),
                recent: Recent::load(),
                left_open: true,
                right_open: opts.size[0] >= 1200.0,
                help_open: false,
            },
            simulation: SimulationPanel { thumbs: Thumbnails::start(), fold_library: false },
            calibration: CalibrationPanel::default(),
            sources: SourcesPanel {
                new_source: NewSource {
                    scene: "smoke".into(),
                    transport: Transport::Udp,
                    address: ":9000".into(),
                    file: crate::paths::data("two-markers.csv"),
                    silence: phyxel_io::source::DEFAULT_SILENCE,
                    allow: String::new(),
                    live_params: false,
                },
                new_output: Default::default(),
            },
            sound: SoundPanel::default(),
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
            viewport: Viewport::default(),
            viewport_grid: [0, 0],
            camera_fitted: None,
            engraved: false,
            run_for: None,
            dialog: None,
            probe_wanted: None,
        };
        // the preset's own scene or paths, unless sources were named
        // those named at start, else the model's own: the session's rule
        for s in SourceKind::at_start(&app.core.state.model, start_sources) {
            app.core.add_source(s);
        }
        // with --steps, the run starts once every source is in (see `ui`)
        app.run_for = opts.stop_after;
        Ok(app)
    }
}

/// A panel's frame without its fill: the window is cleared to the panels'
/// colour instead ([`eframe::App::clear_color`]), which a software renderer
/// does for nothing, where a fill is shaded pixel by pixel (on llvmpipe the
/// fills and the dithering were over half of a paused frame: docs/performance.md).
fn unfilled(frame: egui::Frame) -> egui::Frame {
    frame.fill(egui::Color32::TRANSPARENT)
}

impl eframe::App for PhyxelApp {
    fn clear_color(&self, visuals: &egui::Visuals) -> [f32; 4] {
        visuals.panel_fill.to_normalized_gamma_f32()
    }

    fn ui(&mut self, ui: &mut egui::Ui, frame: &mut eframe::Frame) {
        self.probe_wanted = None; // the simulation view asks again if the pointer is over the grid
        let core = &mut self.core;
        core.poll_starting();
        core.take_live_changes();
        core.tell_refusals();
        if core.starting.is_empty() {
            if let Some(n) = self.run_for.take() {
                core.sim.send(Command::RunFor(n));
            }
        }
        core.frame = core.sim.frame();
        core.tell_notice();
        self.history.on_paint(core.frame.as_deref());
        self.simulation.thumbs.poll(ui.ctx());

        let bare = unfilled(egui::Frame::side_top_panel(ui.style()));
        egui::Panel::top("top").frame(bare).show(ui, |ui| self.top_bar.ui(ui, &mut self.core));
        // side panels: resizable, folded from the top bar's Controls and Sources
        let width = ui.ctx().content_rect().width();
        // resizable from 220 points up to a share of the window
        let side = |p: egui::Panel, size: f32, share: f32| {
            p.frame(bare).resizable(true).default_size(size).size_range(220.0..=(share * width).max(240.0))
        };
        if self.top_bar.left_open {
            side(egui::Panel::left("controls"), 320.0, 0.45).show(ui, |ui| {
                egui::ScrollArea::vertical().show(ui, |ui| match self.core.state.mode {
                    AppMode::Simulation => self.simulation.ui(ui, &mut self.core),
                    AppMode::Calibration => self.calibration.ui(ui, &mut self.core),
                });
            });
        }
        if self.top_bar.right_open {
            side(egui::Panel::right("io"), 290.0, 0.4).show(ui, |ui| {
                egui::ScrollArea::vertical().show(ui, |ui| {
                    self.sources.ui(ui, &mut self.core);
                    ui.separator();
                    self.recording.ui(ui, &mut self.core);
                    ui.separator();
                    self.sound.ui(ui, &mut self.core);
                });
            });
        }
        let central = egui::CentralPanel::default()
            .frame(unfilled(egui::Frame::central_panel(ui.style())))
            .show(ui, |ui| match self.core.state.mode {
                AppMode::Simulation => self.simulation_view(ui, frame),
                AppMode::Calibration => self.calibration.view(ui, &mut self.core),
            })
            .response
            .rect;
        self.core.messages.ui(ui.ctx(), central);
        self.file_dialog(ui.ctx());
        self.shortcuts(ui);

        self.frames_shown += 1;
        // a screenshot once the picture is settled: the frames, the thumbnails, the steps
        // (and the readout under the pointer, when there is one, is in)
        let probed = self
            .probe_wanted
            .is_none_or(|at| self.core.frame.as_ref().and_then(|f| f.probe).is_some_and(|p| p.at == at));
        let settled = self.simulation.thumbs.done
            && self.core.starting.is_empty()
            && probed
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
                // a screenshot run ends here: closing the window through winit
                // raced X11's teardown under Xvfb (BadWindow in XGetGeometry, a panic)
                use std::io::Write;
                let _ = std::io::stdout().flush();
                std::process::exit(0);
            }
        }
        ui.ctx().request_repaint();
    }
}

impl PhyxelApp {
    /// The file dialog a panel asked for; the chosen path goes where it was asked for.
    fn file_dialog(&mut self, ctx: &egui::Context) {
        if let Some((purpose, start)) = self.core.ask_file.take() {
            self.dialog = Some(FileDialog::new(purpose, &start));
        }
        let Some(d) = &mut self.dialog else { return };
        let (chosen, open) = d.ui(ctx);
        let purpose = d.purpose;
        if !open {
            self.dialog = None;
        }
        let Some(p) = chosen else { return };
        let text = p.display().to_string();
        match purpose {
            Purpose::OpenScene => {
                self.top_bar.scene_path = text;
                self.top_bar.open_scene(&mut self.core);
            }
            Purpose::SaveScene => {
                self.top_bar.scene_path = text;
                self.top_bar.save_scene(&mut self.core);
            }
            Purpose::MotionFile => {
                self.sources.new_source.file = text;
                self.core.add_source(SourceKind::File {
                    path: p,
                    looped: true,
                    timing: phyxel_io::source::Timing::Interpolate,
                });
            }
            Purpose::Video => self.recording.video_path = text,
            Purpose::HeightsFolder => self.recording.heights_dir = text,
            Purpose::MarkersFile => self.recording.markers_path = text,
        }
    }

    /// Undo and redo (Ctrl+Z, Ctrl+Shift+Z or Ctrl+Y), unless a text field has the keys.
    fn shortcuts(&mut self, ui: &egui::Ui) {
        if ui.ctx().egui_wants_keyboard_input() {
            return;
        }
        let (undo, redo) = ui.input_mut(|i| {
            let redo = i.consume_shortcut(&egui::KeyboardShortcut::new(
                egui::Modifiers::COMMAND | egui::Modifiers::SHIFT,
                egui::Key::Z,
            )) || i.consume_shortcut(&egui::KeyboardShortcut::new(egui::Modifiers::COMMAND, egui::Key::Y));
            let undo = i.consume_shortcut(&egui::KeyboardShortcut::new(egui::Modifiers::COMMAND, egui::Key::Z));
            (undo, redo)
        });
        if undo {
            self.core.undo();
        }
        if redo {
            self.core.redo();
        }
    }
}

// ——— the simulation's view: the picture, the stroke on it, the HUD ———
impl PhyxelApp {
    /// The simulation's picture (the grid fitted, or zoomed and panned),
    /// the stroke on it, and the HUD.
    fn simulation_view(&mut self, ui: &mut egui::Ui, eframe_frame: &eframe::Frame) {
        let rect = ui.available_rect_before_wrap();
        let response = ui.allocate_rect(rect, Sense::click_and_drag());
        let mut look = self.core.state.look.look();
        let (Some(f), Some(rs)) = (self.core.frame.clone(), eframe_frame.wgpu_render_state()) else {
            ui.centered_and_justified(|ui| ui.spinner());
            return;
        };
        let coef = match self.core.coefficients() {
            Ok(c) => c,
            Err(e) => return self.core.say(format!("{e:#}"), true),
        };
        let grid = [coef.width(), coef.height()];
        if self.viewport_grid != grid {
            // another grid: show it whole
            self.viewport.fit();
            self.viewport_grid = grid;
        }
        let ppp = ui.ctx().pixels_per_point();
        // the picture fills the panel (in steps of 16 pixels, centred); the grid is placed in it
        let px = self.core.view.picture_size([(rect.width() * ppp) as u32, (rect.height() * ppp) as u32]);
        let red = self.core.view.reduction() as f32;
        let shown = Rect::from_center_size(rect.center(), Vec2::new(px[0] as f32, px[1] as f32) * red / ppp);
        self.navigate(ui, &response, shown, grid, look.mode);
        let map = self.viewport.map([shown.width(), shown.height()], grid);
        // the window in the picture's own pixels (fewer than the screen's on a software renderer)
        look.window = map.window.map(|w| phyxel_gpu::render::Window { scale: w.scale * ppp / red, ..w });
        // a file (a screenshot, a video) gets every pixel of the panel, whatever the screen's picture is reduced to
        let file_px = View::file_size([(px[0] as f32 * red) as u32, (px[1] as f32 * red) as u32]);
        let file_window = self.viewport.map([file_px[0] as f32, file_px[1] as f32], grid).window;
        self.core.file_view = Some((file_px, phyxel_gpu::render::Look { window: file_window, ..look.clone() }));
        if let Some(tex) = self.core.view.draw(rs, &f, &coef, px, &look) {
            ui.painter().image(tex, shown, Rect::from_min_max(Pos2::ZERO, Pos2::new(1.0, 1.0)), Color32::WHITE);
            self.stroke(ui, &response, shown, &map, &coef, look.mode);
            if look.mode != RenderMode::Displacement {
                // (the 3D view's camera maps no grid point to the screen here)
                self.listening_points(ui, &response, shown, &map, &coef, &f);
            } else if self.sound.placing && response.clicked() {
                self.core.say("listening points are placed in a 2D view: choose colormap, bump or water", true);
            }
        }
        self.recording.record_video_frame(&f, &mut self.core);
        self.history.ui(ui, rect, &f, &self.core);
        let hints = self.view_hints(ui, rect, look.mode);
        let automatic = look.range <= 0.0;
        let drawn = phyxel_session::AutoRange::from_range(f.auto_range).apply(&look);
        if crate::legend::colour_bar(ui, rect, &drawn, automatic) {
            self.core.sim.send(Command::ResetRange);
            self.core.say("the automatic range is found again from the field", false);
        }
        // the phyxel under the pointer, read out at the view's corner
        let under = response.hover_pos().filter(|_| look.mode != RenderMode::Displacement).and_then(|p| {
            let g = map.grid_at([p.x - shown.left(), p.y - shown.top()]);
            let (i, j) = (g[0].round(), g[1].round());
            (i >= 0.0 && j >= 0.0 && (i as usize) < grid[0] && (j as usize) < grid[1])
                .then_some([i as usize, j as usize])
        });
        self.core.sim.set_probe(under);
        self.probe_wanted = under;
        if let (Some(p), Some(at)) = (f.probe.as_ref(), under) {
            if p.at == at {
                let world = [coef.calibration.x(at[0]), coef.calibration.y(at[1])];
                crate::legend::readout(ui, rect, 18.0 * hints as f32, p, world, f.rest_length);
            }
        }
    }

    /// Zoom, pan and fit in the 2D modes, orbit in the 3D one: the wheel
    /// zooms about the pointer (shift + wheel sizes the stroke, alt + wheel
    /// its depth), a middle or right drag pans, Home or F fits; in the
    /// displacement mode a drag orbits the camera and the wheel moves it.
    fn navigate(&mut self, ui: &egui::Ui, response: &egui::Response, shown: Rect, grid: [usize; 2], mode: RenderMode) {
        let pic = [shown.width(), shown.height()];
        let (scroll, pinch, shift, alt, fit) = ui.input(|i| {
            let d = i.smooth_scroll_delta;
            let fit = i.key_pressed(egui::Key::Home) || i.key_pressed(egui::Key::F);
            (d.x + d.y, i.zoom_delta(), i.modifiers.shift, i.modifiers.alt, fit)
        });
        if fit && !ui.ctx().egui_wants_keyboard_input() {
            self.viewport.fit();
        }
        let panning =
            response.dragged_by(egui::PointerButton::Middle) || response.dragged_by(egui::PointerButton::Secondary);
        if mode != RenderMode::Displacement {
            self.camera_fitted = None;
        }
        if mode == RenderMode::Displacement {
            let cam = &mut self.core.state.look.camera;
            // the whole surface in view at the start, and on F or Home
            let refit = fit && !ui.ctx().egui_wants_keyboard_input();
            if refit || self.camera_fitted != Some(grid) {
                let height = phyxel_gpu::render::Look::default().height;
                *cam = phyxel_gpu::render::fit_camera(*cam, height, grid, [pic[0] as u32, pic[1] as u32]);
                self.camera_fitted = Some(grid);
            }
            if response.dragged_by(egui::PointerButton::Primary) || panning {
                let d = response.drag_delta();
                cam[0] = (cam[0] + 0.4 * d.x + 180.0).rem_euclid(360.0) - 180.0;
                cam[1] = (cam[1] + 0.4 * d.y).clamp(5.0, 89.0);
            }
            if response.hovered() && (scroll != 0.0 || pinch != 1.0) {
                cam[2] = (cam[2] * (-scroll / 400.0).exp() / pinch).clamp(0.6, 12.0);
            }
            return;
        }
        if response.hovered() {
            if scroll != 0.0 && (shift || alt) {
                self.core.state.scale_stroke(scroll / 40.0, alt);
            } else if scroll != 0.0 || pinch != 1.0 {
                if let Some(p) = response.hover_pos() {
                    let at = [p.x - shown.left(), p.y - shown.top()];
                    self.viewport.zoom_at((scroll / 300.0).exp() * pinch, at, pic, grid);
                }
            }
        }
        if panning {
            let d = response.drag_delta();
            self.viewport.pan([d.x, d.y], pic, grid);
        }
    }

    /// What the view can do, in its corner until the user has engraved
    /// once; the overlay's colours when it is on. How many lines it took.
    fn view_hints(&mut self, ui: &egui::Ui, rect: Rect, mode: RenderMode) -> usize {
        let mut lines = Vec::new();
        if !self.engraved && mode != RenderMode::Displacement && self.core.state.stroke.enabled {
            lines.push("drag in the view to engrave · wheel: zoom · middle or right drag: pan · F: fit".to_string());
        }
        if mode == RenderMode::Displacement {
            lines.push("drag: orbit · wheel: closer or farther · F or Home: the whole surface".to_string());
        }
        if self.core.state.look.overlay && mode != RenderMode::Displacement {
            lines.push("markers as spheres of radius R · white: the grid's edge · x axis red, y axis green".into());
        }
        if !self.viewport.is_fitted() && mode != RenderMode::Displacement {
            lines.push(format!("zoom {:.1}× · F or Home fits the grid", self.viewport.zoom));
        }
        let painter = ui.painter_at(rect);
        for (k, l) in lines.iter().rev().enumerate() {
            let at = rect.left_bottom() + Vec2::new(10.0, -10.0 - 18.0 * k as f32);
            let galley = painter.layout_no_wrap(l.clone(), egui::FontId::proportional(13.0), Color32::from_gray(235));
            let bg =
                Rect::from_min_size(at - Vec2::new(4.0, galley.size().y + 2.0), galley.size() + Vec2::new(8.0, 4.0));
            painter.rect_filled(bg, 3.0, Color32::from_black_alpha(150));
            painter.galley(bg.min + Vec2::new(4.0, 2.0), galley, Color32::from_gray(235));
        }
        lines.len()
    }

    /// The listening points on the coat, each a ring of its colour; while
    /// the sound panel places points, a click puts one under the pointer.
    fn listening_points(
        &mut self,
        ui: &egui::Ui,
        response: &egui::Response,
        shown: Rect,
        map: &PictureMap,
        coef: &phyxel::Coefficients,
        f: &crate::engine::Snapshot,
    ) {
        let c = &coef.calibration;
        if let Some(h) = &f.heard {
            for (k, at) in h.at.iter().enumerate() {
                let Some([x, y]) = *at else { continue };
                let g = [(x - c.origin[0]) / c.pitch[0] - 0.5, (y - c.origin[1]) / c.pitch[1] - 0.5];
                let p = map.picture_at(g);
                let (r, gr, b) = crate::panels::sound::colour(k);
                let centre = Pos2::new(shown.left() + p[0], shown.top() + p[1]);
                ui.painter().circle_stroke(centre, 6.0, Stroke::new(2.0, Color32::from_rgb(r, gr, b)));
            }
        }
        if !self.sound.placing {
            return;
        }
        if let Some(p) = response.hover_pos() {
            ui.painter().circle_stroke(p, 6.0, Stroke::new(1.0, Color32::from_white_alpha(200)));
        }
        if let (true, Some(p)) = (response.clicked(), response.interact_pointer_pos()) {
            let [gi, gj] = map.grid_at([p.x - shown.left(), p.y - shown.top()]);
            let world = [c.origin[0] + (gi + 0.5) * c.pitch[0], c.origin[1] + (gj + 0.5) * c.pitch[1]];
            self.sound.place(&mut self.core, world);
        }
    }

    /// Drag to engrave: the pointer's grid position, the pen's pressure.
    fn stroke(
        &mut self,
        ui: &egui::Ui,
        response: &egui::Response,
        shown: Rect,
        map: &PictureMap,
        coef: &phyxel::Coefficients,
        mode: RenderMode,
    ) {
        let usable = self.core.state.stroke.enabled && mode != RenderMode::Displacement && !self.sound.placing;
        let pressed = usable
            && (response.dragged_by(egui::PointerButton::Primary)
                || response.is_pointer_button_down_on() && ui.input(|i| i.pointer.primary_down()));
        let pos = response.interact_pointer_pos().or(response.hover_pos());
        let pressure = ui.input(|i| {
            i.raw.events.iter().rev().find_map(|e| match e {
                egui::Event::Touch { force: Some(f), .. } => Some(*f),
                _ => None,
            })
        });
        let marker = match (pressed, pos) {
            (true, Some(p)) => {
                self.engraved = true;
                // the renderer's own mapping (phyxel_gpu::render::PictureMap), in points
                let [gi, gj] = map.grid_at([p.x - shown.left(), p.y - shown.top()]);
                let (gw, gh) = (coef.width() as f32, coef.height() as f32);
                // as fractions of the extent (phyxel i covers [i, i + 1) of W)
                let (gx, gy) = (gi + 0.5, gj + 0.5);
                let m = self.core.state.stroke_marker(gx / gw, gy / gh, pressure.unwrap_or(1.0));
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
            self.core.sim.set_stroke(marker);
        }
        self.pointer_down = marker.is_some();
        if let (Some(p), true) = (pos, usable && response.hovered()) {
            // the stroke's reach, as a ring under the pointer
            let s = map.scale() / coef.calibration.pitch[0];
            let r = (self.core.state.stroke.radius * s).max(2.0);
            ui.painter().circle_stroke(p, r, Stroke::new(1.0, Color32::from_white_alpha(140)));
        }
    }
}
