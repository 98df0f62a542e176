//! Listening points as an output of the session (docs/audio.md): a frame of
//! samples after every step, into a WAV file, into samples a front end
//! takes (Python), or both. While a session listens it steps one step at a
//! time, so that every step is heard.

use phyxel::audio::wav::WavSummary;
use phyxel::audio::{ListenSpec, Listener, SampleFormat, WavWriter};
use phyxel::{Backend, Coefficients};

use phyxel_io::sound::SoundDevice;

use crate::playback::Playback;
use crate::Simulation;

/// A session's listening points at work.
pub struct Listening {
    listener: Listener,
    wav: Option<WavWriter>,
    /// Samples kept for the front end to take, when it asked.
    kept: Option<Vec<f32>>,
    frame: Vec<f32>,
    /// Heights and velocities read back from a backend that is not the CPU's.
    z: Vec<f32>,
    zp: Vec<f32>,
    /// Played live, when asked.
    playback: Option<Playback>,
}

impl Listening {
    /// `specs` on the model's grid at its step rate, mixed to `channels`.
    pub fn new(specs: &[ListenSpec], channels: usize, coef: &Coefficients) -> anyhow::Result<Listening> {
        let listener = Listener::new(specs, coef.width(), coef.height(), channels, 1.0 / coef.tech)
            .map_err(|e| anyhow::anyhow!("cannot listen: {e}"))?;
        Ok(Listening {
            listener,
            wav: None,
            kept: None,
            frame: Vec::new(),
            z: Vec::new(),
            zp: Vec::new(),
            playback: None,
        })
    }

    pub fn listener(&self) -> &Listener {
        &self.listener
    }

    /// Write every frame from now into a WAV file at `path`.
    pub fn record(&mut self, path: &std::path::Path, format: SampleFormat) -> anyhow::Result<()> {
        let w = WavWriter::create(path, self.listener.channels(), self.listener.rate(), format)
            .map_err(anyhow::Error::msg)?;
        self.wav = Some(w);
        Ok(())
    }

    /// Play every frame from now on `device`, `buffer_frames` a buffer.
    pub fn play(&mut self, device: Box<dyn SoundDevice>, buffer_frames: u32) -> anyhow::Result<()> {
        self.playback = None;
        self.playback = Some(Playback::start(device, self.listener.rate(), self.listener.channels(), buffer_frames)?);
        Ok(())
    }

    /// The live playback, if one runs.
    pub fn playback(&self) -> Option<&Playback> {
        self.playback.as_ref()
    }

    /// Keep the frames for [`Listening::take`] (`false`: drop what is kept).
    pub fn keep(&mut self, on: bool) {
        self.kept = on.then(|| self.kept.take().unwrap_or_default());
    }

    /// The frames kept since the last call, interleaved.
    pub fn take(&mut self, out: &mut Vec<f32>) {
        out.clear();
        if let Some(k) = &mut self.kept {
            std::mem::swap(out, k);
        }
    }

    /// Sample the step just taken.
    pub(crate) fn after_step(&mut self, sim: &Simulation, coef: &Coefficients) -> Result<(), String> {
        let (w, l0) = (coef.width(), coef.ground.rest_length);
        self.frame.clear();
        let reactions = sim.reactions();
        match sim {
            Simulation::Cpu(c) => {
                self.listener.sample(c.heights(), c.previous_heights(), w, l0, reactions, &mut self.frame)
            }
            other => {
                other.read_heights(&mut self.z);
                other.read_velocity(&mut self.zp);
                self.zp.iter_mut().zip(&self.z).for_each(|(v, z)| *v = z - *v);
                self.listener.sample(&self.z, &self.zp, w, l0, reactions, &mut self.frame);
            }
        }
        if let Some(k) = &mut self.kept {
            k.extend_from_slice(&self.frame);
        }
        if let Some(p) = &mut self.playback {
            p.push(&self.frame);
        }
        match &mut self.wav {
            Some(wav) => wav.write(&self.frame).map_err(|e| {
                self.wav = None;
                format!("the audio recording stopped: {e}")
            }),
            None => Ok(()),
        }
    }

    /// Close the WAV file, if one is written: what it holds.
    pub fn finish(&mut self) -> anyhow::Result<Option<WavSummary>> {
        self.wav.take().map(|w| w.finish().map_err(anyhow::Error::msg)).transpose()
    }
}
