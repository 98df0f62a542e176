//! The top bar: mode, transport, speed, scene files and the message line.

use std::path::PathBuf;

use crate::core::Core;
use crate::engine::Command;
use crate::file_dialog::{Purpose, Recent};
use crate::scene_file::SceneFile;
use crate::state::AppMode;
use phyxel::pacing::Pacing;

pub struct TopBar {
    /// Where Save writes (and Open… starts).
    pub scene_path: String,
    pub recent: Recent,
    /// Whether the side panels are shown (the controls on the left; the
    /// sources, outputs and recording on the right).
    pub left_open: bool,
    pub right_open: bool,
    /// The *Help → Keyboard and mouse* window is open.
    pub help_open: bool,
}

/// Every shortcut and drag of the app, as *Help → Keyboard and mouse* lists them.
pub const SHORTCUTS: &[(&str, &str)] = &[
    ("Space", "play or pause"),
    ("Ctrl+Z", "undo the last edit"),
    ("Ctrl+Shift+Z, Ctrl+Y", "redo"),
    ("Ctrl+O", "open a scene file"),
    ("Ctrl+S", "save the scene"),
    ("Ctrl+Q", "quit"),
    ("F, Home", "fit: the whole grid (2D modes), the whole surface (displacement)"),
    ("drag in the view", "engrave by hand (a stroke); in the displacement mode, orbit"),
    ("shift + wheel", "the stroke's radius"),
    ("alt + wheel", "the stroke's depth (a pen's pressure scales it)"),
    ("wheel", "zoom about the pointer; in the displacement mode, closer or farther"),
    ("middle or right drag", "pan"),
    ("click the colour bar", "find the automatic range again"),
    ("calibration: drag a corner", "resize the grid, the opposite corner fixed"),
    ("calibration: drag the plane", "move the grid"),
    ("calibration: drag the background", "orbit the view (F frames it again)"),
    ("a typed field", "Enter or leaving it applies, Esc puts the old value back, a drag changes it"),
];

impl TopBar {
    pub fn ui(&mut self, ui: &mut egui::Ui, core: &mut Core) {
        ui.horizontal(|ui| {
            ui.toggle_value(&mut self.left_open, "Controls").on_hover_text("show or hide the controls (left panel)");
            ui.separator();
            let mut mode = core.state.mode;
            ui.selectable_value(&mut mode, AppMode::Simulation, "Simulation");
            ui.selectable_value(&mut mode, AppMode::Calibration, "Calibration");
            if mode != core.state.mode {
                core.state.set_mode(mode);
            }
            ui.separator();
            let label = if core.state.paused { "Play" } else { "Pause" };
            if ui.button(label).on_hover_text("Space").clicked() {
                core.toggle_pause();
            }
            if ui.add_enabled(core.state.paused, egui::Button::new("Step")).clicked() {
                core.sim.send(Command::Step);
            }
            if ui
                .button("Reset")
                .on_hover_text("Back to the rest state (paper §4.2.4); sources' last markers are let go")
                .clicked()
            {
                core.sim.send(Command::Reset);
            }
            if history_button(ui, "Undo", core.state.history.can_undo(), "Ctrl+Z") {
                core.undo();
            }
            if history_button(ui, "Redo", core.state.history.can_redo(), "Ctrl+Shift+Z") {
                core.redo();
            }
            let speeds = [
                (Pacing::RealTime { speed: 1.0 }, "real time"),
                (Pacing::RealTime { speed: 0.25 }, "×0.25"),
                (Pacing::RealTime { speed: 0.5 }, "×0.5"),
                (Pacing::RealTime { speed: 2.0 }, "×2"),
                (Pacing::RealTime { speed: 4.0 }, "×4"),
                (Pacing::RealTime { speed: 10.0 }, "×10"),
                (Pacing::AsFastAsPossible, "as fast as possible"),
            ];
            let current = speeds.iter().find(|s| s.0 == core.state.speed).map_or("?", |s| s.1);
            egui::ComboBox::from_id_salt("speed").selected_text(current).show_ui(ui, |ui| {
                for (s, name) in speeds {
                    if ui.selectable_value(&mut core.state.speed, s, name).clicked() {
                        core.sim.send(Command::Pacing(s));
                    }
                }
            });
            ui.separator();
            let mut reopen = None;
            ui.menu_button("File", |ui| {
                if ui.button("Open…  (Ctrl+O)").clicked() {
                    core.ask_file = Some((Purpose::OpenScene, self.scene_path.clone()));
                    ui.close();
                }
                ui.add_enabled_ui(!self.recent.list.is_empty(), |ui| {
                    ui.menu_button("Open recent", |ui| {
                        for p in &self.recent.list {
                            if ui.button(p.display().to_string()).clicked() {
                                reopen = Some(p.display().to_string());
                                ui.close();
                            }
                        }
                    });
                });
                ui.separator();
                if ui.button(format!("Save  (Ctrl+S)  to {}", self.scene_path)).clicked() {
                    self.save_scene(core);
                    ui.close();
                }
                if ui.button("Save as…").clicked() {
                    core.ask_file = Some((Purpose::SaveScene, self.scene_path.clone()));
                    ui.close();
                }
                ui.separator();
                if ui.button("Quit  (Ctrl+Q)").clicked() {
                    ui.ctx().send_viewport_cmd(egui::ViewportCommand::Close);
                }
            });
            ui.menu_button("Help", |ui| {
                if ui.button("Keyboard and mouse").clicked() {
                    self.help_open = true;
                    ui.close();
                }
            });
            if let Some(p) = reopen {
                self.scene_path = p;
                self.open_scene(core);
            }
            ui.with_layout(egui::Layout::right_to_left(egui::Align::Center), |ui| {
                ui.toggle_value(&mut self.right_open, "Sources")
                    .on_hover_text("show or hide sources, outputs and recording (right panel)");
            });
        });
        if ui.input(|i| i.key_pressed(egui::Key::Space)) && !ui.ctx().egui_wants_keyboard_input() {
            core.toggle_pause();
        }
        if ui.input_mut(|i| i.consume_shortcut(&egui::KeyboardShortcut::new(egui::Modifiers::COMMAND, egui::Key::Q))) {
            ui.ctx().send_viewport_cmd(egui::ViewportCommand::Close);
        }
        let mut open = self.help_open;
        egui::Window::new("Keyboard and mouse").open(&mut open).resizable(false).show(ui.ctx(), |ui| {
            egui::Grid::new("shortcuts").num_columns(2).striped(true).show(ui, |ui| {
                for (keys, what) in SHORTCUTS {
                    ui.strong(*keys);
                    ui.label(*what);
                    ui.end_row();
                }
            });
        });
        self.help_open = open;
        let (open, save) = ui.input_mut(|i| {
            (
                i.consume_shortcut(&egui::KeyboardShortcut::new(egui::Modifiers::COMMAND, egui::Key::O)),
                i.consume_shortcut(&egui::KeyboardShortcut::new(egui::Modifiers::COMMAND, egui::Key::S)),
            )
        });
        if open {
            core.ask_file = Some((Purpose::OpenScene, self.scene_path.clone()));
        }
        if save {
            self.save_scene(core);
        }
    }

