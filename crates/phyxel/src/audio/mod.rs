//! Sound from the coat (docs/audio.md): a sounding model stepped at audio
//! rate (one step a sample), its listening points ([`listen`]) mixed to
//! channels, the lattice's modes ([`modes`]), WAV files ([`wav`]), and
//! the measures the checks hear a sound with ([`analysis`]).

pub mod analysis;
pub mod listen;
pub mod modes;
pub mod wav;

pub use listen::{ListenSpec, Listener, Quantity};
pub use modes::{lowest_modes, Mode};
pub use wav::{SampleFormat, WavWriter};
