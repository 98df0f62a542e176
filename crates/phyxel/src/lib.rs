//! # phyxel — the Dynamic Particle Coating Method
//!
//! A DPCM is a grid of *phyxels*: masses that move along the plane's normal,
//! tied to their fixed point by a *ground* interaction and to each other by a
//! *neighbour topology*, engraved by moving *markers* (Sillam, Evrard,
//! Luciani 2007; docs/model.md).
//!
//! The crate follows the data, one module per stage, each using only those
//! listed before it:
//!
//! * [`model`] — the model description: TOML presets, validation, maps, live
//!   parameter names (plain data, in physical units);
//! * [`geometry`] — grid calibration ([`geometry::Calibration`]), topologies and boundaries;
//! * [`markers`] — markers as sources give them and as kernels take them,
//!   scripted paths and CSV motion files;
//! * [`coefficients`] — the model converted once to the per-step
//!   coefficients every kernel runs, with the stability margin;
//! * [`simulation`] — the reading pass ([`simulation::reading`]: a step's
//!   marker set) and the simulation pass: the fast CPU kernel and the naive
//!   reference kernel behind one [`simulation::Backend`] trait, and what
//!   each marker feels;
//! * [`volume`] — the 3D DPCM: a block of phyxels with vector
//!   displacements, its coefficients, reference and fast kernels;
//! * [`audio`] — sound: listening points at audio rate, the lattice's
//!   modes, WAV files;
//! * [`output`] — deformation frames to PNG / PNG16 / EXR / NPY, colour maps
//!   and rendering methods;
//! * [`pipeline`] — a model's own marker source (its paths, or a CSV file)
//!   and the frames of its first steps that the agreement tests share;
//!   [`pacing`] — when a live loop's steps are due. A running model (its
//!   sources, batching, recording) is a session, in `phyxel-session`.

// `!(a < b)` is how this crate says "not less, or NaN": the NaN cases matter.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod audio;
pub mod bench;
pub mod coefficients;
pub mod geometry;
pub mod markers;
pub mod model;
pub mod output;
pub mod pacing;
pub mod simulation;
pub mod volume;

pub use coefficients::Coefficients;
pub use markers::Marker;
pub use model::Model;
pub use simulation::{Backend, CpuSimulation, GridMismatch, Isa, MarkerSet, ReferenceSimulation, SimulationError};
pub mod pipeline;
