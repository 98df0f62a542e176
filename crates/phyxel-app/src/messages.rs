//! What the app says: short notes and refusals, shown as toasts at the top
//! left of the view — where the user is looking, never moving the layout,
//! never cut by a narrow window. A note goes after a few seconds; a refusal
//! stays until it is dismissed, answered by a valid edit, or pushed out by
//! newer ones, so that two things said at once (a scene opened, one of its
//! ports in use) are both read.

use std::collections::VecDeque;
use std::time::{Duration, Instant};

use egui::{Color32, RichText};

/// How long a note stays; a refusal stays this much longer.
const NOTE: Duration = Duration::from_secs(5);
const REFUSAL: Duration = Duration::from_secs(30);
/// The most toasts on screen.
const SHOWN: usize = 4;

#[derive(Debug, Clone, PartialEq)]
pub struct Message {
    pub text: String,
    pub error: bool,
    pub at: Instant,
}

#[derive(Debug, Clone, Default)]
pub struct Messages {
    list: VecDeque<Message>,
    /// Show refusals only (a screenshot for a test: notes come and go with timing).
    pub quiet: bool,
}

impl Messages {
    /// Messages that show refusals only when `quiet`.
    pub fn quiet(quiet: bool) -> Messages {
        Messages { list: VecDeque::new(), quiet }
    }

    pub fn say(&mut self, text: String, error: bool) {
        // the same words again (a refusal repeated each frame) refresh the toast
        self.list.retain(|m| m.text != text);
        self.list.push_back(Message { text, error, at: Instant::now() });
        while self.list.len() > SHOWN {
            self.list.pop_front();
        }
    }

    /// The refusals are answered (a valid edit came after them).
    pub fn clear_errors(&mut self) {
        self.list.retain(|m| !m.error);
    }

    /// What is on screen now, oldest first.
    pub fn current(&mut self) -> impl Iterator<Item = &Message> {
        self.list.retain(|m| m.at.elapsed() < if m.error { REFUSAL } else { NOTE });
        self.list.iter()
    }

    /// The newest message (tests, the top bar's tooltip).
    pub fn last(&self) -> Option<&Message> {
        self.list.back()
    }

    /// Draw the toasts at the top left of `rect`, each with a button to dismiss it.
    pub fn ui(&mut self, ctx: &egui::Context, rect: egui::Rect) {
        let quiet = self.quiet;
        let shown: Vec<Message> = self.current().filter(|m| m.error || !quiet).cloned().collect();
        if shown.is_empty() {
            return;
        }
        let mut dismiss = None;
        egui::Area::new(egui::Id::unique("messages"))
            .order(egui::Order::Foreground)
            .pivot(egui::Align2::LEFT_TOP)
            .fixed_pos(rect.left_top() + egui::vec2(12.0, 12.0))
            .interactable(true)
            .show(ctx, |ui| {
                // clear of the HUD at the top right
                ui.set_max_width((rect.width() * 0.55).max(200.0));
                for (k, m) in shown.iter().enumerate() {
                    let (fill, text) = if m.error {
                        (Color32::from_rgb(92, 28, 26), Color32::from_rgb(255, 215, 205))
                    } else {
                        (Color32::from_rgba_unmultiplied(30, 34, 42, 235), Color32::from_gray(235))
                    };
                    egui::Frame::new().fill(fill).corner_radius(4.0).inner_margin(6.0).show(ui, |ui| {
                        ui.horizontal_wrapped(|ui| {
                            ui.label(RichText::new(&m.text).color(text));
                            if ui.small_button("dismiss").clicked() {
                                dismiss = Some(k);
                            }
                        });
                    });
                }
            });
        if let Some(k) = dismiss {
            let text = &shown[k].text;
            self.list.retain(|m| &m.text != text);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn two_things_said_at_once_are_both_shown_and_errors_wait_for_an_answer() {
        let mut m = Messages::default();
        m.say("listen :9000: address already in use".into(), true);
        m.say("opened out/scene.toml".into(), false);
        let now: Vec<String> = m.current().map(|m| m.text.clone()).collect();
        assert_eq!(now.len(), 2, "the refusal is not overwritten: {now:?}");
        m.say("opened out/scene.toml".into(), false);
        assert_eq!(m.current().count(), 2, "repeated words refresh, not pile up");
        m.clear_errors();
        assert!(m.current().all(|m| !m.error));
        for k in 0..10 {
            m.say(format!("note {k}"), false);
        }
        assert_eq!(m.current().count(), SHOWN);
    }
}
