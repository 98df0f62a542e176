//! The sources panel: what runs (counters, a file player's timeline) and
//! what to start (an upstream scene, a port, a motion file).

use std::path::PathBuf;
use std::sync::atomic::Ordering;

use phyxel_io::source::Transport;
use phyxel_session::{OutputKind, OutputSpec, SourceKind};

use crate::core::Core;
use crate::engine::Command;

/// A new source being set up.
pub struct NewSource {
    pub scene: String,
    pub transport: Transport,
    pub address: String,
    pub file: String,
    /// Seconds without a frame before a network source's markers are let go.
    pub silence: f64,
    /// The senders a network source takes input from, comma-separated (empty: anyone).
    pub allow: String,
    /// Whether an OSC source's `/phyxel/param/…` changes the model.
    pub live_params: bool,
}

impl NewSource {
    /// The network source the form describes.
    fn network(&self) -> SourceKind {
        let mut spec = phyxel_io::source::SourceSpec::new(self.transport, self.address.trim());
        spec.silence = self.silence;
        let allow: Vec<String> =
            self.allow.split(',').map(str::trim).filter(|a| !a.is_empty()).map(String::from).collect();
        spec.allow = (!allow.is_empty()).then_some(allow);
        spec.params = self.live_params && self.transport == Transport::Osc;
        SourceKind::Network { spec }
    }
}

/// A new live output being set up.
pub struct NewOutput {
    pub kind: usize,
    pub address: String,
    pub rate: f64,
    /// OSC: send the field downsampled to this many phyxels a side.
    pub field: Option<usize>,
}

impl Default for NewOutput {
    fn default() -> NewOutput {
        NewOutput { kind: 0, address: "127.0.0.1:9100".into(), rate: 60.0, field: None }
    }
}

/// The output kinds, as the panel names them.
const OUTPUT_KINDS: [&str; 4] = ["OSC", "UDP forces", "TCP forces", "shared memory"];

impl NewOutput {
    fn spec(&self) -> OutputSpec {
        let a = self.address.trim().to_string();
        let kind = match self.kind {
            0 => OutputKind::Osc(a),
            1 => OutputKind::Udp(a),
            2 => OutputKind::Tcp(a),
            _ => OutputKind::Shm(a),
        };
        let heights = if self.kind == 0 { self.field.map(|n| [n, n]) } else { None };
        OutputSpec { rate: self.rate, heights, ..OutputSpec::new(kind) }
    }
}

