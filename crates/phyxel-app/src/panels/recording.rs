//! The recording panel: a screenshot of the view, a video at model time,
//! the heights every K steps, the incoming markers as a GMS take.

use std::path::PathBuf;

use phyxel::output::{FrameFormat, VideoSink};

use phyxel_session::VideoClock;

use crate::core::Core;
use crate::engine::{Command, Snapshot};
use crate::file_dialog::Purpose;

/// A video being recorded: the simulation advances exactly to the next
/// frame's step, the view draws it, the frame is written, and so on — every
/// frame at its model time, whatever the display's rate (the offscreen path
/// of `phyxel render`, shown as it goes).
pub struct Video {
    pub sink: VideoSink,
    /// Its frames' size: the panel's full-resolution size when it began.
    pub size: [u32; 2],
    pub path: PathBuf,
    pub fps: f64,
    /// Which step each frame shows.
    pub clock: VideoClock,
    /// Frames written.
    pub frames: u64,
    /// Whether the simulation ran before the recording (it resumes after).
    pub was_running: bool,
}

/// The state of the recording panel.
pub struct RecordingPanel {
    pub video_path: String,
    pub video_fps: f64,
    pub video_seconds: f64,
    pub video: Option<Video>,
    pub heights_dir: String,
    pub heights_format: FrameFormat,
    pub heights_every: u64,
    pub heights_on: bool,
    pub markers_path: String,
    pub markers_on: bool,
    pub shots: u32,
}

