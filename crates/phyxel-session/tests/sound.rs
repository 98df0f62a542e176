//! The sounding presets heard through the session (docs/audio.md): each
//! preset's description held to a number, and the same samples on every
//! run and thread count.

use phyxel::audio::analysis::{cents, channel, flatness, magnitude, peak_near, rms, strongest};
use phyxel::audio::lowest_modes;
use phyxel::Backend;
use phyxel_session::{BackendChoice, Placement, Session, Simulation};

/// `seconds` of `preset` heard at its own listening points (interleaved frames).
fn heard(preset: &str, seconds: f64, threads: Option<usize>) -> (Session, Vec<f32>) {
    heard_on(preset, seconds, threads, |_| {})
}

/// [`heard`] with the CPU kernel set up by `kernel` first.
fn heard_on(
    preset: &str,
    seconds: f64,
    threads: Option<usize>,
    kernel: impl FnOnce(&mut phyxel::CpuSimulation),
) -> (Session, Vec<f32>) {
    let placement = Placement::new(BackendChoice::Cpu).with_threads(threads);
    let mut s = Session::open(preset, None, false, placement).unwrap();
    if let Simulation::Cpu(c) = s.simulation_mut() {
        kernel(c);
    }
    s.start_own_source().unwrap();
    s.listen_as_the_model_says().unwrap();
    s.listening_mut().unwrap().keep(true);
    let steps = (seconds / s.coefficients().tech).round() as u64;
    s.step(steps).unwrap();
    let mut out = Vec::new();
    s.listening_mut().unwrap().take(&mut out);
    assert_eq!(out.len() as u64, steps * s.listening().unwrap().listener().channels() as u64);
    (s, out)
}

// promise: struck-membrane
// Struck once, it rings at the lattice's modes (the strongest sound within a
// cent of one; the lowest two there as peaks) and dies away in about a second.
#[test]
fn the_struck_membrane_rings_at_its_modes_and_dies_away() {
    let (s, frames) = heard("struck-membrane", 1.0, None);
    let rate = 1.0 / s.coefficients().tech;
    let modes: Vec<f64> = lowest_modes(s.coefficients(), 8).unwrap().iter().map(|m| m.hz).collect();
    for c in 0..2 {
        let x = channel(&frames, 2, c);
        let top = strongest(&x, 100.0, 2000.0, rate);
        let nearest = modes.iter().map(|&f| cents(top, f).abs()).fold(f64::INFINITY, f64::min);
        eprintln!("channel {c}: strongest at {top:.3} Hz, {nearest:.4} cents from a mode");
        assert!(nearest < 1.0, "channel {c}: the strongest sound, {top:.2} Hz, is no mode ({modes:?})");
        let bin = rate / x.len() as f64;
        for &f in &modes[..2] {
            let (at, beside) = (magnitude(&x, f, rate), magnitude(&x, f + 4.0 * bin, rate));
            assert!(
                at > 10.0 * beside,
                "channel {c}: no peak at the mode of {f:.2} Hz ({at:.3e} against {beside:.3e})"
            );
        }
        // after the strike (at 2 ms), and in the last tenth of the second
        let n = x.len();
        let (early, late) = (rms(&x[n / 50..n / 50 + n / 10]), rms(&x[n - n / 10..]));
        eprintln!("channel {c}: RMS {early:.4} after the strike, {late:.4} at 0.9 s");
        assert!(early > 0.05 && late < 0.4 * early, "channel {c}: RMS {early:.4} then {late:.4}");
    }
}

// promise: sand-rub
// Rubbed, the sand grinds: a broadband noise (spectral flatness from 1 to
// 10 kHz many times the struck membrane's tones), and the track stays
// engraved while the middle of the circle is untouched.
#[test]
fn rubbed_sand_grinds_in_noise_and_keeps_its_track() {
    let (s, x) = heard("sand-rub", 0.5, None);
    let rate = 1.0 / s.coefficients().tech;
    let sand = flatness(&x[4800..], 1000.0, 10000.0, rate);
    let (_, m) = heard("struck-membrane", 0.5, None);
    let membrane = flatness(&channel(&m, 2, 0)[4800..], 1000.0, 10000.0, rate);
    eprintln!("flatness 1–10 kHz: sand {sand:.4}, struck membrane {membrane:.2e}; sand RMS {:.3}", rms(&x));
    assert!(sand > 0.05, "the sand's sound is not noise-like: flatness {sand:.4}");
    assert!(sand > 100.0 * membrane, "the sand ({sand:.4}) is no noisier than the membrane ({membrane:.2e})");
    assert!(rms(&x) > 0.02, "the grinding is too quiet to hear");
    // the plastic memory: pressed down under the circle, untouched in its middle
    let mut l = Vec::new();
    s.simulation().read_rest_lengths(&mut l);
    let w = s.coefficients().width();
    let deepest = l.iter().fold(0.0f32, |a, &v| a.min(v));
    let middle = l[(w / 2) * w + w / 2];
    eprintln!("the track: {:.2} mm deep at most, the middle at {:.3} mm", -1e3 * deepest, 1e3 * middle);
    assert!(deepest < -1e-3, "no track: the deepest rest length is {deepest} m");
    assert!(middle.abs() < 1e-5, "the middle moved: {middle} m");
}

