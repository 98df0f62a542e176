//! Samples to a sound device (docs/audio.md#live): the device behind one
//! trait, so that the live path is tested with a stub in place of the card
//! ([`NullDevice`]) and plays through `cpal` (the `cpal` feature) where a
//! card exists. The device calls a *fill* function for each buffer it
//! plays; that function must never wait (the session hands it samples
//! through a lock-free ring).

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering::Relaxed};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// What a device is asked to play.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DeviceConfig {
    pub rate: u32,
    pub channels: u16,
    /// Frames a buffer (the device's period): its share of the latency.
    pub buffer_frames: u32,
}

/// Fills one buffer of interleaved frames; called on the device's thread.
pub type Fill = Box<dyn FnMut(&mut [f32]) + Send + 'static>;

/// A place samples are played.
pub trait SoundDevice: Send {
    /// "null (a stub: 48000 Hz, 256 frames a buffer)", the card's name.
    fn describe(&self) -> String;
    /// Start calling `fill` for every buffer.
    fn start(&mut self, config: DeviceConfig, fill: Fill) -> Result<(), String>;
    /// Stop calling it (and close the device).
    fn stop(&mut self);
}

/// The device a user names: `null` (the stub, silent), or with the `cpal`
/// feature `default` or a device's name.
pub fn open(name: &str) -> Result<Box<dyn SoundDevice>, String> {
    if name == "null" {
        return Ok(Box::new(NullDevice::default()));
    }
    #[cfg(feature = "cpal")]
    {
        cpal_device::CpalDevice::open(name).map(|d| Box::new(d) as Box<dyn SoundDevice>)
    }
    #[cfg(not(feature = "cpal"))]
    Err(format!(
        "sound device `{name}`: this phyxel was built without sound output (build it with `--features sound`, which needs ALSA's headers: \
         `apt-get install libasound2-dev`); `null` plays into nothing, for a test"
    ))
}

/// A device that plays into nothing, on its own thread, at the pace of a
/// real one: a buffer every `buffer_frames / rate` seconds. It measures how
/// long each fill took: a fill that waited for the simulation would show.
#[derive(Default)]
pub struct NullDevice {
    thread: Option<JoinHandle<()>>,
    stop: Arc<AtomicBool>,
    config: Option<DeviceConfig>,
    /// Buffers filled.
    pub calls: Arc<AtomicU64>,
    /// The longest fill, in nanoseconds.
    pub longest_ns: Arc<AtomicU64>,
}

impl SoundDevice for NullDevice {
    fn describe(&self) -> String {
        match self.config {
            Some(c) => format!("null (a stub: {} Hz, {} frames a buffer)", c.rate, c.buffer_frames),
            None => "null (a stub)".into(),
        }
    }

    fn start(&mut self, config: DeviceConfig, mut fill: Fill) -> Result<(), String> {
        self.stop();
        self.config = Some(config);
        self.stop.store(false, Relaxed);
        let (stop, calls, longest) = (self.stop.clone(), self.calls.clone(), self.longest_ns.clone());
        let period = Duration::from_secs_f64(config.buffer_frames as f64 / config.rate as f64);
        let mut buffer = vec![0.0f32; config.buffer_frames as usize * config.channels as usize];
        let thread = std::thread::Builder::new()
            .name("phyxel-sound-null".into())
            .spawn(move || {
                let mut next = Instant::now() + period;
                while !stop.load(Relaxed) {
                    let t = Instant::now();
                    fill(&mut buffer);
                    longest.fetch_max(t.elapsed().as_nanos() as u64, Relaxed);
                    calls.fetch_add(1, Relaxed);
                    // the next buffer's deadline, as a card's clock keeps it
                    if let Some(wait) = next.checked_duration_since(Instant::now()) {
                        std::thread::sleep(wait);
                    }
                    next += period;
                }
            })
            .map_err(|e| format!("cannot start the null device's thread: {e}"))?;
        self.thread = Some(thread);
        Ok(())
    }

    fn stop(&mut self) {
        self.stop.store(true, Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

impl Drop for NullDevice {
    fn drop(&mut self) {
        self.stop();
    }
}

#[cfg(feature = "cpal")]
mod cpal_device {
    use cpal::traits::{DeviceTrait, HostTrait, StreamTrait};

    use super::{DeviceConfig, Fill, SoundDevice};

    /// A sound card through cpal.
    pub struct CpalDevice {
        device: cpal::Device,
        name: String,
        stream: Option<cpal::Stream>,
    }

    impl CpalDevice {
        pub fn open(name: &str) -> Result<CpalDevice, String> {
            let host = cpal::default_host();
            let device = if name == "default" {
                host.default_output_device().ok_or("no default sound output device")?
            } else {
                host.output_devices()
                    .map_err(|e| e.to_string())?
                    .find(|d| d.description().is_ok_and(|n| n.name() == name))
                    .ok_or_else(|| format!("no sound output device named `{name}`"))?
            };
            let name = device.description().map(|d| d.name().to_string()).unwrap_or_else(|_| name.to_string());
            Ok(CpalDevice { device, name, stream: None })
        }
    }

    impl SoundDevice for CpalDevice {
        fn describe(&self) -> String {
            self.name.clone()
        }

        fn start(&mut self, c: DeviceConfig, mut fill: Fill) -> Result<(), String> {
            let config = cpal::StreamConfig {
                channels: c.channels,
                sample_rate: c.rate,
                buffer_size: cpal::BufferSize::Fixed(c.buffer_frames),
            };
            let stream = self
                .device
                .build_output_stream(
                    config,
                    move |data: &mut [f32], _: &cpal::OutputCallbackInfo| fill(data),
                    |e| tracing::warn!("sound output: {e}"),
                    None,
                )
                .map_err(|e| format!("{}: {e}", self.name))?;
            stream.play().map_err(|e| format!("{}: {e}", self.name))?;
            self.stream = Some(stream);
            Ok(())
        }

        fn stop(&mut self) {
            self.stream = None;
        }
    }
}
