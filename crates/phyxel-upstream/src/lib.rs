//! # phyxel-upstream — the models whose masses become markers
//!
//! In the paper (§1, §5, §8) the DPCM coats an *upstream* physical model: a
//! mass-interaction network of variable topology run at gesture rate and
//! driven by a person. This crate is such an engine, in the same formalism
//! and time scheme as the DPCM:
//!
//! * [`scene`] — a model as data (TOML): masses, bodies, emitters, links,
//!   thresholded pairwise rules, fields, drivers, the gesture;
//! * [`engine`] — the simulation (`x[n+1] = 2x[n] − x[n−1] + F/M`), with a
//!   spatial hash for the thresholded interactions and a stability report;
//! * [`scenes`] — the built-in scenes of the paper's results;
//! * [`run`] — a scene as a marker source: in process (its own thread at
//!   its own rate, or stepped at simulation time) or streamed to the network.

// `!(a > 0.0)` is how this crate says "not positive, or NaN": the NaN cases matter.
#![allow(clippy::neg_cmp_op_on_partial_ord, clippy::nonminimal_bool)]

pub mod engine;
mod hash;
pub mod run;
pub mod scene;
pub mod scenes;
mod wind;

pub use engine::{CouplingStability, Engine, Stability};
pub use scene::{Scene, SceneError};
