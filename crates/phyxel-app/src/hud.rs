//! The heads-up display over the view: the model and backend, time and
//! step, rates, markers, the sources' counters, the stability margin, and
//! the step time lately.

use std::collections::VecDeque;
use std::time::Instant;

use egui::{Color32, Pos2, Rect, Stroke, StrokeKind, Vec2};

use crate::core::Core;
use crate::engine::Snapshot;

/// Step times (ms) and display frame times (s) lately.
pub struct FrameHistory {
    pub step_ms: VecDeque<f32>,
    pub frame_times: VecDeque<f64>,
    last_paint: Instant,
}

impl Default for FrameHistory {
    fn default() -> Self {
        FrameHistory { step_ms: VecDeque::new(), frame_times: VecDeque::new(), last_paint: Instant::now() }
    }
}

impl FrameHistory {
    /// A display frame begins; `f` is the simulation's newest frame.
    pub fn on_paint(&mut self, f: Option<&Snapshot>) {
        let now = Instant::now();
        self.frame_times.push_back(now.duration_since(self.last_paint).as_secs_f64());
        self.last_paint = now;
        if self.frame_times.len() > 60 {
            self.frame_times.pop_front();
        }
        if let Some(f) = f {
            self.step_ms.push_back(f.step_ms);
            if self.step_ms.len() > 240 {
                self.step_ms.pop_front();
            }
        }
    }

    pub fn ui(&self, ui: &egui::Ui, rect: Rect, f: &Snapshot, core: &Core) {
        let fps = {
            let t: f64 = self.frame_times.iter().sum();
            if t > 0.0 {
                self.frame_times.len() as f64 / t
            } else {
                0.0
            }
        };
        let (mut received, mut lost, mut invalid) = (0u64, 0u64, 0u64);
        for s in &core.sources {
            if let Some(c) = &s.counters {
                let st = c.snapshot("", "");
                received += st.received;
                lost += st.lost;
                invalid += st.invalid;
            }
        }
        let lines = [
            format!("{} — {}", core.state.model.name, f.backend),
            format!("t = {:.2} s, step {}", f.time, f.steps),
            format!("{:.0} steps/s, {:.0} frames/s", f.steps_per_s, fps),
            match f.markers.len() {
                1 => "1 marker".to_string(),
                n => format!("{n} markers"),
            },
            format!("received {received}, lost {lost}, invalid {invalid}"),
            format!("stability margin {:.3}", core.state.stability.margin),
        ];
        // a narrow view keeps most of itself: the first three lines, no plot
        let compact = rect.width() < 560.0;
        let lines = if compact { &lines[..3] } else { &lines[..] };
        let painter = ui.painter_at(rect);
        // as wide as its longest line (11 px monospace digits are ~6.7 px), within the view
        let longest = lines.iter().map(|l| l.chars().count()).max().unwrap_or(0) as f32;
        let w = (longest * 6.8 + 16.0).clamp(if compact { 120.0 } else { 250.0 }, (rect.width() - 16.0).max(120.0));
        let h = 16.0 * lines.len() as f32 + if compact { 10.0 } else { 54.0 };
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
        if let Some(why) = &f.failure {
            painter.text(
                rect.center_top() + Vec2::new(0.0, 30.0),
                egui::Align2::CENTER_TOP,
                format!("stopped: {why} — Reset to go on"),
                egui::FontId::proportional(15.0),
                Color32::from_rgb(240, 100, 90),
            );
        }
        if compact {
            return;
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
    }
}
