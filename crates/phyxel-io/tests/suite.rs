//! The integration tests of the formats and network sources, one module per file, built as one
//! binary: one link instead of one per file, and their tests run side by
//! side rather than binary after binary.

mod access;
mod fuzz;
mod gms;
mod live;
mod osc;
