//! Where the grid sits in the world (calibration) and how its phyxels are
//! linked (topology, boundaries).

pub mod topology;

pub use topology::{Link, Stencil};

/// The calibration of a grid: phyxel (i, j) sits at
/// `(x0 + (i + 0.5)·dx, y0 + (j + 0.5)·dy, zp)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Placement {
    pub width: usize,
    pub height: usize,
    pub origin: [f32; 2],
    pub pitch: [f32; 2],
    pub plane: f32,
}

impl Placement {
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
    /// (clamped to the grid; empty when outside).
    pub fn columns_within(&self, cx: f32, half: f32) -> std::ops::Range<usize> {
        span(cx - self.origin[0], half, self.pitch[0], self.width)
    }
    /// Rows whose phyxel centre lies strictly within `half` of world y `cy`.
    pub fn rows_within(&self, cy: f32, half: f32) -> std::ops::Range<usize> {
        span(cy - self.origin[1], half, self.pitch[1], self.height)
    }
    /// World extent `[width, height]`.
    pub fn extent(&self) -> [f32; 2] {
        [self.pitch[0] * self.width as f32, self.pitch[1] * self.height as f32]
    }
}

/// Indices k in [0, n) with |(k + 0.5)·pitch − c| < half, widened by one on
/// each side so that rounding never drops a phyxel (the force law itself
/// tests the exact distance).
fn span(c: f32, half: f32, pitch: f32, n: usize) -> std::ops::Range<usize> {
    if !(c.is_finite() && half.is_finite()) || half <= 0.0 {
        return 0..0;
    }
    // truncation instead of floor/ceil: the one-phyxel widening covers it
    let lo = ((c - half) / pitch - 0.5) as i64 - 1;
    let hi = ((c + half) / pitch - 0.5) as i64 + 2;
    let lo = lo.clamp(0, n as i64) as usize;
    let hi = hi.clamp(0, n as i64) as usize;
    lo..hi.max(lo)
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
