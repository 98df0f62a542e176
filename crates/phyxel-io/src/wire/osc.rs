//! The OSC address space of SPEC §4 (Open Sound Control 1.0, with rosc):
//!
//! * `/phyxel/frame i` then `/phyxel/marker i f f [f]` (id x y [z]) in one
//!   bundle per frame. Outside a bundle, `/phyxel/frame i` closes the frame
//!   the previous markers built and opens frame i.
//! * `/phyxel/markers b [i]`: a blob of packed big-endian records
//!   `id:i32 x:f32 y:f32` (or `… z:f32` when the optional int is 3): a whole
//!   frame in one message.
//! * TUIO 1.1 `/tuio/2Dcur` (`alive`, `set`, `fseq`): cursors become markers;
//!   their normalised coordinates (y down, as TUIO has it) are mapped onto
//!   the grid's extent, north up. Other TUIO profiles are ignored.
//! * `/phyxel/gesture f f [f]`: a device's point (x y [z]) for an upstream
//!   model's gesture input: a frame of one marker, id 0.
//! * `/phyxel/param/<name> f`: a live parameter change (see
//!   `phyxel::model::params`); `/phyxel/param/ground/stiffness` and
//!   `/phyxel/param/ground.stiffness` are the same.
//!
//! Numbers may come as int, float or double, and ids as integral floats,
//! because Pure Data sends every number as a float.

use std::collections::HashMap;

use phyxel::Marker;
use rosc::{OscBundle, OscMessage, OscPacket, OscTime, OscType};

use crate::frame::{check_markers, Invalid, MarkerFrame, Stream};

/// What a packet brought.
#[derive(Debug, Clone, PartialEq)]
pub enum OscEvent {
    Frame(MarkerFrame),
    Param { name: String, value: f64 },
}

/// The rectangle that TUIO's unit square maps onto: `(origin, extent)`.
pub type Area = ([f32; 2], [f32; 2]);

/// Turns OSC packets into frames and parameter changes, keeping what spans
/// packets: an open frame of bare messages, the TUIO cursors.
#[derive(Debug, Clone)]
pub struct OscReader {
    pending: Option<Pending>,
    tuio: Tuio,
}

#[derive(Debug, Clone, Default)]
struct Pending {
    number: Option<u32>,
    markers: Vec<Marker>,
    error: Option<Invalid>,
    touched: bool,
}

impl Pending {
    fn finish(self) -> Result<OscEvent, Invalid> {
        if let Some(e) = self.error {
            return Err(e);
        }
        check_markers(&self.markers)?;
        Ok(OscEvent::Frame(MarkerFrame::new(self.number, self.markers)))
    }
}

#[derive(Debug, Clone)]
struct Tuio {
    area: Area,
    alive: Vec<i32>,
    pos: HashMap<i32, (f32, f32)>,
}

impl OscReader {
    pub fn new(tuio_area: Area) -> OscReader {
        OscReader { pending: None, tuio: Tuio { area: tuio_area, alive: Vec::new(), pos: HashMap::new() } }
    }

    /// Read one datagram; every frame, parameter change and refusal it holds goes to `out`.
    pub fn datagram(&mut self, bytes: &[u8], out: &mut Vec<Result<OscEvent, Invalid>>) {
        match rosc::decoder::decode_udp(bytes) {
            Ok((_, packet)) => self.packet(packet, out),
            Err(_) => out.push(Err(Invalid::MalformedOsc)),
        }
    }

    pub fn packet(&mut self, packet: OscPacket, out: &mut Vec<Result<OscEvent, Invalid>>) {
        match packet {
            OscPacket::Message(m) => match m.addr.as_str() {
                "/phyxel/frame" => {
                    if let Some(p) = self.pending.take() {
                        out.push(p.finish());
                    }
                    let mut p = Pending::default();
                    self.message(m, &mut p, out);
                    self.pending = Some(p);
                }
                "/phyxel/marker" => {
                    let mut p = self.pending.take().unwrap_or_default();
                    self.message(m, &mut p, out);
                    self.pending = Some(p);
                }
                "/phyxel/markers" => {
                    // outside a bundle, a blob is a whole frame
                    let mut p = Pending::default();
                    self.message(m, &mut p, out);
                    out.push(p.finish());
                }
                _ => self.message(m, &mut Pending::default(), out),
            },
            OscPacket::Bundle(b) => {
                let mut p = Pending::default();
                let mut msgs = Vec::new();
                flatten(b, &mut msgs);
                for m in msgs {
                    self.message(m, &mut p, out);
                }
                if p.touched {
                    out.push(p.finish());
                }
            }
        }
    }

