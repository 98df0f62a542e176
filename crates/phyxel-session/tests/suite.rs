//! The integration tests of the session layer, one module per file, built as one
//! binary: one link instead of one per file, and their tests run side by
//! side rather than binary after binary.

mod coupling;
mod outputs;
mod session;
mod sound;
