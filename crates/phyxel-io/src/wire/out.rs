//! What the coat sends back (docs/output.md#live-output): what each marker
//! feels, and the height field, for other programs.
//!
//! * **The forces frame**, in the paper's frame style (Fig. 7): 32-bit
//!   little-endian words `flag 0xFFFFFFFD, N, frame`, then N records of 5
//!   words `id:u32 force:f32 depth:f32 contacts:u32 area:f32` (newtons,
//!   metres, phyxels, m²): 12 + 20·N bytes. Over UDP one datagram a frame;
//!   over TCP back to back (a reader resyncs on the flag word).
//! * **OSC**: one bundle per output tick, `/phyxel/out/frame i`, then
//!   `/phyxel/out/marker i f f i f` (id, force, depth, contacts, area) per
//!   marker, then optionally `/phyxel/out/heights i i f f b` (width,
//!   height, lo, hi, a blob of the downsampled deformation row-major,
//!   little-endian: f32 values, or u16 levels `lo + q/65535·(hi − lo)`;
//!   the blob's length says which).

use rosc::{OscBundle, OscMessage, OscPacket, OscTime, OscType};

use crate::frame::Invalid;
use crate::wire::udp::{HEADER, MAX_DATAGRAM};

/// The forces frame's flag word.
pub const FLAG_FORCES: u32 = 0xFFFF_FFFD;
/// Bytes per record of a forces frame.
pub const FORCES_RECORD: usize = 20;

/// One marker's line of output (`phyxel::simulation::Reaction` and its area).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Felt {
    pub id: u32,
    /// Newtons along the plane's normal, positive up.
    pub force: f32,
    /// The deepest penetration (m).
    pub depth: f32,
    pub contacts: u32,
    /// m².
    pub area: f32,
}

/// A decoded forces frame.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ForcesFrame {
    pub frame: u32,
    pub felt: Vec<Felt>,
}

/// The most records a forces frame holds in one datagram (3,274).
pub const MAX_FORCES_PER_DATAGRAM: usize = (MAX_DATAGRAM - HEADER) / FORCES_RECORD;

/// Encode a forces frame (little-endian) into `out` (emptied first).
pub fn encode_forces(frame: u32, felt: &[Felt], out: &mut Vec<u8>) {
    out.clear();
    out.reserve(HEADER + FORCES_RECORD * felt.len());
    for w in [FLAG_FORCES, felt.len() as u32, frame] {
        out.extend(w.to_le_bytes());
    }
    for f in felt {
        out.extend(f.id.to_le_bytes());
        out.extend(f.force.to_le_bytes());
        out.extend(f.depth.to_le_bytes());
        out.extend(f.contacts.to_le_bytes());
        out.extend(f.area.to_le_bytes());
    }
}

/// Decode one forces frame (a datagram, or a frame cut from a stream).
pub fn decode_forces(b: &[u8]) -> Result<ForcesFrame, Invalid> {
    if b.len() < HEADER {
        return Err(Invalid::Truncated);
    }
    let word = |k: usize| u32::from_le_bytes([b[4 * k], b[4 * k + 1], b[4 * k + 2], b[4 * k + 3]]);
    if word(0) != FLAG_FORCES {
        return Err(Invalid::BadFlag);
    }
    let n = word(1) as usize;
    if n > crate::wire::udp::MAX_MARKERS || b.len() != HEADER + FORCES_RECORD * n {
        return Err(Invalid::LengthMismatch);
    }
    let felt: Vec<Felt> = (0..n)
        .map(|k| {
            let w = 3 + 5 * k;
            Felt {
                id: word(w),
                force: f32::from_bits(word(w + 1)),
                depth: f32::from_bits(word(w + 2)),
                contacts: word(w + 3),
                area: f32::from_bits(word(w + 4)),
            }
        })
        .collect();
    if felt.iter().any(|f| !(f.force.is_finite() && f.depth.is_finite() && f.area.is_finite())) {
        return Err(Invalid::NonFinite);
    }
    Ok(ForcesFrame { frame: word(2), felt })
}

/// How a height field travels in a blob.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Sample {
    /// 4 bytes a value, the deformation in metres.
    #[default]
    F32,
    /// 2 bytes a value, levels between the message's lo and hi.
    U16,
}