    fn message(&mut self, m: OscMessage, p: &mut Pending, out: &mut Vec<Result<OscEvent, Invalid>>) {
        let bad = |p: &mut Pending| {
            p.touched = true;
            p.error.get_or_insert(Invalid::BadArguments);
        };
        match m.addr.as_str() {
            "/phyxel/frame" => {
                p.touched = true;
                match m.args.as_slice() {
                    [a] if as_index(a).is_some() => p.number = as_index(a),
                    _ => bad(p),
                }
            }
            "/phyxel/marker" => {
                p.touched = true;
                let nums: Option<Vec<f64>> = m.args.iter().skip(1).map(as_number).collect();
                match (m.args.first().and_then(as_id), nums.as_deref()) {
                    (Some(id), Some([x, y])) => p.markers.push(Marker::new_2d(id, *x as f32, *y as f32)),
                    (Some(id), Some([x, y, z])) => p.markers.push(Marker::new_3d(id, *x as f32, *y as f32, *z as f32)),
                    _ => bad(p),
                }
            }
            "/phyxel/markers" => {
                p.touched = true;
                let dims = match m.args.get(1) {
                    None => Some(2),
                    Some(a) => as_index(a).filter(|d| *d == 2 || *d == 3),
                };
                match (m.args.first(), dims, m.args.len() <= 2) {
                    (Some(OscType::Blob(b)), Some(d), true) => match read_blob(b, d == 3) {
                        Some(ms) => p.markers.extend(ms),
                        None => bad(p),
                    },
                    _ => bad(p),
                }
            }
            "/phyxel/gesture" => {
                // a device bridge's point: a frame of one marker, id 0
                let nums: Option<Vec<f64>> = m.args.iter().map(as_number).collect();
                let marker = match nums.as_deref() {
                    Some([x, y]) => Marker::new_2d(0, *x as f32, *y as f32),
                    Some([x, y, z]) => Marker::new_3d(0, *x as f32, *y as f32, *z as f32),
                    _ => return out.push(Err(Invalid::BadArguments)),
                };
                let ms = vec![marker];
                out.push(check_markers(&ms).map(|_| OscEvent::Frame(MarkerFrame::new(None, ms))));
            }
            "/tuio/2Dcur" => self.tuio_message(&m.args, out),
            a if a.starts_with("/tuio/") => {}
            a if a.starts_with("/phyxel/param/") => {
                let name = phyxel::model::params::canonical(&a["/phyxel/param/".len()..]);
                match m.args.as_slice() {
                    [v] if as_number(v).is_some() && !name.is_empty() => {
                        out.push(Ok(OscEvent::Param { name, value: as_number(v).unwrap() }))
                    }
                    _ => out.push(Err(Invalid::BadArguments)),
                }
            }
            _ => out.push(Err(Invalid::UnknownAddress)),
        }
    }

    fn tuio_message(&mut self, args: &[OscType], out: &mut Vec<Result<OscEvent, Invalid>>) {
        let t = &mut self.tuio;
        let cmd = match args.first() {
            Some(OscType::String(s)) => s.as_str(),
            _ => return out.push(Err(Invalid::BadArguments)),
        };
        match cmd {
            "source" => {}
            "alive" => {
                let ids: Option<Vec<i32>> = args[1..].iter().map(|a| as_number(a).map(|v| v as i32)).collect();
                match ids {
                    Some(ids) => {
                        t.pos.retain(|k, _| ids.contains(k));
                        t.alive = ids;
                    }
                    None => out.push(Err(Invalid::BadArguments)),
                }
            }
            "set" => {
                let nums: Option<Vec<f64>> = args[1..].iter().map(as_number).collect();
                match nums.as_deref() {
                    Some([s, x, y, ..]) if x.is_finite() && y.is_finite() => {
                        t.pos.insert(*s as i32, (*x as f32, *y as f32));
                    }
                    Some([_, _, _, ..]) => out.push(Err(Invalid::NonFinite)),
                    _ => out.push(Err(Invalid::BadArguments)),
                }
            }
            "fseq" => {
                let number = match args.get(1).and_then(as_number) {
                    Some(f) if f >= 0.0 => Some(f as u32),
                    Some(_) => None, // -1: a redundant bundle, no new sequence
                    None => return out.push(Err(Invalid::BadArguments)),
                };
                let (o, e) = t.area;
                let markers = t
                    .alive
                    .iter()
                    .filter_map(|s| t.pos.get(s).map(|&(x, y)| (s, x, y)))
                    .map(|(&s, x, y)| Marker::new_2d(s as u32, o[0] + x * e[0], o[1] + (1.0 - y) * e[1]))
                    .collect::<Vec<_>>();
                out.push(
                    check_markers(&markers)
                        .map(|_| OscEvent::Frame(MarkerFrame::new(number, markers).in_stream(Stream::Tuio))),
                );
            }
            _ => out.push(Err(Invalid::BadArguments)),
        }
    }
}

