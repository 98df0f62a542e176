//! The integration tests of the upstream models, one module per file, built as one
//! binary: one link instead of one per file, and their tests run side by
//! side rather than binary after binary.

mod engine;
mod paper;
