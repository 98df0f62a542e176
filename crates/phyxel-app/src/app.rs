//! The `App`: one struct, its UI read top to bottom — the top bar
//! (transport, mode, files), the left panel (the mode's controls), the right
//! panel (sources, recording), the central view with its heads-up display.
//! State lives in [`AppState`]; the simulation on its own thread.

use std::collections::VecDeque;
use std::path::PathBuf;
use std::sync::atomic::Ordering;
use std::sync::Arc;
use std::time::Instant;

use egui::{Color32, Pos2, Rect, Sense, Stroke, StrokeKind, Vec2};
use phyxel::model::params::LIVE_PARAMS;
use phyxel::model::{presets, GroundLaw, TopologyKind};
use phyxel::output::{FrameFormat, VideoSink};
use phyxel::Marker;
use phyxel_gpu::render::Mode;
use phyxel_gpu::Gpu;
use phyxel_io::source::Transport;

use crate::engine::{BackendChoice, Command, Frame, Simulator};
use crate::scene_file::SceneFile;
use crate::sources::{self, Running, SourceKind};
use crate::state::{AppMode, AppState, Edit, Speed};
use crate::view::View;

/// How the app starts.
#[derive(Debug, Clone)]
pub struct Options {
    /// The preset (or TOML file) to open.
    pub preset: String,
    /// Run the simulation on the GPU (the app's own device) rather than the CPU.
    pub gpu_simulation: bool,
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

/// A video being recorded: the simulation advances exactly one frame's
/// steps, the view draws it, the frame is written, and so on — every frame
/// at its model time, whatever the display's rate (the offscreen path of
/// `phyxel render`, shown as it goes).
struct Video {
    sink: VideoSink,
    path: PathBuf,
    fps: f64,
    steps_per_frame: u64,
    /// The step the next frame shows.
    target: u64,
    frames: u64,
    total: u64,
    /// Whether the simulation ran before the recording (it resumes after).
    was_running: bool,
}

/// The state of the recording panel.
struct Recording {
    video_path: String,
    video_fps: f64,
    video_seconds: f64,
    video: Option<Video>,
    heights_dir: String,
    heights_format: FrameFormat,
    heights_every: u64,
    heights_on: bool,
    markers_path: String,
    markers_on: bool,
    shots: u32,
}

/// A new source being set up in the sources panel.
struct NewSource {
    scene: String,
    transport: Transport,
    address: String,
    file: String,
}

pub struct PhyxelApp {
    state: AppState,
    sim: Simulator,
    view: View,
    sources: Vec<Running>,
    next_key: u64,
    new_source: NewSource,
    recording: Recording,
    thumbnails: std::sync::mpsc::Receiver<(String, Vec<u8>)>,
    thumbs: Vec<(String, egui::TextureHandle)>,
    /// Step times (ms) and display frame times (s) lately, for the HUD.
    step_ms: VecDeque<f32>,
    frame_times: VecDeque<f64>,
    last_paint: Instant,
    message: Option<(String, Instant, bool)>,
    scene_path: String,
    /// The calibration view's camera: yaw and elevation, degrees.
    calib_camera: [f32; 2],
    /// The newest frame, kept for the panels.
    frame: Option<Arc<Frame>>,
    screenshot: Option<(PathBuf, u32)>,
    screenshot_done: Arc<std::sync::atomic::AtomicBool>,
    stop_after: Option<u64>,
    thumbs_done: bool,
    screenshot_requested: bool,
    frames_shown: u32,
    pointer_down: bool,
    coef_cache: Option<(phyxel::model::Model, phyxel::Coefficients)>,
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
        let backend = if opts.gpu_simulation { BackendChoice::Gpu(gpu.clone()) } else { BackendChoice::Cpu };
        let mut state = AppState::new(&opts.preset)?;
        let mut start_sources = opts.sources.clone();
        if let Some(p) = &opts.scene {
            let (scene, source) = SceneFile::open(p)?;
            state.load_model(&scene.preset, scene.model, source)?;
            state.look = scene.look;
            state.speed = scene.speed;
            state.gesture = scene.gesture;
            start_sources.extend(scene.sources);
        }
        if opts.calibration {
            state.set_mode(AppMode::Calibration);
        }
        let sim = Simulator::start(state.coefficients()?, backend.clone())?;
        sim.send(Command::Speed(state.speed));
        if opts.stop_after.is_some() {
            // held still until its sources are in (below), so that the picture
            // after N steps does not depend on how fast this thread gets there
            state.paused = true;
            sim.send(Command::Pause(true));
        }
        let mut app = PhyxelApp {
            sim,

            view: View::new(gpu),
            sources: Vec::new(),
            next_key: 1,
            new_source: NewSource {
                scene: "smoke".into(),
                transport: Transport::Udp,
                address: ":9000".into(),
                file: "data/two-markers.csv".into(),
            },
            recording: Recording {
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
            thumbnails: crate::thumbnails::start(),
            thumbs: Vec::new(),
            step_ms: VecDeque::new(),
            frame_times: VecDeque::new(),
            last_paint: Instant::now(),
            message: None,
            scene_path: "out/scene.toml".into(),
            calib_camera: [-30.0, 35.0],
            frame: None,
            screenshot: opts.screenshot,
            screenshot_done: Arc::new(std::sync::atomic::AtomicBool::new(false)),
            stop_after: opts.stop_after,
            thumbs_done: false,
            screenshot_requested: false,
            frames_shown: 0,
            pointer_down: false,
            coef_cache: None,
            state,
        };
        // the preset's own scene or paths, unless sources were named
        if start_sources.is_empty() {
            start_sources.extend(sources::own_source(&app.state.model));
        }
        for s in start_sources {
            app.add_source(s);
        }
        if let Some(n) = opts.stop_after {
            app.sim.send(Command::RunFor(n));
        }
        Ok(app)
    }

    /// The running model's coefficients, rebuilt only when the model changed
    /// (maps are read from their images: not once a frame).
    fn coefficients(&mut self) -> anyhow::Result<phyxel::Coefficients> {
        let m = self.state.running_model();
        if let Some((cm, c)) = &self.coef_cache {
            if *cm == m {
                return Ok(c.clone());
            }
        }
        let c = self.state.coefficients()?;
        self.coef_cache = Some((m, c.clone()));
        Ok(c)
    }

    fn say(&mut self, text: impl Into<String>, error: bool) {
        let text = text.into();
        if error {
            tracing::warn!("{text}");
        }
        self.message = Some((text, Instant::now(), error));
    }

