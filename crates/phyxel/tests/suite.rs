//! The integration tests of the simulation crate, one module per file, built as one
//! binary: one link instead of one per file, and their tests run side by
//! side rather than binary after binary.

mod agreement;
mod common;
mod formats;
mod markers;
mod model;
mod physics;
mod sound;
mod surface;
mod volume;
mod volume_presets;
