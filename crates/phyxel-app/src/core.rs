//! What every panel of the app works on: the edited state, the simulation
//! thread, the running sources, the view, the newest frame and the message
//! line. The panels (`panels/`) each own their own settings and take this.

use std::sync::Arc;

use phyxel_session::{SourceHandle, SourceKind};

use crate::engine::{Command, Simulator, Snapshot};
use crate::history::Change;
use crate::messages::Messages;
use crate::starting::Starter;
use crate::state::{AppState, Edit};
use crate::view::View;

pub struct Core {
    pub state: AppState,
    pub sim: Simulator,
    pub view: View,
    pub sources: Vec<SourceHandle>,
    /// The newest frame, kept for the panels.
    pub frame: Option<Arc<Snapshot>>,
    /// What the app says (toasts over the view).
    pub messages: Messages,
    /// Sources being started, off the window's thread.
    pub starting: Starter,
    /// A panel asks for a file dialog: what for, starting from which path.
    pub ask_file: Option<(crate::file_dialog::Purpose, String)>,
    /// Each network source's mapping as last applied (what an undo goes back from).
    pub applied: std::collections::HashMap<u32, phyxel_io::source::SourceSpec>,
    pub(crate) coef_cache: Option<(phyxel::model::Model, phyxel::Coefficients)>,
    /// What a file picture of the view is (set by the view each frame): its
    /// size in full-resolution pixels and the look at that size.
    pub file_view: Option<([u32; 2], phyxel_gpu::render::Look)>,
    /// The sources whose first refusal was shown in a toast.
    pub(crate) refusals_told: std::collections::HashSet<u32>,
    /// The simulation thread's last notice shown (its number).
    pub(crate) notice_told: u64,
}

impl Core {
    /// A network source's first refusal (a parameter, a bad frame) in a
    /// toast; the rest show in its row with the counters.
    pub fn tell_refusals(&mut self) {
        let mut told = Vec::new();
        for s in &self.sources {
            if self.refusals_told.contains(&s.key) {
                continue;
            }
            if let Some(w) = s.counters.as_ref().and_then(|c| c.snapshot("", "").last_warning) {
                told.push((s.key, format!("{}: {w} (its row in Sources counts the rest)", s.describe())));
            }
        }
        for (k, text) in told {
            self.refusals_told.insert(k);
            self.say(text, true);
        }
    }

    /// The newest frame as the view shows it, drawn for a file at `size`
    /// (the view's own file size if `None`): every pixel, whatever the
    /// screen's picture is reduced to.
    pub fn file_picture(&mut self, size: Option<[u32; 2]>) -> Option<image::RgbaImage> {
        let (shown, mut look) = self.file_view.clone()?;
        let size = size.unwrap_or(shown);
        if size != shown {
            // another size than the panel's (a video begun before a resize): the same part of the grid
            let k = (size[0] as f32 / shown[0] as f32).min(size[1] as f32 / shown[1] as f32);
            look.window = look.window.map(|w| phyxel_gpu::render::Window { scale: w.scale * k, ..w });
        }
        let frame = self.frame.clone()?;
        let coef = self.coefficients().ok()?;
        self.view.picture_for_file(&frame, &coef, size, &look)
    }

    /// The running model's coefficients, rebuilt only when the model changed
    /// (maps are read from their images: not once a frame).
    pub fn coefficients(&mut self) -> anyhow::Result<phyxel::Coefficients> {
        let m = self.state.running_model();
        if let Some((cm, c)) = &self.coef_cache {
            if *cm == m {
                return Ok(c.clone());
            }
        }
        let c = self.state.coefficients()?;
        self.coef_cache = Some((m, c.clone()));
        Ok(c)
    }

    /// What the simulation thread said since the last frame, as a toast.
    pub fn tell_notice(&mut self) {
        let Some(n) = self.frame.as_ref().and_then(|f| f.notice.clone()) else { return };
        if n.seq != self.notice_told {
            self.notice_told = n.seq;
            self.say(n.text, n.error);
        }
    }

    pub fn say(&mut self, text: impl Into<String>, error: bool) {
        let text = text.into();
        if error {
            tracing::warn!("{text}");
        }
        self.messages.say(text, error);
    }

    /// Hand an edit's outcome to the simulation, or say why not.
    pub fn apply(&mut self, e: Edit) {
        match e {
            Edit::Applied(c) => {
                self.send_model(*c);
                // a refusal shown before is answered by this valid edit
                self.messages.clear_errors();
            }
            Edit::Unstable(_) => {} // shown in the panel, with "apply anyway"
            Edit::Invalid(why) => self.say(why, true),
        }
    }

    /// Hand the running model and its coefficients `c` to the simulation.
    pub fn send_model(&mut self, c: phyxel::Coefficients) {
        let m = self.state.running_model();
        self.sim.send(Command::Model(Box::new(m), self.state.source.clone(), Box::new(c)));
    }

    /// Take the live parameters that sources changed into the edited model
    /// (so the panels show them). Called every frame.
    pub fn take_live_changes(&mut self) {
        for (name, value) in self.sim.take_live_changes() {
            self.state.take_live(&name, value);
        }
    }

    /// Go back one edit, saying which: the model's, or a source's mapping.
    pub fn undo(&mut self) {
        self.walk_history(false);
    }