    pub fn save_scene(&mut self, core: &mut Core) {
        let scene = SceneFile {
            preset: core.state.preset.clone(),
            speed: core.state.speed,
            stroke: core.state.stroke,
            look: core.state.look.clone(),
            sources: core.sources.iter().filter_map(|s| s.kind.clone()).collect(),
            outputs: core.frame.as_ref().map(|f| f.outputs.iter().map(|o| o.0.clone()).collect()).unwrap_or_default(),
            model: core.state.model.clone(),
        };
        let p = PathBuf::from(&self.scene_path);
        match scene.save(&p) {
            Ok(()) => {
                core.say(format!("saved {}", p.display()), false);
                self.recent.add(&p);
            }
            Err(e) => core.say(format!("{e:#}"), true),
        }
    }

    pub fn open_scene(&mut self, core: &mut Core) {
        let p = PathBuf::from(&self.scene_path);
        let (scene, source) = match SceneFile::open(&p) {
            Ok(s) => s,
            Err(e) => return core.say(format!("{e:#}"), true),
        };
        match core.state.load_model(&scene.preset, scene.model, source) {
            Ok(c) => {
                core.state.look = scene.look;
                core.state.speed = scene.speed;
                core.state.stroke = scene.stroke;
                core.send_model(c);
                core.sim.send(Command::Reset);
                core.sim.send(Command::Pacing(core.state.speed));
                let keys = core.sources.iter().map(|s| s.key).chain(core.starting.iter().map(|s| s.key));
                for k in keys.collect::<Vec<_>>() {
                    core.remove_source(k);
                }
                let asked = scene.sources.len();
                for s in scene.sources {
                    core.add_source(s);
                }
                let running = core.frame.as_ref().map_or(0, |f| f.outputs.len());
                for i in (0..running).rev() {
                    core.sim.send(Command::RemoveOutput(i));
                }
                for o in scene.outputs {
                    core.sim.send(Command::AddOutput(Box::new(o)));
                }
                core.sim.send(Command::ResetRange);
                // a source that cannot start (a port in use) says so in its own
                // toast, which stays; the rest of the scene is kept
                core.say(
                    format!(
                        "opened {} ({} starting)",
                        p.display(),
                        crate::widgets::count(asked as u64, "source", "sources")
                    ),
                    false,
                );
                self.recent.add(&p);
            }
            Err(e) => core.say(format!("{e:#}"), true),
        }
    }
}

/// Undo or Redo: enabled when there is an edit to take, which its tooltip names.
fn history_button(ui: &mut egui::Ui, label: &str, what: Option<&str>, keys: &str) -> bool {
    let tip = match what {
        Some(w) => format!("{} {w} ({keys})", label.to_lowercase()),
        None => format!("nothing to {}", label.to_lowercase()),
    };
    ui.add_enabled(what.is_some(), egui::Button::new(label)).on_hover_text(tip).clicked()
}
