//! Motion files as marker sources: frames at known times (a GMS file's
//! frequency, a CSV file's `t` column), held or interpolated between, read
//! one frame at a time so a file of any size plays in constant memory.

use std::path::Path;

use phyxel::markers::csv::CsvMotion;
use phyxel::markers::MarkerSource;
use phyxel::Marker;

use super::Timing;
use crate::wire::gms::{GmsError, GmsReader};

/// Frames with times, read by index.
pub trait FrameStore: Send {
    fn frame_count(&self) -> u64;
    /// Time of frame `i` (seconds).
    fn frame_time(&self, i: u64) -> f64;
    /// The last frame at or before `t`, if `t` is not before the first.
    fn frame_at(&self, t: f64) -> Option<u64>;
    fn read(&mut self, i: u64, out: &mut Vec<Marker>) -> Result<(), String>;
    /// Frames per second, if the format fixes it.
    fn rate(&self) -> Option<f64> {
        None
    }
    /// Whether positions carry a height.
    fn is_3d(&self) -> bool;
}

impl FrameStore for CsvMotion {
    fn frame_count(&self) -> u64 {
        self.frames().len() as u64
    }
    fn frame_time(&self, i: u64) -> f64 {
        self.frames()[i as usize].0
    }
    fn frame_at(&self, t: f64) -> Option<u64> {
        let k = self.frames().partition_point(|f| f.0 <= t);
        (k > 0).then(|| k as u64 - 1)
    }
    fn read(&mut self, i: u64, out: &mut Vec<Marker>) -> Result<(), String> {
        out.clear();
        out.extend_from_slice(&self.frames()[i as usize].1);
        Ok(())
    }
    fn is_3d(&self) -> bool {
        self.frames().iter().flat_map(|f| &f.1).any(|m| m.z.is_some())
    }
}

impl<R: std::io::Read + std::io::Seek + Send> FrameStore for GmsReader<R> {
    fn frame_count(&self) -> u64 {
        GmsReader::frame_count(self)
    }
    fn frame_time(&self, i: u64) -> f64 {
        i as f64 / self.header().freq
    }
    fn frame_at(&self, t: f64) -> Option<u64> {
        (t >= 0.0 && self.frame_count() > 0)
            .then(|| ((t * self.header().freq + 1e-9).floor() as u64).min(self.frame_count() - 1))
    }
    fn read(&mut self, i: u64, out: &mut Vec<Marker>) -> Result<(), String> {
        self.read_markers(i, out).map_err(|e| e.to_string())
    }
    fn rate(&self) -> Option<f64> {
        Some(self.header().freq)
    }
    fn is_3d(&self) -> bool {
        self.marker_channels().iter().any(|m| m.three_d)
    }
}

#[derive(Debug, thiserror::Error)]
pub enum OpenError {
    #[error(transparent)]
    Gms(#[from] GmsError),
    #[error(transparent)]
    Csv(#[from] phyxel::markers::csv::CsvError),
    #[error("{0}: a motion file must end in .gms or .csv")]
    Extension(String),
}

/// Open a motion file by its extension (`.gms` or `.csv`); GMS warnings
/// (what the tolerant reader accepted) are logged.
pub fn open_motion(path: &Path) -> Result<Box<dyn FrameStore>, OpenError> {
    match path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase).as_deref() {
        Some("gms") => {
            let r = GmsReader::open(path)?;
            for w in r.warnings() {
                tracing::warn!("{}: {w}", path.display());
            }
            Ok(Box::new(r))
        }
        Some("csv") => Ok(Box::new(CsvMotion::from_file(path)?)),
        _ => Err(OpenError::Extension(path.display().to_string())),
    }
}

/// A motion file played at simulation time.
pub struct Playback {
    store: Box<dyn FrameStore>,
    timing: Timing,
    looped: bool,
    a: Option<(u64, Vec<Marker>)>,
    b: Option<(u64, Vec<Marker>)>,
    failed: bool,
}

impl Playback {
    pub fn new(store: Box<dyn FrameStore>, timing: Timing, looped: bool) -> Playback {
        Playback { store, timing, looped, a: None, b: None, failed: false }
    }

