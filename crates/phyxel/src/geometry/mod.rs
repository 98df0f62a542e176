//! Where the grid sits in the world (calibration) and how its phyxels are
//! linked (topology, boundaries).

pub mod topology;

pub use topology::{Link, Stencil};

/// The calibration of a grid: phyxel (i, j) sits at
/// `(x0 + (i + 0.5)·dx, y0 + (j + 0.5)·dy, zp)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Calibration {
    pub width: usize,
    pub height: usize,
    pub origin: [f32; 2],
    pub pitch: [f32; 2],
    pub plane: f32,
}

impl Calibration {
    /// World x of column i. Both kernels use this one formula so that they
    /// see the same positions to the bit.
    #[inline(always)]
    pub fn x(&self, i: usize) -> f32 {
        // through i32: exact for any grid (< 2^24 columns) and vectorisable
        self.origin[0] + (i as i32 as f32 + 0.5) * self.pitch[0]
    }
    /// World y of row j.
    #[inline(always)]
    pub fn y(&self, j: usize) -> f32 {
        self.origin[1] + (j as i32 as f32 + 0.5) * self.pitch[1]
    }
    /// Columns whose phyxel centre lies strictly within `half` of world x `cx`
    /// (clamped to the grid; empty when outside), widened by just more than
    /// f32 rounding can move a centre: every phyxel that the force law
    /// (which tests the exact distance) can reach, and none a whole
    /// phyxel beyond.
    pub fn columns_within(&self, cx: f32, half: f32) -> std::ops::Range<usize> {
        span(cx, self.origin[0], half, self.pitch[0], self.width)
    }
    /// Rows whose phyxel centre lies strictly within `half` of world y `cy`
    /// (widened likewise).
    pub fn rows_within(&self, cy: f32, half: f32) -> std::ops::Range<usize> {
        span(cy, self.origin[1], half, self.pitch[1], self.height)
    }
    /// The phyxel whose cell holds the world point (x, y), if one does.
    pub fn phyxel_at(&self, x: f32, y: f32) -> Option<[usize; 2]> {
        let i = ((x - self.origin[0]) / self.pitch[0]).floor();
        let j = ((y - self.origin[1]) / self.pitch[1]).floor();
        (i >= 0.0 && j >= 0.0 && (i as usize) < self.width && (j as usize) < self.height)
            .then_some([i as usize, j as usize])
    }
    /// World extent `[width, height]`.
    pub fn extent(&self) -> [f32; 2] {
        [self.pitch[0] * self.width as f32, self.pitch[1] * self.height as f32]
    }
}

/// Indices k in [0, n) with |o + (k + 0.5)·pitch − c| < half, widened on
/// each side by a twentieth of a phyxel plus 10⁻⁶ of the magnitudes
/// involved, more than the rounding of `x(k)`, of `c` and of their
/// difference: a phyxel left out is then more than `half` away however
/// the kernels round, and its force is exactly 0. (An older span widened
/// by a whole phyxel each side: for markers of radius 10, 23 rows where
/// 20 are reached, an eighth of the splat spent on rows of zeros.)
#[inline]
fn span(c: f32, o: f32, half: f32, pitch: f32, n: usize) -> std::ops::Range<usize> {
    if !(c.is_finite() && half.is_finite() && o.is_finite() && pitch > 0.0) || half <= 0.0 {
        return 0..0;
    }
    // in phyxels from the centre of phyxel 0 (one division: the margin
    // covers the rounding of products by 1/pitch too)
    let ip = 1.0 / pitch;
    let u = (c - o) * ip - 0.5;
    let reach = (half + 0.05 * pitch + 1e-6 * (c.abs() + o.abs() + half)) * ip;
    // k > u − reach and k < u + reach, from bounds first cut to [−2, n + 1]
    // (so that a huge reach, even an infinite one, overflows nothing; a NaN reaches nothing)
    let (a, b) = (u - reach, u + reach);
    if !(a < n as f32 && b > -1.0) {
        return 0..0;
    }
    let lo = floor(a.max(-2.0)) + 1;
    let hi = -floor(-b.min(n as f32 + 1.0));
    let lo = lo.clamp(0, n as i64) as usize;
    let hi = hi.clamp(0, n as i64) as usize;
    lo..hi.max(lo)
}

