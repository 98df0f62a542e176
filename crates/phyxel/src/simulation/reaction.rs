//! What each marker feels (docs/model.md#what-a-marker-feels): the
//! reaction of the phyxels it pushes, the number it touches and how deep
//! it goes. The DPCM never applies it to its markers (the paper's model is
//! one-way); it is an output, and the input of an optional coupling.
//!
//! The CPU kernels compute it here, from the state and markers a step
//! reads, over each marker's footprint only (its cost follows the contact
//! area, not the grid); the GPU computes the same sums in
//! `phyxel-gpu/src/simulation/reaction.wgsl`.

use super::law;
use crate::markers::ActiveMarker;
use crate::model::Coefficients;

/// One marker's reaction in one step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Reaction {
    /// The marker's id (as its source gave it).
    pub id: u32,
    /// The force the phyxels exert on the marker along the plane's normal,
    /// in newtons: minus the sum of the marker forces it applied, each a
    /// per-step force times m/Tech². Positive pushes the marker up, away
    /// from the plane.
    pub force: f32,
    /// The deepest penetration, `max(R − d)` over the phyxels it touches
    /// (world units; `d` is the flattened distance of the law), 0 when none.
    pub depth: f32,
    /// How many phyxel tips are within R (`d < R`).
    pub contacts: u32,
}

impl Reaction {
    /// The contact area: contacts × one phyxel's area (m²).
    pub fn area(&self, coef: &Coefficients) -> f32 {
        self.contacts as f32 * coef.placement.pitch[0] * coef.placement.pitch[1]
    }
}

/// The factor from a per-step force to newtons, `m / Tech²`.
pub fn newtons_per_step_force(coef: &Coefficients) -> f32 {
    (coef.mass / (coef.tech * coef.tech)) as f32
}

/// Each marker's reaction to the step that reads heights `z` (at n) and
/// `zp` (at n−1), in the markers' order. Each marker's forces are summed row by row,
/// column by column, in f32 (the order the GPU's reduction does not
/// keep: the two agree to rounding, not to the bit).
pub fn reactions(coef: &Coefficients, z: &[f32], zp: &[f32], markers: &[ActiveMarker], out: &mut Vec<Reaction>) {
    let to_newtons = newtons_per_step_force(coef);
    let pl = &coef.placement;
    let w = coef.width();
    out.clear();
    out.extend(markers.iter().map(|m| {
        let (mut sum, mut depth, mut contacts) = (0.0f32, 0.0f32, 0u32);
        let inv_f = 1.0 / m.flattening;
        let dzm = m.dz();
        let cols = pl.columns_within(m.p[0], m.radius);
        for j in pl.rows_within(m.p[1], m.radius) {
            let dy = pl.y(j) - m.p[1];
            for i in cols.clone() {
                let p = j * w + i;
                let dz = pl.plane + z[p] - m.p[2];
                let f = law::marker(pl.x(i) - m.p[0], dy, dz, inv_f, m.radius, m.km, m.zm, z[p] - zp[p], dzm);
                let (within, reach) = law::marker_reach(pl.x(i) - m.p[0], dy, dz, inv_f, m.radius);
                if within {
                    contacts += 1;
                    depth = depth.max(reach);
                }
                sum += f;
            }
        }
        Reaction { id: m.id, force: -sum * to_newtons, depth, contacts }
    }));
}

/// A CPU backend's reactions: whether they are asked for, and those of the
/// last step taken.
#[derive(Debug, Clone, Default)]
pub(crate) struct Reactions {
    pub on: bool,
    pub last: Vec<Reaction>,
}

impl Reactions {
    /// Before a step that reads `z`, `zp` and `markers`: its reactions, when asked for.
    pub fn before_step(&mut self, coef: &Coefficients, z: &[f32], zp: &[f32], markers: &[ActiveMarker]) {
        if self.on {
            reactions(coef, z, zp, markers, &mut self.last);
        }
    }

    pub fn set(&mut self, on: bool) {
        self.on = on;
        self.last.clear();
    }
}
