//! GMS motion files (Luciani et al., GRAPP 2006; docs/sources.md#gms-motion-files): an IFF-style
//! chunked file, big-endian. The reader streams frames (one frame in memory,
//! random access by frame index), so a file of any size plays in constant
//! memory and seeks at once. It is tolerant: both file-type spellings,
//! unknown chunks skipped, a pad byte after an odd chunk or none, a FRAM
//! chunk cut short (a recording that was killed) read up to its last
//! complete frame with a warning. Errors name the byte offset and what was
//! expected there.

use std::io::{self, Read, Seek, SeekFrom, Write};

use phyxel::markers::MarkerParams;
use phyxel::Marker;

/// Value encoding of the frames (`dataType`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DataType {
    Float32 = 1,
    Float64 = 2,
    Int32 = 3,
}

impl DataType {
    pub fn size(self) -> usize {
        match self {
            DataType::Float32 | DataType::Int32 => 4,
            DataType::Float64 => 8,
        }
    }
    fn from_code(c: u16) -> Option<DataType> {
        [DataType::Float32, DataType::Float64, DataType::Int32].into_iter().find(|d| *d as u16 == c)
    }
}

/// A channel's dimension: which axes it has tracks for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Dimension {
    D0 = 0,
    X = 1,
    Y = 2,
    Z = 3,
    XY = 4,
    YZ = 5,
    ZX = 6,
    XYZ = 7,
}

