//! What every volume kernel keeps and shares: the displacements, the edge
//! rule of the six faces, the footprint of a marker in a displaced block,
//! and what each marker feels (docs/model.md#markers-in-3d).

use super::law as law3;
use super::VolumeCoefficients;
use crate::markers::ActiveMarker;
use crate::model::{Edge, Motion};
use crate::simulation::{law, MarkerSet};

/// A volume's state, one array per component (index `(k·H + j)·W + i`).
/// A volume of pins keeps z alone (`u[0]` and `u[1]` are empty).
#[derive(Debug, Clone)]
pub struct VolumeState {
    /// Displacements at n.
    pub u: [Vec<f32>; 3],
    /// Displacements at n−1.
    pub up: [Vec<f32>; 3],
    /// Plastic rest displacements.
    pub l: [Vec<f32>; 3],
    pub step: u64,
    pub markers: MarkerSet,
    /// The largest `|u − L0|` of each component: how far from its rest
    /// position a marker may find a phyxel.
    pub reach: [f32; 3],
}

impl VolumeState {
    pub fn at_rest(c: &VolumeCoefficients) -> VolumeState {
        let n = c.len();
        let l0 = c.layer.ground.rest_length;
        let comp = |v: f32, on: bool| if on { vec![v; n] } else { Vec::new() };
        let free = c.motion == Motion::Free;
        let field = || [comp(0.0, free), comp(0.0, free), comp(l0, true)];
        VolumeState { u: field(), up: field(), l: field(), step: 0, markers: MarkerSet::new(), reach: [0.0; 3] }
    }

    /// The components a kernel steps: all three, or z for pins.
    pub fn components(c: &VolumeCoefficients) -> std::ops::Range<usize> {
        match c.motion {
            Motion::Free => 0..3,
            Motion::Pins => 2..3,
        }
    }

    /// The rest displacement `L0` of a component.
    pub fn l0(c: &VolumeCoefficients, comp: usize) -> f32 {
        if comp == 2 {
            c.layer.ground.rest_length
        } else {
            0.0
        }
    }

    /// `u − L0` of every phyxel, as (D, H, W, 3) values (x, y, z together).
    pub fn displacement(&self, c: &VolumeCoefficients, out: &mut Vec<f32>) {
        self.interleave(c, &self.u, out);
    }

    /// `L − L0`, the plastic memory, as (D, H, W, 3) values.
    pub fn plastic_memory(&self, c: &VolumeCoefficients, out: &mut Vec<f32>) {
        self.interleave(c, &self.l, out);
    }

    fn interleave(&self, c: &VolumeCoefficients, f: &[Vec<f32>; 3], out: &mut Vec<f32>) {
        let n = c.len();
        let l0 = c.layer.ground.rest_length;
        out.clear();
        out.reserve(3 * n);
        for p in 0..n {
            let x = f[0].get(p).copied().unwrap_or(0.0);
            let y = f[1].get(p).copied().unwrap_or(0.0);
            out.extend_from_slice(&[x, y, f[2][p] - l0]);
        }
    }

    /// Place every phyxel at rest displacement `L0 + values` (as (D, H, W, 3)
    /// values; a pin takes z alone), with no velocity.
    pub fn set_displacement(
        &mut self,
        c: &VolumeCoefficients,
        values: &[f32],
    ) -> Result<(), crate::simulation::FieldMismatch> {
        let n = c.len();
        if values.len() != 3 * n {
            return Err(crate::simulation::FieldMismatch { expected: 3 * n, got: values.len() });
        }
        for a in Self::components(c) {
            let l0 = Self::l0(c, a);
            for p in 0..n {
                self.u[a][p] = l0 + values[3 * p + a];
            }
            self.up[a].copy_from_slice(&self.u[a]);
        }
        self.measure_reach(c);
        Ok(())
    }

    /// Recompute [`VolumeState::reach`] from the displacements.
    pub fn measure_reach(&mut self, c: &VolumeCoefficients) {
        for comp in 0..3 {
            let l0 = Self::l0(c, comp);
            self.reach[comp] = self.u[comp].iter().fold(0.0f32, |a, &v| a.max((v - l0).abs()));
        }
    }
}

/// What lies at (i + di, j + dj, k + dk) under the faces' rules.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Neighbour3 {
    /// A phyxel of the block, by index.
    Phyxel(usize),
    /// Beyond a fixed or absorbing face: a virtual phyxel at rest.
    Rest,
    /// Beyond a free face: no link.
    Absent,
}

/// The neighbour of (i, j, k) at offset (di, dj, dk): a link wraps across
/// periodic faces; one that leaves through a free face meets nothing, one
/// that leaves through any other meets the rest.
#[inline]
pub fn neighbour(c: &VolumeCoefficients, i: usize, j: usize, k: usize, di: i32, dj: i32, dk: i32) -> Neighbour3 {
    let size = [c.width() as i64, c.height() as i64, c.depth as i64];
    let mut at = [i as i64 + di as i64, j as i64 + dj as i64, k as i64 + dk as i64];
    let (mut absent, mut outside) = (false, false);
    for a in 0..3 {
        if at[a] < 0 || at[a] >= size[a] {
            match c.faces[2 * a + (at[a] >= 0) as usize] {
                Edge::Periodic => at[a] = at[a].rem_euclid(size[a]),
                Edge::Free => absent = true,
                Edge::Fixed | Edge::Absorbing => outside = true,
            }
        }
    }
    if absent {
        Neighbour3::Absent
    } else if outside {
        Neighbour3::Rest
    } else {
        Neighbour3::Phyxel(((at[2] * size[1] + at[1]) * size[0] + at[0]) as usize)
    }
}