// promise: scraped-relief
// Scraped across ribs 4 mm apart at 0.6 m/s, the plate buzzes at 150 Hz
// and its harmonics; the ribs stay shaved along the track and stand beside it.
#[test]
fn a_scraped_relief_buzzes_at_its_ribs_rate_and_stays_shaved() {
    let (s, x) = heard("scraped-relief", 0.22, None);
    let rate = 1.0 / s.coefficients().tech;
    // the scrape across the ribs: from 20 ms (over the first rib) to 0.18 s
    let scrape = &x[(0.02 * rate) as usize..(0.18 * rate) as usize];
    let top = strongest(scrape, 50.0, 2000.0, rate);
    eprintln!("strongest at {top:.2} Hz (ribs met 150 times a second); RMS {:.3}", rms(scrape));
    assert!((top - 150.0).abs() < 3.0, "the buzz is at {top:.2} Hz, not the ribs' 150 Hz");
    for h in [150.0, 300.0, 450.0] {
        let (at, beside) =
            (magnitude(scrape, peak_near(scrape, h, 4.0, rate), rate), magnitude(scrape, h + 75.0, rate));
        eprintln!("{h} Hz: {at:.3e}, between the harmonics {beside:.3e}");
        assert!(at > 5.0 * beside, "no harmonic at {h} Hz ({at:.3e} against {beside:.3e})");
    }
    assert!(rms(scrape) > 0.05, "the buzz is too quiet to hear");
    // the relief: each rib's height above its neighbouring trough, on the
    // track's row (y = 12 mm) and on a row 10 mm beside it (3 marker radii)
    let mut l = Vec::new();
    s.simulation().read_rest_lengths(&mut l);
    let w = s.coefficients().width();
    let row = |j: usize| -> f32 {
        let r = &l[j * w..(j + 1) * w];
        // ribs' crests at i = 16 + 4k, troughs at 14 + 4k, inside the ribbed span
        let peaks: Vec<f32> = (0..25).map(|k| r[16 + 4 * k] - r[14 + 4 * k]).collect();
        peaks.iter().sum::<f32>() / peaks.len() as f32
    };
    let (on, beside) = (row(12), row(2));
    eprintln!("ribs {:.3} mm high on the track, {:.3} mm beside it", 1e3 * on, 1e3 * beside);
    assert!(beside > 0.5e-3, "the ribs beside the track wore away: {beside} m high");
    assert!(on < 0.7 * beside, "the ribs on the track were not shaved: {on} m high against {beside} m");
}

// promise: scrape-seen-and-heard
// The seen board (1 kHz) and the heard plate (48 kHz) are scraped by the
// same marker: the plate, given the marker resampled, sounds as the plate
// scraped alone does (one seen step behind), buzzing at 150 Hz, and the
// board shows the shaved track.
#[test]
fn a_seen_coat_drives_its_sounding_coat_with_the_marker_resampled() {
    let mut s = Session::open("scrape-seen-and-heard", None, false, Placement::new(BackendChoice::Cpu)).unwrap();
    s.start_own_source().unwrap();
    s.listen_as_the_model_says().unwrap();
    s.listening_mut().unwrap().keep(true);
    let ratio = s.sounding().unwrap().ratio() as usize;
    assert_eq!(ratio, 48, "48 kHz over 1 kHz");
    s.step(220).unwrap();
    let mut coupled = Vec::new();
    s.listening_mut().unwrap().take(&mut coupled);
    assert_eq!(coupled.len(), 220 * ratio, "a sample a sounding step");
    let (_, alone) = heard("scraped-relief", 0.22, None);
    // the first-order hold puts sounding step m where the path was at m + 1 − N
    let lag = ratio - 1;
    let span = 960..8640;
    let worst = span.clone().map(|m| (alone[m] - coupled[m + lag]).abs()).fold(0.0f32, f32::max);
    let peak = alone[span.clone()].iter().fold(0.0f32, |a, v| a.max(v.abs()));
    eprintln!("coupled against alone, {lag} samples later: worst difference {worst:.2e} of a peak {peak:.3}");
    assert!(worst < 1e-3 * peak, "the sounding coat does not follow the marker: {worst} against a peak {peak}");
    let top = strongest(&coupled[span], 50.0, 2000.0, 48000.0);
    assert!((top - 150.0).abs() < 3.0, "the coupled buzz is at {top:.2} Hz");
    // the seen board keeps the shaved track: ribs at 8 phyxels a period here
    let mut l = Vec::new();
    s.simulation().read_rest_lengths(&mut l);
    let w = s.coefficients().width();
    let row = |j: usize| -> f32 {
        let r = &l[j * w..(j + 1) * w];
        let h: Vec<f32> = (0..25).map(|k| r[33 + 8 * k] - r[29 + 8 * k]).collect();
        h.iter().sum::<f32>() / h.len() as f32
    };
    let (on, beside) = (row(24), row(4));
    eprintln!("the seen board's ribs: {:.3} mm high on the track, {:.3} mm beside it", 1e3 * on, 1e3 * beside);
    assert!(beside > 0.4e-3 && on < 0.7 * beside, "ribs {on} m on the track, {beside} m beside it");
}

