//! The sound panel (docs/audio.md, docs/app.md#sound): listening points
//! placed with a click on the coat, what they hear as a scope, the master
//! gain and mute, the live sound on a device, and a WAV recording.

use egui::{Color32, Pos2, Sense, Stroke, Vec2};
use phyxel::audio::{ListenSpec, Quantity};

use crate::core::Core;
use crate::engine::{Command, Heard};

/// The sound panel's own settings.
pub struct SoundPanel {
    /// A click on the coat places a listening point (instead of engraving).
    pub placing: bool,
    /// What a new point hears, and its gain.
    pub quantity: Quantity,
    pub gain: f64,
    pub wav_path: String,
    /// The device to play on: `default` or a card's name (a build with
    /// the `sound` feature), or `null` (into nothing, at a card's pace).
    pub device: String,
}

impl Default for SoundPanel {
    fn default() -> SoundPanel {
        SoundPanel {
            placing: false,
            quantity: Quantity::Displacement,
            gain: 100.0,
            wav_path: "out/sound.wav".into(),
            device: "default".into(),
        }
    }
}

impl SoundPanel {
    pub fn ui(&mut self, ui: &mut egui::Ui, core: &mut Core) {
        ui.heading("Sound");
        let heard = core.frame.as_ref().and_then(|f| f.heard.clone());
        // placing points with the mouse
        ui.horizontal(|ui| {
            ui.checkbox(&mut self.placing, "Place points")
                .on_hover_text("a click on the coat adds a listening point there, instead of engraving (in a 2D view)");
            egui::ComboBox::from_id_salt("listen quantity").selected_text(self.quantity.name()).show_ui(ui, |ui| {
                for q in [Quantity::Displacement, Quantity::Velocity] {
                    ui.selectable_value(&mut self.quantity, q, q.name());
                }
            });
            crate::widgets::number(ui, &mut self.gain, |d| d.range(0.0..=1e9).speed(1.0).prefix("×"))
                .on_hover_text("a new point's gain: its sample is the quantity (world units) times this");
        });
        let Some(h) = heard else {
            if ui
                .button("Listen as the model says")
                .on_hover_text("the model's own listening points; or tick Place points and click on the coat")
                .clicked()
            {
                core.sim.send(Command::ListenAsTheModelSays);
            }
            return;
        };
        let what = match &h.sounding {
            Some(name) => format!("heard on its sounding coat {name}, "),
            None => String::new(),
        };
        ui.label(format!("{what}{} point(s), {} channel(s) at {} Hz", h.points.len(), h.channels, h.rate));
        self.points(ui, core, &h);
        ui.horizontal(|ui| {
            let mut gain = h.gain;
            let r = ui.add(egui::Slider::new(&mut gain, 0.0..=16.0).logarithmic(true).text("gain"));
            if r.changed() {
                core.sim.send(Command::SoundGain(gain));
            }
            let mut muted = h.muted;
            if ui.checkbox(&mut muted, "mute").on_hover_text("silence the speakers; a recording goes on").changed() {
                core.sim.send(Command::Mute(muted));
            }
        });
        scope(ui, &h);
        // live sound
        ui.horizontal(|ui| match &h.playing {
            None => {
                egui::ComboBox::from_id_salt("sound device").selected_text(self.device.as_str()).show_ui(ui, |ui| {
                    for d in ["default", "null"] {
                        ui.selectable_value(&mut self.device, d.to_string(), d);
                    }
                });
                if ui.button("Play").on_hover_text("play what is heard on this device, live").clicked() {
                    core.sim.send(Command::PlaySound(Some(self.device.clone())));
                }
            }
            Some(_) => {
                if ui.button("Stop playing").clicked() {
                    core.sim.send(Command::PlaySound(None));
                }
            }
        });
        if let Some(p) = &h.playing {
            ui.label(egui::RichText::new(p).small());
        }
        // the recording
        ui.horizontal(|ui| match &h.recording {
            None => {
                ui.add(egui::TextEdit::singleline(&mut self.wav_path).desired_width(150.0));
                if ui.button("Record WAV").clicked() {
                    let path = std::path::PathBuf::from(&self.wav_path);
                    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
                        let _ = std::fs::create_dir_all(dir);
                    }
                    core.sim.send(Command::RecordSound(Some(path)));
                }
            }
            Some((path, frames)) => {
                ui.colored_label(Color32::from_rgb(255, 90, 80), "REC");
                ui.label(format!("{}: {:.2} s", path.display(), *frames as f64 / h.rate));
                if ui.button("Stop").clicked() {
                    core.sim.send(Command::RecordSound(None));
                }
            }
        });
        if ui.button("Stop listening").clicked() {
            core.sim.send(Command::Listen(Vec::new(), 1));
        }
    }

    /// The points, each with its gain and a button to remove it.
    fn points(&mut self, ui: &mut egui::Ui, core: &mut Core, h: &Heard) {
        let mut changed: Option<Vec<ListenSpec>> = None;
        for (k, p) in h.points.iter().enumerate() {
            ui.horizontal(|ui| {
                let (r, g, b) = colour(k);
                let (dot, _) = ui.allocate_exact_size(Vec2::splat(10.0), Sense::hover());
                ui.painter().circle_stroke(dot.center(), 4.0, Stroke::new(2.0, Color32::from_rgb(r, g, b)));
                let place = match (p.phyxel, p.marker) {
                    (Some([i, j]), _) => format!("({i}, {j})"),
                    (_, Some(id)) => format!("marker {id}"),
                    _ => "?".into(),
                };
                let channel = p.channel.map_or("every channel".to_string(), |c| format!("channel {c}"));
                ui.label(format!("{place} {}, {channel}", p.quantity.name()));
                let mut gain = p.gain;
                if crate::widgets::number(ui, &mut gain, |d| d.range(0.0..=1e9).speed(1.0).prefix("×")).changed() {
                    let mut all = h.points.clone();
                    all[k].gain = gain;
                    changed = Some(all);
                }
                if ui.small_button("×").on_hover_text("stop listening here").clicked() {
                    let mut all = h.points.clone();
                    all.remove(k);
                    changed = Some(all);
                }
            });
        }
        if let Some(points) = changed {
            core.sim.send(Command::Listen(points, h.channels));
        }
    }

    /// A click on the coat at the world point `at`: a listening point there.
    pub fn place(&self, core: &mut Core, at: [f32; 2]) {
        core.sim.send(Command::ListenAt(at, self.quantity, self.gain));
    }
}

