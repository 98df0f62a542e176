//! What each marker feels (docs/model.md#what-a-marker-feels): the
//! reaction of the phyxels it pushes, the number it touches and how deep
//! it goes. The DPCM never applies it to its markers (the paper's model is
//! one-way); it is an output, and the input of an optional coupling.
//!
//! It is the force the markers of the last step exert on the coat as a
//! batch of steps left it (heights at n and n−1): what those markers push
//! against now, and what the next step would apply if they stayed. The
//! CPU kernels compute it here, over each marker's footprint only (its
//! cost follows the contact area, not the grid), once a batch; the GPU
//! computes the same sums in `phyxel-gpu/src/simulation/reaction.wgsl`.

use super::law;
use crate::coefficients::Coefficients;
use crate::markers::ActiveMarker;

pub use crate::markers::Reaction;

/// What a marker feels, in the model's terms.
impl Reaction {
    /// The contact area: contacts × one phyxel's area (m²).
    pub fn area(&self, coef: &Coefficients) -> f32 {
        self.contacts as f32 * coef.calibration.pitch[0] * coef.calibration.pitch[1]
    }
}

/// The factor from a per-step force to newtons, `m / Tech²`.
pub fn newtons_per_step_force(coef: &Coefficients) -> f32 {
    (coef.mass / (coef.tech * coef.tech)) as f32
}

/// Each marker's reaction to the coat at heights `z` (at n) and `zp` (at
/// n−1), in the markers' order. Each marker's forces are summed row by row,
/// column by column, in f32 (the order the GPU's reduction does not
/// keep: the two agree to rounding, not to the bit).
pub fn reactions(coef: &Coefficients, z: &[f32], zp: &[f32], markers: &[ActiveMarker], out: &mut Vec<Reaction>) {
    let to_newtons = newtons_per_step_force(coef);
    let pl = &coef.calibration;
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
    /// After the steps of a batch, with the heights `z`, `zp` they ended
    /// in and the markers of the last step: their reactions, when asked for.
    pub fn after_steps(&mut self, coef: &Coefficients, z: &[f32], zp: &[f32], markers: &[ActiveMarker]) {
        if self.on {
            reactions(coef, z, zp, markers, &mut self.last);
        }
    }

    /// Turn on or off; what the last step felt stays unless this turns them off.
    pub fn set(&mut self, on: bool) {
        self.on = on;
        if !on {
            self.last.clear();
        }
    }
}
