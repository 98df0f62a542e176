//! The sources panel: what runs (counters, a file player's timeline) and
//! what to start (an upstream scene, a port, a motion file).

use std::path::PathBuf;
use std::sync::atomic::Ordering;

use phyxel_io::source::Transport;
use phyxel_session::SourceKind;

use crate::core::Core;

/// A new source being set up.
pub struct NewSource {
    pub scene: String,
    pub transport: Transport,
    pub address: String,
    pub file: String,
}

pub struct SourcesPanel {
    pub new_source: NewSource,
}

impl SourcesPanel {
    pub fn ui(&mut self, ui: &mut egui::Ui, core: &mut Core) {
        ui.heading("Sources");
        let mut stop = None;
        for s in &core.sources {
            ui.group(|ui| {
                ui.horizontal(|ui| {
                    ui.strong(s.describe());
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
            core.remove_source(k);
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
                start = Some(SourceKind::File {
                    path: PathBuf::from(&self.new_source.file),
                    looped: true,
                    timing: phyxel_io::source::Timing::Interpolate,
                });
            }
        });
        ui.small("e.g. `phyxel upstream smoke --udp 127.0.0.1:9000` into UDP :9000, with the smoke-coating preset.");
        if let Some(k) = start {
            core.add_source(k);
        }
    }
}
