//! # phyxel-io — where the markers come from
//!
//! The reading pass of the DPCM (paper §4.2.1): markers from a network
//! stream, a motion file or a gesture device, taken by the simulation
//! without ever waiting. Following the data:
//!
//! * [`wire`] — the formats, byte for byte (docs/sources.md): the paper's UDP
//!   frame and its byte-stream form, the OSC address space with TUIO, GMS
//!   motion files;
//! * [`frame`] — what they decode to, and the classes of refused input;
//! * [`source`] — live network sources (a receiving thread each, a
//!   lock-free hand-off of the newest frame), file playback, per-source
//!   calibration, counters, hold or interpolation, the merge of several
//!   sources, live parameter changes;
//! * [`send`] and [`record`] — replaying a file to the network, recording
//!   the network to a file;
//! * [`wire::out`] — what goes back out: the forces frame, the OSC output
//!   bundle, downsampled height blobs;
//! * [`sound`] — samples to a sound device (a stub, or a card through cpal).

pub mod flood;
pub mod frame;
pub mod record;
pub mod send;
pub mod sink;
pub mod sound;
pub mod source;

pub mod wire {
    pub mod gms;
    pub mod osc;
    pub mod out;
    pub mod stream;
    pub mod udp;
}

pub use frame::{Invalid, MarkerFrame};
pub use source::playback::{open_motion, FrameStore};
