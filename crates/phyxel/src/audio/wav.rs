//! Listening points to a WAV file (the `hound` crate): 16- or 24-bit PCM or
//! 32-bit float, written as the samples come. A run writes the same bytes
//! every time (the kernels give the same bits on every thread count and
//! instruction set, and the samples are rounded one way).

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

/// How samples are stored.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SampleFormat {
    /// 16-bit PCM: a sample of 1.0 is full scale; beyond ±1 it is clipped (and counted).
    #[default]
    Pcm16,
    /// 24-bit PCM, clipped likewise.
    Pcm24,
    /// 32-bit float: the samples as they are, never clipped.
    Float,
}

impl std::str::FromStr for SampleFormat {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "16" | "pcm16" => Ok(SampleFormat::Pcm16),
            "24" | "pcm24" => Ok(SampleFormat::Pcm24),
            "float" | "f32" | "32f" => Ok(SampleFormat::Float),
            _ => Err(format!("`{s}` is not a WAV sample format: 16, 24 or float")),
        }
    }
}

/// A WAV file being written.
pub struct WavWriter {
    path: PathBuf,
    writer: hound::WavWriter<BufWriter<File>>,
    format: SampleFormat,
    channels: usize,
    frames: u64,
    clipped: u64,
    peak: f32,
}

/// What a finished file holds.
#[derive(Debug, Clone, PartialEq)]
pub struct WavSummary {
    pub path: PathBuf,
    pub frames: u64,
    pub rate: u32,
    /// Samples beyond full scale, clipped (PCM only).
    pub clipped: u64,
    /// The largest |sample| before clipping.
    pub peak: f32,
}

impl WavWriter {
    /// A new file of `channels` at `rate` Hz; `rate` must be a whole number
    /// of Hz (a WAV's rate is an integer), which the model's step sets.
    pub fn create(path: &Path, channels: usize, rate: f64, format: SampleFormat) -> Result<WavWriter, String> {
        let hz = rate.round();
        if !(hz >= 1.0 && hz <= u32::MAX as f64 && (rate - hz).abs() <= 1e-6 * rate) {
            return Err(format!(
                "{}: the model steps at {rate} Hz, and a WAV file needs a whole number of Hz (set `[time] rate`)",
                path.display()
            ));
        }
        let channels16 = u16::try_from(channels).map_err(|_| format!("{channels} channels"))?;
        let (bits, kind) = match format {
            SampleFormat::Pcm16 => (16, hound::SampleFormat::Int),
            SampleFormat::Pcm24 => (24, hound::SampleFormat::Int),
            SampleFormat::Float => (32, hound::SampleFormat::Float),
        };
        let spec =
            hound::WavSpec { channels: channels16, sample_rate: hz as u32, bits_per_sample: bits, sample_format: kind };
        let writer = hound::WavWriter::create(path, spec).map_err(|e| format!("{}: {e}", path.display()))?;
        Ok(WavWriter { path: path.to_path_buf(), writer, format, channels, frames: 0, clipped: 0, peak: 0.0 })
    }

    /// Append interleaved frames (a whole number of them).
    pub fn write(&mut self, samples: &[f32]) -> Result<(), String> {
        debug_assert_eq!(samples.len() % self.channels, 0);
        let err = |e: hound::Error| format!("{}: {e}", self.path.display());
        for &s in samples {
            self.peak = self.peak.max(s.abs());
            match self.format {
                SampleFormat::Float => self.writer.write_sample(s).map_err(err)?,
                SampleFormat::Pcm16 | SampleFormat::Pcm24 => {
                    let full = if self.format == SampleFormat::Pcm16 { 32767.0 } else { 8_388_607.0 };
                    let v = s as f64 * full;
                    // a NaN is silence; beyond full scale is clipped and counted
                    let c = if v.is_nan() { 0.0 } else { v.clamp(-full, full) };
                    self.clipped += (c != v && !v.is_nan()) as u64;
                    self.writer.write_sample(c.round() as i32).map_err(err)?;
                }
            }
        }
        self.frames += (samples.len() / self.channels) as u64;
        Ok(())
    }

    pub fn frames(&self) -> u64 {
        self.frames
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Write the header's lengths and close the file.
    pub fn finish(self) -> Result<WavSummary, String> {
        let rate = self.writer.spec().sample_rate;
        let (path, frames, clipped, peak) = (self.path.clone(), self.frames, self.clipped, self.peak);
        self.writer.finalize().map_err(|e| format!("{}: {e}", path.display()))?;
        Ok(WavSummary { path, frames, rate, clipped, peak })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_wav_reads_back_as_written_and_clips_counted() {
        let dir = std::env::temp_dir().join(format!("phyxel-wav-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        for format in [SampleFormat::Pcm16, SampleFormat::Pcm24, SampleFormat::Float] {
            let path = dir.join(format!("{format:?}.wav"));
            let mut w = WavWriter::create(&path, 2, 48000.0, format).unwrap();
            w.write(&[0.5, -0.25, 1.5, -2.0]).unwrap();
            let s = w.finish().unwrap();
            assert_eq!((s.frames, s.rate, s.peak), (2, 48000, 2.0));
            let r = hound::WavReader::open(&path).unwrap();
            assert_eq!((r.spec().channels, r.spec().sample_rate, r.len()), (2, 48000, 4));
            if format == SampleFormat::Float {
                assert_eq!(s.clipped, 0);
                let v: Vec<f32> = r.into_samples::<f32>().map(Result::unwrap).collect();
                assert_eq!(v, [0.5, -0.25, 1.5, -2.0]);
            } else {
                assert_eq!(s.clipped, 2);
                let full = if format == SampleFormat::Pcm16 { 32767 } else { 8_388_607 };
                let v: Vec<i32> = r.into_samples::<i32>().map(Result::unwrap).collect();
                assert_eq!(
                    v,
                    [(full as f64 * 0.5).round() as i32, (-(full as f64) * 0.25).round() as i32, full, -full]
                );
            }
        }
        let e = WavWriter::create(&dir.join("x.wav"), 1, 1000.5, SampleFormat::Pcm16).err().expect("refused");
        assert!(e.contains("whole number"), "{e}");
    }
}
