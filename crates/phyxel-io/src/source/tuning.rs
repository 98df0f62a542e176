//! Live parameter changes arriving from sources (`/phyxel/param/<name> f`):
//! checked on the receiving thread, handed to the simulation without a lock
//! it could wait on, applied between two steps.
//!
//! A session keeps one `Tuning` for its whole life: the sources it opened
//! hold it, so a new model from the front end ([`Tuning::replace`]) is the
//! one their changes are made to (docs/session.md#live-parameters).

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

use arc_swap::ArcSwapOption;
use phyxel::coefficients::Coefficients;
use phyxel::model::params::{self, ParamError};
use phyxel::model::{Model, Origin};

/// A change accepted and not yet applied: the model with it, and its coefficients.
pub struct Pending {
    pub model: Model,
    pub coefficients: Coefficients,
}

pub struct Tuning {
    model: Mutex<Held>,
    pending: ArcSwapOption<Pending>,
    /// Counts the models this tuning held (each accepted change, each replacement).
    revision: AtomicU64,
}

/// The model changes are made to, and the changes accepted since the simulation last took one.
struct Held {
    model: Model,
    origin: Origin,
    untaken: Vec<(String, f64)>,
}

impl Tuning {
    pub fn new(model: Model, origin: Origin) -> Tuning {
        Tuning {
            model: Mutex::new(Held { model, origin, untaken: Vec::new() }),
            pending: ArcSwapOption::empty(),
            revision: AtomicU64::new(0),
        }
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Held> {
        self.model.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Check a change and, if it is sound, queue it for the simulation.
    pub fn apply(&self, name: &str, value: f64) -> Result<(), ParamError> {
        let mut g = self.lock();
        let (m, c) = params::with_param(&g.model, &g.origin, name, value)?;
        g.model = m.clone();
        g.untaken.push((params::canonical(name), value));
        // stored under the lock, so that the newest pending change is the newest model
        self.pending.store(Some(Arc::new(Pending { model: m, coefficients: c })));
        self.revision.fetch_add(1, Ordering::Relaxed);
        Ok(())
    }

    /// The newest accepted change (model and coefficients), once. Waits on
    /// the receiving threads only when there is one (a check in progress).
    pub fn take(&self) -> Option<Pending> {
        self.pending.load().as_ref()?;
        let mut g = self.lock();
        g.untaken.clear();
        self.pending.swap(None).map(|p| {
            Arc::try_unwrap(p)
                .unwrap_or_else(|p| Pending { model: p.model.clone(), coefficients: p.coefficients.clone() })
        })
    }

    /// A new model from the front end (an edit, a preset): later changes
    /// are made to it, and so are those accepted before and not yet taken
    /// (a source's change that crossed the front end's edit on its way to
    /// the simulation stays), each checked again against it.
    pub fn replace(&self, model: Model, origin: Origin) {
        let mut g = self.lock();
        let untaken = std::mem::take(&mut g.untaken);
        let mut m = model;
        let mut pending = None;
        for (name, value) in untaken {
            if let Ok((with, c)) = params::with_param(&m, &origin, &name, value) {
                m = with;
                pending = Some(Pending { model: m.clone(), coefficients: c });
                g.untaken.push((name, value));
            }
        }
        g.model = m;
        g.origin = origin;
        self.pending.store(pending.map(Arc::new));
        self.revision.fetch_add(1, Ordering::Relaxed);
    }

    /// The model with every accepted change.
    pub fn model(&self) -> Model {
        self.lock().model.clone()
    }

    /// Where the model came from (its maps' folder).
    pub fn origin(&self) -> Origin {
        self.lock().origin.clone()
    }

    /// How many models this tuning has held: a front end that shows the
    /// model reads it again when this moves.
    pub fn revision(&self) -> u64 {
        self.revision.load(Ordering::Relaxed)
    }
}
