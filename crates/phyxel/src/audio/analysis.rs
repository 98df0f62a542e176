//! Measuring a sound as the checks do: the windowed spectrum at any
//! frequency (not only an FFT's bins), a peak found to a small fraction of
//! a bin, levels in cents and RMS.

use std::f64::consts::PI;

/// |DTFT| of the Hann-windowed signal at `f` Hz, `rate` samples a second.
pub fn magnitude(x: &[f32], f: f64, rate: f64) -> f64 {
    let n = x.len();
    let (c, s) = ((2.0 * PI * f / rate).cos(), (2.0 * PI * f / rate).sin());
    let (mut re, mut im, mut wr, mut wi) = (0.0f64, 0.0f64, 1.0f64, 0.0f64);
    let (wc, ws) = ((2.0 * PI / n as f64).cos(), (2.0 * PI / n as f64).sin());
    let (mut hr, mut hi) = (1.0f64, 0.0f64);
    for &v in x {
        // the window's cosine and the frequency's phasor by rotation, not a cos() a sample
        let w = 0.5 - 0.5 * hr;
        re += w * v as f64 * wr;
        im -= w * v as f64 * wi;
        (wr, wi) = (wr * c - wi * s, wr * s + wi * c);
        (hr, hi) = (hr * wc - hi * ws, hr * ws + hi * wc);
    }
    re.hypot(im)
}

/// The spectrum's highest point within `±span` Hz of `f` (golden-section
/// search: one peak there is assumed).
pub fn peak_near(x: &[f32], f: f64, span: f64, rate: f64) -> f64 {
    let g = (5f64.sqrt() - 1.0) / 2.0;
    let (mut a, mut b) = ((f - span).max(0.0), f + span);
    for _ in 0..60 {
        let (c, d) = (b - g * (b - a), a + g * (b - a));
        if magnitude(x, c, rate) > magnitude(x, d, rate) {
            b = d;
        } else {
            a = c;
        }
    }
    (a + b) / 2.0
}

/// The strongest frequency between `lo` and `hi` Hz: the highest of a scan
/// at a quarter of a bin, refined by [`peak_near`].
pub fn strongest(x: &[f32], lo: f64, hi: f64, rate: f64) -> f64 {
    let bin = rate / x.len().max(1) as f64;
    let mut best = (0.0, lo);
    let mut f = lo;
    while f <= hi {
        let m = magnitude(x, f, rate);
        if m > best.0 {
            best = (m, f);
        }
        f += bin / 4.0;
    }
    peak_near(x, best.1, bin / 2.0, rate)
}

/// `f` against `reference` in cents (1200 a doubling).
pub fn cents(f: f64, reference: f64) -> f64 {
    1200.0 * (f / reference).log2()
}

/// Root mean square.
pub fn rms(x: &[f32]) -> f64 {
    (x.iter().map(|&v| v as f64 * v as f64).sum::<f64>() / x.len().max(1) as f64).sqrt()
}

/// One channel of interleaved frames.
pub fn channel(frames: &[f32], channels: usize, c: usize) -> Vec<f32> {
    frames.iter().skip(c).step_by(channels).copied().collect()
}

/// Spectral flatness between `lo` and `hi` Hz: the geometric mean of the
/// power over its arithmetic mean, at every `2·rate/len` Hz (every other
/// bin). Near 0 for tones, about 0.5 for white noise.
pub fn flatness(x: &[f32], lo: f64, hi: f64, rate: f64) -> f64 {
    let step = 2.0 * rate / x.len().max(1) as f64;
    let power: Vec<f64> = (0..)
        .map(|k| lo + k as f64 * step)
        .take_while(|&f| f <= hi)
        .map(|f| magnitude(x, f, rate).powi(2).max(1e-300))
        .collect();
    let n = power.len().max(1) as f64;
    let geometric = (power.iter().map(|p| p.ln()).sum::<f64>() / n).exp();
    geometric / (power.iter().sum::<f64>() / n)
}
