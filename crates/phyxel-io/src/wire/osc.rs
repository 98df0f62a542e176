//! The OSC address space of docs/sources.md#osc (Open Sound Control 1.0, with rosc):
//!
//! * `/phyxel/frame i` then `/phyxel/marker i f f [f] [s f]…` (id x y [z],
//!   then the marker's own parameters as name–value pairs: `radius`,
//!   `stiffness`, `viscosity`, `flattening`) in one bundle per frame.
//!   Outside a bundle, `/phyxel/frame i` closes the frame the previous
//!   markers built and opens frame i.
//! * `/phyxel/markers b [i|s]`: a blob of packed big-endian records
//!   `id:i32 x:f32 y:f32` (or `… z:f32` when the optional int is 3, or the
//!   fields the optional string names, e.g. `"x,y,z,radius"`; NaN in `z` or
//!   a parameter means "not given"): a whole frame in one message.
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

use phyxel::markers::MarkerParams;
use phyxel::Marker;
use rosc::{OscBundle, OscMessage, OscPacket, OscTime, OscType};

use crate::frame::{check_markers, Invalid, MarkerFrame, Stream, MAX_BUNDLE_DEPTH};
use crate::wire::udp::MAX_MARKERS;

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
        if bundle_depth(bytes) > MAX_BUNDLE_DEPTH {
            // refused before the (recursive) decoder sees it
            return out.push(Err(Invalid::TooDeep));
        }
        match rosc::decoder::decode_udp(bytes) {
            // bytes left over: a bundle element whose size runs past the packet
            Ok(([], packet)) => self.packet(packet, out),
            Ok(_) => out.push(Err(Invalid::MalformedOsc)),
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
                match read_marker(&m.args) {
                    Ok(marker) => p.markers.push(marker),
                    Err(e) => {
                        p.error.get_or_insert(e);
                    }
                }
            }
            "/phyxel/markers" => {
                p.touched = true;
                let layout = match m.args.get(1) {
                    None => Ok(Layout::XY),
                    Some(OscType::String(s)) => Layout::parse(s),
                    Some(a) => match as_index(a) {
                        Some(2) => Ok(Layout::XY),
                        Some(3) => Ok(Layout::XYZ),
                        _ => Err(Invalid::BadArguments),
                    },
                };
                match (m.args.first(), layout, m.args.len() <= 2) {
                    (Some(OscType::Blob(b)), Ok(l), true) => match l.read(b) {
                        Some(ms) => p.markers.extend(ms),
                        None => bad(p),
                    },
                    (_, Err(e), _) => {
                        p.error.get_or_insert(e);
                    }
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
                    Some(ids) if ids.len() > MAX_MARKERS => out.push(Err(Invalid::TooMany)),
                    Some(ids) => {
                        let alive: std::collections::HashSet<i32> = ids.iter().copied().collect();
                        t.pos.retain(|k, _| alive.contains(k));
                        t.alive = ids;
                    }
                    None => out.push(Err(Invalid::BadArguments)),
                }
            }
            "set" => {
                let nums: Option<Vec<f64>> = args[1..].iter().map(as_number).collect();
                match nums.as_deref() {
                    Some([s, ..]) if t.pos.len() >= MAX_MARKERS && !t.pos.contains_key(&(*s as i32)) => {
                        // cursors set but never said alive do not pile up without end
                        out.push(Err(Invalid::TooMany))
                    }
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

/// How deep the bundles of an OSC packet nest (0: a message), read from
/// the bytes without recursion; a malformed element ends the walk (the
/// decoder then says what is wrong).
fn bundle_depth(bytes: &[u8]) -> usize {
    const TAG: &[u8] = b"#bundle\0";
    // (element bytes, depth of the bundle they are in)
    let mut open: Vec<(&[u8], usize)> = Vec::new();
    let mut deepest = 0;
    if bytes.starts_with(TAG) && bytes.len() >= 16 {
        open.push((&bytes[16..], 1));
        deepest = 1;
    }
    while let Some((rest, depth)) = open.pop() {
        let mut rest = rest;
        while rest.len() >= 4 {
            let size = u32::from_be_bytes([rest[0], rest[1], rest[2], rest[3]]) as usize;
            let Some(element) = rest.get(4..4 + size) else { break };
            if element.starts_with(TAG) && element.len() >= 16 {
                deepest = deepest.max(depth + 1);
                if deepest > MAX_BUNDLE_DEPTH {
                    return deepest;
                }
                open.push((&element[16..], depth + 1));
            }
            rest = &rest[4 + size..];
        }
    }
    deepest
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

/// `/phyxel/marker`'s arguments: id, x, y [, z], then name–value pairs of
/// the marker's own parameters.
fn read_marker(args: &[OscType]) -> Result<Marker, Invalid> {
    let id = args.first().and_then(as_id).ok_or(Invalid::BadArguments)?;
    let npos = args[1..].iter().take_while(|a| as_number(a).is_some()).count();
    let pos: Vec<f32> = args[1..1 + npos].iter().map(|a| as_number(a).unwrap() as f32).collect();
    let mut marker = match pos.as_slice() {
        [x, y] => Marker::new_2d(id, *x, *y),
        [x, y, z] => Marker::new_3d(id, *x, *y, *z),
        _ => return Err(Invalid::BadArguments),
    };
    let rest = &args[1 + npos..];
    if rest.len() % 2 != 0 {
        return Err(Invalid::BadArguments);
    }
    let mut params = MarkerParams::default();
    for pair in rest.chunks_exact(2) {
        let (OscType::String(name), Some(v)) = (&pair[0], as_number(&pair[1])) else {
            return Err(Invalid::BadArguments);
        };
        if params.get(name).is_some() || !params.set(name, Some(v)) {
            // a name given twice, or not a parameter's
            return Err(Invalid::BadParameter);
        }
    }
    params.fill(&mut marker);
    Ok(marker)
}

/// The fields of a `/phyxel/markers` blob's records after the id.
#[derive(Debug, Clone, PartialEq)]
struct Layout {
    z: Option<usize>,
    /// Where each of `MarkerParams::NAMES` is in a record, in words.
    params: [Option<usize>; 4],
    words: usize,
}

impl Layout {
    const XY: Layout = Layout { z: None, params: [None; 4], words: 3 };
    /// The legacy 3D layout: z always given (no NaN meaning "2D").
    const XYZ: Layout = Layout { z: Some(3), params: [None; 4], words: 4 };

    /// `"x,y[,z][,radius][,stiffness]…"` (commas or spaces), x and y first.
    fn parse(s: &str) -> Result<Layout, Invalid> {
        let fields: Vec<&str> = s.split([',', ' ']).filter(|f| !f.is_empty()).collect();
        if fields.len() < 2 || fields[0] != "x" || fields[1] != "y" {
            return Err(Invalid::BadArguments);
        }
        let mut l = Layout { z: None, params: [None; 4], words: 1 + fields.len() };
        for (k, f) in fields.iter().enumerate().skip(2) {
            let slot = if *f == "z" {
                &mut l.z
            } else {
                match MarkerParams::NAMES.iter().position(|n| n == f) {
                    Some(i) => &mut l.params[i],
                    None => return Err(Invalid::BadParameter),
                }
            };
            if slot.replace(1 + k).is_some() {
                return Err(Invalid::BadArguments);
            }
        }
        Ok(l)
    }

    /// The layout string of markers that carry what `markers` carry.
    fn of(markers: &[Marker], three_d: bool) -> String {
        let mut s = String::from("x,y");
        if three_d {
            s.push_str(",z");
        }
        for n in MarkerParams::NAMES {
            if markers.iter().any(|m| m.params().get(n).is_some()) {
                s.push(',');
                s.push_str(n);
            }
        }
        s
    }

    fn read(&self, b: &[u8]) -> Option<Vec<Marker>> {
        let rec = 4 * self.words;
        if b.len() % rec != 0 {
            return None;
        }
        let f = |c: &[u8], k: usize| f32::from_be_bytes([c[4 * k], c[4 * k + 1], c[4 * k + 2], c[4 * k + 3]]);
        let given = |v: f32| (!v.is_nan()).then_some(v);
        let legacy = *self == Layout::XYZ;
        Some(
            b.chunks_exact(rec)
                .map(|c| {
                    let id = u32::from_be_bytes([c[0], c[1], c[2], c[3]]);
                    let mut m = Marker::new_2d(id, f(c, 1), f(c, 2));
                    m.z = self.z.and_then(|k| if legacy { Some(f(c, k)) } else { given(f(c, k)) });
                    let mut p = MarkerParams::default();
                    for (i, k) in self.params.iter().enumerate() {
                        if let Some(k) = k {
                            p.set(MarkerParams::NAMES[i], given(f(c, *k)).map(f64::from));
                        }
                    }
                    p.fill(&mut m);
                    m
                })
                .collect(),
        )
    }

    fn write(&self, m: &Marker, out: &mut Vec<u8>) {
        let mut words = vec![f32::NAN; self.words];
        words[1] = m.x;
        words[2] = m.y;
        if let Some(k) = self.z {
            words[k] = m.z.unwrap_or(f32::NAN);
        }
        let p = m.params();
        for (i, k) in self.params.iter().enumerate() {
            if let (Some(k), Some(v)) = (k, p.get(MarkerParams::NAMES[i])) {
                words[*k] = v as f32;
            }
        }
        out.extend(m.id.to_be_bytes());
        for w in &words[1..] {
            out.extend(w.to_be_bytes());
        }
    }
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
        let with_params = markers.iter().any(Marker::has_params);
        let (layout, arg) = match (with_params, three_d) {
            (false, false) => (Layout::XY, None),
            (false, true) => (Layout::XYZ, Some(OscType::Int(3))),
            (true, _) => {
                let s = Layout::of(markers, three_d);
                (Layout::parse(&s).expect("a layout phyxel writes parses"), Some(OscType::String(s)))
            }
        };
        let mut blob = Vec::with_capacity(markers.len() * 4 * layout.words);
        for m in markers {
            if layout == Layout::XYZ {
                // the legacy 3D record: a 2D marker goes at height 0
                let m = Marker { z: Some(m.z.unwrap_or(0.0)), ..*m };
                layout.write(&m, &mut blob);
            } else {
                layout.write(m, &mut blob);
            }
        }
        let mut args = vec![OscType::Blob(blob)];
        args.extend(arg);
        content.push(OscPacket::Message(OscMessage { addr: "/phyxel/markers".into(), args }));
    } else {
        for m in markers {
            // ids beyond an int32 go as int64, so that none reads back negative
            let id = i32::try_from(m.id).map_or(OscType::Long(m.id as i64), OscType::Int);
            let mut args = vec![id, OscType::Float(m.x), OscType::Float(m.y)];
            if three_d {
                args.push(OscType::Float(m.z.unwrap_or(0.0)));
            }
            let p = m.params();
            for n in MarkerParams::NAMES {
                if let Some(v) = p.get(n) {
                    args.push(OscType::String(n.into()));
                    args.push(match n {
                        // Km and Zm are f64 in the model: keep them exact
                        "stiffness" | "viscosity" => OscType::Double(v),
                        _ => OscType::Float(v as f32),
                    });
                }
            }
            content.push(OscPacket::Message(OscMessage { addr: "/phyxel/marker".into(), args }));
        }
    }
    let bundle = OscPacket::Bundle(OscBundle { timetag: OscTime { seconds: 0, fractional: 1 }, content });
    rosc::encoder::encode(&bundle).expect("an OSC bundle of numbers always encodes")
}
