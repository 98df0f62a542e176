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
    /// A master gain over every channel (the app's), and whether the live
    /// sound is muted (the recording and the samples kept go on).
    gain: f32,
    muted: bool,
    silence: Vec<f32>,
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
            gain: 1.0,
            muted: false,
            silence: Vec::new(),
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

    /// Take over what `old` was doing: its WAV file, its live sound, its
    /// gain, its mute and its kept frames (the same channels: checked by the caller).
    fn carry_over(&mut self, old: Listening) {
        self.wav = old.wav;
        self.playback = old.playback;
        self.gain = old.gain;
        self.muted = old.muted;
        self.kept = old.kept;
    }

    /// Multiply every sample from now by `gain` (1 leaves them as they are).
    pub fn set_gain(&mut self, gain: f32) {
        self.gain = if gain.is_finite() { gain.max(0.0) } else { 1.0 };
    }

    pub fn gain(&self) -> f32 {
        self.gain
    }

    /// Silence the live sound, or not; what is recorded and kept goes on.
    pub fn set_muted(&mut self, muted: bool) {
        self.muted = muted;
    }

    pub fn muted(&self) -> bool {
        self.muted
    }

    /// Stop playing live (the device is closed); listening goes on.
    pub fn stop_playing(&mut self) {
        self.playback = None;
    }

    /// The WAV file being written and the frames it holds so far.
    pub fn recording(&self) -> Option<(&std::path::Path, u64)> {
        self.wav.as_ref().map(|w| (w.path(), w.frames()))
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
        if self.gain != 1.0 {
            let g = self.gain;
            self.frame.iter_mut().for_each(|v| *v *= g);
        }
        if let Some(k) = &mut self.kept {
            k.extend_from_slice(&self.frame);
        }
        if let Some(p) = &mut self.playback {
            if self.muted {
                self.silence.resize(self.frame.len(), 0.0);
                p.push(&self.silence);
            } else {
                p.push(&self.frame);
            }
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

// ── listening, a part of the session ─────────────────────────────────

impl crate::Session {
    /// Listen at `specs`, mixed to `channels`, from the next step on (one
    /// step at a time from then); an empty list stops listening (a WAV being
    /// written is closed: what it holds).
    pub fn listen(
        &mut self,
        specs: &[phyxel::audio::ListenSpec],
        channels: usize,
    ) -> anyhow::Result<Option<phyxel::audio::wav::WavSummary>> {
        let closed = self.finish_audio()?;
        // a coupled model is heard on its sounding coat
        let coef = self.sounding.as_ref().map_or(&self.coef, |s| s.coefficients());
        self.listening = if specs.is_empty() { None } else { Some(Listening::new(specs, channels, coef)?) };
        self.sync_reactions();
        Ok(closed)
    }

    /// Listen at other points, mixed to the same channels, from the next
    /// step: a WAV file being written goes on, and so does the live sound.
    /// (The points' DC blockers start again.)
    pub fn change_listening_points(&mut self, specs: &[phyxel::audio::ListenSpec]) -> anyhow::Result<()> {
        let Some(old) = self.listening.take() else { anyhow::bail!("nothing is listened to") };
        let coef = self.sounding.as_ref().map_or(&self.coef, |s| s.coefficients());
        match Listening::new(specs, old.listener().channels(), coef) {
            Ok(mut new) => {
                new.carry_over(old);
                self.listening = Some(new);
                self.sync_reactions();
                Ok(())
            }
            Err(e) => {
                self.listening = Some(old);
                Err(e)
            }
        }
    }

    /// Listen where the model's `[audio]` says; an error when it says nothing.
    pub fn listen_as_the_model_says(&mut self) -> anyhow::Result<()> {
        let (model, origin) = match &self.sounding {
            Some(s) => (s.model(), s.origin()),
            None => (&self.model, &self.origin),
        };
        match &model.audio {
            Some(a) if !a.listen.is_empty() => {
                let (specs, channels) = (a.listen.clone(), a.channels);
                self.listen(&specs, channels).map(|_| ())
            }
            _ => anyhow::bail!(
                "{origin} has no listening point (`[[audio.listen]]` in the model, or `--listen I,J` on the command line)"
            ),
        }
    }

    pub fn listening(&self) -> Option<&Listening> {
        self.listening.as_ref()
    }

    pub fn listening_mut(&mut self) -> Option<&mut Listening> {
        self.listening.as_mut()
    }

    /// The phyxel of the coat that is heard (the sounding coat, where the
    /// model couples one) under the world point (x, y) of the coat that is
    /// seen: where a listening point placed there listens.
    pub fn heard_phyxel_at(&self, x: f32, y: f32) -> Option<[usize; 2]> {
        match &self.sounding {
            Some(s) => s.phyxel_at(x, y),
            None => self.coef.calibration.phyxel_at(x, y),
        }
    }

    /// Where the heard coat's phyxel (i, j) lies in the seen coat's world
    /// (the same coat's, where the model couples none): to draw the point.
    pub fn heard_world(&self, i: usize, j: usize) -> [f32; 2] {
        match &self.sounding {
            Some(s) => s.world_of(i, j),
            None => [self.coef.calibration.x(i), self.coef.calibration.y(j)],
        }
    }

    /// Write what the listening points hear into a WAV file (listening must be on).
    pub fn record_audio(&mut self, path: &std::path::Path, format: phyxel::audio::SampleFormat) -> anyhow::Result<()> {
        match &mut self.listening {
            Some(l) => l.record(path, format),
            None => anyhow::bail!("nothing to record into {}: no listening point is set", path.display()),
        }
    }

    /// Play what the listening points hear on a sound device (listening must
    /// be on): a lock-free ring between this thread and the device's.
    pub fn play_audio(
        &mut self,
        device: Box<dyn phyxel_io::sound::SoundDevice>,
        buffer_frames: u32,
    ) -> anyhow::Result<()> {
        match &mut self.listening {
            Some(l) => l.play(device, buffer_frames),
            None => anyhow::bail!("nothing to play: no listening point is set"),
        }
    }

    /// Close the WAV file being written, if any: what it holds.
    pub fn finish_audio(&mut self) -> anyhow::Result<Option<phyxel::audio::wav::WavSummary>> {
        self.listening.as_mut().map_or(Ok(None), |l| l.finish())
    }

    /// Compute what each marker feels after every batch even without an
    /// output or a coupling ([`Session::reactions`]).
    pub fn track_reactions(&mut self, on: bool) {
        // asked again: what the last step felt stays
        if on != self.reactions_asked {
            self.reactions_asked = on;
            self.sync_reactions();
        }
    }

    pub(crate) fn sync_reactions(&mut self) {
        let on = self.wants_reactions();
        self.sim.set_reactions(on);
        let forces = self.listens_to_forces();
        if let Some(s) = &mut self.sounding {
            s.sim.set_reactions(forces);
        }
    }
}
