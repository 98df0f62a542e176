//! The two-way coupling (docs/upstream.md#two-way-coupling): which masses
//! feel the coat, what they felt last, and how close the coupling is to
//! instability. The engine adds the felt forces in its step.

use std::collections::HashMap;

use super::Engine;
use crate::scene::CouplingSpec;

/// How close a coupling is to instability: the coat, held rigid under a
/// coupled mass, is a spring of `contacts · km`; with the gain and one step
/// of delay, the mass's explicit step stays stable when
/// `value = gain · contacts · km · T² / M < 1` for its lightest mass M.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CouplingStability {
    pub gain: f64,
    pub lightest: f64,
    pub contacts: usize,
    pub km: f64,
    pub value: f64,
}

impl CouplingStability {
    pub fn is_stable(&self) -> bool {
        self.value < 1.0
    }
}

impl Engine {
    /// Mark the masses `c` names (by `names`, or their group) as coupled;
    /// the key and the message of what is wrong.
    pub(super) fn couple(&mut self, c: &CouplingSpec, names: &HashMap<String, usize>) -> Result<(), (String, String)> {
        if self.dims != 3 {
            return Err((
                "coupling".into(),
                "needs a 3D scene (`dims = 3`): the coat pushes its markers along the plane's normal, z".into(),
            ));
        }
        if !(c.gain >= 0.0 && c.gain.is_finite()) {
            return Err(("coupling.gain".into(), format!("must be a non-negative number, got {}", c.gain)));
        }
        for (k, name) in c.masses.iter().enumerate() {
            let key = format!("coupling.masses[{k}]");
            let group = self.group_names.iter().position(|g| g == name);
            let hit: Vec<usize> = match (names.get(name), group) {
                (Some(&i), _) => vec![i],
                (None, Some(g)) => (0..self.pos.len()).filter(|&i| self.group[i] as usize == g).collect(),
                (None, None) => return Err((key, format!("no mass or group named `{name}`"))),
            };
            if hit.is_empty() {
                return Err((key, format!("`{name}` has no mass at the start (emitted masses cannot feel the coat)")));
            }
            for i in hit {
                if !self.is_marker_group[self.group[i] as usize] || self.inv_mass[i] == 0.0 {
                    return Err((key, format!("`{name}` must be mobile masses that are markers, to feel the coat")));
                }
                self.coupled[i] = true;
            }
        }
        Ok(())
    }

    /// Whether some masses feel the coat.
    pub fn is_coupled(&self) -> bool {
        self.coupled.iter().any(|&c| c)
    }

    /// The coupling's gain.
    pub fn coupling_gain(&self) -> f64 {
        self.coupling_gain
    }

    /// What the coat's phyxels exerted on each marker (id, newtons along
    /// z), sorted by id; coupled masses feel it, times the gain, at every
    /// step until the next call. A coupled mass whose marker is not listed
    /// feels nothing.
    pub fn feel(&mut self, felt: &[(u32, f32)]) {
        for i in 0..self.pos.len() {
            if self.coupled[i] {
                self.felt[i] = match felt.binary_search_by_key(&self.id[i], |f| f.0) {
                    Ok(k) => felt[k].1 as f64 * self.coupling_gain,
                    Err(_) => 0.0,
                };
            }
        }
    }

    /// The coupling's stability (docs/upstream.md#two-way-coupling) against
    /// a coat whose markers have stiffness `km` (N/m per phyxel touched)
    /// and radius `radius` (the scene's own if it sets one), on phyxels
    /// `pitch` apart: `None` when the scene is not coupled.
    pub fn coupling_stability(&self, km: f64, radius: f64, pitch: [f64; 2]) -> Option<CouplingStability> {
        let lightest = (0..self.pos.len())
            .filter(|&i| self.coupled[i])
            .map(|i| 1.0 / self.inv_mass[i])
            .fold(f64::INFINITY, f64::min);
        if !lightest.is_finite() {
            return None;
        }
        let r = self.marker_radius.map_or(radius, |r| r as f64);
        // the phyxels a marker can touch: grid points within R of its centre
        let (ni, nj) = ((r / pitch[0]).ceil() as i64, (r / pitch[1]).ceil() as i64);
        let contacts = (-nj..=nj)
            .flat_map(|j| (-ni..=ni).map(move |i| (i, j)))
            .filter(|&(i, j)| ((i as f64 * pitch[0]).powi(2) + (j as f64 * pitch[1]).powi(2)).sqrt() < r)
            .count();
        let value = self.coupling_gain * contacts as f64 * km * self.dt * self.dt / lightest;
        Some(CouplingStability { gain: self.coupling_gain, lightest, contacts, km, value })
    }

    /// The force (N along z) each coupled mass feels now, by mass name order of creation.
    pub fn felt(&self) -> impl Iterator<Item = (usize, f64)> + '_ {
        (0..self.pos.len()).filter(|&i| self.coupled[i]).map(|i| (i, self.felt[i]))
    }

    /// The lowest coupled mass's height and the largest force a coupled
    /// mass feels (N), for reports; `None` when the scene is not coupled.
    pub fn coupling_report(&self) -> Option<(f64, f64)> {
        let mut it = (0..self.pos.len()).filter(|&i| self.coupled[i]).peekable();
        it.peek()?;
        Some(it.fold((f64::INFINITY, 0.0f64), |(z, f), i| (z.min(self.pos[i][2]), f.max(self.felt[i].abs()))))
    }
}
