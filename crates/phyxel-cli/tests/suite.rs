//! The integration tests of the command line and the app in a window, one module per file, built as one
//! binary: one link instead of one per file, and their tests run side by
//! side rather than binary after binary.

mod app;
mod cli;
mod common;
mod conformance;
mod sound;
mod sources;
mod volume_view;
