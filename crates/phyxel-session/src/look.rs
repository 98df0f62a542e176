//! The look of a session's pictures: the renderer's [`Look`] from the
//! model's preview hints ([`Look::for_preview`]), and the automatic range
//! every front end shares.

use phyxel::output::robust_amplitude;
pub use phyxel_gpu::render::{Look, Palette, RenderMode};

/// The automatic range of the colour map and the relief, one policy for
/// every front end (docs/session.md#the-automatic-range): the session looks
/// at the field every [`AutoRange::LOOK_EVERY`] seconds of model time, at
/// the steps that are multiples of that interval (a batch ends at each);
/// the first field that moves sets ±1.5 × the 99.5th percentile of |u|,
/// and later ones grow it when they outgrow it by a quarter — never on
/// small changes, never down (what was seen stays comparable). Model time,
/// not wall time: a video, the app and Python have the same range at the
/// same step. Reset with the simulation, or when the user asks.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct AutoRange {
    range: Option<f32>,
}

impl AutoRange {
    /// Headroom over the moving field's amplitude.
    pub const HEADROOM: f32 = 1.5;

    /// How often the field is looked at, in seconds of model time.
    pub const LOOK_EVERY: f64 = 0.5;

    /// A range already found (one published by a session on another thread).
    pub fn from_range(range: Option<f32>) -> AutoRange {
        AutoRange { range }
    }

    /// The steps between two looks at a time step of `tech` seconds.
    pub fn every(tech: f64) -> u64 {
        (Self::LOOK_EVERY / tech).round().max(1.0) as u64
    }

    /// The range a field `u` asks for on its own: 1.5 × its 99.5th
    /// percentile of |u|; `None` at rest.
    pub fn of_field(u: &[f32]) -> Option<f32> {
        let a = Self::HEADROOM * robust_amplitude(u);
        (a > 0.0 && a.is_finite()).then_some(a)
    }

    /// Look at the deformation `u`: the range found, or grown.
    pub fn look(&mut self, u: &[f32]) -> Option<f32> {
        match (self.range, Self::of_field(u)) {
            (None, a) => self.range = a,
            (Some(r), Some(a)) if a > 1.25 * r => self.range = Some(a),
            _ => {}
        }
        self.range
    }

    pub fn range(&self) -> Option<f32> {
        self.range
    }

    pub fn reset(&mut self) {
        *self = AutoRange::default();
    }

    /// Whether `look` asks for the automatic range (no range > 0 of its own; NaN included).
    pub fn is_asked_by(look: &Look) -> bool {
        !(look.range > 0.0)
    }

    /// The range to draw `look` with: its own when set (> 0), else the
    /// automatic one, else 1 (a field at rest).
    pub fn apply(&self, look: &Look) -> Look {
        let mut l = look.clone();
        if AutoRange::is_asked_by(&l) {
            l.range = self.range.unwrap_or(1.0);
        }
        l
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_range_is_found_then_grows_with_the_field_and_never_shrinks() {
        let mut a = AutoRange::default();
        let field = |v: f32| vec![v; 100];
        let near = |r: Option<f32>, v: f32| r.is_some_and(|r| (r - v).abs() < 1e-6);
        assert_eq!(AutoRange::every(1e-3), 500, "half a second of a 1 kHz model");
        assert_eq!(a.look(&field(0.0)), None, "at rest: nothing yet");
        assert!(near(a.look(&field(0.01)), 0.015));
        assert!(near(a.look(&field(0.011)), 0.015), "a small change keeps the scale");
        assert!(near(a.look(&field(0.1)), 0.15), "tracks deepened: the scale follows");
        assert!(near(a.look(&field(0.001)), 0.15), "never back down");
        a.reset();
        assert_eq!(a.range(), None);
    }

    #[test]
    fn the_first_moving_field_sets_the_range_from_its_percentile() {
        let mut a = AutoRange::default();
        let mut u = vec![0.0f32; 1000];
        u[3] = -0.2;
        for v in &mut u[10..20] {
            *v = 0.1;
        }
        let r = a.look(&u).unwrap();
        assert!((r - 0.15).abs() < 1e-6, "1.5 × the 99.5th percentile, not the spike: {r}");
        let look = Look { range: 0.0, ..Look::default() };
        assert_eq!(a.apply(&look).range, r);
        assert_eq!(a.apply(&Look { range: 2.0, ..look }).range, 2.0, "a range given is kept");
    }

    #[test]
    fn a_preset_look_comes_from_its_preview() {
        let m = phyxel::model::presets::built_in("lake-boats").unwrap();
        let l = Look::for_preview(&m.preview);
        assert_eq!(l.mode, RenderMode::Water);
        assert_eq!((l.base, l.relief), ([0.78, 0.88, 0.92], 6.0), "the water's own tint");
    }
}
