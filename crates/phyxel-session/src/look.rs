//! The look of a session's pictures: the renderer's [`Look`] from the
//! model's preview hints ([`Look::for_preview`]), and the automatic range
//! every front end shares.

use phyxel::output::robust_amplitude;
pub use phyxel_gpu::render::{Look, Palette, RenderMode};

/// The automatic range of the colour map and the relief: ±1.5 × the
/// 99.5th percentile of |u| of the first field that moves, then held (a
/// picture whose scale changed every frame could not be compared with the
/// one before). Reset with the simulation.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct AutoRange {
    range: Option<f32>,
}

impl AutoRange {
    /// Headroom over the first moving field's amplitude.
    pub const HEADROOM: f32 = 1.5;

    /// A range already found (one published by a session on another thread).
    pub fn from_range(range: Option<f32>) -> AutoRange {
        AutoRange { range }
    }

    /// Whether a field is still wanted (no range yet).
    pub fn wants_field(&self) -> bool {
        self.range.is_none()
    }

    /// Look at a deformation field `u`; the range once one moved.
    pub fn observe(&mut self, u: &[f32]) -> Option<f32> {
        if self.range.is_none() {
            let a = robust_amplitude(u);
            if a > 0.0 && a.is_finite() {
                self.range = Some(Self::HEADROOM * a);
            }
        }
        self.range
    }

    /// As [`AutoRange::observe`], and afterwards a range that follows the
    /// field up: it grows when the field's amplitude outgrows it by a
    /// quarter (tracks deepening after the first touch, smoke thickening),
    /// never on small changes, and never shrinks (what was seen stays
    /// comparable). For a display that looks now and then; a video keeps
    /// the held one.
    pub fn follow(&mut self, u: &[f32]) -> Option<f32> {
        let Some(r) = self.range else { return self.observe(u) };
        let a = Self::HEADROOM * robust_amplitude(u);
        if a.is_finite() && a > 1.25 * r {
            self.range = Some(a);
        }
        self.range
    }

    pub fn range(&self) -> Option<f32> {
        self.range
    }

    pub fn reset(&mut self) {
        self.range = None;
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
    fn a_followed_range_grows_with_the_field_and_never_shrinks() {
        let mut a = AutoRange::default();
        let field = |v: f32| vec![v; 100];
        let near = |r: Option<f32>, v: f32| r.is_some_and(|r| (r - v).abs() < 1e-6);
        assert_eq!(a.follow(&field(0.0)), None, "at rest: nothing yet");
        assert!(near(a.follow(&field(0.01)), 0.015));
        assert!(near(a.follow(&field(0.011)), 0.015), "a small change keeps the scale");
        assert!(near(a.follow(&field(0.1)), 0.15), "tracks deepened: the scale follows");
        assert!(near(a.follow(&field(0.001)), 0.15), "never back down");
    }

    #[test]
    fn the_first_moving_field_sets_the_range_and_it_holds() {
        let mut a = AutoRange::default();
        assert_eq!(a.observe(&[0.0; 16]), None, "a field at rest sets nothing");
        let mut u = vec![0.0f32; 1000];
        u[3] = -0.2;
        for v in &mut u[10..20] {
            *v = 0.1;
        }
        let r = a.observe(&u).unwrap();
        assert!((r - 0.15).abs() < 1e-6, "1.5 × the 99.5th percentile, not the spike: {r}");
        assert_eq!(a.observe(&vec![5.0; 1000]), Some(r), "held");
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