    /// Hand an edit's outcome to the simulation, or say why not.
    fn apply(&mut self, e: Edit) {
        match e {
            Edit::Applied(c) => self.sim.send(Command::Coefficients(c)),
            Edit::Unstable(_) => {} // shown in the panel, with "apply anyway"
            Edit::Invalid(why) => self.say(why, true),
        }
    }

    fn add_source(&mut self, kind: SourceKind) {
        let key = self.next_key;
        self.next_key += 1;
        match sources::start(key, &kind, &self.state.model) {
            Ok((running, src)) => {
                self.sim.send(Command::AddSource(key, src));
                self.say(format!("started {}", kind.describe()), false);
                self.sources.push(running);
            }
            Err(e) => self.say(format!("{}: {e:#}", kind.describe()), true),
        }
    }

    fn remove_source(&mut self, key: u64) {
        self.sim.send(Command::RemoveSource(key));
        self.sources.retain(|s| s.key != key);
    }

    fn load_preset(&mut self, name: &str) {
        match self.state.load_preset(name) {
            Ok(c) => {
                self.sim.send(Command::Coefficients(Box::new(c)));
                self.sim.send(Command::Reset);
                self.view.reset_range();
                // the preset's scene or paths replace those running; network and file sources stay
                let own: Vec<u64> = self
                    .sources
                    .iter()
                    .filter(|s| matches!(s.kind, SourceKind::Upstream { .. } | SourceKind::Script))
                    .map(|s| s.key)
                    .collect();
                for k in own {
                    self.remove_source(k);
                }
                if let Some(s) = sources::own_source(&self.state.model) {
                    self.add_source(s);
                }
                self.say(format!("loaded {name}"), false);
            }
            Err(e) => self.say(format!("{e:#}"), true),
        }
    }
}

impl eframe::App for PhyxelApp {
    fn ui(&mut self, ui: &mut egui::Ui, frame: &mut eframe::Frame) {
        let now = Instant::now();
        self.frame_times.push_back(now.duration_since(self.last_paint).as_secs_f64());
        self.last_paint = now;
        if self.frame_times.len() > 60 {
            self.frame_times.pop_front();
        }
        self.frame = self.sim.frame();
        if let Some(f) = &self.frame {
            self.step_ms.push_back(f.step_ms);
            if self.step_ms.len() > 240 {
                self.step_ms.pop_front();
            }
        }
        loop {
            let (name, px) = match self.thumbnails.try_recv() {
                Ok(t) => t,
                Err(std::sync::mpsc::TryRecvError::Empty) => break,
                Err(std::sync::mpsc::TryRecvError::Disconnected) => {
                    self.thumbs_done = true;
                    break;
                }
            };
            let img = egui::ColorImage::from_rgba_unmultiplied([crate::thumbnails::SIZE, crate::thumbnails::SIZE], &px);
            let tex = ui.ctx().load_texture(format!("thumb-{name}"), img, egui::TextureOptions::LINEAR);
            self.thumbs.push((name, tex));
        }

        egui::Panel::top("top").show(ui, |ui| self.top_bar(ui));
        egui::Panel::left("controls").resizable(true).default_size(330.0).show(ui, |ui| {
            egui::ScrollArea::vertical().show(ui, |ui| match self.state.mode {
                AppMode::Simulation => self.simulation_panel(ui),
                AppMode::Calibration => self.calibration_panel(ui),
            });
        });
        egui::Panel::right("io").resizable(true).default_size(300.0).show(ui, |ui| {
            egui::ScrollArea::vertical().show(ui, |ui| {
                self.sources_panel(ui);
                ui.separator();
                self.recording_panel(ui);
            });
        });
        egui::CentralPanel::default().show(ui, |ui| match self.state.mode {
            AppMode::Simulation => self.simulation_view(ui, frame),
            AppMode::Calibration => self.calibration_view(ui),
        });

        self.frames_shown += 1;
        // a screenshot once the picture is settled: the frames, the thumbnails, the steps
        let settled =
            self.thumbs_done && self.stop_after.is_none_or(|n| self.frame.as_ref().is_some_and(|f| f.steps >= n));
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

// ——— the top bar: transport, mode, scene files ———
impl PhyxelApp {
    fn top_bar(&mut self, ui: &mut egui::Ui) {
        ui.horizontal(|ui| {
            ui.strong("phyxel");
            ui.separator();
            let mut mode = self.state.mode;
            ui.selectable_value(&mut mode, AppMode::Simulation, "Simulation");
            ui.selectable_value(&mut mode, AppMode::Calibration, "Calibration");
            if mode != self.state.mode {
                self.state.set_mode(mode);
            }
            ui.separator();
            let label = if self.state.paused { "Play" } else { "Pause" };
            if ui.button(label).on_hover_text("Space").clicked() {
                self.toggle_pause();
            }
            if ui.add_enabled(self.state.paused, egui::Button::new("Step")).clicked() {
                self.sim.send(Command::Step);
            }
            if ui.button("Reset").on_hover_text("Back to the rest state (paper §4.2.4)").clicked() {
                self.sim.send(Command::Reset);
                self.view.reset_range();
            }
            let speeds = [
                (Speed::RealTime, "real time"),
                (Speed::Times(0.25), "×0.25"),
                (Speed::Times(2.0), "×2"),
                (Speed::Times(4.0), "×4"),
                (Speed::Times(10.0), "×10"),
                (Speed::AsFastAsPossible, "as fast as possible"),
            ];
            let current = speeds.iter().find(|s| s.0 == self.state.speed).map_or("?", |s| s.1);
            egui::ComboBox::from_id_salt("speed").selected_text(current).show_ui(ui, |ui| {
                for (s, name) in speeds {
                    if ui.selectable_value(&mut self.state.speed, s, name).clicked() {
                        self.sim.send(Command::Speed(s));
                    }
                }
            });
            ui.separator();
            ui.label("scene");
            ui.add(egui::TextEdit::singleline(&mut self.scene_path).desired_width(140.0));
            if ui.button("Save").clicked() {
                self.save_scene();
            }
            if ui.button("Open").clicked() {
                self.open_scene();
            }
            if let Some((text, at, error)) = &self.message {
                if at.elapsed().as_secs() < 8 {
                    ui.separator();
                    let c = if *error { Color32::from_rgb(230, 90, 80) } else { ui.visuals().weak_text_color() };
                    ui.colored_label(c, text);
                }
            }
        });
        if ui.input(|i| i.key_pressed(egui::Key::Space)) && !ui.ctx().egui_wants_keyboard_input() {
            self.toggle_pause();
        }
    }

    fn toggle_pause(&mut self) {
        self.state.paused = !self.state.paused;
        self.sim.send(Command::Pause(self.state.paused));
    }

    fn save_scene(&mut self) {
        let scene = SceneFile {
            preset: self.state.preset.clone(),
            speed: self.state.speed,
            gesture: self.state.gesture,
            look: self.state.look.clone(),
            sources: self.sources.iter().map(|s| s.kind.clone()).collect(),
            model: self.state.model.clone(),
        };
        let p = PathBuf::from(&self.scene_path);
        match scene.save(&p) {
            Ok(()) => self.say(format!("saved {}", p.display()), false),
            Err(e) => self.say(format!("{e:#}"), true),
        }
    }

    fn open_scene(&mut self) {
        let p = PathBuf::from(&self.scene_path);
        let (scene, source) = match SceneFile::open(&p) {
            Ok(s) => s,
            Err(e) => return self.say(format!("{e:#}"), true),
        };
        match self.state.load_model(&scene.preset, scene.model, source) {
            Ok(c) => {
                self.state.look = scene.look;
                self.state.speed = scene.speed;
                self.state.gesture = scene.gesture;
                self.sim.send(Command::Coefficients(Box::new(c)));
                self.sim.send(Command::Reset);
                self.sim.send(Command::Speed(self.state.speed));
                for k in self.sources.iter().map(|s| s.key).collect::<Vec<_>>() {
                    self.remove_source(k);
                }
                for s in scene.sources {
                    self.add_source(s);
                }
                self.view.reset_range();
                self.say(format!("opened {}", p.display()), false);
            }
            Err(e) => self.say(format!("{e:#}"), true),
        }
    }
}

// ——— simulation mode (paper §7.2): laws, live parameters, presets, look ———
impl PhyxelApp {
    fn simulation_panel(&mut self, ui: &mut egui::Ui) {
        self.stability_line(ui);
        ui.separator();
        egui::CollapsingHeader::new("Preset library").default_open(true).show(ui, |ui| self.preset_library(ui));
        egui::CollapsingHeader::new("Interaction laws").default_open(true).show(ui, |ui| self.laws(ui));
        egui::CollapsingHeader::new("Parameters (live)").default_open(true).show(ui, |ui| self.parameters(ui));
        egui::CollapsingHeader::new("Rendering").default_open(true).show(ui, |ui| self.rendering(ui));
        egui::CollapsingHeader::new("Gesture (mouse, pen)").default_open(false).show(ui, |ui| {
            ui.checkbox(&mut self.state.gesture.enabled, "drag in the view to engrave");
            let pitch = self.state.model.grid.pitch()[0];
            ui.add(
                egui::Slider::new(&mut self.state.gesture.radius, pitch..=0.25 * self.state.model.grid.extent()[0])
                    .logarithmic(true)
                    .text("radius R (wheel)"),
            );
            let r = self.state.gesture.radius;
            ui.add(egui::Slider::new(&mut self.state.gesture.depth, 0.0..=2.0 * r).text("depth (shift + wheel)"));
            ui.small("A pen's pressure scales the depth.");
        });
    }

    fn stability_line(&mut self, ui: &mut egui::Ui) {
        let s = &self.state.stability;
        let used = 100.0 * (4.0 - s.margin) / 4.0;
        let (c, text) = if s.is_stable() {
            (Color32::from_rgb(90, 180, 90), format!("stable — margin {:.3} ({used:.0}% of the limit used)", s.margin))
        } else {
            (Color32::from_rgb(230, 90, 80), format!("UNSTABLE — margin {:.3}", s.margin))
        };
        ui.colored_label(c, text);
        if let Some(p) = self.state.pending.clone() {
            ui.group(|ui| {
                ui.colored_label(Color32::from_rgb(230, 160, 60), format!("{} would make the model unstable:", p.what));
                ui.small(&p.why);
                ui.horizontal(|ui| {
                    if ui.button("Keep the model").clicked() {
                        self.state.drop_pending();
                    }
                    if ui.button("Apply anyway").clicked() {
                        if let Some(e) = self.state.apply_pending() {
                            self.apply(e);
                        }
                    }
                });
            });
        }
    }

    fn preset_library(&mut self, ui: &mut egui::Ui) {
        let mut load = None;
        for (name, _) in presets::BUILT_IN {
            let Ok(m) = presets::built_in(name) else { continue };
            let selected = self.state.preset == *name;
            ui.horizontal(|ui| {
                if let Some((_, t)) = self.thumbs.iter().find(|(n, _)| n == name) {
                    ui.image((t.id(), Vec2::splat(40.0)));
                } else {
                    ui.add_sized([40.0, 40.0], egui::Spinner::new());
                }
                ui.vertical(|ui| {
                    if ui.selectable_label(selected, egui::RichText::new(*name).strong()).clicked() {
                        load = Some(name.to_string());
                    }
                    ui.small(m.title()).on_hover_text(&m.description);
                });
            });
        }
        if let Some(n) = load {
            self.load_preset(&n);
        }
        if let Ok(v) = self.state.model.variants() {
            if v.len() > 1 {
                ui.horizontal(|ui| {
                    ui.label("variant shown:");
                    for (k, (label, _)) in v.iter().enumerate() {
                        if ui.selectable_label(self.state.variant == k, label).clicked() && self.state.variant != k {
                            self.state.variant = k;
                            if let Ok(c) = self.state.coefficients() {
                                self.sim.send(Command::Coefficients(Box::new(c)));
                                self.sim.send(Command::Reset);
                            }
                        }
                    }
                });
            }
        }
    }

    fn laws(&mut self, ui: &mut egui::Ui) {
        let laws = [
            (GroundLaw::Elastic, "elastic"),
            (GroundLaw::Viscous, "viscous"),
            (GroundLaw::ViscoElastic, "visco-elastic"),
            (GroundLaw::Plastic, "plastic"),
        ];
        let law = self.state.model.ground.law;
        egui::ComboBox::from_label("ground law")
            .selected_text(laws.iter().find(|l| l.0 == law).map_or("?", |l| l.1))
            .show_ui(ui, |ui| {
                for (l, name) in laws {
                    if ui.selectable_label(law == l, name).clicked() && law != l {
                        let e = self.state.set_ground_law(l);
                        self.apply(e);
                    }
                }
            });
        let topologies = [
            (TopologyKind::None, "none (no links)"),
            (TopologyKind::Axis, "axis (4)"),
            (TopologyKind::Diagonal, "diagonal (4)"),
            (TopologyKind::Moore, "Moore (8)"),
            (TopologyKind::Radius, "radius r"),
            (TopologyKind::Stochastic, "stochastic"),
            (TopologyKind::Custom, "custom stencil"),
        ];
        let t = self.state.model.neighbours.topology;
        egui::ComboBox::from_label("neighbour topology")
            .selected_text(topologies.iter().find(|x| x.0 == t).map_or("?", |x| x.1))
            .show_ui(ui, |ui| {
                for (k, name) in topologies {
                    if ui.selectable_label(t == k, name).clicked() && t != k {
                        let e = self.state.set_topology(k);
                        self.apply(e);
                    }
                }
            });
        if t == TopologyKind::Radius {
            let mut r = self.state.model.neighbours.radius.unwrap_or(2.0);
            if ui.add(egui::Slider::new(&mut r, 1.0..=8.0).text("radius (phyxels)")).changed() {
                let e = self.state.edit_model("neighbours.radius", |m| m.neighbours.radius = Some(r));
                self.apply(e);
            }
        }
        if t == TopologyKind::Stochastic {
            let mut p = self.state.model.neighbours.probability.unwrap_or(0.5);
            if ui.add(egui::Slider::new(&mut p, 0.0..=1.0).text("link probability")).changed() {
                let e = self.state.edit_model("neighbours.probability", |m| m.neighbours.probability = Some(p));
                self.apply(e);
            }
        }
    }

    fn parameters(&mut self, ui: &mut egui::Ui) {
        ui.small("Stiffness and viscosity on logarithmic sliders; type a value to set it exactly.");
        for p in LIVE_PARAMS {
            let v = self.state.param(p.name);
            if !v.is_finite() {
                continue;
            }
            let mut x = v;
            let log = p.name.ends_with("stiffness") || p.name.ends_with("viscosity");
            let max = if log { (v.abs() * 100.0).max(1e3) } else { (v.abs() * 4.0).max(1.0) };
            let changed = ui
                .horizontal(|ui| {
                    // never clamped: a value outside the slider's span stays as typed
                    let s = ui.add(
                        egui::Slider::new(&mut x, 0.0..=max)
                            .logarithmic(log)
                            .clamping(egui::SliderClamping::Never)
                            .show_value(false),
                    );
                    let d = ui.add(egui::DragValue::new(&mut x).speed(v.abs() * 0.01 + 1e-6));
                    ui.label(p.name).on_hover_text(p.doc);
                    s.changed() || d.changed()
                })
                .inner;
            if changed && x != v {
                let e = self.state.set_param(p.name, x);
                self.apply(e);
            }
        }
    }

    fn rendering(&mut self, ui: &mut egui::Ui) {
        let look = &mut self.state.look;
        egui::ComboBox::from_label("mode").selected_text(look.mode.clone()).show_ui(ui, |ui| {
            for m in phyxel::model::RENDER_MODES {
                ui.selectable_value(&mut look.mode, m.to_string(), *m);
            }
        });
        let maps = ["pinscreen", "grey", "viridis", "magma", "diverging", "axis"];
        egui::ComboBox::from_label("colour map").selected_text(look.colormap.clone()).show_ui(ui, |ui| {
            for m in maps {
                ui.selectable_value(&mut look.colormap, m.to_string(), m);
            }
        });
        if look.colormap == "axis" {
            ui.horizontal(|ui| {
                ui.label("low");
                ui.color_edit_button_srgb(&mut look.axis[0]);
                ui.label("high");
                ui.color_edit_button_srgb(&mut look.axis[1]);
            });
        }
        ui.horizontal(|ui| {
            let mut auto = look.range <= 0.0;
            if ui.checkbox(&mut auto, "automatic range").changed() {
                look.range = if auto { 0.0 } else { 0.5 * self.state.model.markers.radius };
                self.view.reset_range();
            }
            if !auto {
                ui.add(egui::Slider::new(&mut look.range, 1e-5..=1.0).logarithmic(true).text("± range"));
            }
        });
        ui.label("light direction");
        for (k, axis) in ["x", "y", "z"].iter().enumerate() {
            ui.add(egui::Slider::new(&mut look.light[k], -1.0..=1.0).text(*axis));
        }
        ui.label("camera (displacement)");
        ui.add(egui::Slider::new(&mut look.camera[0], -180.0..=180.0).text("yaw °"));
        ui.add(egui::Slider::new(&mut look.camera[1], 5.0..=89.0).text("pitch °"));
        ui.add(egui::Slider::new(&mut look.camera[2], 0.8..=6.0).text("distance"));
        ui.checkbox(&mut look.overlay, "markers as spheres (2D modes)");
    }

    /// The simulation's picture, the gesture on it, and the HUD.
    fn simulation_view(&mut self, ui: &mut egui::Ui, eframe_frame: &eframe::Frame) {
        let rect = ui.available_rect_before_wrap();
        let response = ui.allocate_rect(rect, Sense::click_and_drag());
        let look = self.state.look.look();
        let (Some(f), Some(rs)) = (self.frame.clone(), eframe_frame.wgpu_render_state()) else {
            ui.centered_and_justified(|ui| ui.spinner());
            return;
        };
        let coef = match self.coefficients() {
            Ok(c) => c,
            Err(e) => return self.say(format!("{e:#}"), true),
        };
        let ppp = ui.ctx().pixels_per_point();
        let px = [(rect.width() * ppp) as u32, (rect.height() * ppp) as u32];
        if let Some(tex) = self.view.draw(rs, &f, &coef, px, &look) {
            // the texture is drawn at its rounded size, centred
            let s = self.view.size();
            let size = Vec2::new(s[0] as f32 / ppp, s[1] as f32 / ppp);
            let shown = Rect::from_center_size(rect.center(), size);
            ui.painter().image(tex, shown, Rect::from_min_max(Pos2::ZERO, Pos2::new(1.0, 1.0)), Color32::WHITE);
            self.gesture(ui, &response, shown, &coef, look.mode);
        }
        self.record_video_frame(&f);
        self.hud(ui, rect, &f);
    }

    /// Drag to engrave: the pointer's grid position, the pen's pressure.
    fn gesture(
        &mut self,
        ui: &egui::Ui,
        response: &egui::Response,
        shown: Rect,
        coef: &phyxel::Coefficients,
        mode: Mode,
    ) {
        let usable = self.state.gesture.enabled && mode != Mode::Displacement;
        if response.hovered() {
            let (scroll, shift) = ui.input(|i| (i.smooth_scroll_delta.y, i.modifiers.shift));
            if scroll != 0.0 {
                self.state.scale_gesture(scroll / 40.0, shift);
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
                // the renderer's mapping: the grid covers the picture, centred, north up
                let (gw, gh) = (coef.width() as f32, coef.height() as f32);
                let s = (shown.width() / gw).max(shown.height() / gh);
                let gx = (p.x - shown.center().x) / s + 0.5 * gw;
                let gy = (shown.center().y - p.y) / s + 0.5 * gh;
                let m = self.state.gesture_marker(gx / gw, gy / gh, pressure.unwrap_or(1.0));
                // the pointer also leads the upstream scenes' gesture (the digger's handle)
                for s in &self.sources {
                    if let Some(g) = &s.gesture {
                        *g.lock().unwrap() = Some([m.x as f64, m.y as f64, m.z.unwrap_or(0.0) as f64]);
                    }
                }
                Some(m)
            }
            _ => None,
        };
        if marker.is_some() != self.pointer_down || marker.is_some() {
            self.sim.set_gesture(marker);
        }
        self.pointer_down = marker.is_some();
        if let (Some(p), true) = (pos, usable && response.hovered()) {
            // the gesture's reach, as a ring under the pointer
            let s = shown.width() / (coef.width() as f32 * coef.placement.pitch[0]);
            let r = (self.state.gesture.radius * s).max(2.0);
            ui.painter().circle_stroke(p, r, Stroke::new(1.0, Color32::from_white_alpha(140)));
        }
    }

    fn hud(&mut self, ui: &egui::Ui, rect: Rect, f: &Frame) {
        let fps = {
            let t: f64 = self.frame_times.iter().sum();
            if t > 0.0 {
                self.frame_times.len() as f64 / t
            } else {
                0.0
            }
        };
        let (mut received, mut lost, mut invalid) = (0u64, 0u64, 0u64);
        for s in &self.sources {
            if let Some(c) = &s.counters {
                let st = c.snapshot("", "");
                received += st.received;
                lost += st.lost;
                invalid += st.invalid;
            }
        }
        let lines = [
            format!("{} — {}", self.state.model.name, f.backend),
            format!("t = {:.2} s, step {}", f.time, f.steps),
            format!("{:.0} steps/s, {:.0} frames/s", f.steps_per_s, fps),
            format!("{} markers", f.markers.len()),
            format!("received {received}, lost {lost}, invalid {invalid}"),
            format!("stability margin {:.3}", self.state.stability.margin),
        ];
        let painter = ui.painter_at(rect);
        let w = 250.0;
        let h = 16.0 * lines.len() as f32 + 54.0;
        let bg = Rect::from_min_size(rect.right_top() + Vec2::new(-w - 8.0, 8.0), Vec2::new(w, h));
        painter.rect_filled(bg, 4.0, Color32::from_black_alpha(170));
        for (k, l) in lines.iter().enumerate() {
            painter.text(
                bg.left_top() + Vec2::new(8.0, 6.0 + 16.0 * k as f32),
                egui::Align2::LEFT_TOP,
                l,
                egui::FontId::monospace(11.0),
                Color32::from_gray(230),
            );
        }
        // step time, lately (ms)
        let plot = Rect::from_min_size(
            bg.left_top() + Vec2::new(8.0, 16.0 * lines.len() as f32 + 10.0),
            Vec2::new(w - 16.0, 36.0),
        );
        painter.rect_stroke(plot, 0.0, Stroke::new(1.0, Color32::from_gray(90)), StrokeKind::Inside);
        let max = self.step_ms.iter().copied().fold(1e-3f32, f32::max);
        let n = self.step_ms.len().max(2);
        let pts: Vec<Pos2> = self
            .step_ms
            .iter()
            .enumerate()
            .map(|(k, &v)| {
                Pos2::new(
                    plot.left() + plot.width() * k as f32 / (n - 1) as f32,
                    plot.bottom() - plot.height() * v / max,
                )
            })
            .collect();
        painter.line(pts, Stroke::new(1.0, Color32::from_rgb(120, 200, 255)));
        painter.text(
            plot.right_top(),
            egui::Align2::RIGHT_TOP,
            format!("step {max:.3} ms max"),
            egui::FontId::monospace(9.0),
            Color32::from_gray(200),
        );
        if let Some(why) = &f.failure {
            painter.text(
                rect.center_top() + Vec2::new(0.0, 30.0),
                egui::Align2::CENTER_TOP,
                format!("stopped: {why} — Reset to go on"),
                egui::FontId::proportional(15.0),
                Color32::from_rgb(240, 100, 90),
            );
        }
    }
}

// ——— calibration mode (paper §7.1): the grid placed against the markers ———
impl PhyxelApp {
    fn calibration_panel(&mut self, ui: &mut egui::Ui) {
        ui.heading("Grid");
        ui.small("Drag the plane to move it, a corner to resize it; or type the values.");
        let g = self.state.model.grid.clone();
        let mut origin = g.origin;
        let mut extent = g.extent();
        let mut plane = g.plane;
        let mut changed = false;
        ui.horizontal(|ui| {
            ui.label("origin");
            changed |= ui.add(egui::DragValue::new(&mut origin[0]).speed(0.01)).changed();
            changed |= ui.add(egui::DragValue::new(&mut origin[1]).speed(0.01)).changed();
        });
        ui.horizontal(|ui| {
            ui.label("extent");
            changed |= ui.add(egui::DragValue::new(&mut extent[0]).speed(0.01).range(1e-3..=1e6)).changed();
            changed |= ui.add(egui::DragValue::new(&mut extent[1]).speed(0.01).range(1e-3..=1e6)).changed();
        });
        ui.horizontal(|ui| {
            ui.label("plane height");
            changed |= ui.add(egui::DragValue::new(&mut plane).speed(0.01)).changed();
        });
        if changed {
            let e = self.state.edit_model("grid", |m| {
                m.grid.origin = origin;
                m.grid.extent = Some(extent);
                m.grid.plane = plane;
            });
            self.apply(e);
        }
        if ui.button("Fit to markers").clicked() {
            let markers = self.frame.as_ref().map(|f| f.markers.clone()).unwrap_or_default();
            let e = self.state.fit_to_markers(&markers);
            self.apply(e);
        }
        ui.horizontal(|ui| {
            ui.label("view");
            ui.add(egui::Slider::new(&mut self.calib_camera[0], -180.0..=180.0).text("yaw °"));
        });
        ui.add(egui::Slider::new(&mut self.calib_camera[1], 5.0..=90.0).text("elevation °"));
        ui.separator();
        ui.heading("Source mappings");
        ui.small(
            "Each network source's axes, rotation, scale, offset, 2D height and marker parameters \
             (what a marker sends wins, then its id's entry, then the source's); Apply changes it as it runs.",
        );
        let mut applied = None;
        let model_markers = self.state.model.markers.clone();
        for s in &mut self.sources {
            let key = s.key;
            let SourceKind::Network { spec } = &mut s.kind else { continue };
            let mut apply = false;
            egui::CollapsingHeader::new(spec.display_name()).id_salt(key).show(ui, |ui| {
                let m = &mut spec.mapping;
                ui.horizontal(|ui| {
                    ui.checkbox(&mut m.swap_xy, "swap x, y");
                    ui.checkbox(&mut m.flip_x, "flip x");
                    ui.checkbox(&mut m.flip_y, "flip y");
                });
                ui.add(egui::Slider::new(&mut m.rotation, -180.0..=180.0).text("rotation °"));
                for (k, a) in ["x", "y", "z"].iter().enumerate() {
                    ui.horizontal(|ui| {
                        ui.label(format!("{a}: scale"));
                        ui.add(egui::DragValue::new(&mut m.scale[k]).speed(0.01));
                        ui.label("offset");
                        ui.add(egui::DragValue::new(&mut m.offset[k]).speed(0.01));
                    });
                }
                let mut h = m.height.is_some();
                ui.horizontal(|ui| {
                    ui.checkbox(&mut h, "2D height");
                    let mut v = m.height.unwrap_or(0.0);
                    if h {
                        ui.add(egui::DragValue::new(&mut v).speed(0.005));
                    }
                    m.height = h.then_some(v);
                });
                ui.separator();
                ui.label("Every marker of this source that sends no parameters of its own:");
                crate::widgets::marker_params(ui, &mut spec.markers, &model_markers);
                let mut remove = None;
                for (k, e) in spec.marker.iter_mut().enumerate() {
                    ui.horizontal(|ui| {
                        ui.label("id");
                        ui.add(egui::DragValue::new(&mut e.id));
                        if ui.small_button("remove").clicked() {
                            remove = Some(k);
                        }
                    });
                    let mut p = e.params();
                    crate::widgets::marker_params(ui, &mut p, &model_markers);
                    (e.radius, e.stiffness, e.viscosity, e.flattening) =
                        (p.radius, p.stiffness, p.viscosity, p.flattening);
                }
                if let Some(k) = remove {
                    spec.marker.remove(k);
                }
                if ui.button("Add an id's parameters").clicked() {
                    let id = spec.marker.iter().map(|e| e.id + 1).max().unwrap_or(0);
                    spec.marker.push(phyxel_io::source::IdParams {
                        id,
                        radius: None,
                        stiffness: None,
                        viscosity: None,
                        flattening: None,
                    });
                }
                apply = ui.button("Apply").clicked();
            });
            if apply {
                // in place: the port, its counters and its frame numbering stay
                let result = match (&s.calibrator, &s.kind) {
                    (Some(c), SourceKind::Network { spec }) => c.set(spec),
                    _ => Err("the source is not running".into()),
                };
                applied = Some((s.kind.describe(), result));
            }
        }
        if let Some((name, result)) = applied {
            match result {
                Ok(()) => self.say(format!("{name}: calibration applied"), false),
                Err(e) => self.say(format!("{name}: {e}; the source keeps its calibration"), true),
            }
        }
    }

    /// The markers as spheres of radius R over the DPCM plane, in 3D (an
    /// orthographic orbit view), with the plane's handles.
    fn calibration_view(&mut self, ui: &mut egui::Ui) {
        let rect = ui.available_rect_before_wrap();
        let response = ui.allocate_rect(rect, Sense::click_and_drag());
        let painter = ui.painter_at(rect);
        painter.rect_filled(rect, 0.0, Color32::from_rgb(28, 30, 36));
        let g = self.state.model.grid.clone();
        let e = g.extent();
        let markers = self.frame.as_ref().map(|f| f.markers.clone()).unwrap_or_default();
        // the view is fixed on the markers (their centre), so that dragging
        // the plane moves the plane; without markers, on the grid
        let gc = [g.origin[0] + 0.5 * e[0], g.origin[1] + 0.5 * e[1]];
        let c = if markers.is_empty() {
            [gc[0], gc[1], g.plane]
        } else {
            let n = markers.len() as f32;
            [markers.iter().map(|m| m.x).sum::<f32>() / n, markers.iter().map(|m| m.y).sum::<f32>() / n, g.plane]
        };
        let mut reach = (gc[0] - c[0]).hypot(gc[1] - c[1]) + 0.5 * e[0].hypot(e[1]);
        for m in &markers {
            reach = reach.max((m.x - c[0]).abs()).max((m.y - c[1]).abs());
        }
        let scale = 0.42 * rect.width().min(rect.height()) / reach.max(1e-6);
        let (yaw, elev) = (self.calib_camera[0].to_radians(), self.calib_camera[1].to_radians());
        let project = |x: f32, y: f32, z: f32| -> Pos2 {
            let (dx, dy, dz) = (x - c[0], y - c[1], z - c[2]);
            let x1 = yaw.cos() * dx - yaw.sin() * dy;
            let y1 = yaw.sin() * dx + yaw.cos() * dy;
            rect.center() + Vec2::new(x1 * scale, -(y1 * elev.sin() + dz * elev.cos()) * scale)
        };
        // the plane: its outline, a few phyxel rows, its axes
        let corners = [
            project(g.origin[0], g.origin[1], g.plane),
            project(g.origin[0] + e[0], g.origin[1], g.plane),
            project(g.origin[0] + e[0], g.origin[1] + e[1], g.plane),
            project(g.origin[0], g.origin[1] + e[1], g.plane),
        ];
        painter.add(egui::Shape::convex_polygon(
            corners.to_vec(),
            Color32::from_rgba_unmultiplied(90, 120, 160, 60),
            Stroke::new(1.5, Color32::from_rgb(140, 170, 220)),
        ));
        for k in 1..8 {
            let t = k as f32 / 8.0;
            let grid_line = Stroke::new(0.5, Color32::from_rgba_unmultiplied(140, 170, 220, 90));
            painter.line_segment(
                [
                    project(g.origin[0] + t * e[0], g.origin[1], g.plane),
                    project(g.origin[0] + t * e[0], g.origin[1] + e[1], g.plane),
                ],
                grid_line,
            );
            painter.line_segment(
                [
                    project(g.origin[0], g.origin[1] + t * e[1], g.plane),
                    project(g.origin[0] + e[0], g.origin[1] + t * e[1], g.plane),
                ],
                grid_line,
            );
        }
        painter.line_segment([corners[0], corners[1]], Stroke::new(2.5, Color32::from_rgb(230, 80, 70)));
        painter.line_segment([corners[0], corners[3]], Stroke::new(2.5, Color32::from_rgb(90, 200, 90)));
        // the markers, far ones first
        let z2d = g.plane + self.state.model.ground.rest_length + self.state.model.markers.height_offset;
        let mut ms: Vec<(f32, Pos2, f32)> = markers
            .iter()
            .map(|m: &Marker| {
                let z = m.z.unwrap_or(z2d);
                let r = m.radius.unwrap_or(self.state.model.markers.radius);
                let depth = yaw.sin() * (m.x - c[0]) + yaw.cos() * (m.y - c[1]);
                (depth, project(m.x, m.y, z), r * scale)
            })
            .collect();
        ms.sort_by(|a, b| b.0.total_cmp(&a.0));
        for (_, p, r) in ms {
            painter.circle(
                p,
                r.max(1.5),
                Color32::from_rgba_unmultiplied(240, 190, 90, 110),
                Stroke::new(1.0, Color32::from_rgb(250, 210, 120)),
            );
        }
        // handles: drag the plane's centre to move it, a corner to resize it
        let centre = project(gc[0], gc[1], g.plane);
        painter.circle_filled(centre, 6.0, Color32::WHITE);
        for p in &corners {
            painter.rect_filled(Rect::from_center_size(*p, Vec2::splat(9.0)), 1.0, Color32::WHITE);
        }
        painter.text(
            rect.left_bottom() + Vec2::new(10.0, -10.0),
            egui::Align2::LEFT_BOTTOM,
            format!(
                "{} markers · grid {:.3} × {:.3} at ({:.3}, {:.3}), plane {:.3} · x red, y green",
                markers.len(),
                e[0],
                e[1],
                g.origin[0],
                g.origin[1],
                g.plane
            ),
            egui::FontId::proportional(13.0),
            Color32::from_gray(220),
        );
        if response.drag_started() {
            let at = response.interact_pointer_pos().unwrap_or_default();
            let grab = if corners.iter().any(|p| p.distance(at) < 12.0) { 2 } else { 1 };
            ui.memory_mut(|m| m.data.insert_temp(egui::Id::unique("calib-grab"), grab));
        }
        if response.dragged() {
            let grab: u8 = ui.memory(|m| m.data.get_temp(egui::Id::unique("calib-grab")).unwrap_or(1));
            let d = response.drag_delta();
            if grab == 2 {
                // a corner: scale about the centre by how far the pointer moved from it
                if let Some(at) = response.interact_pointer_pos() {
                    let before = (at - d).distance(centre).max(1.0);
                    let k = at.distance(centre) / before;
                    let e = self.state.resize_grid(k);
                    self.apply(e);
                }
            } else {
                // screen → world on the plane (the inverse of the projection's ground part)
                let (sx, sy) = (d.x / scale, -d.y / (scale * elev.sin().max(0.2)));
                let (wx, wy) = (yaw.cos() * sx + yaw.sin() * sy, -yaw.sin() * sx + yaw.cos() * sy);
                let e = self.state.move_grid(wx, wy);
                self.apply(e);
            }
        }
    }
}

// ——— sources and recording ———
impl PhyxelApp {
    fn sources_panel(&mut self, ui: &mut egui::Ui) {
        ui.heading("Sources");
        let mut stop = None;
        for s in &self.sources {
            ui.group(|ui| {
                ui.horizontal(|ui| {
                    ui.strong(s.kind.describe());
                    if ui.small_button("stop").clicked() {
                        stop = Some(s.key);
                    }
                });
                if let Some(l) = &s.local {
                    ui.small(format!("listening on {l}"));
                }
                if let Some(c) = &s.counters {
                    let st = c.snapshot("", "");
                    ui.small(format!(
                        "received {} · taken {} · lost {} · invalid {} · out of order {} · markers {}",
                        st.received, st.taken, st.lost, st.invalid, st.out_of_order, st.markers
                    ));
                    if let Some(age) = st.last_frame_age_s {
                        ui.small(format!("last frame {age:.2} s ago"));
                    }
                }
                if let Some(p) = &s.player {
                    let mut playing = p.playing.load(Ordering::Relaxed);
                    let mut looped = p.looped.load(Ordering::Relaxed);
                    let mut pos = *p.position.lock().unwrap();
                    let mut speed = *p.speed.lock().unwrap();
                    ui.horizontal(|ui| {
                        if ui.button(if playing { "Pause" } else { "Play" }).clicked() {
                            playing = !playing;
                        }
                        ui.checkbox(&mut looped, "loop");
                        ui.add(egui::Slider::new(&mut speed, 0.1..=8.0).logarithmic(true).text("×"));
                    });
                    if ui.add(egui::Slider::new(&mut pos, 0.0..=p.duration.max(1e-6)).text("s")).changed() {
                        *p.seek.lock().unwrap() = Some(pos);
                    }
                    p.playing.store(playing, Ordering::Relaxed);
                    p.looped.store(looped, Ordering::Relaxed);
                    *p.speed.lock().unwrap() = speed;
                }
            });
        }
        if let Some(k) = stop {
            self.remove_source(k);
        }
        ui.label("Start a source:");
        let mut start = None;
        ui.horizontal(|ui| {
            egui::ComboBox::from_id_salt("scene").selected_text(self.new_source.scene.clone()).show_ui(ui, |ui| {
                for (name, _) in phyxel_upstream::scenes::BUILT_IN {
                    ui.selectable_value(&mut self.new_source.scene, name.to_string(), *name);
                }
            });
            if ui.button("upstream scene").clicked() {
                start = Some(SourceKind::Upstream { scene: self.new_source.scene.clone() });
            }
        });
        ui.horizontal(|ui| {
            egui::ComboBox::from_id_salt("transport")
                .selected_text(format!("{:?}", self.new_source.transport).to_uppercase())
                .show_ui(ui, |ui| {
                    for t in [Transport::Udp, Transport::Osc, Transport::Tcp] {
                        ui.selectable_value(&mut self.new_source.transport, t, format!("{t:?}").to_uppercase());
                    }
                });
            ui.add(egui::TextEdit::singleline(&mut self.new_source.address).desired_width(90.0));
            if ui.button("listen").clicked() {
                let spec = phyxel_io::source::SourceSpec::new(self.new_source.transport, &self.new_source.address);
                start = Some(SourceKind::Network { spec });
            }
        });
        ui.horizontal(|ui| {
            ui.add(egui::TextEdit::singleline(&mut self.new_source.file).desired_width(150.0));
            if ui.button("play file").clicked() {
                start = Some(SourceKind::File { path: PathBuf::from(&self.new_source.file), looped: true });
            }
        });
        ui.small("e.g. `phyxel upstream smoke --udp 127.0.0.1:9000` into UDP :9000, with the smoke-coating preset.");
        if let Some(k) = start {
            self.add_source(k);
        }
    }

    fn recording_panel(&mut self, ui: &mut egui::Ui) {
        ui.heading("Recording");
        let f = self.frame.clone();
        if ui.button("Screenshot").clicked() {
            self.recording.shots += 1;
            let p = PathBuf::from(format!("out/screenshot-{:03}.png", self.recording.shots));
            match self.view.picture() {
                Some(img) => {
                    let r = std::fs::create_dir_all("out").map_err(anyhow::Error::from).and_then(|_| Ok(img.save(&p)?));
                    match r {
                        Ok(()) => self.say(format!("wrote {}", p.display()), false),
                        Err(e) => self.say(format!("cannot write {}: {e}", p.display()), true),
                    }
                }
                None => self.say("nothing drawn yet", true),
            }
        }
        ui.separator();
        let rec = &mut self.recording;
        ui.label("Video (mp4 through ffmpeg, .gif, or a folder/ of PNGs)");
        ui.add(egui::TextEdit::singleline(&mut rec.video_path));
        ui.horizontal(|ui| {
            ui.add(egui::DragValue::new(&mut rec.video_fps).range(1.0..=120.0).suffix(" fps"));
            ui.add(egui::DragValue::new(&mut rec.video_seconds).range(0.1..=3600.0).suffix(" s of model time"));
        });
        let mut start_video = false;
        let mut stop_video = false;
        match &rec.video {
            None => start_video = ui.button("Record video").clicked(),
            Some(v) => {
                ui.add(
                    egui::ProgressBar::new(v.frames as f32 / v.total.max(1) as f32)
                        .text(format!("{} / {} frames", v.frames, v.total)),
                );
                stop_video = ui.button("Stop").clicked();
            }
        }
        if start_video {
            let path = PathBuf::from(&rec.video_path);
            if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
                let _ = std::fs::create_dir_all(dir);
            }
            let size = self.view.size();
            match VideoSink::open(&path, size, rec.video_fps) {
                Ok(sink) => {
                    let tech = self.state.model.time.step;
                    let steps_per_frame = ((1.0 / rec.video_fps) / tech).round().max(1.0) as u64;
                    let now = f.as_ref().map_or(0, |f| f.steps);
                    let total = (rec.video_seconds * rec.video_fps).round().max(1.0) as u64;
                    rec.video = Some(Video {
                        sink,
                        path,
                        fps: rec.video_fps,
                        steps_per_frame,
                        target: now + steps_per_frame,
                        frames: 0,
                        total,
                        was_running: !self.state.paused,
                    });
                    self.state.paused = true;
                    self.sim.send(Command::RunFor(steps_per_frame));
                }
                Err(e) => self.say(format!("{e:#}"), true),
            }
        }
        if stop_video {
            self.finish_video();
        }
        ui.separator();
        let rec = &mut self.recording;
        ui.label("Heights (the raw deformation)");
        ui.horizontal(|ui| {
            ui.add(egui::TextEdit::singleline(&mut rec.heights_dir).desired_width(120.0));
            egui::ComboBox::from_id_salt("hfmt").selected_text(format!("{:?}", rec.heights_format)).show_ui(ui, |ui| {
                for fm in [FrameFormat::Exr, FrameFormat::Npy, FrameFormat::Png16] {
                    ui.selectable_value(&mut rec.heights_format, fm, format!("{fm:?}"));
                }
            });
            ui.add(egui::DragValue::new(&mut rec.heights_every).range(1..=100000).prefix("every "));
        });
        let label = if rec.heights_on { "Stop heights" } else { "Record heights" };
        if ui.button(label).clicked() {
            rec.heights_on = !rec.heights_on;
            let c = rec.heights_on.then(|| (PathBuf::from(&rec.heights_dir), rec.heights_format, rec.heights_every));
            self.sim.send(Command::RecordHeights(c));
        }
        if let (true, Some(f)) = (self.recording.heights_on, &f) {
            ui.small(format!("{} frames written", f.heights_written));
        }
        let rec = &mut self.recording;
        ui.label("Incoming markers (GMS)");
        ui.add(egui::TextEdit::singleline(&mut rec.markers_path));
        let label = if rec.markers_on { "Stop markers" } else { "Record markers" };
        if ui.button(label).clicked() {
            rec.markers_on = !rec.markers_on;
            let c = rec.markers_on.then(|| PathBuf::from(&rec.markers_path));
            if let Some(dir) = c.as_ref().and_then(|p| p.parent()).filter(|d| !d.as_os_str().is_empty()) {
                let _ = std::fs::create_dir_all(dir);
            }
            self.sim.send(Command::RecordMarkers(c));
        }
        if let (true, Some(f)) = (self.recording.markers_on, &f) {
            ui.small(format!("{} frames written", f.markers_written));
        }
    }

    /// When the simulation has reached the next frame's step: write the
    /// picture drawn from it, and let the simulation go one frame further.
    fn record_video_frame(&mut self, f: &Frame) {
        let Some(v) = &self.recording.video else { return };
        if f.steps < v.target {
            return;
        }
        let Some(img) = self.view.picture() else { return };
        let v = self.recording.video.as_mut().unwrap();
        if let Err(e) = v.sink.push(v.frames, img, v.fps) {
            self.recording.video = None;
            return self.say(format!("the video stopped: {e:#}"), true);
        }
        v.frames += 1;
        v.target += v.steps_per_frame;
        if v.frames >= v.total {
            self.finish_video();
        } else {
            self.sim.send(Command::RunFor(v.steps_per_frame));
        }
    }

    fn finish_video(&mut self) {
        if let Some(v) = self.recording.video.take() {
            let (path, n) = (v.path.clone(), v.frames);
            if v.was_running {
                self.state.paused = false;
                self.sim.send(Command::Pause(false));
            }
            match v.sink.finish() {
                Ok(()) => self.say(format!("wrote {} ({n} frames)", path.display()), false),
                Err(e) => self.say(format!("{e:#}"), true),
            }
        }
    }
}