fn flatten(b: OscBundle, out: &mut Vec<OscMessage>) {
    for p in b.content {
        match p {
            OscPacket::Message(m) => out.push(m),
            OscPacket::Bundle(b) => flatten(b, out),
        }
    }
}

fn as_number(a: &OscType) -> Option<f64> {
    match *a {
        OscType::Int(v) => Some(v as f64),
        OscType::Float(v) => Some(v as f64),
        OscType::Double(v) => Some(v),
        OscType::Long(v) => Some(v as f64),
        _ => None,
    }
}

/// An id or frame number: an OSC int read as the u32 it was sent as (frame
/// numbers wrap through 2³¹), or an integral non-negative float (Pure Data).
fn as_index(a: &OscType) -> Option<u32> {
    match *a {
        OscType::Int(v) => Some(v as u32),
        OscType::Long(v) => u32::try_from(v).ok(),
        _ => as_number(a).filter(|v| v.fract() == 0.0 && *v >= 0.0 && *v <= u32::MAX as f64).map(|v| v as u32),
    }
}

/// A marker id: a non-negative int (an int64 above 2³¹ − 1) or an integral
/// non-negative float. A negative id is refused, as the CSV reader does,
/// rather than wrapped into a large one.
fn as_id(a: &OscType) -> Option<u32> {
    match *a {
        OscType::Int(v) => u32::try_from(v).ok(),
        _ => as_index(a),
    }
}

fn read_blob(b: &[u8], three_d: bool) -> Option<Vec<Marker>> {
    let rec = if three_d { 16 } else { 12 };
    if b.len() % rec != 0 {
        return None;
    }
    let f = |c: &[u8], k: usize| f32::from_be_bytes([c[4 * k], c[4 * k + 1], c[4 * k + 2], c[4 * k + 3]]);
    Some(
        b.chunks_exact(rec)
            .map(|c| {
                let id = u32::from_be_bytes([c[0], c[1], c[2], c[3]]);
                if three_d {
                    Marker::new_3d(id, f(c, 1), f(c, 2), f(c, 3))
                } else {
                    Marker::new_2d(id, f(c, 1), f(c, 2))
                }
            })
            .collect(),
    )
}

/// Markers per frame above which `encode_frame` packs them into one blob
/// (keeps a frame within one datagram).
pub const BLOB_ABOVE: usize = 1000;

/// One frame as an OSC bundle: `/phyxel/frame` then one `/phyxel/marker`
/// per marker, or one `/phyxel/markers` blob for large frames.
pub fn encode_frame(number: u32, markers: &[Marker], three_d: bool) -> Vec<u8> {
    let mut content =
        vec![OscPacket::Message(OscMessage { addr: "/phyxel/frame".into(), args: vec![OscType::Int(number as i32)] })];
    if markers.len() > BLOB_ABOVE {
        let mut blob = Vec::with_capacity(markers.len() * 16);
        for m in markers {
            blob.extend(m.id.to_be_bytes());
            blob.extend(m.x.to_be_bytes());
            blob.extend(m.y.to_be_bytes());
            if three_d {
                blob.extend(m.z.unwrap_or(0.0).to_be_bytes());
            }
        }
        let mut args = vec![OscType::Blob(blob)];
        if three_d {
            args.push(OscType::Int(3));
        }
        content.push(OscPacket::Message(OscMessage { addr: "/phyxel/markers".into(), args }));
    } else {
        for m in markers {
            // ids beyond an int32 go as int64, so that none reads back negative
            let id = i32::try_from(m.id).map_or(OscType::Long(m.id as i64), OscType::Int);
            let mut args = vec![id, OscType::Float(m.x), OscType::Float(m.y)];
            if three_d {
                args.push(OscType::Float(m.z.unwrap_or(0.0)));
            }
            content.push(OscPacket::Message(OscMessage { addr: "/phyxel/marker".into(), args }));
        }
    }
    let bundle = OscPacket::Bundle(OscBundle { timetag: OscTime { seconds: 0, fractional: 1 }, content });
    rosc::encoder::encode(&bundle).expect("an OSC bundle of numbers always encodes")
}
