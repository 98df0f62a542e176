//! What every panel of the app works on: the edited state, the simulation
//! thread, the running sources, the view, the newest frame and the message
//! line. The panels (`panels/`) each own their own settings and take this.

use std::sync::Arc;
use std::time::Instant;

use phyxel_session::{SourceHandle, SourceKind};

use crate::engine::{Command, Simulator, Snapshot};
use crate::state::{AppState, Edit};
use crate::view::View;

pub struct Core {
    pub state: AppState,
    pub sim: Simulator,
    pub view: View,
    pub sources: Vec<SourceHandle>,
    /// The newest frame, kept for the panels.
    pub frame: Option<Arc<Snapshot>>,
    /// The message line: text, when, whether an error.
    pub message: Option<(String, Instant, bool)>,
    pub(crate) coef_cache: Option<(phyxel::model::Model, phyxel::Coefficients)>,
}

impl Core {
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

    pub fn say(&mut self, text: impl Into<String>, error: bool) {
        let text = text.into();
        if error {
            tracing::warn!("{text}");
        }
        self.message = Some((text, Instant::now(), error));
    }

    /// Hand an edit's outcome to the simulation, or say why not.
    pub fn apply(&mut self, e: Edit) {
        match e {
            Edit::Applied(c) => {
                self.sim.send(Command::Coefficients(c, None));
                // a refusal shown before is answered by this valid edit
                if self.message.as_ref().is_some_and(|m| m.2) {
                    self.message = None;
                }
            }
            Edit::Unstable(_) => {} // shown in the panel, with "apply anyway"
            Edit::Invalid(why) => self.say(why, true),
        }
    }

    pub fn add_source(&mut self, kind: SourceKind) {
        // the lowest key no running source holds: the simulation keeps it until removed
        let Some(key) = (0..phyxel_session::sources::MAX_SOURCES).find(|k| self.sources.iter().all(|s| s.key != *k))
        else {
            return self.say("too many sources: remove one first", true);
        };
        match phyxel_session::sources::open(&kind, &self.state.model, &Default::default()) {
            Ok((src, mut handle)) => {
                handle.key = key;
                self.sim.send(Command::AddSource(src, Box::new(handle.clone())));
                self.say(format!("started {}", kind.describe()), false);
                self.sources.push(handle);
            }
            Err(e) => self.say(format!("{}: {e:#}", kind.describe()), true),
        }
    }

    pub fn remove_source(&mut self, key: u32) {
        self.sim.send(Command::RemoveSource(key));
        self.sources.retain(|s| s.key != key);
    }

    pub fn load_preset(&mut self, name: &str) {
        match self.state.load_preset(name) {
            Ok(c) => {
                self.sim.send(Command::Coefficients(Box::new(c), Some(Box::new(self.state.model.clone()))));
                self.sim.send(Command::Reset);
                // the preset's scene or paths replace those running; network and file sources stay
                let own: Vec<u32> = self
                    .sources
                    .iter()
                    .filter(|s| s.kind.as_ref().is_some_and(SourceKind::belongs_to_model))
                    .map(|s| s.key)
                    .collect();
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
