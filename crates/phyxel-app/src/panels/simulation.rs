//! The simulation mode's panel (paper §7.2): the stability line, the preset
//! library, the interaction laws, the live parameters, the look, the gesture.

use egui::{Color32, Vec2};
use phyxel::model::params::LIVE_PARAMS;
use phyxel::model::{presets, GroundLaw, TopologyKind};
use phyxel_gpu::render::RenderMode;

use crate::core::Core;
use crate::engine::Command;
use crate::state::Colouring;

/// The presets' thumbnails, arriving from their own thread.
pub struct Thumbnails {
    rx: std::sync::mpsc::Receiver<(String, Vec<u8>)>,
    pub list: Vec<(String, egui::TextureHandle)>,
    pub done: bool,
}

impl Thumbnails {
    pub fn start() -> Thumbnails {
        Thumbnails { rx: crate::thumbnails::start(), list: Vec::new(), done: false }
    }

    /// Take the thumbnails rendered since the last frame.
    pub fn poll(&mut self, ctx: &egui::Context) {
        loop {
            let (name, px) = match self.rx.try_recv() {
                Ok(t) => t,
                Err(std::sync::mpsc::TryRecvError::Empty) => break,
                Err(std::sync::mpsc::TryRecvError::Disconnected) => {
                    self.done = true;
                    break;
                }
            };
            let img = egui::ColorImage::from_rgba_unmultiplied([crate::thumbnails::SIZE, crate::thumbnails::SIZE], &px);
            let tex = ctx.load_texture(format!("thumb-{name}"), img, egui::TextureOptions::LINEAR);
            self.list.push((name, tex));
        }
    }
}

pub struct SimulationPanel {
    pub thumbs: Thumbnails,
}

impl SimulationPanel {
    pub fn ui(&mut self, ui: &mut egui::Ui, core: &mut Core) {
        self.stability_line(ui, core);
        ui.separator();
        egui::CollapsingHeader::new("Preset library").default_open(true).show(ui, |ui| self.preset_library(ui, core));
        egui::CollapsingHeader::new("Interaction laws").default_open(true).show(ui, |ui| self.laws(ui, core));
        egui::CollapsingHeader::new("Parameters (live)").default_open(true).show(ui, |ui| self.parameters(ui, core));
        egui::CollapsingHeader::new("Rendering").default_open(true).show(ui, |ui| self.rendering(ui, core));
        egui::CollapsingHeader::new("Gesture (mouse, pen)").default_open(false).show(ui, |ui| {
            ui.checkbox(&mut core.state.gesture.enabled, "drag in the view to engrave");
            let pitch = core.state.model.grid.pitch()[0];
            ui.add(
                egui::Slider::new(&mut core.state.gesture.radius, pitch..=0.25 * core.state.model.grid.extent()[0])
                    .logarithmic(true)
                    .text("radius R (wheel)"),
            );
            let r = core.state.gesture.radius;
            ui.add(egui::Slider::new(&mut core.state.gesture.depth, 0.0..=2.0 * r).text("depth (shift + wheel)"));
            ui.small("A pen's pressure scales the depth.");
        });
    }

    fn stability_line(&mut self, ui: &mut egui::Ui, core: &mut Core) {
        let s = &core.state.stability;
        let used = 100.0 * (4.0 - s.margin) / 4.0;
        let (c, text) = if s.is_stable() {
            (Color32::from_rgb(90, 180, 90), format!("stable — margin {:.3} ({used:.0}% of the limit used)", s.margin))
        } else {
            (Color32::from_rgb(230, 90, 80), format!("UNSTABLE — margin {:.3}", s.margin))
        };
        ui.colored_label(c, text);
        if let Some(p) = core.state.pending.clone() {
            ui.group(|ui| {
                ui.colored_label(Color32::from_rgb(230, 160, 60), format!("{} would make the model unstable:", p.what));
                ui.small(&p.why);
                ui.horizontal(|ui| {
                    if ui.button("Keep the model").clicked() {
                        core.state.drop_pending();
                    }
                    if ui.button("Apply anyway").clicked() {
                        if let Some(e) = core.state.apply_pending() {
                            core.apply(e);
                        }
                    }
                });
            });
        }
    }