/// The phyxels a marker may reach in a block displaced by at most
/// `reach` per component: columns, rows and layers whose rest position
/// lies within R (R·f in z) plus the reach, with a margin for rounding.
pub fn footprint(
    c: &VolumeCoefficients,
    reach: [f32; 3],
    m: &ActiveMarker,
) -> (std::ops::Range<usize>, std::ops::Range<usize>, std::ops::Range<usize>) {
    let pl = &c.layer.calibration;
    let widen = |r: f32, half: f32| half + r * (1.0 + 1e-5) + 1e-6 * half;
    let cols = pl.columns_within(m.p[0], widen(reach[0], m.radius));
    let rows = pl.rows_within(m.p[1], widen(reach[1], m.radius));
    // layers: the marker's height against each layer's rest tip height
    let half = widen(reach[2], m.radius * m.flattening);
    let l0 = c.layer.ground.rest_length;
    let bottom = c.layer_z(0) + l0;
    let d = c.depth as f32;
    let (lo, hi) = ((m.p[2] - half - bottom) / c.dz, (m.p[2] + half - bottom) / c.dz);
    let layers = if !(lo.is_finite() && hi.is_finite()) || hi < -1.0 || lo > d {
        0..0
    } else {
        let a = (lo.max(-1.0).floor() as i64 - 1).clamp(0, c.depth as i64) as usize;
        let b = (hi.min(d).ceil() as i64 + 2).clamp(0, c.depth as i64) as usize;
        a..b.max(a)
    };
    (cols, rows, layers)
}

/// What a marker feels in a volume, in the model's terms.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct VolumeReaction {
    pub id: u32,
    /// `−Σ Fm·m/T²` over the phyxels it reaches (N): the push of the block on the marker.
    pub force: [f32; 3],
    /// The deepest penetration `max(R − d)`, 0 when none.
    pub depth: f32,
    pub contacts: u32,
}

/// The force of marker `m` on phyxel p at (i, j, k) of a state, per
/// component (pins: z only, the 2D law), whether it reaches it and how deep.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub fn marker_force(
    c: &VolumeCoefficients,
    s: &VolumeState,
    m: &ActiveMarker,
    inv_f: f32,
    p: usize,
    i: usize,
    j: usize,
    k: usize,
) -> ([f32; 3], bool, f32) {
    let pl = &c.layer.calibration;
    let (uz, duz) = (s.u[2][p], s.u[2][p] - s.up[2][p]);
    let rz = (c.layer_z(k) + uz) - m.p[2];
    match c.motion {
        Motion::Pins => {
            let (dx, dy) = (pl.x(i) - m.p[0], pl.y(j) - m.p[1]);
            let f = law::marker(dx, dy, rz, inv_f, m.radius, m.km, m.zm, duz, m.dz());
            let (within, depth) = law::marker_reach(dx, dy, rz, inv_f, m.radius);
            ([0.0, 0.0, f], within, depth)
        }
        Motion::Free => {
            let (ux, uy) = (s.u[0][p], s.u[1][p]);
            let r = [(pl.x(i) + ux) - m.p[0], (pl.y(j) + uy) - m.p[1], rz];
            let du = [ux - s.up[0][p], uy - s.up[1][p], duz];
            let dc = [m.p[0] - m.prev[0], m.p[1] - m.prev[1], m.p[2] - m.prev[2]];
            law3::marker(r, inv_f, m.radius, m.km, m.zm, du, dc)
        }
    }
}

/// Each marker's reaction to the block as a step left it, summed over its
/// footprint layer by layer, row by row, column by column.
pub fn reactions(c: &VolumeCoefficients, s: &VolumeState, out: &mut Vec<VolumeReaction>) {
    let to_newtons = (c.layer.mass / (c.layer.tech * c.layer.tech)) as f32;
    let (w, h) = (c.width(), c.height());
    out.clear();
    for m in s.markers.as_slice() {
        let (cols, rows, layers) = footprint(c, s.reach, m);
        let inv_f = 1.0 / m.flattening;
        let mut r = VolumeReaction { id: m.id, ..Default::default() };
        let mut sum = [0.0f32; 3];
        for k in layers {
            for j in rows.clone() {
                for i in cols.clone() {
                    let p = (k * h + j) * w + i;
                    let (f, within, depth) = marker_force(c, s, m, inv_f, p, i, j, k);
                    if within {
                        r.contacts += 1;
                        r.depth = r.depth.max(depth);
                        for a in 0..3 {
                            sum[a] += f[a];
                        }
                    }
                }
            }
        }
        r.force = sum.map(|v| -v * to_newtons);
        out.push(r);
    }
}