/// The colour of point `k`, in the panel and on the coat.
pub fn colour(k: usize) -> (u8, u8, u8) {
    const C: [(u8, u8, u8); 6] =
        [(255, 196, 0), (0, 200, 255), (255, 90, 160), (120, 230, 90), (200, 140, 255), (255, 140, 60)];
    C[k % C.len()]
}

/// The newest frames heard, channel by channel, scaled to their peak.
fn scope(ui: &mut egui::Ui, h: &Heard) {
    let w = ui.available_width().max(120.0);
    let (rect, _) = ui.allocate_exact_size(Vec2::new(w, 90.0), Sense::hover());
    let painter = ui.painter_at(rect);
    painter.rect_filled(rect, 3.0, Color32::from_gray(18));
    painter.line_segment(
        [Pos2::new(rect.left(), rect.center().y), Pos2::new(rect.right(), rect.center().y)],
        Stroke::new(1.0, Color32::from_gray(60)),
    );
    let c = h.channels.max(1);
    let frames = h.scope.len() / c;
    let peak = h.scope.iter().fold(0.0f32, |a, v| a.max(v.abs()));
    if frames >= 2 {
        // scaled to the peak, but no more than ×100: a faint tail stays faint
        let zoom = 0.45 * rect.height() / peak.max(0.01);
        for ch in 0..c.min(4) {
            let shade = [Color32::from_rgb(120, 220, 120), Color32::from_rgb(120, 180, 255)][ch % 2];
            let n = (rect.width() as usize).min(frames);
            let pts: Vec<Pos2> = (0..n)
                .map(|x| {
                    let f = (x * (frames - 1)) / (n - 1).max(1);
                    let v = h.scope[f * c + ch];
                    Pos2::new(rect.left() + x as f32 * rect.width() / n as f32, rect.center().y - v * zoom)
                })
                .collect();
            painter.add(egui::Shape::line(pts, Stroke::new(1.0, shade)));
        }
    }
    let text = format!("{:.0} ms, peak {:.3} of full scale", 1e3 * frames as f64 / h.rate, peak);
    let colour = if peak > 1.0 { Color32::from_rgb(255, 110, 90) } else { Color32::from_gray(170) };
    painter.text(
        rect.left_top() + Vec2::new(4.0, 2.0),
        egui::Align2::LEFT_TOP,
        text,
        egui::FontId::monospace(10.0),
        colour,
    );
}