impl RecordingPanel {
    pub fn ui(&mut self, ui: &mut egui::Ui, core: &mut Core) {
        ui.heading("Recording");
        let f = core.frame.clone();
        if ui.button("Screenshot").clicked() {
            self.shots += 1;
            let p = PathBuf::from(format!("out/screenshot-{:03}.png", self.shots));
            match core.file_picture(None) {
                Some(img) => {
                    let r = std::fs::create_dir_all("out").map_err(anyhow::Error::from).and_then(|_| Ok(img.save(&p)?));
                    match r {
                        Ok(()) => core.say(format!("wrote {}", p.display()), false),
                        Err(e) => core.say(format!("cannot write {}: {e}", p.display()), true),
                    }
                }
                None => core.say("nothing drawn yet", true),
            }
        }
        ui.separator();
        let rec = &mut *self;
        ui.label("Video (mp4 through ffmpeg, .gif, or a folder/ of PNGs)");
        ui.horizontal(|ui| {
            ui.add(egui::TextEdit::singleline(&mut rec.video_path).desired_width(170.0));
            if ui.button("…").on_hover_text("choose where the video goes").clicked() {
                core.ask_file = Some((Purpose::Video, rec.video_path.clone()));
            }
        });
        ui.horizontal(|ui| {
            crate::widgets::number(ui, &mut rec.video_fps, |d| d.range(1.0..=120.0).suffix(" fps"));
            crate::widgets::number(ui, &mut rec.video_seconds, |d| d.range(0.1..=3600.0).suffix(" s of model time"));
        });
        let mut start_video = false;
        let mut stop_video = false;
        match &rec.video {
            None => start_video = ui.button("Record video").clicked(),
            Some(v) => {
                ui.add(
                    egui::ProgressBar::new(v.frames as f32 / v.clock.frames.max(1) as f32)
                        .text(format!("{} / {} frames", v.frames, v.clock.frames)),
                );
                stop_video = ui.button("Stop").clicked();
            }
        }
        if start_video {
            let path = PathBuf::from(&rec.video_path);
            if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
                let _ = std::fs::create_dir_all(dir);
            }
            let size = core.file_view.as_ref().map_or([640, 480], |v| v.0);
            match VideoSink::open(&path, size, rec.video_fps) {
                Ok(sink) => {
                    let now = f.as_ref().map_or(0, |f| f.steps);
                    let clock = VideoClock::new(now, rec.video_fps, rec.video_seconds, core.state.model.time.step);
                    rec.video = Some(Video {
                        sink,
                        size,
                        path,
                        fps: rec.video_fps,
                        clock,
                        frames: 0,
                        was_running: !core.state.paused,
                    });
                    // held still: the first frame is the present one
                    core.state.paused = true;
                    core.sim.send(Command::RunFor(0));
                }
                Err(e) => core.say(format!("{e:#}"), true),
            }
        }
        if stop_video {
            self.finish_video(core);
        }
        ui.separator();
        let rec = &mut *self;
        ui.label("Heights (the raw deformation)");
        ui.horizontal(|ui| {
            ui.add(egui::TextEdit::singleline(&mut rec.heights_dir).desired_width(100.0));
            if ui.button("…").on_hover_text("choose the folder").clicked() {
                core.ask_file = Some((Purpose::HeightsFolder, rec.heights_dir.clone()));
            }
            egui::ComboBox::from_id_salt("hfmt").selected_text(format!("{:?}", rec.heights_format)).show_ui(ui, |ui| {
                for fm in [FrameFormat::Exr, FrameFormat::Npy, FrameFormat::Png16] {
                    ui.selectable_value(&mut rec.heights_format, fm, format!("{fm:?}"));
                }
            });
            crate::widgets::number(ui, &mut rec.heights_every, |d| d.range(1..=100000).prefix("every "));
        });
        let label = if rec.heights_on { "Stop heights" } else { "Record heights" };
        if ui.button(label).clicked() {
            rec.heights_on = !rec.heights_on;
            let c = rec.heights_on.then(|| (PathBuf::from(&rec.heights_dir), rec.heights_format, rec.heights_every));
            core.sim.send(Command::RecordHeights(c));
        }
        if let (true, Some(f)) = (self.heights_on, &f) {
            ui.small(format!("{} written", crate::widgets::count(f.heights_written, "frame", "frames")));
        }
        let rec = &mut *self;
        ui.label("Incoming markers (GMS)");
        ui.horizontal(|ui| {
            ui.add(egui::TextEdit::singleline(&mut rec.markers_path).desired_width(170.0));
            if ui.button("…").on_hover_text("choose the GMS file").clicked() {
                core.ask_file = Some((Purpose::MarkersFile, rec.markers_path.clone()));
            }
        });
        let label = if rec.markers_on { "Stop markers" } else { "Record markers" };
        if ui.button(label).clicked() {
            rec.markers_on = !rec.markers_on;
            let c = rec.markers_on.then(|| PathBuf::from(&rec.markers_path));
            if let Some(dir) = c.as_ref().and_then(|p| p.parent()).filter(|d| !d.as_os_str().is_empty()) {
                let _ = std::fs::create_dir_all(dir);
            }
            core.sim.send(Command::RecordMarkers(c));
        }
        if let (true, Some(f)) = (self.markers_on, &f) {
            ui.small(format!("{} written", crate::widgets::count(f.markers_written, "frame", "frames")));
        }
    }

    /// When the simulation has reached the next frame's step: write the
    /// picture drawn from it, and let the simulation go one frame further.
    pub fn record_video_frame(&mut self, f: &Snapshot, core: &mut Core) {
        let Some(v) = &self.video else { return };
        if f.steps < v.clock.step_of(v.frames) {
            return;
        }
        let Some(img) = core.file_picture(Some(v.size)) else { return };
        let v = self.video.as_mut().unwrap();
        if let Err(e) = v.sink.push(v.frames, img, v.fps) {
            self.video = None;
            return core.say(format!("the video stopped: {e:#}"), true);
        }
        v.frames += 1;
        if v.frames >= v.clock.frames {
            self.finish_video(core);
        } else {
            core.sim.send(Command::RunFor(v.clock.step_of(v.frames).saturating_sub(f.steps)));
        }
    }

    fn finish_video(&mut self, core: &mut Core) {
        if let Some(v) = self.video.take() {
            core.view.drop_file_renderer();
            let (path, n) = (v.path.clone(), v.frames);
            if v.was_running {
                core.state.paused = false;
                core.sim.send(Command::Pause(false));
            }
            match v.sink.finish() {
                Ok(()) => core
                    .say(format!("wrote {} ({})", path.display(), crate::widgets::count(n, "frame", "frames")), false),
                Err(e) => core.say(format!("{e:#}"), true),
            }
        }
    }
}
