//! The sound flags of `run` and `listen` (docs/audio.md): listening points
//! into a WAV file, or played live on a sound device.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;

use phyxel::audio::{ListenSpec, SampleFormat};
use phyxel_session::Session;

#[derive(Args, Default)]
pub struct AudioArgs {
    /// Write what the listening points hear, a sample a step, into this WAV file
    /// (the model's `[[audio.listen]]` points, or --listen).
    #[arg(long, value_name = "FILE.wav")]
    pub audio: Option<PathBuf>,
    /// Play what the listening points hear live on a sound device: `default`, a device's name
    /// (with the `sound` feature), or `null` (plays into nothing, at a card's pace: a test).
    #[arg(long, value_name = "DEVICE")]
    pub audio_out: Option<String>,
    /// With --audio-out: frames a buffer of the device (its share of the latency).
    #[arg(long, value_name = "FRAMES", default_value_t = 256)]
    pub audio_buffer: u32,
    /// A listening point, I,J[:QUANTITY[:GAIN[:CHANNEL]]] (quantity: displacement or velocity)
    /// or marker=ID[:GAIN[:CHANNEL]] (its contact force); repeat for more. Replaces the model's points.
    #[arg(long, value_name = "POINT")]
    pub listen: Vec<ListenSpec>,
    /// Channels the --listen points mix to (default: the model's, else 1).
    #[arg(long, value_name = "N")]
    pub channels: Option<usize>,
    /// WAV samples: 16 or 24-bit PCM (full scale at ±1, beyond it clipped and counted) or float.
    #[arg(long, value_name = "16|24|float", default_value = "16")]
    pub audio_format: SampleFormat,
}

impl AudioArgs {
    /// Whether a WAV file is asked for (then the model runs on the CPU unless a backend was named).
    pub fn wanted(&self) -> bool {
        self.audio.is_some() || self.audio_out.is_some()
    }

    /// Start listening, recording and playing before the first step.
    pub fn start(&self, session: &mut Session) -> Result<()> {
        if !self.wanted() {
            anyhow::ensure!(
                self.listen.is_empty() && self.channels.is_none(),
                "--listen and --channels say where to listen: give --audio FILE.wav or --audio-out DEVICE too"
            );
            return Ok(());
        }
        if self.listen.is_empty() {
            session.listen_as_the_model_says()?;
        } else {
            let channels = self.channels.or(session.model().audio.as_ref().map(|a| a.channels)).unwrap_or(1);
            session.listen(&self.listen, channels)?;
        }
        if let Some(path) = &self.audio {
            session.record_audio(path, self.audio_format)?;
        }
        if let Some(name) = &self.audio_out {
            let device = phyxel_io::sound::open(name).map_err(anyhow::Error::msg)?;
            session.play_audio(device, self.audio_buffer)?;
            if let Some(p) = session.listening().and_then(|l| l.playback()) {
                println!("sound: playing on {} ({} frames a buffer)", p.describe(), self.audio_buffer);
            }
        }
        Ok(())
    }

    /// One line of what the live sound did, while it plays.
    pub fn live_line(session: &Session) -> Option<String> {
        session.listening().and_then(|l| l.playback()).map(|p| format!("sound: {}", p.summary()))
    }

    /// Close the WAV file and say what it holds (and what the live sound did).
    pub fn finish(&self, session: &mut Session) -> Result<()> {
        if let Some(line) = Self::live_line(session) {
            println!("{line}");
        }
        if let Some(s) = session.finish_audio()? {
            let channels = session.listening().map_or(1, |l| l.listener().channels());
            println!(
                "audio: {} — {} frames ({:.2} s at {} Hz, {channels} channel{}), peak {:.3}",
                s.path.display(),
                s.frames,
                s.frames as f64 / s.rate as f64,
                s.rate,
                if channels == 1 { "" } else { "s" },
                s.peak
            );
            if s.clipped > 0 {
                eprintln!(
                    "warning: {} samples were beyond full scale and clipped: lower the points' gains (peak {:.3}), or write `--audio-format float`",
                    s.clipped, s.peak
                );
            }
        }
        Ok(())
    }
}
