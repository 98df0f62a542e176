//! Undo and redo of the user's edits (Ctrl+Z, Ctrl+Shift+Z): the model's
//! parameters, laws, topology and grid calibration, and a network source's
//! mapping as applied. A drag makes one step, not one a frame: edits of the
//! same thing in quick succession are merged.

use std::time::{Duration, Instant};

use phyxel::model::Model;
use phyxel_io::source::SourceSpec;

/// Edits of one key closer than this are one step of the history.
const MERGE: Duration = Duration::from_millis(800);
/// Enough for an afternoon's tuning; the oldest go first.
const DEPTH: usize = 200;

/// What an edit changed, as it was before (or after, on the redo side).
#[derive(Debug, Clone, PartialEq)]
pub enum Change {
    Model(Box<Model>),
    /// A network source's mapping and marker parameters, by its key.
    Mapping {
        key: u32,
        spec: Box<SourceSpec>,
    },
}

#[derive(Debug, Clone)]
struct Entry {
    what: String,
    change: Change,
    at: Instant,
}

#[derive(Debug, Clone, Default)]
pub struct History {
    undo: Vec<Entry>,
    redo: Vec<Entry>,
}

impl History {
    /// `before` was the state until an edit of `what` replaced it.
    pub fn record(&mut self, what: &str, before: Change) {
        self.redo.clear();
        if let Some(last) = self.undo.last_mut() {
            if last.what == what && last.at.elapsed() < MERGE {
                last.at = Instant::now(); // the same drag goes on: keep the state from before it
                return;
            }
        }
        self.undo.push(Entry { what: what.to_string(), change: before, at: Instant::now() });
        if self.undo.len() > DEPTH {
            self.undo.remove(0);
        }
    }

    /// Go back one edit: `now` gives the present state of what the edit
    /// changed (`None`: it is gone, a source since removed — the edit is
    /// dropped). The state to restore, and what the edit was.
    pub fn undo(&mut self, now: impl Fn(&Change) -> Option<Change>) -> Option<(String, Change)> {
        Self::step(&mut self.undo, &mut self.redo, now, Instant::now())
    }

    /// Do again the edit last undone.
    pub fn redo(&mut self, now: impl Fn(&Change) -> Option<Change>) -> Option<(String, Change)> {
        // (back on the undo side, never merged with the next edit)
        Self::step(&mut self.redo, &mut self.undo, now, Instant::now() - MERGE)
    }

    fn step(
        from: &mut Vec<Entry>,
        to: &mut Vec<Entry>,
        now: impl Fn(&Change) -> Option<Change>,
        at: Instant,
    ) -> Option<(String, Change)> {
        while let Some(e) = from.pop() {
            if let Some(present) = now(&e.change) {
                to.push(Entry { what: e.what.clone(), change: present, at });
                return Some((e.what, e.change));
            }
        }
        None
    }

    /// A new model (a preset, a scene file): its edits start afresh.
    pub fn clear(&mut self) {
        self.undo.clear();
        self.redo.clear();
    }

    pub fn can_undo(&self) -> Option<&str> {
        self.undo.last().map(|e| e.what.as_str())
    }

    pub fn can_redo(&self) -> Option<&str> {
        self.redo.last().map(|e| e.what.as_str())
    }
}
