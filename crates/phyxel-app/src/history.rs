//! Undo and redo of the model's edits (Ctrl+Z, Ctrl+Shift+Z): parameters,
//! laws, topology, the grid's calibration. A drag makes one step, not one a
//! frame: edits of the same thing in quick succession are merged.

use std::time::{Duration, Instant};

use phyxel::model::Model;

/// Edits of one key closer than this are one step of the history.
const MERGE: Duration = Duration::from_millis(800);
/// Enough for an afternoon's tuning; the oldest go first.
const DEPTH: usize = 200;

#[derive(Debug, Clone)]
struct Entry {
    what: String,
    model: Model,
    at: Instant,
}

#[derive(Debug, Clone, Default)]
pub struct History {
    undo: Vec<Entry>,
    redo: Vec<Entry>,
}

impl History {
    /// `before` was the model until an edit of `what` replaced it.
    pub fn record(&mut self, what: &str, before: &Model) {
        self.redo.clear();
        if let Some(last) = self.undo.last_mut() {
            if last.what == what && last.at.elapsed() < MERGE {
                last.at = Instant::now(); // the same drag goes on: keep the model from before it
                return;
            }
        }
        self.undo.push(Entry { what: what.to_string(), model: before.clone(), at: Instant::now() });
        if self.undo.len() > DEPTH {
            self.undo.remove(0);
        }
    }

    /// The model to go back to from `now`, and what the undone edit was.
    pub fn undo(&mut self, now: &Model) -> Option<(String, Model)> {
        let e = self.undo.pop()?;
        self.redo.push(Entry { what: e.what.clone(), model: now.clone(), at: Instant::now() });
        Some((e.what, e.model))
    }

    /// The model an undo left, again.
    pub fn redo(&mut self, now: &Model) -> Option<(String, Model)> {
        let e = self.redo.pop()?;
        self.undo.push(Entry { what: e.what.clone(), model: now.clone(), at: Instant::now() - MERGE });
        Some((e.what, e.model))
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