impl Sample {
    pub fn bytes(self) -> usize {
        match self {
            Sample::F32 => 4,
            Sample::U16 => 2,
        }
    }
}

impl std::str::FromStr for Sample {
    type Err = String;
    fn from_str(s: &str) -> Result<Sample, String> {
        match s.to_ascii_lowercase().as_str() {
            "f32" | "float" => Ok(Sample::F32),
            "u16" | "16" => Ok(Sample::U16),
            _ => Err(format!("`{s}` is not a sample format: f32 or u16")),
        }
    }
}

/// A downsampled field for `/phyxel/out/heights`.
#[derive(Debug, Clone, PartialEq)]
pub struct HeightsBlob {
    pub width: usize,
    pub height: usize,
    pub lo: f32,
    pub hi: f32,
    pub bytes: Vec<u8>,
}

impl HeightsBlob {
    /// Encode `values` (`width × height`, row-major) as `sample`; u16 levels
    /// span `range`, or the values' own range when `None`.
    pub fn encode(width: usize, height: usize, values: &[f32], sample: Sample, range: Option<[f32; 2]>) -> HeightsBlob {
        let (lo, hi) = match range {
            Some([a, b]) => (a, b),
            None => values.iter().fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), &v| (a.min(v), b.max(v))),
        };
        let (lo, hi) = if lo.is_finite() && hi.is_finite() { (lo, hi) } else { (0.0, 0.0) };
        let mut bytes = Vec::with_capacity(values.len() * sample.bytes());
        match sample {
            Sample::F32 => values.iter().for_each(|v| bytes.extend(v.to_le_bytes())),
            Sample::U16 => {
                let scale = if hi > lo { 65535.0 / (hi - lo) } else { 0.0 };
                for v in values {
                    let q = ((v - lo) * scale).round().clamp(0.0, 65535.0) as u16;
                    bytes.extend(q.to_le_bytes());
                }
            }
        }
        HeightsBlob { width, height, lo, hi, bytes }
    }

    /// The values back (what a receiver computes).
    pub fn decode(&self) -> Vec<f32> {
        let n = self.width * self.height;
        if self.bytes.len() == 4 * n {
            self.bytes.chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect()
        } else {
            let step = (self.hi - self.lo) / 65535.0;
            self.bytes.chunks_exact(2).map(|c| self.lo + u16::from_le_bytes([c[0], c[1]]) as f32 * step).collect()
        }
    }
}

/// The OSC bytes of one output tick: frame, markers, then the heights if given.
pub fn encode_osc(frame: u32, felt: &[Felt], heights: Option<&HeightsBlob>) -> Vec<u8> {
    let msg = |addr: &str, args: Vec<OscType>| OscPacket::Message(OscMessage { addr: addr.into(), args });
    let mut content = Vec::with_capacity(felt.len() + 2);
    content.push(msg("/phyxel/out/frame", vec![OscType::Int(frame as i32)]));
    for f in felt {
        content.push(msg(
            "/phyxel/out/marker",
            vec![
                OscType::Int(f.id as i32),
                OscType::Float(f.force),
                OscType::Float(f.depth),
                OscType::Int(f.contacts as i32),
                OscType::Float(f.area),
            ],
        ));
    }
    if let Some(h) = heights {
        content.push(msg(
            "/phyxel/out/heights",
            vec![
                OscType::Int(h.width as i32),
                OscType::Int(h.height as i32),
                OscType::Float(h.lo),
                OscType::Float(h.hi),
                OscType::Blob(h.bytes.clone()),
            ],
        ));
    }
    let bundle = OscPacket::Bundle(OscBundle { timetag: OscTime { seconds: 0, fractional: 1 }, content });
    rosc::encoder::encode(&bundle).expect("an OSC bundle of numbers always encodes")
}

/// The bytes of `/phyxel/out/heights` for a field of `width × height` in
/// `sample` (what must fit in a datagram beside the frame message).
pub fn osc_heights_bytes(width: usize, height: usize, sample: Sample) -> usize {
    // the bundle header, the frame message, the heights message's address,
    // type tags and numbers, the blob's size word
    16 + 32 + 4 + 28 + 12 + 16 + 4 + width * height * sample.bytes()
}