impl Dimension {
    pub fn tracks(self) -> usize {
        match self {
            Dimension::D0 => 0,
            Dimension::X | Dimension::Y | Dimension::Z => 1,
            Dimension::XY | Dimension::YZ | Dimension::ZX => 2,
            Dimension::XYZ => 3,
        }
    }
    fn from_code(c: u16) -> Option<Dimension> {
        use Dimension::*;
        [D0, X, Y, Z, XY, YZ, ZX, XYZ].into_iter().find(|d| *d as u16 == c)
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ChannelKind {
    Position = 0,
    Force = 1,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Channel {
    pub name: String,
    pub dimension: Dimension,
    pub kind: ChannelKind,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Unit {
    pub name: String,
    pub channels: Vec<Channel>,
}

/// The scene header: everything before the frames (the VERS and SCEN chunks).
#[derive(Debug, Clone, PartialEq)]
pub struct Header {
    pub version: (u16, u16),
    pub name: String,
    /// `nbFrame` as the file says it (the reader trusts the FRAM chunk).
    pub frames: u32,
    /// Frames per second.
    pub freq: f64,
    pub data_type: DataType,
    pub scale: f64,
    pub block_size: u32,
    pub units: Vec<Unit>,
}

/// A marker of the file: a position channel of dimension xy or xyz.
#[derive(Debug, Clone, PartialEq)]
pub struct MarkerChannel {
    /// Its order among the file's markers: the marker's id.
    pub id: u32,
    pub name: String,
    /// Index of its x track in a frame.
    pub track: usize,
    pub three_d: bool,
    /// The tracks of its own parameters, in the order of
    /// `MarkerParams::NAMES`: channels of dimension x named
    /// `<marker>/radius`, `<marker>/stiffness`, … (docs/sources.md#gms-motion-files).
    pub params: [Option<usize>; 4],
}

impl Header {
    /// A header of `names.len()` marker channels (xy, or xyz if `three_d`)
    /// in one unit, float32 values — what phyxel writes.
    pub fn for_markers(name: &str, freq: f64, names: &[String], three_d: bool) -> Header {
        let dimension = if three_d { Dimension::XYZ } else { Dimension::XY };
        Header {
            version: (1, 0),
            name: name.to_string(),
            frames: 0,
            freq,
            data_type: DataType::Float32,
            scale: 1.0,
            block_size: 0,
            units: vec![Unit {
                name: "markers".into(),
                channels: names
                    .iter()
                    .map(|n| Channel { name: n.clone(), dimension, kind: ChannelKind::Position })
                    .collect(),
            }],
        }
    }

    /// The same header with, after every marker channel, one track per
    /// marker parameter (`<marker>/radius`, …), as `phyxel record` writes
    /// them when its source sends parameters.
    pub fn with_parameters(mut self) -> Header {
        for u in &mut self.units {
            let mut channels = Vec::new();
            for c in u.channels.drain(..) {
                let marker = c.kind == ChannelKind::Position && matches!(c.dimension, Dimension::XY | Dimension::XYZ);
                let name = c.name.clone();
                channels.push(c);
                if marker {
                    channels.extend(MarkerParams::NAMES.iter().map(|p| Channel {
                        name: format!("{name}/{p}"),
                        dimension: Dimension::X,
                        kind: ChannelKind::Position,
                    }));
                }
            }
            u.channels = channels;
        }
        self
    }

    pub fn tracks(&self) -> usize {
        self.units.iter().flat_map(|u| &u.channels).map(|c| c.dimension.tracks()).sum()
    }

    pub fn frame_bytes(&self) -> usize {
        self.tracks() * self.data_type.size()
    }

    pub fn markers(&self) -> Vec<MarkerChannel> {
        let mut out = Vec::new();
        let mut one_track = std::collections::HashMap::new();
        let mut track = 0;
        for c in self.units.iter().flat_map(|u| &u.channels) {
            if c.kind == ChannelKind::Position && matches!(c.dimension, Dimension::XY | Dimension::XYZ) {
                out.push(MarkerChannel {
                    id: out.len() as u32,
                    name: c.name.clone(),
                    track,
                    three_d: c.dimension == Dimension::XYZ,
                    params: [None; 4],
                });
            } else if c.dimension == Dimension::X {
                one_track.insert(c.name.as_str(), track);
            }
            track += c.dimension.tracks();
        }
        for m in &mut out {
            for (k, p) in MarkerParams::NAMES.iter().enumerate() {
                m.params[k] = one_track.get(format!("{}/{p}", m.name).as_str()).copied();
            }
        }
        out
    }
}

#[derive(Debug, thiserror::Error)]
pub enum GmsError {
    #[error("{0}")]
    Io(#[from] io::Error),
    #[error("byte {offset}: expected {expected}, found {found}")]
    Format { offset: u64, expected: String, found: String },
    #[error("{path}: {err}")]
    File { path: String, err: Box<GmsError> },
}

impl GmsError {
    fn at(offset: u64, expected: impl Into<String>, found: impl Into<String>) -> GmsError {
        GmsError::Format { offset, expected: expected.into(), found: found.into() }
    }
    /// The same error, naming the file.
    pub fn in_file(self, path: &std::path::Path) -> GmsError {
        GmsError::File { path: path.display().to_string(), err: Box::new(self) }
    }
}

fn fourcc(b: &[u8]) -> String {
    if b.iter().all(|c| c.is_ascii_graphic() || *c == b' ') {
        format!("'{}'", String::from_utf8_lossy(b))
    } else {
        format!("bytes {b:02X?}")
    }
}

/// A cursor over one chunk's body that names offsets in errors.
struct Body<'a> {
    b: &'a [u8],
    at: usize,
    base: u64,
    chunk: &'static str,
}

impl Body<'_> {
    fn take(&mut self, n: usize, what: &str) -> Result<&[u8], GmsError> {
        if self.at + n > self.b.len() {
            return Err(GmsError::at(
                self.base + self.at as u64,
                format!("{what} ({n} bytes) in the {} chunk", self.chunk),
                format!("the chunk's end after {} bytes", self.b.len() - self.at),
            ));
        }
        self.at += n;
        Ok(&self.b[self.at - n..self.at])
    }
    fn u16(&mut self, what: &str) -> Result<u16, GmsError> {
        let b = self.take(2, what)?;
        Ok(u16::from_be_bytes([b[0], b[1]]))
    }
    fn u32(&mut self, what: &str) -> Result<u32, GmsError> {
        let b = self.take(4, what)?;
        Ok(u32::from_be_bytes([b[0], b[1], b[2], b[3]]))
    }
    fn f64(&mut self, what: &str) -> Result<f64, GmsError> {
        let b = self.take(8, what)?;
        Ok(f64::from_be_bytes(b.try_into().unwrap()))
    }
    fn name(&mut self, what: &str) -> Result<String, GmsError> {
        let n = self.u16(&format!("the length of {what}"))? as usize;
        Ok(String::from_utf8_lossy(self.take(n, what)?).into_owned())
    }
    fn offset(&self) -> u64 {
        self.base + self.at as u64
    }
}

/// A GMS file open for reading, frame by frame.
pub struct GmsReader<R> {
    r: R,
    header: Header,
    markers: Vec<MarkerChannel>,
    data_start: u64,
    frames: u64,
    next: u64,
    buf: Vec<u8>,
    values: Vec<f64>,
    warnings: Vec<String>,
    refused_params: u64,
}

impl GmsReader<io::BufReader<std::fs::File>> {
    pub fn open(path: &std::path::Path) -> Result<Self, GmsError> {
        let f = std::fs::File::open(path).map_err(|e| GmsError::Io(e).in_file(path))?;
        GmsReader::new(io::BufReader::with_capacity(1 << 16, f)).map_err(|e| e.in_file(path))
    }
}

impl<R: Read + Seek> GmsReader<R> {
    pub fn new(mut r: R) -> Result<Self, GmsError> {
        let len = r.seek(SeekFrom::End(0))?;
        r.seek(SeekFrom::Start(0))?;
        let mut head = [0u8; 12];
        let got = read_up_to(&mut r, &mut head)?;
        if got < 4 || &head[..4] != b"FORM" {
            return Err(GmsError::at(0, "'FORM' (a GMS file)", fourcc(&head[..got.min(4)])));
        }
        if got < 12 {
            return Err(GmsError::at(got as u64, "the FORM size and file type", "the end of the file"));
        }
        let form_size = u32::from_be_bytes(head[4..8].try_into().unwrap()) as u64;
        if &head[8..12] != b"GMS " && &head[8..12] != b"GSM " {
            return Err(GmsError::at(8, "the file type 'GMS ' (or 'GSM ')", fourcc(&head[8..12])));
        }
        let mut warnings = Vec::new();
        if form_size + 8 != len {
            warnings.push(format!(
                "the FORM chunk declares {} bytes but the file holds {len}: a recording stopped abruptly, or a file cut short",
                form_size + 8
            ));
        }
        let mut version = (0, 0);
        let mut scen: Option<(String, u32, f64, DataType, f64, u32)> = None;
        let mut units: Vec<Unit> = Vec::new();
        let mut fram: Option<(u64, u64)> = None;
        let mut pos = 12u64;
        while pos + 8 <= len {
            r.seek(SeekFrom::Start(pos))?;
            let mut h = [0u8; 8];
            r.read_exact(&mut h)?;
            let id = [h[0], h[1], h[2], h[3]];
            let size = u32::from_be_bytes(h[4..8].try_into().unwrap()) as u64;
            let body_at = pos + 8;
            if &id == b"FRAM" {
                fram = Some((body_at, size));
                break;
            }
            if body_at + size > len {
                return Err(GmsError::at(
                    pos + 4,
                    format!("a size that fits the file for the {} chunk", fourcc(&id)),
                    format!("{size} bytes, {} past the end", body_at + size - len),
                ));
            }
            let known: Option<&'static str> = match &id {
                b"VERS" => Some("VERS"),
                b"SCEN" => Some("SCEN"),
                b"UNIT" => Some("UNIT"),
                b"CHAN" => Some("CHAN"),
                _ => None,
            };
            if let Some(chunk) = known {
                let mut raw = vec![0u8; size as usize];
                r.read_exact(&mut raw)?;
                let mut b = Body { b: &raw, at: 0, base: body_at, chunk };
                match chunk {
                    "VERS" => version = (b.u16("versNum")?, b.u16("subVersNum")?),
                    "SCEN" => {
                        let name = b.name("the scene name")?;
                        let nb = b.u32("nbFrame")?;
                        let freq = b.f64("freq")?;
                        let at = b.offset();
                        let dt = b.u16("dataType")?;
                        let dt = DataType::from_code(dt).ok_or_else(|| {
                            GmsError::at(at, "dataType 1 (float32), 2 (float64) or 3 (int32)", dt.to_string())
                        })?;
                        let scale = b.f64("scale")?;
                        let block = b.u32("blockSize")?;
                        if !(freq > 0.0 && freq.is_finite()) {
                            return Err(GmsError::at(
                                body_at + 2 + name.len() as u64 + 4,
                                "a positive freq",
                                freq.to_string(),
                            ));
                        }
                        scen = Some((name, nb, freq, dt, scale, block));
                    }
                    "UNIT" => units.push(Unit { name: b.name("the unit name")?, channels: Vec::new() }),
                    _ => {
                        let name = b.name("the channel name")?;
                        let at = b.offset();
                        let d = b.u16("dimension")?;
                        let dimension = Dimension::from_code(d)
                            .ok_or_else(|| GmsError::at(at, "a dimension from 0 (0D) to 7 (xyz)", d.to_string()))?;
                        let at = b.offset();
                        let k = b.u16("type")?;
                        let kind = match k {
                            0 => ChannelKind::Position,
                            1 => ChannelKind::Force,
                            _ => {
                                return Err(GmsError::at(at, "a channel type 0 (position) or 1 (force)", k.to_string()))
                            }
                        };
                        if units.is_empty() {
                            // tolerated: a channel before any unit gets an unnamed one
                            units.push(Unit { name: String::new(), channels: Vec::new() });
                        }
                        units.last_mut().unwrap().channels.push(Channel { name, dimension, kind });
                    }
                }
            }
            pos = body_at + size;
            if size % 2 == 1 && pos < len {
                // IFF pads odd chunks with a zero byte; chunk ids never start with 0
                let mut p = [0u8; 1];
                r.seek(SeekFrom::Start(pos))?;
                r.read_exact(&mut p)?;
                if p[0] == 0 {
                    pos += 1;
                }
            }
        }
        let (name, nb, freq, data_type, scale, block_size) = scen
            .ok_or_else(|| GmsError::at(pos.min(len), "a SCEN chunk (the scene header)", "none before the frames"))?;
        let header = Header { version, name, frames: nb, freq, data_type, scale, block_size, units };
        let frame_bytes = header.frame_bytes() as u64;
        let frames = match fram {
            None => {
                warnings.push("no FRAM chunk: the file holds no frames".into());
                0
            }
            Some((start, declared)) => {
                let avail = len.saturating_sub(start);
                let bytes = if declared > avail {
                    warnings.push(format!(
                        "the FRAM chunk declares {declared} bytes but only {avail} are in the file: reading its complete frames"
                    ));
                    avail
                } else if form_size + 8 < len && start + declared == form_size + 8 {
                    // the header was last written before more frames came: a recording stopped abruptly
                    avail
                } else {
                    declared
                };
                if frame_bytes == 0 {
                    nb as u64
                } else {
                    if bytes % frame_bytes != 0 {
                        warnings.push(format!(
                            "the last frame is incomplete ({} of {frame_bytes} bytes) and is left out",
                            bytes % frame_bytes
                        ));
                    }
                    bytes / frame_bytes
                }
            }
        };
        if frames != nb as u64 && warnings.is_empty() {
            warnings.push(format!("SCEN says {nb} frames, the FRAM chunk holds {frames}: using {frames}"));
        }
        let markers = header.markers();
        Ok(GmsReader {
            r,
            data_start: fram.map_or(len, |f| f.0),
            frames,
            next: u64::MAX,
            buf: vec![0; frame_bytes as usize],
            values: Vec::new(),
            markers,
            header,
            warnings,
            refused_params: 0,
        })
    }

    pub fn header(&self) -> &Header {
        &self.header
    }
    pub fn marker_channels(&self) -> &[MarkerChannel] {
        &self.markers
    }
    /// Complete frames in the file.
    pub fn frame_count(&self) -> u64 {
        self.frames
    }
    /// What the reader tolerated.
    /// Markers whose parameter tracks held a value out of range (their
    /// positions were read, their parameters left to the model).
    pub fn refused_parameters(&self) -> u64 {
        self.refused_params
    }

    pub fn warnings(&self) -> &[String] {
        &self.warnings
    }

    /// Every track of frame `i`, scaled.
    pub fn read_tracks(&mut self, i: u64) -> Result<&[f64], GmsError> {
        if i >= self.frames {
            return Err(GmsError::at(self.data_start, format!("a frame index below {}", self.frames), i.to_string()));
        }
        let fb = self.buf.len() as u64;
        if self.next != i {
            self.r.seek(SeekFrom::Start(self.data_start + i * fb))?;
        }
        self.r.read_exact(&mut self.buf)?;
        self.next = i + 1;
        let s = self.header.scale;
        self.values.clear();
        match self.header.data_type {
            DataType::Float32 => self
                .values
                .extend(self.buf.chunks_exact(4).map(|c| f32::from_be_bytes(c.try_into().unwrap()) as f64 * s)),
            DataType::Int32 => self
                .values
                .extend(self.buf.chunks_exact(4).map(|c| i32::from_be_bytes(c.try_into().unwrap()) as f64 * s)),
            DataType::Float64 => {
                self.values.extend(self.buf.chunks_exact(8).map(|c| f64::from_be_bytes(c.try_into().unwrap()) * s))
            }
        }
        Ok(&self.values)
    }

    /// The markers of frame `i` (into `out`, cleared first). A marker whose
    /// position is not finite in that frame is absent from it (that is how
    /// phyxel records a marker that vanished).
    pub fn read_markers(&mut self, i: u64, out: &mut Vec<Marker>) -> Result<(), GmsError> {
        out.clear();
        self.read_tracks(i)?;
        for m in &self.markers {
            let v = &self.values[m.track..];
            let (x, y) = (v[0] as f32, v[1] as f32);
            let mut marker =
                if m.three_d { Marker::new_3d(m.id, x, y, v[2] as f32) } else { Marker::new_2d(m.id, x, y) };
            if x.is_finite() && y.is_finite() && marker.z.is_none_or(f32::is_finite) {
                // a parameter track's NaN is "not given": the model's value
                let mut p = MarkerParams::default();
                for (k, t) in m.params.iter().enumerate() {
                    if let Some(&v) = t.map(|t| &self.values[t]).filter(|v| !v.is_nan()) {
                        p.set(MarkerParams::NAMES[k], Some(v));
                    }
                }
                match p.validate() {
                    Ok(()) => p.fill(&mut marker),
                    Err(e) => {
                        // the position stands; the out-of-range values take the model's
                        if self.refused_params == 0 {
                            tracing::warn!(
                                "frame {i}, marker {} (`{}`): {e}; the model's values are used",
                                m.id,
                                m.name
                            );
                        }
                        self.refused_params += 1;
                    }
                }
                out.push(marker);
            }
        }
        Ok(())
    }
}

fn read_up_to(r: &mut impl Read, buf: &mut [u8]) -> io::Result<usize> {
    let mut n = 0;
    while n < buf.len() {
        match r.read(&mut buf[n..])? {
            0 => break,
            k => n += k,
        }
    }
    Ok(n)
}

/// Writes a GMS file frame by frame. The sizes and the frame count are
/// patched in at every [`GmsWriter::sync`], so a file whose writer is killed
/// is valid up to its last synced frame, and readable (with a warning) up to
/// its last complete one.
pub struct GmsWriter<W: Write + Seek> {
    w: W,
    tracks: usize,
    frames: u32,
    nb_frame_at: u64,
    freq_at: u64,
    fram_at: u64,
    freq: f64,
    buf: Vec<u8>,
}

fn chunk(out: &mut Vec<u8>, id: &[u8; 4], body: &[u8]) {
    out.extend_from_slice(id);
    out.extend_from_slice(&(body.len() as u32).to_be_bytes());
    out.extend_from_slice(body);
    if body.len() % 2 == 1 {
        out.push(0); // IFF-85 pad, not counted in the size
    }
}

fn name_bytes(out: &mut Vec<u8>, name: &str) {
    let b = &name.as_bytes()[..name.len().min(u16::MAX as usize)];
    out.extend_from_slice(&(b.len() as u16).to_be_bytes());
    out.extend_from_slice(b);
}

impl<W: Write + Seek> GmsWriter<W> {
    /// Start a file: its header, then an empty FRAM chunk. Values are written
    /// as float32 with scale 1.
    pub fn new(mut w: W, header: &Header) -> io::Result<GmsWriter<W>> {
        let mut h = Vec::new();
        h.extend_from_slice(b"FORM");
        h.extend_from_slice(&0u32.to_be_bytes());
        h.extend_from_slice(b"GMS ");
        let mut vers = Vec::new();
        vers.extend(header.version.0.to_be_bytes());
        vers.extend(header.version.1.to_be_bytes());
        chunk(&mut h, b"VERS", &vers);
        let mut scen = Vec::new();
        name_bytes(&mut scen, &header.name);
        let nb_frame_at = (h.len() + 8 + scen.len()) as u64;
        scen.extend(0u32.to_be_bytes());
        let freq_at = (h.len() + 8 + scen.len()) as u64;
        scen.extend(header.freq.to_be_bytes());
        scen.extend((DataType::Float32 as u16).to_be_bytes());
        scen.extend(1.0f64.to_be_bytes());
        scen.extend(0u32.to_be_bytes());
        chunk(&mut h, b"SCEN", &scen);
        for u in &header.units {
            let mut b = Vec::new();
            name_bytes(&mut b, &u.name);
            chunk(&mut h, b"UNIT", &b);
            for c in &u.channels {
                let mut b = Vec::new();
                name_bytes(&mut b, &c.name);
                b.extend((c.dimension as u16).to_be_bytes());
                b.extend((c.kind as u16).to_be_bytes());
                chunk(&mut h, b"CHAN", &b);
            }
        }
        let fram_at = h.len() as u64;
        chunk(&mut h, b"FRAM", &[]);
        w.write_all(&h)?;
        let mut g = GmsWriter {
            w,
            tracks: header.tracks(),
            frames: 0,
            nb_frame_at,
            freq_at,
            fram_at,
            freq: header.freq,
            buf: Vec::new(),
        };
        g.sync()?;
        Ok(g)
    }

    /// Append one frame: every track, in declaration order.
    pub fn write_tracks(&mut self, values: &[f32]) -> io::Result<()> {
        assert_eq!(values.len(), self.tracks, "a GMS frame has one value per track");
        self.buf.clear();
        for v in values {
            self.buf.extend(v.to_be_bytes());
        }
        self.w.write_all(&self.buf)?;
        self.frames += 1;
        Ok(())
    }

    pub fn frames(&self) -> u32 {
        self.frames
    }

    /// Change the frequency written in the header (at the next sync).
    pub fn set_freq(&mut self, freq: f64) {
        self.freq = freq;
    }

    /// Patch the sizes, the frame count and the frequency into the header and flush.
    pub fn sync(&mut self) -> io::Result<()> {
        let fram_bytes = self.frames as u64 * self.tracks as u64 * 4;
        let end = self.fram_at + 8 + fram_bytes;
        let patch = |w: &mut W, at: u64, b: &[u8]| -> io::Result<()> {
            w.seek(SeekFrom::Start(at))?;
            w.write_all(b)
        };
        patch(&mut self.w, 4, &((end - 8) as u32).to_be_bytes())?;
        patch(&mut self.w, self.nb_frame_at, &self.frames.to_be_bytes())?;
        patch(&mut self.w, self.freq_at, &self.freq.to_be_bytes())?;
        patch(&mut self.w, self.fram_at + 4, &(fram_bytes as u32).to_be_bytes())?;
        self.w.seek(SeekFrom::Start(end))?;
        self.w.flush()
    }

    /// Hand the stream back as it stands, the header not brought up to
    /// date: what a writer killed now leaves behind.
    pub fn into_inner_unsynced(mut self) -> io::Result<W> {
        self.w.flush()?;
        Ok(self.w)
    }

    /// Sync and hand the stream back. (FRAM's size is a multiple of 4, so no pad is needed.)
    pub fn finish(mut self) -> io::Result<W> {
        self.sync()?;
        Ok(self.w)
    }
}