/// ⌊x⌋ as an integer for |x| < 2⁶², without a call into libm on CPUs
/// without a rounding instruction.
#[inline(always)]
fn floor(x: f32) -> i64 {
    let t = x as i64;
    t - ((t as f32) > x) as i64
}

use crate::model::Edge;

/// What lies at (i + di, j + dj) under an edge rule.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Neighbour {
    /// A phyxel of the grid, by index `j·W + i`.
    Phyxel(usize),
    /// Outside a fixed (or absorbing) edge: a virtual phyxel held at rest.
    Rest,
    /// Outside a free edge: no link.
    Absent,
}

/// The neighbour of (i, j) at offset (di, dj) on a `w × h` grid.
#[inline]
pub fn neighbour(edge: Edge, w: usize, h: usize, i: usize, j: usize, di: i32, dj: i32) -> Neighbour {
    let (x, y) = (i as i64 + di as i64, j as i64 + dj as i64);
    let (wi, hi) = (w as i64, h as i64);
    if x >= 0 && x < wi && y >= 0 && y < hi {
        return Neighbour::Phyxel(y as usize * w + x as usize);
    }
    match edge {
        Edge::Periodic => Neighbour::Phyxel(y.rem_euclid(hi) as usize * w + x.rem_euclid(wi) as usize),
        Edge::Fixed | Edge::Absorbing => Neighbour::Rest,
        Edge::Free => Neighbour::Absent,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The spans hold every phyxel whose centre, as the kernels compute it
    /// in f32, is within reach, and none a whole phyxel beyond; near the
    /// world's origin and far from it (where f32 positions are coarse).
    #[test]
    fn spans_hold_every_reached_phyxel_and_no_more() {
        let mut rng = crate::markers::script::SplitMix(99);
        let mut next = || rng.unit();
        for origin in [0.0f32, -0.37, 1234.5] {
            let pl = Calibration { width: 64, height: 48, origin: [origin, -origin], pitch: [0.05, 0.07], plane: 0.0 };
            for _ in 0..2000 {
                let (cx, cy) = (origin - 0.5 + 4.2 * next(), -origin - 0.5 + 4.4 * next());
                let half = 0.4 * next();
                let (cols, rows) = (pl.columns_within(cx, half), pl.rows_within(cy, half));
                for i in 0..pl.width {
                    let d = (pl.x(i) - cx).abs();
                    assert!(d >= half || cols.contains(&i), "column {i} at {d} < {half} left out of {cols:?}");
                    assert!(d < half + pl.pitch[0] || !cols.contains(&i), "column {i} at {d} in {cols:?}");
                }
                for j in 0..pl.height {
                    let d = (pl.y(j) - cy).abs();
                    assert!(d >= half || rows.contains(&j), "row {j} at {d} < {half} left out of {rows:?}");
                    assert!(d < half + pl.pitch[1] || !rows.contains(&j), "row {j} at {d} in {rows:?}");
                }
                // at most ⌊2·(R + 0.05)⌋ + 1 phyxels (the splat's window is sized by it)
                assert!(cols.len() <= (2.0 * (half / pl.pitch[0] + 0.05)) as usize + 2);
            }
        }
        let pl = Calibration { width: 10, height: 10, origin: [0.0, 0.0], pitch: [1.0, 1.0], plane: 0.0 };
        assert_eq!(pl.columns_within(4.3, 2.0), 2..6);
        assert_eq!(pl.rows_within(4.5, 2.0), 2..7, "centres exactly at R are within the margin");
        assert_eq!(pl.columns_within(-30.0, 2.0), 0..0);
        assert_eq!(pl.columns_within(f32::NAN, 2.0), 0..0);
        // reaches beyond any integer, and beyond f32
        assert_eq!(pl.columns_within(4.3, 1e30), 0..10);
        assert_eq!(pl.rows_within(-1e30, 5.0), 0..0);
        assert_eq!(pl.rows_within(1e30, f32::INFINITY), 0..0, "an infinite reach is refused, as NaN is");
        assert_eq!(pl.rows_within(4.3, f32::MAX), 0..10);
        assert_eq!(pl.rows_within(0.2, 0.0), 0..0);
    }
}
