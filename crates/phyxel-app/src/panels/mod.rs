//! The app's panels, each a small struct with its own settings and a
//! `ui()` that takes the shared [`Core`](crate::core::Core).

pub mod calibration;
pub mod recording;
pub mod simulation;
pub mod sound;
pub mod sources;
pub mod top_bar;