/// Box-filter `field` (`w × h`) down to `to = [tw, th]` (each output value
/// the mean of the phyxels its cell covers) into `out`.
pub fn downsample(field: &[f32], w: usize, h: usize, to: [usize; 2], out: &mut Vec<f32>) {
    let [tw, th] = to;
    out.clear();
    out.reserve(tw * th);
    // the cells' rows summed column by column (a loop over slices the
    // compiler vectorises), then each cell's columns: one pass over the field
    let mut rows = vec![0.0f32; w];
    for y in 0..th {
        let (j0, j1) = (y * h / th, ((y + 1) * h / th).max(y * h / th + 1).min(h));
        rows.fill(0.0);
        for j in j0..j1 {
            for (a, v) in rows.iter_mut().zip(&field[j * w..(j + 1) * w]) {
                *a += v;
            }
        }
        for x in 0..tw {
            let (i0, i1) = (x * w / tw, ((x + 1) * w / tw).max(x * w / tw + 1).min(w));
            let s: f32 = rows[i0..i1].iter().sum();
            out.push(s / ((j1 - j0) * (i1 - i0)) as f32);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_forces_frame_is_12_plus_20_n_bytes_and_reads_back() {
        let felt = [
            Felt { id: 3, force: 1.5, depth: 0.002, contacts: 17, area: 1.7e-5 },
            Felt { id: 9, force: -0.25, depth: 0.0, contacts: 0, area: 0.0 },
        ];
        let mut b = Vec::new();
        encode_forces(42, &felt, &mut b);
        assert_eq!(b.len(), 12 + 20 * 2);
        assert_eq!(&b[..4], &[0xFD, 0xFF, 0xFF, 0xFF]);
        assert_eq!(decode_forces(&b).unwrap(), ForcesFrame { frame: 42, felt: felt.to_vec() });
        assert_eq!(decode_forces(&b[..30]), Err(Invalid::LengthMismatch));
        assert_eq!(decode_forces(&b[..8]), Err(Invalid::Truncated));
        b[0] = 0;
        assert_eq!(decode_forces(&b), Err(Invalid::BadFlag));
    }

    #[test]
    fn heights_blobs_read_back_within_a_level() {
        let v: Vec<f32> = (0..12).map(|k| (k as f32 - 5.0) * 0.001).collect();
        let f = HeightsBlob::encode(4, 3, &v, Sample::F32, None);
        assert_eq!(f.bytes.len(), 48);
        assert_eq!(f.decode(), v);
        let q = HeightsBlob::encode(4, 3, &v, Sample::U16, None);
        assert_eq!(q.bytes.len(), 24);
        assert_eq!((q.lo, q.hi), (v[0], v[11]), "the values' own range");
        for (a, b) in q.decode().iter().zip(&v) {
            assert!((a - b).abs() <= 0.011 / 65535.0, "{a} {b}");
        }
    }

    #[test]
    fn downsampling_averages_each_cell() {
        let field: Vec<f32> = (0..16).map(|k| k as f32).collect();
        let mut out = Vec::new();
        downsample(&field, 4, 4, [2, 2], &mut out);
        assert_eq!(out, [2.5, 4.5, 10.5, 12.5]);
        downsample(&field, 4, 4, [4, 4], &mut out);
        assert_eq!(out, field);
        downsample(&field, 4, 4, [1, 1], &mut out);
        assert_eq!(out, [7.5]);
    }

    #[test]
    fn the_osc_bundle_names_every_part() {
        let felt = [Felt { id: 1, force: 2.0, depth: 0.5, contacts: 3, area: 0.1 }];
        let h = HeightsBlob::encode(8, 8, &[0.0; 64], Sample::F32, None);
        let b = encode_osc(7, &felt, Some(&h));
        assert!(b.len() <= osc_heights_bytes(8, 8, Sample::F32) + 64, "{} bytes", b.len());
        let (_, p) = rosc::decoder::decode_udp(&b).unwrap();
        let OscPacket::Bundle(bundle) = p else { panic!("not a bundle") };
        let addrs: Vec<String> = bundle
            .content
            .iter()
            .map(|p| match p {
                OscPacket::Message(m) => m.addr.clone(),
                _ => String::new(),
            })
            .collect();
        assert_eq!(addrs, ["/phyxel/out/frame", "/phyxel/out/marker", "/phyxel/out/heights"]);
    }
}
