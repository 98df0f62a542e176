//! The markers of a model's own paths: its marker source, and the frames
//! of its first steps (the input the agreement tests share). A running
//! model — sources, batching, pacing — is a session (`phyxel-session`).

use std::path::Path;

use crate::markers::csv::{CsvError, CsvMotion};
use crate::markers::script::{PathSpec, Script};
use crate::markers::{Marker, MarkerSource};
use crate::model::Model;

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

/// Steps read and simulated together (a session's batch, the bench's timed
/// unit): a multiple of the CPU backend's temporal block, enough to
/// amortise a GPU submission, few enough that the markers of a batch stay
/// in cache and a live display stays fresh.
pub const BATCH: usize = 64;
