//! What a session writes while it runs: deformation frames every K steps,
//! the markers of every step as a GMS take, and the markers each step took
//! as CSV rows (a row set whenever they change). Each is opened — and so
//! checked — when asked for, before a step is taken.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::Instant;

use phyxel::markers::csv;
use phyxel::output::{FrameFormat, FrameWriter};
use phyxel::Marker;
use phyxel_io::record::Recorder;

/// Deformation frames every `every` steps into a folder.
pub struct HeightsRecording {
    pub(crate) writer: FrameWriter,
    pub(crate) every: u64,
    pub(crate) written: u64,
    pub(crate) dir: PathBuf,
}

impl HeightsRecording {
    /// Frames named after `name` (the model's) in `dir`, in `format`.
    pub fn open(
        dir: &Path,
        format: FrameFormat,
        grid: [usize; 2],
        name: &str,
        every: u64,
    ) -> anyhow::Result<HeightsRecording> {
        let writer = FrameWriter::new(dir, format, grid[0], grid[1], name)
            .map_err(|e| anyhow::anyhow!("cannot record into {}: {e}", dir.display()))?;
        Ok(HeightsRecording { writer: writer.keep_previews(false), every: every.max(1), written: 0, dir: dir.into() })
    }

    /// The frame writer, to set its colour map or range.
    pub fn writer(self, f: impl FnOnce(FrameWriter) -> FrameWriter) -> HeightsRecording {
        HeightsRecording { writer: f(self.writer), ..self }
    }

    pub fn every(&self) -> u64 {
        self.every
    }

    /// Frames written so far.
    pub fn written(&self) -> u64 {
        self.written
    }

    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The previews kept so far as an animated GIF in the folder (see
    /// [`FrameWriter::keep_previews`]); its path, if there were any.
    pub fn write_animation(&self, name: &str, fps: u32) -> anyhow::Result<Option<PathBuf>> {
        self.writer.write_animation(name, fps)
    }
}

/// The markers each step took, as CSV `t,id,x,y[,z]…` rows whenever they change.
pub struct MarkerLog {
    out: BufWriter<File>,
    logged: Vec<Marker>,
    path: PathBuf,
}

impl MarkerLog {
    pub fn create(path: &Path) -> anyhow::Result<MarkerLog> {
        let f = File::create(path).map_err(|e| anyhow::anyhow!("cannot create {}: {e}", path.display()))?;
        let mut out = BufWriter::new(f);
        writeln!(out, "{}", csv::FULL_HEADER)?;
        Ok(MarkerLog { out, logged: Vec::new(), path: path.into() })
    }

    /// The markers of the step at time `t`: a row set if they changed (an
    /// emptied set, 2D/3D mixes and every per-marker parameter included, so
    /// a replay takes what the run took).
    fn push(&mut self, t: f64, markers: &[Marker]) -> std::io::Result<()> {
        if markers == self.logged.as_slice() {
            return Ok(());
        }
        if markers.is_empty() {
            writeln!(self.out, "{}", csv::empty_row(t))?;
        }
        for m in markers {
            writeln!(self.out, "{}", csv::full_row(t, m))?;
        }
        self.logged.clear();
        self.logged.extend_from_slice(markers);
        Ok(())
    }
}

/// The recordings of a session.
#[derive(Default)]
pub struct Recording {
    pub(crate) heights: Option<HeightsRecording>,
    pub(crate) markers: Option<Recorder>,
    pub(crate) log: Option<MarkerLog>,
}

/// How many of each a session wrote.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Written {
    pub height_frames: u64,
    pub marker_frames: u32,
}

impl Recording {
    pub fn written(&self) -> Written {
        Written {
            height_frames: self.heights.as_ref().map_or(0, |h| h.written),
            marker_frames: self.markers.as_ref().map_or(0, |r| r.frames()),
        }
    }