/// The same samples, bit for bit, on every run: stepped on the calling
/// thread or on two of the pool's, and on every instruction set this CPU has.
#[test]
fn a_sound_is_the_same_on_every_run_thread_count_and_instruction_set() {
    let (_, one) = heard("struck-membrane", 0.05, Some(1));
    assert!(one.iter().any(|v| *v != 0.0), "silence");
    let same = |other: &[f32]| one.iter().zip(other).all(|(a, b)| a.to_bits() == b.to_bits());
    assert!(same(&heard("struck-membrane", 0.05, Some(1)).1), "two runs differ");
    let (_, pooled) = heard_on("struck-membrane", 0.05, Some(2), |c| c.set_inline(false));
    assert!(same(&pooled), "the pool's threads changed the sound");
    for isa in [phyxel::Isa::Avx2, phyxel::Isa::Baseline] {
        let (_, other) = heard_on("struck-membrane", 0.05, Some(1), |c| c.set_isa(isa));
        assert!(same(&other), "{isa:?} changed the sound");
    }
}

/// Live playback through the device boundary, with the card stubbed
/// (`NullDevice`: a buffer of 256 frames every 5.3 ms on its own thread):
/// the simulation is stalled on purpose for 40 ms now and then, and the
/// device's callback still never waits (each fill well under a
/// millisecond); it plays silence where the ring ran dry and counts it.
#[test]
fn live_sound_never_waits_for_a_stalled_simulation() {
    use std::sync::atomic::Ordering::Relaxed;
    use std::time::{Duration, Instant};

    let placement = Placement::new(BackendChoice::Cpu);
    let mut s = Session::open("struck-membrane", Some([32, 32]), false, placement).unwrap();
    s.start_own_source().unwrap();
    s.listen_as_the_model_says().unwrap();
    let device = phyxel_io::sound::NullDevice::default();
    let (calls, longest) = (device.calls.clone(), device.longest_ns.clone());
    s.play_audio(Box::new(device), 256).unwrap();
    s.set_pacing(phyxel::pacing::Pacing::RealTime { speed: 1.0 });
    s.restart_clock();
    let start = Instant::now();
    let mut stalls = 0;
    while start.elapsed() < Duration::from_millis(800) {
        s.tick_or_wait(Duration::from_millis(2)).unwrap();
        // a slow step now and then: the simulation falls 40 ms behind the card
        if start.elapsed() > Duration::from_millis(150 * (stalls + 1)) {
            std::thread::sleep(Duration::from_millis(40));
            stalls += 1;
        }
    }
    let p = s.listening().unwrap().playback().expect("playing");
    let st = p.stats();
    let (buffers, underruns) = (st.buffers.load(Relaxed), st.underruns.load(Relaxed));
    let longest_us = longest.load(Relaxed) as f64 / 1e3;
    eprintln!(
        "{} buffers played in 0.8 s ({} calls), {underruns} underruns, {} overruns, longest fill {longest_us:.1} µs, {stalls} stalls of 40 ms, latency now {:.1} ms",
        buffers,
        calls.load(Relaxed),
        st.overruns.load(Relaxed),
        1e3 * p.latency()
    );
    // the card's pace held: 0.8 s is 150 buffers of 256 frames at 48 kHz
    assert!(buffers >= 120, "{buffers} buffers played");
    assert!(longest_us < 1000.0, "a fill took {longest_us} µs: it waited");
    assert!(underruns >= stalls, "the stalls ran the ring dry: {underruns} underruns counted");
    eprintln!("{}", p.summary());
    assert!(p.mean_latency() <= 0.010, "latency {} s on average", p.mean_latency());
}
