//! Listening points played live (docs/audio.md#live): the session pushes a
//! frame after every step into a lock-free ring (`rtrb`), the device's
//! callback takes what is there and never waits — short of frames it plays
//! silence for the rest and counts an underrun; more than a buffer behind,
//! it skips the oldest frames, so that the latency stays under two buffers.

use std::sync::atomic::{AtomicU64, Ordering::Relaxed};
use std::sync::Arc;

use phyxel_io::sound::{DeviceConfig, SoundDevice};

/// What live playback counts, shared with the device's thread.
#[derive(Debug, Default)]
pub struct PlaybackStats {
    /// Buffers the device played.
    pub buffers: AtomicU64,
    /// Buffers the ring could not fill (silence played for the rest).
    pub underruns: AtomicU64,
    /// Frames dropped because the ring was full (the simulation ran ahead).
    pub overruns: AtomicU64,
    /// Frames skipped to keep the latency down: after a stall the
    /// simulation catches up in a burst, and what it made beyond a buffer
    /// ahead would be heard late for good.
    pub skipped: AtomicU64,
    /// Frames waiting in the ring after the last buffer was taken, and the most seen.
    pub queued: AtomicU64,
    pub queued_peak: AtomicU64,
    /// The queued frames summed over every buffer (for the mean latency).
    pub queued_sum: AtomicU64,
}

/// Live playback of a session's listening points.
pub struct Playback {
    producer: rtrb::Producer<f32>,
    device: Box<dyn SoundDevice>,
    stats: Arc<PlaybackStats>,
    config: DeviceConfig,
}

impl Playback {
    /// Play on `device` at `rate` Hz, `channels`, `buffer_frames` a buffer;
    /// the ring holds a tenth of a second beyond the buffer.
    pub fn start(
        mut device: Box<dyn SoundDevice>,
        rate: f64,
        channels: usize,
        buffer_frames: u32,
    ) -> anyhow::Result<Playback> {
        let hz = rate.round();
        anyhow::ensure!(
            (rate - hz).abs() <= 1e-6 * rate && hz >= 1.0,
            "live sound needs a whole number of Hz, not {rate}"
        );
        let config = DeviceConfig { rate: hz as u32, channels: channels as u16, buffer_frames: buffer_frames.max(16) };
        let frames = config.buffer_frames as usize + (hz as usize / 10);
        let (producer, mut consumer) = rtrb::RingBuffer::<f32>::new(frames * channels);
        let stats = Arc::new(PlaybackStats::default());
        let s = stats.clone();
        device
            .start(
                config,
                Box::new(move |out: &mut [f32]| {
                    // at most a buffer waits behind this one: older frames go
                    let ahead = consumer.slots().saturating_sub(2 * out.len()) / channels * channels;
                    if ahead > 0 {
                        if let Ok(old) = consumer.read_chunk(ahead) {
                            old.commit_all();
                        }
                        s.skipped.fetch_add((ahead / channels) as u64, Relaxed);
                    }
                    // never waits: what the ring holds, then silence
                    let n = consumer.slots().min(out.len()) / channels * channels;
                    if let Ok(chunk) = consumer.read_chunk(n) {
                        let (a, b) = chunk.as_slices();
                        out[..a.len()].copy_from_slice(a);
                        out[a.len()..a.len() + b.len()].copy_from_slice(b);
                        chunk.commit_all();
                    }
                    if n < out.len() {
                        out[n..].fill(0.0);
                        s.underruns.fetch_add(1, Relaxed);
                    }
                    let q = (consumer.slots() / channels) as u64;
                    s.queued.store(q, Relaxed);
                    s.queued_peak.fetch_max(q, Relaxed);
                    s.queued_sum.fetch_add(q, Relaxed);
                    s.buffers.fetch_add(1, Relaxed);
                }),
            )
            .map_err(anyhow::Error::msg)?;
        Ok(Playback { producer, device, stats, config })
    }

    /// Queue one frame (dropped, and counted, when the ring is full).
    pub(crate) fn push(&mut self, frame: &[f32]) {
        match self.producer.write_chunk_uninit(frame.len()) {
            Ok(chunk) => {
                chunk.fill_from_iter(frame.iter().copied());
            }
            Err(_) => {
                self.stats.overruns.fetch_add(1, Relaxed);
            }
        }
    }

    pub fn stats(&self) -> &PlaybackStats {
        &self.stats
    }

    pub fn describe(&self) -> String {
        self.device.describe()
    }

    /// From a frame's step to its sound: the frames queued now plus the
    /// device's buffer, in seconds.
    pub fn latency(&self) -> f64 {
        (self.stats.queued.load(Relaxed) as f64 + self.config.buffer_frames as f64) / self.config.rate as f64
    }

    /// [`Playback::latency`] on average over every buffer played so far.
    pub fn mean_latency(&self) -> f64 {
        let b = self.stats.buffers.load(Relaxed).max(1) as f64;
        (self.stats.queued_sum.load(Relaxed) as f64 / b + self.config.buffer_frames as f64) / self.config.rate as f64
    }

    /// "default: 1,234 buffers, 2 underruns, 0 overruns, latency 7.9 ms (at most 10.6)".
    pub fn summary(&self) -> String {
        let st = &self.stats;
        let peak = (st.queued_peak.load(Relaxed) as f64 + self.config.buffer_frames as f64) / self.config.rate as f64;
        format!(
            "{}: {} buffers, {} underruns, {} overruns, {} frames skipped, latency {:.1} ms (at most {:.1})",
            self.describe(),
            st.buffers.load(Relaxed),
            st.underruns.load(Relaxed),
            st.overruns.load(Relaxed),
            st.skipped.load(Relaxed),
            1e3 * self.mean_latency(),
            1e3 * peak
        )
    }
}

impl Drop for Playback {
    fn drop(&mut self) {
        self.device.stop();
    }
}
