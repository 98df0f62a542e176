//! The data path of a run: a marker source feeds the reading pass, the
//! backend takes the simulation pass, frames go out.

use std::path::Path;

use crate::markers::csv::{CsvError, CsvMotion};
use crate::markers::script::Script;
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

/// A backend driven by a marker source, one step at a time.
pub struct Run<B: Backend> {
    pub backend: B,
    source: Box<dyn MarkerSource + Send>,
    markers: Vec<Marker>,
}

impl<B: Backend> Run<B> {
    pub fn new(backend: B, source: Box<dyn MarkerSource + Send>) -> Run<B> {
        Run { backend, source, markers: Vec::new() }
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

    /// Markers of the last step read.
    pub fn markers(&self) -> &[Marker] {
        &self.markers
    }
}
