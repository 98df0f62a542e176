//! What every wire format decodes to: a frame of markers, and the classes of
//! input that are refused (each class has its own counter).

use phyxel::Marker;
use serde::Serialize;

/// One frame of markers as a sender gave it, in the sender's units.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct MarkerFrame {
    /// The sender's frame number (wraps), if the format carries one.
    pub number: Option<u32>,
    pub markers: Vec<Marker>,
    /// Which numbering the frame number belongs to: one port may carry
    /// several (`/phyxel/frame` and TUIO's `fseq` on one OSC port).
    pub stream: Stream,
}

/// The frame numberings a source tells apart.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Stream {
    /// phyxel's own frames: UDP/TCP frame words, `/phyxel/frame`.
    #[default]
    Phyxel,
    /// TUIO's `fseq`.
    Tuio,
}

impl Stream {
    pub const COUNT: usize = 2;
    pub fn index(self) -> usize {
        self as usize
    }
}

impl MarkerFrame {
    pub fn new(number: Option<u32>, markers: Vec<Marker>) -> MarkerFrame {
        MarkerFrame { number, markers, stream: Stream::Phyxel }
    }

    /// The same frame, numbered in another stream.
    pub fn in_stream(mut self, stream: Stream) -> MarkerFrame {
        self.stream = stream;
        self
    }

    /// Whether any marker carries a height (a 3D frame).
    pub fn is_3d(&self) -> bool {
        self.markers.iter().any(|m| m.z.is_some())
    }
}

/// Why a datagram, a stream frame or an OSC message was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, thiserror::Error)]
#[serde(rename_all = "snake_case")]
pub enum Invalid {
    /// Shorter than a frame header (12 bytes).
    #[error("shorter than a frame header")]
    Truncated,
    /// The first word is neither 0xFFFFFFFF (2D) nor 0xFFFFFFFE (3D).
    #[error("wrong flag word")]
    BadFlag,
    /// N disagrees with the datagram's length in either byte order.
    #[error("N disagrees with the length")]
    LengthMismatch,
    /// A coordinate is NaN or infinite.
    #[error("a non-finite coordinate")]
    NonFinite,
    /// Two markers of one frame share an id.
    #[error("duplicate marker ids")]
    DuplicateId,
    /// Bytes skipped on a byte stream to find the next flag word.
    #[error("bytes skipped to resynchronise")]
    Resync,
    /// Not an OSC packet.
    #[error("not a valid OSC packet")]
    MalformedOsc,
    /// An OSC address outside `/phyxel/...` and `/tuio/2Dcur`.
    #[error("unknown OSC address")]
    UnknownAddress,
    /// An OSC message whose arguments do not fit its address.
    #[error("wrong OSC arguments")]
    BadArguments,
    /// A marker's own parameter out of range (R or f ≤ 0, Km or Zm < 0,
    /// one not finite) or not a parameter's name.
    #[error("a marker parameter out of range")]
    BadParameter,
    /// OSC bundles nested deeper than [`MAX_BUNDLE_DEPTH`].
    #[error("OSC bundles nested too deeply")]
    TooDeep,
    /// More markers, cursors or messages than a frame may hold
    /// ([`crate::wire::udp::MAX_MARKERS`]; TUIO cursors likewise).
    #[error("more markers than a frame may hold")]
    TooMany,
}

/// How deep OSC bundles may nest (senders nest one or two; a packet of
/// thousands of levels is an attack on the decoder's stack).
pub const MAX_BUNDLE_DEPTH: usize = 8;

impl Invalid {
    pub const ALL: [Invalid; 12] = [
        Invalid::Truncated,
        Invalid::BadFlag,
        Invalid::LengthMismatch,
        Invalid::NonFinite,
        Invalid::DuplicateId,
        Invalid::Resync,
        Invalid::MalformedOsc,
        Invalid::UnknownAddress,
        Invalid::BadArguments,
        Invalid::BadParameter,
        Invalid::TooDeep,
        Invalid::TooMany,
    ];

    /// The counter's name (as in the stats JSON).
    pub fn name(self) -> &'static str {
        match self {
            Invalid::Truncated => "truncated",
            Invalid::BadFlag => "bad_flag",
            Invalid::LengthMismatch => "length_mismatch",
            Invalid::NonFinite => "non_finite",
            Invalid::DuplicateId => "duplicate_id",
            Invalid::Resync => "resync",
            Invalid::MalformedOsc => "malformed_osc",
            Invalid::UnknownAddress => "unknown_address",
            Invalid::BadArguments => "bad_arguments",
            Invalid::BadParameter => "bad_parameter",
            Invalid::TooDeep => "too_deep",
            Invalid::TooMany => "too_many",
        }
    }

    pub fn index(self) -> usize {
        Invalid::ALL.iter().position(|&c| c == self).unwrap()
    }
}

/// Refuse a frame with a non-finite coordinate, a marker parameter out of
/// range or a repeated id (docs/sources.md#what-is-refused).
pub fn check_markers(markers: &[Marker]) -> Result<(), Invalid> {
    if markers.iter().any(|m| !(m.x.is_finite() && m.y.is_finite() && m.z.is_none_or(f32::is_finite))) {
        return Err(Invalid::NonFinite);
    }
    if markers.iter().any(|m| m.has_params() && m.params().validate().is_err()) {
        return Err(Invalid::BadParameter);
    }
    // most frames are already in id order: then one pass suffices
    if markers.windows(2).all(|w| w[0].id < w[1].id) {
        return Ok(());
    }
    let mut ids: Vec<u32> = markers.iter().map(|m| m.id).collect();
    ids.sort_unstable();
    if ids.windows(2).any(|w| w[0] == w[1]) {
        return Err(Invalid::DuplicateId);
    }
    Ok(())
}