    /// Steps from `done` to the next heights frame (a batch ends there).
    pub(crate) fn steps_to_frame(&self, done: u64) -> Option<u64> {
        self.heights.as_ref().map(|h| h.every - done % h.every)
    }

    /// The markers of steps `t0`, `t0 + 1`, … just taken.
    pub(crate) fn markers(&mut self, frames: &[Vec<Marker>], t0: u64, dt: f64) -> Result<(), String> {
        if let Some(rec) = &mut self.markers {
            let now = Instant::now();
            for f in frames {
                if let Err(e) = rec.push(f, now) {
                    self.markers = None;
                    return Err(format!("recording the markers: {e}"));
                }
            }
        }
        if let Some(log) = &mut self.log {
            for (s, f) in frames.iter().enumerate() {
                if let Err(e) = log.push((t0 + s as u64) as f64 * dt, f) {
                    let p = log.path.display().to_string();
                    self.log = None;
                    return Err(format!("writing {p}: {e}"));
                }
            }
        }
        Ok(())
    }

    /// Whether step `done` is one a heights frame is written at.
    pub(crate) fn frame_due(&self, done: u64) -> bool {
        self.heights.as_ref().is_some_and(|h| done % h.every == 0)
    }

    pub(crate) fn write_heights(&mut self, u: &[f32], done: u64, time: f64) -> Result<(), String> {
        if let Some(h) = &mut self.heights {
            match h.writer.write(u, done, time) {
                Ok(_) => h.written += 1,
                Err(e) => {
                    let dir = h.dir.display().to_string();
                    self.heights = None;
                    return Err(format!("recording the heights into {dir}: {e}"));
                }
            }
        }
        Ok(())
    }

    /// Close what is open: the GMS take's header is completed, the CSV flushed.
    pub(crate) fn finish(&mut self) -> Result<(), String> {
        let mut err = None;
        if let Some(r) = self.markers.take() {
            if let Err(e) = r.finish() {
                err = Some(format!("the marker recording did not close: {e}"));
            }
        }
        if let Some(mut l) = self.log.take() {
            if let Err(e) = l.out.flush() {
                err = Some(format!("writing {}: {e}", l.path.display()));
            }
        }
        self.heights = None;
        err.map_or(Ok(()), Err)
    }
}

/// The steps a video's frames show: frame k at k·`frame_dt` seconds of
/// model time after the step it starts at, the nearest step — the rule of
/// [`Session::advance_to`](crate::Session::advance_to), so a video recorded
/// in the app and one rendered by `phyxel render` show the same steps, and
/// a frame interval that is no whole number of steps does not drift.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VideoClock {
    pub start: u64,
    /// Model seconds between two frames (1/fps, or a time-lapse's interval).
    pub frame_dt: f64,
    /// The model's time step.
    pub dt: f64,
    /// Frames in the video.
    pub frames: u64,
}

impl VideoClock {
    /// `seconds` of model time at `fps`, from step `start`.
    pub fn new(start: u64, fps: f64, seconds: f64, dt: f64) -> VideoClock {
        VideoClock { start, frame_dt: 1.0 / fps, dt, frames: (seconds * fps).round().max(1.0) as u64 }
    }

    /// The step frame `k` shows.
    pub fn step_of(&self, k: u64) -> u64 {
        self.start + (k as f64 * self.frame_dt / self.dt).round() as u64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_video_clock_does_not_drift() {
        // 30 fps at 1 ms a step: 33.3 steps a frame
        let c = VideoClock::new(500, 30.0, 10.0, 1e-3);
        assert_eq!(c.frames, 300);
        assert_eq!(c.step_of(0), 500, "the first frame is the present state");
        assert_eq!(c.step_of(1), 533);
        assert_eq!(c.step_of(2), 567);
        assert_eq!(c.step_of(300), 10_500, "10 s later, exactly");
        assert_eq!(VideoClock::new(0, 30.0, 0.0, 1e-3).frames, 1, "at least one frame");
    }
}
