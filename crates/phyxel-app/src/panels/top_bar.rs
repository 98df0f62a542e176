//! The top bar: mode, transport, speed, scene files and the message line.

use std::path::PathBuf;

use egui::Color32;

use crate::core::Core;
use crate::engine::Command;
use crate::scene_file::SceneFile;
use crate::state::{AppMode, Speed};

pub struct TopBar {
    pub scene_path: String,
}

impl TopBar {
    pub fn ui(&mut self, ui: &mut egui::Ui, core: &mut Core) {
        ui.horizontal(|ui| {
            ui.strong("phyxel");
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
            if ui.button("Reset").on_hover_text("Back to the rest state (paper §4.2.4)").clicked() {
                core.sim.send(Command::Reset);
            }
            let speeds = [
                (Speed::RealTime, "real time"),
                (Speed::Times(0.25), "×0.25"),
                (Speed::Times(0.5), "×0.5"),
                (Speed::Times(2.0), "×2"),
                (Speed::Times(4.0), "×4"),
                (Speed::Times(10.0), "×10"),
                (Speed::AsFastAsPossible, "as fast as possible"),
            ];
            let current = speeds.iter().find(|s| s.0 == core.state.speed).map_or("?", |s| s.1);
            egui::ComboBox::from_id_salt("speed").selected_text(current).show_ui(ui, |ui| {
                for (s, name) in speeds {
                    if ui.selectable_value(&mut core.state.speed, s, name).clicked() {
                        core.sim.send(Command::Speed(s));
                    }
                }
            });
            ui.separator();
            ui.label("scene");
            ui.add(egui::TextEdit::singleline(&mut self.scene_path).desired_width(140.0));
            if ui.button("Save").clicked() {
                self.save_scene(core);
            }
            if ui.button("Open").clicked() {
                self.open_scene(core);
            }
            if let Some((text, at, error)) = &core.message {
                if at.elapsed().as_secs() < 8 {
                    ui.separator();
                    let c = if *error { Color32::from_rgb(230, 90, 80) } else { ui.visuals().weak_text_color() };
                    ui.colored_label(c, text);
                }
            }
        });
        if ui.input(|i| i.key_pressed(egui::Key::Space)) && !ui.ctx().egui_wants_keyboard_input() {
            core.toggle_pause();
        }
    }

    fn save_scene(&mut self, core: &mut Core) {
        let scene = SceneFile {
            preset: core.state.preset.clone(),
            speed: core.state.speed,
            gesture: core.state.gesture,
            look: core.state.look.clone(),
            sources: core.sources.iter().filter_map(|s| s.kind.clone()).collect(),
            outputs: core.frame.as_ref().map(|f| f.outputs.iter().map(|o| o.0.clone()).collect()).unwrap_or_default(),
            model: core.state.model.clone(),
        };
        let p = PathBuf::from(&self.scene_path);
        match scene.save(&p) {
            Ok(()) => core.say(format!("saved {}", p.display()), false),
            Err(e) => core.say(format!("{e:#}"), true),
        }
    }

    fn open_scene(&mut self, core: &mut Core) {
        let p = PathBuf::from(&self.scene_path);
        let (scene, source) = match SceneFile::open(&p) {
            Ok(s) => s,
            Err(e) => return core.say(format!("{e:#}"), true),
        };
        match core.state.load_model(&scene.preset, scene.model, source) {
            Ok(c) => {
                core.state.look = scene.look;
                core.state.speed = scene.speed;
                core.state.gesture = scene.gesture;
                core.sim.send(Command::Coefficients(Box::new(c), Some(Box::new(core.state.model.clone()))));
                core.sim.send(Command::Reset);
                core.sim.send(Command::Speed(core.state.speed));
                for k in core.sources.iter().map(|s| s.key).collect::<Vec<_>>() {
                    core.remove_source(k);
                }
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
                core.say(format!("opened {}", p.display()), false);
            }
            Err(e) => core.say(format!("{e:#}"), true),
        }
    }
}
