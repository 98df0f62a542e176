//! Recording the frames a source receives into a GMS file. The file is
//! created when the recorder is (so an unwritable path fails at once); its
//! header is written at the first frame, which fixes 2D or 3D and the
//! channel count, and synced several times a second, so a recording cut
//! short is a valid file up to its last complete frame. A recording that
//! got no frame is still a valid file, of no frames.
//!
//! A GMS file has a fixed set of channels, a network source does not: each
//! channel is a *slot* that holds one marker id while it lives. A marker
//! that vanishes frees its slot (from the next frame on; its positions are
//! written as NaN meanwhile, which the reader takes as "absent"). A new id
//! takes a free slot; when none is free it is not recorded, and counted.
//!
//! When the first frame's markers carry their own parameters (radius,
//! stiffness, viscosity, flattening), every slot gets a parameter track
//! each (`slot k/radius`, …; NaN where a marker sends none). Parameters
//! that arrive later in a file without such tracks are counted.

use std::collections::HashMap;
use std::fs::File;
use std::io::{self, BufWriter};
use std::path::Path;
use std::time::{Duration, Instant};

use phyxel::Marker;

use crate::wire::gms::{GmsWriter, Header};

/// How often the header is brought up to date.
pub const SYNC_EVERY: Duration = Duration::from_millis(250);

pub struct Recorder {
    path: std::path::PathBuf,
    min_slots: usize,
    rate: Option<f64>,
    /// The created file, until the first frame writes its header.
    created: Option<File>,
    file: Option<Open>,
    /// Ids that found no slot (counted once per frame each).
    pub unrecorded: u64,
    /// Markers whose own parameters the file had no tracks for.
    pub unrecorded_params: u64,
    /// Write parameter tracks whatever the first frame carries.
    always_params: bool,
}

struct Open {
    w: GmsWriter<BufWriter<File>>,
    three_d: bool,
    params: bool,
    slot_of: HashMap<u32, usize>,
    ids: Vec<Option<u32>>,
    free: Vec<usize>,
    freed: Vec<usize>,
    values: Vec<f32>,
    first: Instant,
    last: Instant,
    synced: Instant,
    dirty: bool,
}

impl Recorder {
    /// `slots`: channels to reserve (at least the first frame's marker
    /// count); `rate`: the frequency to write, else measured from arrivals.
    pub fn new(path: &Path, slots: usize, rate: Option<f64>) -> io::Result<Recorder> {
        let created = File::create(path)
            .map_err(|e| io::Error::new(e.kind(), format!("cannot create {}: {e}", path.display())))?;
        Ok(Recorder {
            path: path.to_path_buf(),
            min_slots: slots,
            rate,
            created: Some(created),
            file: None,
            unrecorded: 0,
            unrecorded_params: 0,
            always_params: false,
        })
    }

    /// Give every slot its parameter tracks even when the first frame
    /// carries no parameters (a source that sends them only later).
    pub fn with_parameters(mut self, always: bool) -> Recorder {
        self.always_params = always;
        self
    }

    pub fn frames(&self) -> u32 {
        self.file.as_ref().map_or(0, |f| f.w.frames())
    }

    /// Write the header: `three_d` and the channel count are fixed from here on.
    fn open(&mut self, three_d: bool, params: bool, markers: usize, at: Instant) -> io::Result<()> {
        let n = self.min_slots.max(markers).max(1);
        let names: Vec<String> = (0..n).map(|k| format!("slot {k}")).collect();
        let mut scene = Header::for_markers("phyxel recording", self.rate.unwrap_or(1000.0), &names, three_d);
        let params = params || self.always_params;
        if params {
            scene = scene.with_parameters();
        }
        let f = match self.created.take() {
            Some(f) => f,
            None => File::create(&self.path)
                .map_err(|e| io::Error::new(e.kind(), format!("cannot create {}: {e}", self.path.display())))?,
        };
        let w = GmsWriter::new(BufWriter::with_capacity(1 << 16, f), &scene)
            .map_err(|e| io::Error::new(e.kind(), format!("cannot write {}: {e}", self.path.display())))?;
        self.file = Some(Open {
            w,
            three_d,
            params,
            slot_of: HashMap::new(),
            ids: vec![None; n],
            free: (0..n).rev().collect(),
            freed: Vec::new(),
            values: Vec::new(),
            first: at,
            last: at,
            synced: Instant::now(),
            dirty: false,
        });
        Ok(())
    }

    pub fn push(&mut self, markers: &[Marker], at: Instant) -> io::Result<()> {
        if self.file.is_none() {
            let three_d = markers.iter().any(|m| m.z.is_some());
            self.open(three_d, markers.iter().any(Marker::has_params), markers.len(), at)?;
        }
        let f = self.file.as_mut().unwrap();
        // slots freed by the previous frame become free now
        f.free.append(&mut f.freed);
        let present: std::collections::HashSet<u32> = markers.iter().map(|m| m.id).collect();
        for (slot, id) in f.ids.iter_mut().enumerate() {
            if let Some(i) = *id {
                if !present.contains(&i) {
                    f.slot_of.remove(&i);
                    *id = None;
                    f.freed.push(slot);
                }
            }
        }
        let dims = if f.three_d { 3 } else { 2 };
        let words = dims + if f.params { 4 } else { 0 };
        f.values.clear();
        f.values.resize(f.ids.len() * words, f32::NAN);
        for m in markers {
            let slot = match f.slot_of.get(&m.id) {
                Some(&s) => s,
                None => match f.free.pop() {
                    Some(s) => {
                        f.slot_of.insert(m.id, s);
                        f.ids[s] = Some(m.id);
                        s
                    }
                    None => {
                        self.unrecorded += 1;
                        continue;
                    }
                },
            };
            let v = &mut f.values[slot * words..];
            v[0] = m.x;
            v[1] = m.y;
            if dims == 3 {
                v[2] = m.z.unwrap_or(0.0);
            }
            if f.params {
                let p = m.params();
                for (k, n) in phyxel::markers::MarkerParams::NAMES.iter().enumerate() {
                    v[dims + k] = p.get(n).map_or(f32::NAN, |x| x as f32);
                }
            } else if m.has_params() {
                self.unrecorded_params += 1;
            }
        }
        f.w.write_tracks(&f.values)?;
        f.last = at;
        f.dirty = true;
        if f.synced.elapsed() >= SYNC_EVERY {
            self.sync()?;
        }
        Ok(())
    }

    /// Call when no frame came for a while: brings the file on disk up to
    /// date, so even a kill −9 between bursts loses nothing.
    pub fn idle(&mut self) -> io::Result<()> {
        match &self.file {
            Some(f) if f.dirty => self.sync(),
            _ => Ok(()),
        }
    }

    fn sync(&mut self) -> io::Result<()> {
        let rate = self.rate;
        if let Some(f) = &mut self.file {
            let n = f.w.frames();
            let span = f.last.duration_since(f.first).as_secs_f64();
            let freq = rate.unwrap_or(if n > 1 && span > 0.0 { (n - 1) as f64 / span } else { 1000.0 });
            f.w.set_freq(freq);
            f.w.sync()?;
            f.synced = Instant::now();
            f.dirty = false;
        }
        Ok(())
    }

    /// Write the final header. Returns the frames written.
    pub fn finish(mut self) -> io::Result<u32> {
        if self.file.is_none() {
            // no frame came: a valid file of no frames, not an empty one
            self.open(false, false, 0, Instant::now())?;
        }
        self.sync()?;
        let n = self.frames();
        if let Some(f) = self.file.take() {
            f.w.finish()?;
        }
        Ok(n)
    }
}