    fn preset_library(&mut self, ui: &mut egui::Ui, core: &mut Core) {
        let mut load = None;
        for (name, _) in presets::BUILT_IN {
            let Ok(m) = presets::built_in(name) else { continue };
            let selected = core.state.preset == *name;
            ui.horizontal(|ui| {
                if let Some((_, t)) = self.thumbs.list.iter().find(|(n, _)| n == name) {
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
            core.load_preset(&n);
        }
        if let Ok(v) = core.state.model.variants() {
            if v.len() > 1 {
                ui.horizontal(|ui| {
                    ui.label("variant shown:");
                    for (k, (label, _)) in v.iter().enumerate() {
                        if ui.selectable_label(core.state.variant == k, label).clicked() && core.state.variant != k {
                            core.state.variant = k;
                            if let Ok(c) = core.state.coefficients() {
                                core.sim
                                    .send(Command::Coefficients(Box::new(c), Some(Box::new(core.state.model.clone()))));
                                core.sim.send(Command::Reset);
                            }
                        }
                    }
                });
            }
        }
    }

    fn laws(&mut self, ui: &mut egui::Ui, core: &mut Core) {
        let laws = [
            (GroundLaw::Elastic, "elastic"),
            (GroundLaw::Viscous, "viscous"),
            (GroundLaw::ViscoElastic, "visco-elastic"),
            (GroundLaw::Plastic, "plastic"),
        ];
        let law = core.state.model.ground.law;
        egui::ComboBox::from_label("ground law")
            .selected_text(laws.iter().find(|l| l.0 == law).map_or("?", |l| l.1))
            .show_ui(ui, |ui| {
                for (l, name) in laws {
                    if ui.selectable_label(law == l, name).clicked() && law != l {
                        let e = core.state.set_ground_law(l);
                        core.apply(e);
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
        let t = core.state.model.neighbours.topology;
        egui::ComboBox::from_label("neighbour topology")
            .selected_text(topologies.iter().find(|x| x.0 == t).map_or("?", |x| x.1))
            .show_ui(ui, |ui| {
                for (k, name) in topologies {
                    if ui.selectable_label(t == k, name).clicked() && t != k {
                        let e = core.state.set_topology(k);
                        core.apply(e);
                    }
                }
            });
        if t == TopologyKind::Radius {
            let mut r = core.state.model.neighbours.radius.unwrap_or(2.0);
            if ui.add(egui::Slider::new(&mut r, 1.0..=8.0).text("radius (phyxels)")).changed() {
                let e = core.state.edit_model("neighbours.radius", |m| m.neighbours.radius = Some(r));
                core.apply(e);
            }
        }
        if t == TopologyKind::Stochastic {
            let mut p = core.state.model.neighbours.probability.unwrap_or(0.5);
            if ui.add(egui::Slider::new(&mut p, 0.0..=1.0).text("link probability")).changed() {
                let e = core.state.edit_model("neighbours.probability", |m| m.neighbours.probability = Some(p));
                core.apply(e);
            }
        }
    }

    fn parameters(&mut self, ui: &mut egui::Ui, core: &mut Core) {
        ui.small("Stiffness and viscosity on logarithmic sliders; type a value to set it exactly.");
        for p in LIVE_PARAMS {
            let v = core.state.param(p.name);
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
                    let d = crate::widgets::number(ui, &mut x, |d| d.speed(v.abs() * 0.01 + 1e-6));
                    ui.label(p.name).on_hover_text(p.doc);
                    s.changed() || d.changed()
                })
                .inner;
            if changed && x != v {
                let e = core.state.set_param(p.name, x);
                core.apply(e);
            }
        }
    }

    fn rendering(&mut self, ui: &mut egui::Ui, core: &mut Core) {
        let look = &mut core.state.look;
        egui::ComboBox::from_label("mode").selected_text(look.mode.name()).show_ui(ui, |ui| {
            for m in RenderMode::ALL {
                ui.selectable_value(&mut look.mode, m, m.name()).on_hover_text(m.describe());
            }
        });
        egui::ComboBox::from_label("colour map").selected_text(look.colormap.name()).show_ui(ui, |ui| {
            for c in Colouring::all() {
                ui.selectable_value(&mut look.colormap, c, c.name());
            }
        });
        if look.colormap == Colouring::Axis {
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
                look.range = if auto { 0.0 } else { 0.5 * core.state.model.markers.radius };
                core.sim.send(Command::ResetRange);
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
}