pub struct SourcesPanel {
    pub new_source: NewSource,
    pub new_output: NewOutput,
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
                    let silence = match &s.kind {
                        Some(SourceKind::Network { spec }) if spec.silence > 0.0 => {
                            format!(" · markers let go after {:.1} s of silence", spec.silence)
                        }
                        Some(SourceKind::Network { .. }) => " · markers held through any silence".into(),
                        _ => String::new(),
                    };
                    ui.small(format!("listening on {l}{silence}"));
                }
                if let Some(e) = &s.exposure {
                    ui.small(e);
                }
                if let Some(c) = &s.counters {
                    let st = c.snapshot("", "");
                    // the markers it presses now (none once a silent sender's are let go), as the HUD counts them
                    let pressing =
                        core.frame.as_ref().map_or(0, |f| f.markers.iter().filter(|m| m.id >> 24 == s.key).count());
                    ui.small(format!(
                        "received {} · taken {} · lost {} · invalid {} · out of order {} · pressing {}",
                        st.received,
                        st.taken,
                        st.lost,
                        st.invalid,
                        st.out_of_order,
                        crate::widgets::count(pressing as u64, "marker", "markers")
                    ));
                    if st.not_allowed + st.connections_refused > 0 {
                        ui.small(format!(
                            "not allowed {} · connections refused {}",
                            st.not_allowed, st.connections_refused
                        ))
                        .on_hover_text("input from senders outside the allow list, dropped unread; TCP senders past the most served at once");
                    }
                    if st.params_applied + st.params_refused > 0 {
                        ui.small(format!("parameters: {} applied · {} refused", st.params_applied, st.params_refused));
                    }
                    if let Some(age) = st.last_frame_age_s {
                        ui.small(format!("last frame {age:.2} s ago"));
                    }
                    if let Some(w) = &st.last_warning {
                        ui.colored_label(egui::Color32::from_rgb(240, 170, 80), format!("refused: {w}"))
                            .on_hover_text("the newest input this source refused (the counters above sum them all)");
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
        for s in core.starting.iter() {
            ui.group(|ui| {
                ui.horizontal(|ui| {
                    ui.spinner();
                    ui.strong(format!("starting {}…", s.kind.describe()));
                    if ui.small_button("cancel").clicked() {
                        stop = Some(s.key);
                    }
                });
                ui.small(format!("{:.1} s", s.since.elapsed().as_secs_f32()));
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
                start = Some(SourceKind::upstream(self.new_source.scene.clone()));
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
                start = Some(self.new_source.network());
            }
        });
        ui.horizontal(|ui| {
            ui.label("from");
            ui.add(egui::TextEdit::singleline(&mut self.new_source.allow).hint_text("anyone").desired_width(150.0))
                .on_hover_text(
                    "only these senders, comma-separated: addresses, networks, host names \
                     (127.0.0.1, 192.168.10.0/24); empty: anyone who can reach the port. TOML key `allow`",
                );
            ui.add_enabled(
                self.new_source.transport == Transport::Osc,
                egui::Checkbox::new(&mut self.new_source.live_params, "live parameters"),
            )
            .on_hover_text("let this OSC source's /phyxel/param/… change the model; TOML key `params`");
        });
        ui.horizontal(|ui| {
            ui.label("let markers go after");
            crate::widgets::number(ui, &mut self.new_source.silence, |d| {
                d.speed(0.05).range(0.0..=3600.0).suffix(" s")
            })
            .on_hover_text("of silence from the sender (0: hold them); TOML key `silence`");
        });
        ui.horizontal(|ui| {
            ui.add(egui::TextEdit::singleline(&mut self.new_source.file).desired_width(130.0));
            if ui.button("…").on_hover_text("pick a motion file (.gms, .csv, .json) and play it").clicked() {
                core.ask_file = Some((crate::file_dialog::Purpose::MotionFile, self.new_source.file.clone()));
            }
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
        ui.separator();
        self.outputs_ui(ui, core);
    }

    /// Live output: what runs (counters, its last failure) and what to start.
    fn outputs_ui(&mut self, ui: &mut egui::Ui, core: &mut Core) {
        ui.heading("Outputs").on_hover_text("What the coat does, to other programs while it runs (docs/output.md)");
        let running = core.frame.as_ref().map(|f| f.outputs.clone()).unwrap_or_default();
        let mut stop = None;
        for (i, (spec, c)) in running.iter().enumerate() {
            ui.group(|ui| {
                ui.horizontal(|ui| {
                    ui.strong(spec.describe());
                    if ui.small_button("stop").clicked() {
                        stop = Some(i);
                    }
                });
                let mut line = format!("sent {} · dropped {}", c.sent, c.dropped);
                if let OutputKind::Tcp(_) = spec.kind {
                    line += if c.connected { " · connected" } else { " · no reader yet" };
                }
                ui.small(line);
                if let Some(e) = &c.last_error {
                    ui.colored_label(ui.visuals().error_fg_color, format!("{} failed: {e}", c.errors));
                }
            });
        }
        if let Some(i) = stop {
            core.sim.send(Command::RemoveOutput(i));
        }
        let o = &mut self.new_output;
        ui.horizontal(|ui| {
            egui::ComboBox::from_id_salt("output kind").selected_text(OUTPUT_KINDS[o.kind]).show_ui(ui, |ui| {
                for (k, name) in OUTPUT_KINDS.iter().enumerate() {
                    ui.selectable_value(&mut o.kind, k, *name);
                }
            });
            let hint = if o.kind == 3 { "name in /dev/shm, or a path" } else { "HOST:PORT" };
            ui.add(egui::TextEdit::singleline(&mut o.address).hint_text(hint).desired_width(120.0));
        });
        ui.horizontal(|ui| {
            ui.label("rate");
            crate::widgets::number(ui, &mut o.rate, |d| d.range(0.1..=10_000.0).speed(1.0).suffix(" Hz"));
            if o.kind == 0 {
                let mut with_field = o.field.is_some();
                ui.checkbox(&mut with_field, "field")
                    .on_hover_text("also send the deformation, downsampled, in /phyxel/out/heights");
                o.field = if with_field { Some(o.field.unwrap_or(64)) } else { None };
                if let Some(n) = &mut o.field {
                    crate::widgets::number(ui, n, |d| d.range(1..=180).suffix(" px"));
                }
            }
        });
        if ui.button("start output").clicked() {
            let spec = o.spec();
            match core.coefficients().map(|c| spec.check(&c)) {
                Ok(Ok(())) => {
                    core.say(format!("started {}", spec.describe()), false);
                    core.sim.send(Command::AddOutput(Box::new(spec)));
                }
                Ok(Err(e)) | Err(e) => core.say(format!("{e:#}"), true),
            }
        }
    }
}
