//! The paper's UDP marker frame (Fig. 7; docs/sources.md#the-udp-frame-the-papers-fig-7): 32-bit words
//! `flag, N, frame, N × (id, x, y)`; our 3D variant has flag `0xFFFFFFFE`
//! and `N × (id, x, y, z)`. Little-endian by default; a datagram whose
//! length only fits N read big-endian is read big-endian.

use phyxel::Marker;
use serde::{Deserialize, Serialize};

use crate::frame::{check_markers, Invalid, MarkerFrame};

pub const FLAG_2D: u32 = 0xFFFF_FFFF;
pub const FLAG_3D: u32 = 0xFFFF_FFFE;
/// Bytes before the records.
pub const HEADER: usize = 12;
/// The most markers one frame may declare (a 3D frame of this many is 1 MiB);
/// larger counts are refused rather than allocated.
pub const MAX_MARKERS: usize = 65_536;

/// The largest UDP payload over IPv4 (65,535 − 8 bytes of UDP header − 20
/// of IP header): a frame larger than this cannot go in one datagram.
pub const MAX_DATAGRAM: usize = 65_507;

/// The most markers a frame can carry in one datagram: 5,457 in 2D, 4,093 in 3D.
pub const fn max_markers_per_datagram(three_d: bool) -> usize {
    (MAX_DATAGRAM - HEADER) / if three_d { 16 } else { 12 }
}

/// The byte order of a source.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "lowercase")]
pub enum ByteOrder {
    /// Little-endian unless the length only fits big-endian.
    #[default]
    Auto,
    Little,
    Big,
}

fn word(b: &[u8], k: usize, big: bool) -> u32 {
    let w = [b[4 * k], b[4 * k + 1], b[4 * k + 2], b[4 * k + 3]];
    if big {
        u32::from_be_bytes(w)
    } else {
        u32::from_le_bytes(w)
    }
}

/// The record size a header announces in one byte order, if its flag is one of ours.
fn layout(b: &[u8], big: bool) -> Option<(usize, usize)> {
    let rec = match word(b, 0, big) {
        FLAG_2D => 12,
        FLAG_3D => 16,
        _ => return None,
    };
    Some((word(b, 1, big) as usize, rec))
}

/// Decode one datagram.
pub fn decode(b: &[u8], order: ByteOrder) -> Result<MarkerFrame, Invalid> {
    if b.len() < HEADER {
        return Err(Invalid::Truncated);
    }
    let orders: &[bool] = match order {
        ByteOrder::Auto => &[false, true],
        ByteOrder::Little => &[false],
        ByteOrder::Big => &[true],
    };
    let mut flag_seen = false;
    for &big in orders {
        let Some((n, rec)) = layout(b, big) else { continue };
        flag_seen = true;
        if n <= MAX_MARKERS && b.len() == HEADER + n * rec {
            return decode_records(b, n, rec == 16, big);
        }
    }
    Err(if flag_seen { Invalid::LengthMismatch } else { Invalid::BadFlag })
}

/// Decode a frame whose header was already checked (also used by the stream reader).
pub(crate) fn decode_records(b: &[u8], n: usize, three_d: bool, big: bool) -> Result<MarkerFrame, Invalid> {
    let rec_words = if three_d { 4 } else { 3 };
    let number = word(b, 2, big);
    let mut markers = Vec::with_capacity(n);
    for k in 0..n {
        let w = 3 + k * rec_words;
        let id = word(b, w, big);
        let x = f32::from_bits(word(b, w + 1, big));
        let y = f32::from_bits(word(b, w + 2, big));
        markers.push(if three_d {
            Marker::new_3d(id, x, y, f32::from_bits(word(b, w + 3, big)))
        } else {
            Marker::new_2d(id, x, y)
        });
    }
    check_markers(&markers)?;
    Ok(MarkerFrame::new(Some(number), markers))
}