    /// Do again the edit last undone.
    pub fn redo(&mut self) {
        self.walk_history(true);
    }

    fn walk_history(&mut self, redo: bool) {
        let now = self.present();
        let (r, done, none) = if redo {
            (self.state.history.redo(now), "redone", "nothing to redo")
        } else {
            (self.state.history.undo(now), "undone", "nothing to undo")
        };
        self.take_back(r, done, none);
    }

    /// The present state of what a change of the history is about (a copy:
    /// the history is borrowed while it asks).
    fn present(&self) -> impl Fn(&Change) -> Option<Change> + use<> {
        let (model, applied) = (self.state.model.clone(), self.applied.clone());
        move |c| match c {
            Change::Model(_) => Some(Change::Model(Box::new(model.clone()))),
            Change::Mapping { key, .. } => {
                applied.get(key).map(|spec| Change::Mapping { key: *key, spec: Box::new(spec.clone()) })
            }
        }
    }

    fn take_back(&mut self, r: Option<(String, Change)>, done: &str, none: &str) {
        match r {
            Some((what, Change::Model(m))) => {
                if let Some(e) = self.state.restore(Change::Model(m)) {
                    self.apply(e);
                }
                self.say(format!("{done}: {what}"), false);
            }
            Some((what, Change::Mapping { key, spec })) => match self.set_mapping(key, *spec) {
                Ok(()) => self.say(format!("{done}: {what}"), false),
                Err(e) => self.say(format!("{what}: {e}"), true),
            },
            None => self.say(none, false),
        }
    }

    /// Apply a network source's mapping as it runs (its port, counters and
    /// numbering stay), remembering it as the one applied.
    pub fn set_mapping(&mut self, key: u32, spec: phyxel_io::source::SourceSpec) -> Result<(), String> {
        let s = self.sources.iter_mut().find(|s| s.key == key).ok_or("the source is gone")?;
        let c = s.calibrator.as_ref().ok_or("the source is not running")?;
        c.set(&spec)?;
        s.kind = Some(SourceKind::Network { spec: spec.clone() });
        self.applied.insert(key, spec);
        Ok(())
    }

    /// Apply a mapping edited in the panel, as an edit that can be undone.
    pub fn apply_mapping(&mut self, key: u32, spec: phyxel_io::source::SourceSpec) -> Result<(), String> {
        let before = self.applied.get(&key).cloned();
        self.set_mapping(key, spec.clone())?;
        if let Some(before) = before.filter(|b| *b != spec) {
            let what = format!("{} mapping", spec.display_name());
            self.state.history.record(&what, Change::Mapping { key, spec: Box::new(before) });
        }
        Ok(())
    }

    /// Start a source: opened on its own thread (an upstream scene builds
    /// its bodies, a port is bound), shown as "starting…" meanwhile, handed
    /// to the simulation when ready — the window and the simulation never wait.
    pub fn add_source(&mut self, kind: SourceKind) {
        // the session's key (the lowest it holds for no source or start) and its wiring
        let opener = self.sim.opener().clone();
        let key = match opener.reserve() {
            Ok(k) => k,
            Err(e) => return self.say(format!("{e:#}"), true),
        };
        let k = kind.clone();
        let o = opener.clone();
        if let Err(e) = self.starting.start(key, kind, move || o.open(&k, key)) {
            opener.release(key);
            self.say(e, true);
        }
    }

    /// Hand the sources that finished starting to the simulation; say why
    /// those that failed did. Called every frame.
    pub fn poll_starting(&mut self) {
        for (s, result) in self.starting.finished() {
            match result {
                Ok((src, mut handle)) => {
                    handle.key = s.key;
                    if let Some(SourceKind::Network { spec }) = &handle.kind {
                        self.applied.insert(s.key, spec.clone());
                    }
                    self.sim.send(Command::AddSource(src, Box::new(handle.clone())));
                    self.say(format!("started {}", s.kind.describe()), false);
                    self.sources.push(handle);
                }
                Err(e) => {
                    self.sim.opener().release(s.key);
                    self.say(format!("{}: {e:#}", s.kind.describe()), true)
                }
            }
        }
    }

    pub fn remove_source(&mut self, key: u32) {
        self.sim.send(Command::RemoveSource(key));
        self.sources.retain(|s| s.key != key);
        self.starting.cancel(key);
    }

    pub fn load_preset(&mut self, name: &str) {
        match self.state.load_preset(name) {
            Ok(c) => {
                self.send_model(c);
                self.sim.send(Command::Reset);
                // the preset's scene or paths replace those running; network and file sources stay
                let mut own: Vec<u32> = self
                    .sources
                    .iter()
                    .filter(|s| s.kind.as_ref().is_some_and(SourceKind::belongs_to_model))
                    .map(|s| s.key)
                    .collect();
                own.extend(self.starting.iter().filter(|s| s.kind.belongs_to_model()).map(|s| s.key));
                for k in own {
                    self.remove_source(k);
                }
                if let Some(s) = SourceKind::of_model(&self.state.model) {
                    self.add_source(s);
                }
                self.say(format!("loaded {name}"), false);
            }
            Err(e) => self.say(format!("{e:#}"), true),
        }
    }

    pub fn toggle_pause(&mut self) {
        self.state.paused = !self.state.paused;
        self.sim.send(Command::Pause(self.state.paused));
    }
}