    /// Length in seconds (the last frame's time).
    pub fn duration(&self) -> f64 {
        match self.store.frame_count() {
            0 => 0.0,
            n => self.store.frame_time(n - 1),
        }
    }

    fn load(&mut self, slot_b: bool, i: u64) {
        let slot = if slot_b { &mut self.b } else { &mut self.a };
        if slot.as_ref().is_some_and(|s| s.0 == i) {
            return;
        }
        let mut v = slot.take().map(|s| s.1).unwrap_or_default();
        if let Err(e) = self.store.read(i, &mut v) {
            // keep playing what was read; say it once
            if !self.failed {
                tracing::warn!("motion file: frame {i}: {e}; holding the last frame read");
                self.failed = true;
            }
            return;
        }
        // sorted by id once, so interpolation is one merge
        v.sort_by_key(|m| m.id);
        let slot = if slot_b { &mut self.b } else { &mut self.a };
        *slot = Some((i, v));
    }
}

impl MarkerSource for Playback {
    fn markers_at(&mut self, t: f64, out: &mut Vec<Marker>) {
        out.clear();
        let n = self.store.frame_count();
        if n == 0 {
            return;
        }
        let mut t = t;
        let d = self.duration();
        if self.looped && t > d {
            // the period is one frame interval longer than the last frame's time
            let period = d + if n > 1 { d / (n - 1) as f64 } else { 1.0 };
            t %= period.max(1e-9);
        }
        let Some(i) = self.store.frame_at(t) else { return };
        if self.a.as_ref().is_some_and(|a| a.0 + 1 == i) && self.b.as_ref().is_some_and(|b| b.0 == i) {
            // moving on by one frame: reuse the frame already read
            std::mem::swap(&mut self.a, &mut self.b);
        }
        self.load(false, i);
        match self.timing {
            Timing::Interpolate if i + 1 < n => {
                self.load(true, i + 1);
                let (ta, tb) = (self.store.frame_time(i), self.store.frame_time(i + 1));
                let alpha = if tb > ta { ((t - ta) / (tb - ta)) as f32 } else { 0.0 };
                if let (Some(a), Some(b)) = (&self.a, &self.b) {
                    return super::interpolate(&a.1, &b.1, alpha.clamp(0.0, 1.0), out);
                }
                if let Some(a) = &self.a {
                    out.extend_from_slice(&a.1);
                }
            }
            _ => {
                if let Some(a) = &self.a {
                    out.extend_from_slice(&a.1);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wire::gms::{GmsWriter, Header};
    use std::io::Cursor;

    fn file() -> Box<dyn FrameStore> {
        let names = vec!["a".to_string()];
        let mut w = GmsWriter::new(Cursor::new(Vec::new()), &Header::for_markers("t", 10.0, &names, false)).unwrap();
        w.write_tracks(&[0.0, 0.0]).unwrap();
        w.write_tracks(&[1.0, 2.0]).unwrap();
        Box::new(GmsReader::new(Cursor::new(w.finish().unwrap().into_inner())).unwrap())
    }

    #[test]
    fn hold_and_interpolate_at_simulation_time() {
        let mut out = Vec::new();
        let mut hold = Playback::new(file(), Timing::Hold, false);
        hold.markers_at(0.05, &mut out);
        assert_eq!(out, vec![Marker::new_2d(0, 0.0, 0.0)]);
        hold.markers_at(0.5, &mut out);
        assert_eq!(out, vec![Marker::new_2d(0, 1.0, 2.0)], "the last frame is held");
        let mut lerp = Playback::new(file(), Timing::Interpolate, false);
        lerp.markers_at(0.025, &mut out);
        assert_eq!(out, vec![Marker::new_2d(0, 0.25, 0.5)]);
        let mut looped = Playback::new(file(), Timing::Hold, true);
        looped.markers_at(0.21, &mut out); // period 0.2 s: back to frame 0
        assert_eq!(out, vec![Marker::new_2d(0, 0.0, 0.0)]);
    }
}