/// Encode a frame: 3D (flag `0xFFFFFFFE`) if `three_d`, else 2D; a 2D
/// marker in a 3D frame is sent at height 0, a 3D marker in a 2D frame
/// loses its height.
pub fn encode(number: u32, markers: &[Marker], three_d: bool, big: bool, out: &mut Vec<u8>) {
    out.clear();
    let mut put = |w: u32| out.extend_from_slice(&if big { w.to_be_bytes() } else { w.to_le_bytes() });
    put(if three_d { FLAG_3D } else { FLAG_2D });
    put(markers.len() as u32);
    put(number);
    for m in markers {
        put(m.id);
        put(m.x.to_bits());
        put(m.y.to_bits());
        if three_d {
            put(m.z.unwrap_or(0.0).to_bits());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn byte_exact_little_endian_2d() {
        // flag, N = 1, frame = 7, id = 3, x = 1.0, y = -2.0
        let bytes = [
            0xFF, 0xFF, 0xFF, 0xFF, 1, 0, 0, 0, 7, 0, 0, 0, 3, 0, 0, 0, 0x00, 0x00, 0x80, 0x3F, 0x00, 0x00, 0x00, 0xC0,
        ];
        let f = decode(&bytes, ByteOrder::Auto).unwrap();
        assert_eq!(f.number, Some(7));
        assert_eq!(f.markers, vec![Marker::new_2d(3, 1.0, -2.0)]);
        let mut out = Vec::new();
        encode(7, &f.markers, false, false, &mut out);
        assert_eq!(out, bytes);
    }

    #[test]
    fn byte_exact_big_endian_3d() {
        // flag 3D, N = 1, frame = 0x01020304, id = 9, x = 0.5, y = 2.0, z = -1.0
        let bytes = [
            0xFF, 0xFF, 0xFF, 0xFE, 0, 0, 0, 1, 1, 2, 3, 4, 0, 0, 0, 9, 0x3F, 0x00, 0x00, 0x00, 0x40, 0x00, 0x00, 0x00,
            0xBF, 0x80, 0x00, 0x00,
        ];
        let f = decode(&bytes, ByteOrder::Auto).unwrap();
        assert_eq!(f.number, Some(0x0102_0304));
        assert_eq!(f.markers, vec![Marker::new_3d(9, 0.5, 2.0, -1.0)]);
        let mut out = Vec::new();
        encode(0x0102_0304, &f.markers, true, true, &mut out);
        assert_eq!(out, bytes);
        assert_eq!(decode(&bytes, ByteOrder::Little), Err(Invalid::BadFlag));
    }

    #[test]
    fn byte_exact_little_endian_3d_and_big_endian_2d() {
        // 3D little-endian: flag FE FF FF FF, N = 1, frame = 2, id = 1, x = 1.0, y = 2.0, z = 0.5
        let le3 = [
            0xFE, 0xFF, 0xFF, 0xFF, 1, 0, 0, 0, 2, 0, 0, 0, 1, 0, 0, 0, 0x00, 0x00, 0x80, 0x3F, 0x00, 0x00, 0x00, 0x40,
            0x00, 0x00, 0x00, 0x3F,
        ];
        let f = decode(&le3, ByteOrder::Auto).unwrap();
        assert_eq!((f.number, f.markers.clone()), (Some(2), vec![Marker::new_3d(1, 1.0, 2.0, 0.5)]));
        let mut out = Vec::new();
        encode(2, &f.markers, true, false, &mut out);
        assert_eq!(out, le3);
        // 2D big-endian: the flag reads the same both ways, the length decides: N = 2 only fits big-endian
        let be2 = [
            0xFF, 0xFF, 0xFF, 0xFF, 0, 0, 0, 2, 0, 0, 0, 5, 0, 0, 0, 7, 0x3F, 0x80, 0x00, 0x00, 0x40, 0x00, 0x00, 0x00,
            0, 0, 0, 8, 0xC0, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00,
        ];
        let f = decode(&be2, ByteOrder::Auto).unwrap();
        assert_eq!(f.number, Some(5));
        assert_eq!(f.markers, vec![Marker::new_2d(7, 1.0, 2.0), Marker::new_2d(8, -2.0, 0.0)]);
        encode(5, &f.markers, false, true, &mut out);
        assert_eq!(out, be2);
        assert_eq!(decode(&be2, ByteOrder::Little), Err(Invalid::LengthMismatch));
    }

    #[test]
    fn every_malformed_class_is_named() {
        let mut b = Vec::new();
        encode(1, &[Marker::new_2d(1, 0.0, 0.0), Marker::new_2d(2, 1.0, 1.0)], false, false, &mut b);
        assert_eq!(decode(&b[..8], ByteOrder::Auto), Err(Invalid::Truncated));
        assert_eq!(decode(&b[..b.len() - 4], ByteOrder::Auto), Err(Invalid::LengthMismatch));
        let mut bad = b.clone();
        bad[0] = 0;
        assert_eq!(decode(&bad, ByteOrder::Auto), Err(Invalid::BadFlag));
        encode(1, &[Marker::new_2d(1, f32::NAN, 0.0)], false, false, &mut b);
        assert_eq!(decode(&b, ByteOrder::Auto), Err(Invalid::NonFinite));
        encode(1, &[Marker::new_2d(4, 0.0, 0.0), Marker::new_2d(4, 1.0, 0.0)], false, false, &mut b);
        assert_eq!(decode(&b, ByteOrder::Auto), Err(Invalid::DuplicateId));
        // an empty frame is valid: every marker vanished
        encode(1, &[], false, false, &mut b);
        assert_eq!(decode(&b, ByteOrder::Auto).unwrap().markers.len(), 0);
    }
}
