//! The integration tests of the GPU backend, one module per file, built as one
//! binary: one link instead of one per file, and their tests run side by
//! side rather than binary after binary.

mod agreement;
mod random_models;
mod render;
mod volume;
mod volume_view;
