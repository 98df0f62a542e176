//! The simulation mode's panel (paper §7.2): the stability line, the preset
//! library, the interaction laws, the live parameters, the look, the stroke (engraving by hand).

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
    /// Fold the library on the next frame (a preset was chosen from it), so
    /// that the parameters below come into view; the picker stays.
    pub fold_library: bool,
}

impl SimulationPanel {
    pub fn ui(&mut self, ui: &mut egui::Ui, core: &mut Core) {
        self.stability_line(ui, core);
        ui.separator();
        self.preset_picker(ui, core);
        let mut library = egui::CollapsingHeader::new("Preset library").default_open(true);
        if std::mem::take(&mut self.fold_library) {
            library = library.open(Some(false));
        }
        library.show(ui, |ui| self.preset_library(ui, core));
        egui::CollapsingHeader::new("Interaction laws").default_open(true).show(ui, |ui| self.laws(ui, core));
        egui::CollapsingHeader::new("Parameters (live)").default_open(true).show(ui, |ui| self.parameters(ui, core));
        egui::CollapsingHeader::new("Rendering").default_open(true).show(ui, |ui| self.rendering(ui, core));
        egui::CollapsingHeader::new("Stroke: engrave by hand (mouse, pen)").default_open(false).show(ui, |ui| {
            ui.checkbox(&mut core.state.stroke.enabled, "drag in the view to engrave");
            let pitch = core.state.model.grid.pitch()[0];
            ui.add(
                egui::Slider::new(&mut core.state.stroke.radius, pitch..=0.25 * core.state.model.grid.extent()[0])
                    .logarithmic(true)
                    .text("radius R (wheel)"),
            );
            let r = core.state.stroke.radius;
            ui.add(egui::Slider::new(&mut core.state.stroke.depth, 0.0..=2.0 * r).text("depth (shift + wheel)"));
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
        // one line, whatever happens: a warning here must not move the panel under the pointer
        let held = core.state.pending.as_ref().map(|p| format!(" · `{}` held back (see under it)", p.what));
        let c = if held.is_some() { Color32::from_rgb(230, 160, 60) } else { c };
        ui.add(egui::Label::new(egui::RichText::new(text + &held.unwrap_or_default()).color(c)).truncate());
    }

    /// The preset in one line: a picker of every built-in one, their titles on hover.
    fn preset_picker(&mut self, ui: &mut egui::Ui, core: &mut Core) {
        let mut load = None;
        ui.horizontal(|ui| {
            ui.label("Preset");
            egui::ComboBox::from_id_salt("preset picker").selected_text(core.state.preset.clone()).show_ui(ui, |ui| {
                for (name, _) in presets::BUILT_IN {
                    let title = presets::built_in(name).map(|m| m.title().to_string()).unwrap_or_default();
                    if ui.selectable_label(core.state.preset == *name, *name).on_hover_text(title).clicked() {
                        load = Some(name.to_string());
                    }
                }
            });
        });
        if let Some(n) = load {
            core.load_preset(&n);
        }
    }

    fn preset_library(&mut self, ui: &mut egui::Ui, core: &mut Core) {
        let mut load = None;
        for (name, _) in presets::BUILT_IN {
            let Ok(m) = presets::built_in(name) else { continue };
            let selected = core.state.preset == *name;
            ui.horizontal(|ui| {
                if let Some((_, t)) = self.thumbs.list.iter().find(|(n, _)| n == name) {
                    ui.image((t.id(), Vec2::splat(48.0)));
                } else {
                    ui.add_sized([48.0, 48.0], egui::Spinner::new());
                }
                ui.vertical(|ui| {
                    if ui.selectable_label(selected, egui::RichText::new(*name).strong()).clicked() {
                        load = Some(name.to_string());
                    }
                    ui.add(egui::Label::new(egui::RichText::new(m.title()).size(12.5)).wrap())
                        .on_hover_text(&m.description);
                });
            });
        }
        if let Some(n) = load {
            core.load_preset(&n);
            self.fold_library = true;
        }
        if let Ok(v) = core.state.model.variants() {
            if v.len() > 1 {
                ui.horizontal(|ui| {
                    ui.label("variant shown:");
                    for (k, (label, _)) in v.iter().enumerate() {
                        if ui.selectable_label(core.state.variant == k, label).clicked() && core.state.variant != k {
                            core.state.variant = k;
                            if let Ok(c) = core.state.coefficients() {
                                core.send_model(c);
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
        // a law or topology switch held back is answered here, by its control
        if core.state.pending.as_ref().is_some_and(|h| !LIVE_PARAMS.iter().any(|p| p.name == h.what)) {
            pending_box(ui, core);
        }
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
        ui.small("Drag a slider (Shift for fine steps) or type a value and press Enter; reset (or a right click) puts the preset's value back.");
        for p in LIVE_PARAMS {
            let v = core.state.param(p.name);
            if !v.is_finite() {
                continue;
            }
            let default = core.state.default_param(p.name);
            let mut x = v;
            let (t, m) = (core.state.model.time.step, core.state.model.time.mass);
            let tip = param_tooltip(p, v, default, t, m);
            let mut reset = false;
            // its name in words on a line of its own (never cut), then its controls
            let unit = if p.unit.is_empty() { String::new() } else { format!(" ({})", p.unit) };
            let label = ui
                .add(
                    egui::Label::new(egui::RichText::new(format!("{}{unit}", p.label)).small())
                        .sense(egui::Sense::click()),
                )
                .on_hover_text(&tip);
            let changed = ui
                .horizontal(|ui| {
                    ui.spacing_mut().slider_width = (ui.available_width() - 130.0).max(60.0);
                    let s = ui.add(fine_slider(&mut x, v, default, logarithmic(p))).on_hover_text(&tip);
                    let d = crate::widgets::number(ui, &mut x, |d| {
                        d.speed(v.abs() * 0.01 + 1e-6).custom_formatter(|v, _| crate::widgets::short(v))
                    })
                    .on_hover_text(&tip);
                    reset = ui
                        .add_enabled(v != default, egui::Button::new("reset").small())
                        .on_hover_text(format!("back to the preset's {}", crate::widgets::short(default)))
                        .clicked()
                        || label.secondary_clicked()
                        || d.secondary_clicked();
                    if s.dragged() && ui.input(|i| i.modifiers.shift) {
                        x = fine(v, x, logarithmic(p));
                    }
                    s.changed() || d.changed()
                })
                .inner;
            if reset {
                let e = core.state.reset_param(p.name);
                core.apply(e);
            } else if changed && x != v {
                let e = core.state.set_param(p.name, x);
                core.apply(e);
            }
            if core.state.pending.as_ref().is_some_and(|h| h.what == p.name) {
                pending_box(ui, core);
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

/// Whether a parameter's slider is logarithmic: the stiffnesses and
/// viscosities (the values a step scales by T²/m or T/m), which span decades.
fn logarithmic(p: &phyxel::model::params::LiveParam) -> bool {
    p.per_step != phyxel::model::params::PerStep::Same
}

/// Where a slider runs: four decades about the preset's value for
/// stiffness and viscosity (a pixel is then a few per cent, not a decade),
/// up to four times it for the rest; a value beyond stays as typed.
fn slider_span(v: f64, default: f64, log: bool) -> std::ops::RangeInclusive<f64> {
    let base = if default.abs() > 0.0 { default.abs() } else { v.abs().max(1.0) };
    if log {
        base / 100.0..=base * 100.0
    } else {
        0.0..=(base * 4.0).max(1.0)
    }
}

fn fine_slider<'a>(x: &'a mut f64, v: f64, default: f64, log: bool) -> egui::Slider<'a> {
    let span = slider_span(v, default, log);
    // never clamped: a value outside the slider's span stays as typed
    egui::Slider::new(x, span).logarithmic(log).clamping(egui::SliderClamping::Never).show_value(false)
}

/// With Shift held, a slider moves a tenth as far (in its own scale).
fn fine(v: f64, x: f64, log: bool) -> f64 {
    if log && v > 0.0 && x > 0.0 {
        v * (x / v).powf(0.1)
    } else {
        v + 0.1 * (x - v)
    }
}

/// A parameter's tooltip: the TOML key, the formula's symbol, what a step
/// uses, the preset's value.
fn param_tooltip(p: &phyxel::model::params::LiveParam, v: f64, default: f64, t: f64, m: f64) -> String {
    use phyxel::model::params::PerStep;
    let per_step = match p.per_step {
        PerStep::Stiffness => {
            format!("\nper step: {}·T²/m = {}", p.symbol, crate::widgets::short(p.per_step.of(v, t, m)))
        }
        PerStep::Viscosity => {
            format!("\nper step: {}·T/m = {}", p.symbol, crate::widgets::short(p.per_step.of(v, t, m)))
        }
        PerStep::Same => String::new(),
    };
    format!(
        "{} — symbol {}{}\nTOML key `{}`{per_step}\npreset's value {} (reset, or right click)",
        p.label,
        p.symbol,
        if p.unit.is_empty() { String::new() } else { format!(", in {}", p.unit) },
        p.name,
        crate::widgets::short(default)
    )
}

/// An edit held back as unstable, by the control that made it: why, the
/// values it names to lower (the parameter and the time step) to edit
/// right there, and the choice to keep the model or apply it anyway.
pub fn pending_box(ui: &mut egui::Ui, core: &mut Core) {
    let Some(p) = core.state.pending.clone() else { return };
    egui::Frame::group(ui.style()).fill(Color32::from_rgb(60, 40, 20)).show(ui, |ui| {
        ui.colored_label(Color32::from_rgb(240, 170, 70), format!("{} would make the model unstable", p.what));
        ui.small(&p.why);
        let culprit = phyxel::coefficients::Coefficients::new(&p.model, &core.state.source)
            .map(|c| c.stability().culprit())
            .unwrap_or("time.step");
        for name in [culprit, "time.step"] {
            let value = if name == "time.step" {
                p.model.time.step
            } else {
                phyxel::model::params::get(&p.model, name).unwrap_or(f64::NAN)
            };
            if !value.is_finite() {
                continue;
            }
            let mut x = value;
            ui.horizontal(|ui| {
                ui.label(format!("`{name}`"));
                let r = crate::widgets::number(ui, &mut x, |d| d.speed(value.abs() * 0.01 + 1e-9));
                if r.changed() && x != value {
                    // the held model, with this value: applied when it is stable, else held again
                    let mut m = p.model.clone();
                    let ok = if name == "time.step" {
                        m.time.step = x;
                        true
                    } else {
                        phyxel::model::params::set(&m, name, x).map(|n| m = n).is_ok()
                    };
                    if ok {
                        let e = core.state.edit_model(&p.what, |into| *into = m);
                        core.apply(e);
                    }
                }
            });
        }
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
