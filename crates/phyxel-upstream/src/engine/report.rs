//! What an engine reports of itself: its energy and momentum, and how much
//! of its stability limit it uses.

use super::{add_to, dot, scale, sub, Engine, V};
use crate::scene::LinkKind;

impl Engine {
    /// Kinetic energy `Σ ½·m·v²` of the mobile masses (J).
    pub fn kinetic_energy(&self) -> f64 {
        let mut e = 0.0;
        for i in 0..self.pos.len() {
            if self.inv_mass[i] > 0.0 {
                let v = scale(sub(self.pos[i], self.prev[i]), 1.0 / self.dt);
                e += 0.5 * dot(v, v) / self.inv_mass[i];
            }
        }
        e
    }

    /// Total momentum `Σ m·(x[n] − x[n−1])/T` of the mobile masses.
    pub fn momentum(&self) -> V {
        let mut p = [0.0; 3];
        for i in 0..self.pos.len() {
            if self.inv_mass[i] > 0.0 {
                add_to(&mut p, scale(sub(self.pos[i], self.prev[i]), 1.0 / (self.inv_mass[i] * self.dt)));
            }
        }
        p
    }

    /// The stability report (like the DPCM's): the largest `(λK + 2·λZ)/M`
    /// over the masses (a Gershgorin bound of the step's stiffness and
    /// damping), as a fraction of the limit 4: at the last sample and the
    /// largest over the run.
    pub fn stability(&self) -> Stability {
        Stability { used: self.last_margin_used, peak_used: self.peak_margin_used }
    }

    /// Per-step coefficients of the explicit links, for the report.
    pub fn link_summary(&self) -> Vec<(LinkKind, f64, f64)> {
        let mut v: Vec<(LinkKind, f64, f64)> = Vec::new();
        for l in &self.links {
            let m = self.inv_mass[l.a].max(self.inv_mass[l.b]);
            v.push((l.kind, l.k * m, l.z * m));
        }
        v
    }
}

/// How much of the stability limit (`λK + 2·λZ < 4`, per mass) the model uses.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stability {
    pub used: f64,
    pub peak_used: f64,
}

impl Stability {
    pub fn is_stable(&self) -> bool {
        self.peak_used < 1.0
    }
}
