//! Deformation → colour, for previews (docs/gpu.md#the-renderer, "colour map").

use serde::{Deserialize, Serialize};

/// A colour map from a scalar in [0, 1] to RGB. Its names (`pinscreen`, …)
/// are the ones a preset's `preview.colormap`, the CLI's `--colormap` and the
/// app's list use: [`ColorMap::ALL`] is the one list they all read.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum ColorMap {
    /// Alexeïeff's pinscreen: white where the pins are lowest, black where highest.
    #[default]
    Pinscreen,
    /// Black low, white high.
    Grey,
    Viridis,
    Magma,
    /// Blue below rest, white at rest, red above.
    Diverging,
}

#[allow(clippy::approx_constant)] // colour samples, not π
const VIRIDIS: [[f32; 3]; 9] = [
    [0.267, 0.005, 0.329],
    [0.283, 0.141, 0.458],
    [0.254, 0.265, 0.530],
    [0.207, 0.372, 0.553],
    [0.164, 0.471, 0.558],
    [0.128, 0.567, 0.551],
    [0.135, 0.659, 0.518],
    [0.478, 0.821, 0.318],
    [0.993, 0.906, 0.144],
];

const MAGMA: [[f32; 3]; 9] = [
    [0.001, 0.000, 0.014],
    [0.114, 0.065, 0.277],
    [0.317, 0.071, 0.485],
    [0.513, 0.148, 0.508],
    [0.716, 0.215, 0.475],
    [0.904, 0.310, 0.388],
    [0.986, 0.534, 0.382],
    [0.996, 0.757, 0.544],
    [0.987, 0.991, 0.750],
];

impl ColorMap {
    pub const ALL: [ColorMap; 5] =
        [ColorMap::Pinscreen, ColorMap::Grey, ColorMap::Viridis, ColorMap::Magma, ColorMap::Diverging];

    pub fn name(self) -> &'static str {
        match self {
            ColorMap::Pinscreen => "pinscreen",
            ColorMap::Grey => "grey",
            ColorMap::Viridis => "viridis",
            ColorMap::Magma => "magma",
            ColorMap::Diverging => "diverging",
        }
    }

    pub fn from_name(s: &str) -> Option<ColorMap> {
        ColorMap::ALL.into_iter().find(|m| m.name() == s)
    }

    /// The names, comma-separated (for messages and docs).
    pub fn names() -> String {
        super::look::list(ColorMap::ALL.iter().map(|m| m.name()))
    }

    /// Colour of `t` in [0, 1] (clamped).
    pub fn rgb(self, t: f32) -> [u8; 3] {
        let t = if t.is_finite() { t.clamp(0.0, 1.0) } else { 0.5 };
        let c = match self {
            ColorMap::Pinscreen => [1.0 - t; 3],
            ColorMap::Grey => [t; 3],
            ColorMap::Viridis => lerp_table(&VIRIDIS, t),
            ColorMap::Magma => lerp_table(&MAGMA, t),
            ColorMap::Diverging => {
                let (lo, mid, hi) = ([0.230, 0.299, 0.754], [0.865, 0.865, 0.865], [0.706, 0.016, 0.150]);
                if t < 0.5 {
                    mix(lo, mid, t * 2.0)
                } else {
                    mix(mid, hi, t * 2.0 - 1.0)
                }
            }
        };
        c.map(|v| (v * 255.0 + 0.5) as u8)
    }
}

fn mix(a: [f32; 3], b: [f32; 3], t: f32) -> [f32; 3] {
    [a[0] + (b[0] - a[0]) * t, a[1] + (b[1] - a[1]) * t, a[2] + (b[2] - a[2]) * t]
}

fn lerp_table(tab: &[[f32; 3]], t: f32) -> [f32; 3] {
    let x = t * (tab.len() - 1) as f32;
    let k = (x.floor() as usize).min(tab.len() - 2);
    mix(tab[k], tab[k + 1], x - k as f32)
}

/// A symmetric range `±a` that ignores outliers: the 99.5th percentile of
/// |u| (so one spike does not wash the picture out). 0 for a field at rest.
pub fn robust_amplitude(u: &[f32]) -> f32 {
    let mut a: Vec<f32> = u.iter().map(|v| v.abs()).filter(|v| v.is_finite()).collect();
    if a.is_empty() {
        return 0.0;
    }
    let k = ((a.len() as f64 * 0.995) as usize).min(a.len() - 1);
    let (_, v, _) = a.select_nth_unstable_by(k, f32::total_cmp);
    let v = *v;
    if v > 0.0 {
        v
    } else {
        a.iter().copied().fold(0.0, f32::max)
    }
}

impl std::fmt::Display for ColorMap {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for ColorMap {
    type Err = super::look::UnknownName;
    fn from_str(s: &str) -> Result<ColorMap, Self::Err> {
        ColorMap::from_name(s).ok_or_else(|| super::look::UnknownName::new("colour map", s, ColorMap::names()))
    }
}
