//! The data path of a run: a marker source feeds the reading pass, the
//! backend takes the simulation pass, frames go out.

use std::path::Path;

use crate::markers::csv::{CsvError, CsvMotion};
use crate::markers::script::{PathSpec, Script};
use crate::markers::{Marker, MarkerSource};
use crate::model::Model;
use crate::simulation::{Backend, SimulationError};

/// The marker source of a model: the CSV file if one is given, else the
/// preset's scripted paths.
pub fn marker_source(model: &Model, csv: Option<&Path>) -> Result<Box<dyn MarkerSource + Send>, CsvError> {
    match csv {
        Some(p) => Ok(Box::new(CsvMotion::from_file(p)?)),
        None => {
            let o = model.grid.origin;
            let e = model.grid.extent();
            Ok(Box::new(Script::new(&model.paths, [o, [o[0] + e[0], o[1] + e[1]]])))
        }
    }
}

/// The markers of the first `steps` steps of a model's scripted paths. A
/// model without paths (the bench preset, those driven by an upstream
/// scene) or whose paths end early (a single poke) gets two seeded random
/// walks across its grid as well, so that every preset has markers moving
/// to the end: the input the agreement tests of both backends share.
pub fn scripted_frames(model: &Model, steps: usize) -> Vec<Vec<Marker>> {
    let mut m = model.clone();
    let ends_early = m.paths.iter().all(|p| p.stop.is_some_and(|s| (s as f64) < steps as f64 * m.time.step));
    if ends_early {
        let e = m.grid.extent();
        let r = 6.0 * m.grid.pitch()[0];
        m.paths = (0..2).map(|k| PathSpec::random_walk(k, [[0.0, 0.0], e], 0.3 * e[0], r)).collect();
    }
    path_frames(&m, steps)
}

/// The markers of a model's own paths for its first `steps` steps, as
/// `phyxel run` takes them (nothing added).
pub fn path_frames(m: &Model, steps: usize) -> Vec<Vec<Marker>> {
    let o = m.grid.origin;
    let e = m.grid.extent();
    let mut src = Script::new(&m.paths, [o, [o[0] + e[0], o[1] + e[1]]]);
    (0..steps)
        .map(|n| {
            let mut f = Vec::new();
            src.markers_at(n as f64 * m.time.step, &mut f);
            f
        })
        .collect()
}

/// Steps read and simulated together by [`Run::advance_many`]: a multiple
/// of the CPU backend's temporal block, small enough that the markers of a
/// batch stay in cache.
pub const BATCH: usize = 64;

/// A backend driven by a marker source, one step at a time.
pub struct Run<B: Backend> {
    pub backend: B,
    source: Box<dyn MarkerSource + Send>,
    markers: Vec<Marker>,
    frames: Vec<Vec<Marker>>,
}

impl<B: Backend> Run<B> {
    pub fn new(backend: B, source: Box<dyn MarkerSource + Send>) -> Run<B> {
        Run { backend, source, markers: Vec::new(), frames: Vec::new() }
    }

    /// Time of the step about to be taken (seconds).
    pub fn time(&self) -> f64 {
        self.backend.steps_done() as f64 * self.backend.coefficients().tech
    }

    /// Read the markers of this step, then simulate it.
    pub fn advance(&mut self) -> Result<(), SimulationError> {
        let t = self.time();
        self.source.markers_at(t, &mut self.markers);
        self.backend.set_markers(&self.markers);
        self.backend.step()
    }

    /// Read the markers of the next `n` steps, then simulate them together
    /// (a backend may block them in time; the result is the same). Steps go
    /// in batches of [`BATCH`], so memory does not grow with `n`.
    pub fn advance_many(&mut self, n: usize) -> Result<(), SimulationError> {
        let tech = self.backend.coefficients().tech;
        let mut left = n;
        while left > 0 {
            let k = left.min(BATCH);
            let t0 = self.backend.steps_done();
            self.frames.resize_with(k.max(self.frames.len()), Vec::new);
            for (s, f) in self.frames[..k].iter_mut().enumerate() {
                self.source.markers_at((t0 + s as u64) as f64 * tech, f);
            }
            if let Some(last) = self.frames[..k].last() {
                self.markers.clone_from(last);
            }
            let refs: Vec<&[Marker]> = self.frames[..k].iter().map(Vec::as_slice).collect();
            self.backend.step_many(&refs)?;
            left -= k;
        }
        Ok(())
    }

    /// Markers of the last step read.
    pub fn markers(&self) -> &[Marker] {
        &self.markers
    }
}
