//! # phyxel — the Dynamic Particle Coating Method
//!
//! A DPCM is a grid of *phyxels*: masses that move along the plane's normal,
//! tied to their fixed point by a *ground* interaction and to each other by a
//! *neighbour topology*, engraved by moving *markers* (Sillam, Evrard,
//! Luciani 2007; docs/model.md).
//!
//! The crate follows the data, one module per stage:
//!
//! * [`model`] — the model description (TOML presets, validation) and its
//!   conversion to per-step [`model::Coefficients`] with the stability margin;
//! * [`geometry`] — grid placement (calibration), topologies and boundaries;
//! * [`markers`] — marker sets, scripted paths and CSV motion files (the
//!   reading pass);
//! * [`simulation`] — the simulation pass: the fast CPU kernel and the naive
//!   reference kernel behind one [`simulation::Backend`] trait;
//! * [`output`] — deformation frames to PNG / PNG16 / EXR / NPY, colour maps
//!   and rendering methods;
//! * [`pipeline`] and [`pacing`] — a backend driven by a marker source, and
//!   when a live loop's steps are due.

// `!(a < b)` is how this crate says "not less, or NaN": the NaN cases matter.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod bench;
pub mod geometry;
pub mod markers;
pub mod model;
pub mod output;
pub mod pacing;
pub mod simulation;

pub use markers::{Marker, MarkerSet};
pub use model::{Coefficients, Model};
pub use simulation::{Backend, CpuSimulation, GridMismatch, Isa, ReferenceSimulation, SimulationError};
pub mod pipeline;
