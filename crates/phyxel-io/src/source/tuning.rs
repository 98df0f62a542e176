//! Live parameter changes arriving from sources (`/phyxel/param/<name> f`):
//! checked on the receiving thread, handed to the simulation without a lock
//! it could wait on, applied between two steps.

use std::sync::{Arc, Mutex};

use arc_swap::ArcSwapOption;
use phyxel::model::params::{self, ParamError};
use phyxel::model::{Coefficients, Model, Origin};

pub struct Tuning {
    model: Mutex<(Model, Origin)>,
    pending: ArcSwapOption<Coefficients>,
}

impl Tuning {
    pub fn new(model: Model, source: Origin) -> Tuning {
        Tuning { model: Mutex::new((model, source)), pending: ArcSwapOption::empty() }
    }

    /// Check a change and, if it is sound, queue it for the simulation.
    pub fn apply(&self, name: &str, value: f64) -> Result<(), ParamError> {
        let mut g = self.model.lock().unwrap_or_else(|e| e.into_inner());
        let (m, c) = params::with_param(&g.0, &g.1, name, value)?;
        g.0 = m;
        self.pending.store(Some(Arc::new(c)));
        Ok(())
    }

    /// The newest accepted coefficients, once.
    pub fn take(&self) -> Option<Coefficients> {
        self.pending.swap(None).map(|c| Arc::try_unwrap(c).unwrap_or_else(|c| (*c).clone()))
    }

    /// The model with every accepted change.
    pub fn model(&self) -> Model {
        self.model.lock().unwrap_or_else(|e| e.into_inner()).0.clone()
    }
}
