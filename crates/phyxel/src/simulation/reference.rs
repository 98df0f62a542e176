//! The naive reference kernel: one phyxel at a time, every marker tested
//! against every phyxel, the edge rule looked up for every link. Written to
//! be read against docs/model.md, not to be fast; the tests hold the fast
//! kernel and the GPU to it. It sums in the same order and form as they do
//! (see [`GroupedLinks`], [`crate::MarkerSet::summation_order`]), so that
//! all three agree to the bit, even where a discontinuity of the model
//! would turn a rounding into a visible difference.

use super::law::{self, GroundAt};
use super::{Backend, GridMismatch, GroupedLinks, SimulationError, State};
use crate::coefficients::Coefficients;
use crate::geometry::{neighbour, Neighbour};
use crate::markers::Marker;
use crate::model::GroundLaw;

pub struct ReferenceSimulation {
    coef: Coefficients,
    state: State,
}

impl ReferenceSimulation {
    pub fn new(coef: Coefficients) -> ReferenceSimulation {
        ReferenceSimulation { state: State::at_rest(&coef), coef }
    }

    pub fn heights(&self) -> &[f32] {
        &self.state.z
    }
    pub fn rest_lengths(&self) -> &[f32] {
        &self.state.l
    }

    /// One step, subnormals flushed (see [`super::flush_subnormals`]).
    fn step_flushed(&mut self) -> Result<(), SimulationError> {
        let c = &self.coef;
        let (w, h) = (c.width(), c.height());
        let s = &self.state;
        let l0 = c.ground.rest_length;
        let mut z_next = vec![0.0f32; w * h];
        let mut l_next = s.l.clone();
        let mut order = Vec::new();
        s.markers.summation_order(&c.calibration, &mut order);
        let grouped = GroupedLinks::of(c);
        let (kn, zn) = (c.links.kn, c.links.zn);
        // a phyxel's link potential, and what stands beyond a fixed edge
        let potential = |n: usize| law::potential(kn, zn, s.z[n], s.z[n] - s.zp[n]);
        let rest_potential = law::potential(kn, zn, l0, 0.0);
        for j in 0..h {
            for i in 0..w {
                let p = j * w + i;
                let (z, zp) = (s.z[p], s.zp[p]);
                let dz = z - zp;

                // 1. markers acting on the phyxel (unidirectional)
                let mut marker_force = 0.0f32;
                for &k in &order {
                    let m = &s.markers.as_slice()[k as usize];
                    let dx = c.calibration.x(i) - m.p[0];
                    let dy = c.calibration.y(j) - m.p[1];
                    let dzm = c.calibration.plane + z - m.p[2];
                    marker_force += law::marker(dx, dy, dzm, 1.0 / m.flattening, m.radius, m.km, m.zm, dz, m.dz());
                }

                // 2. neighbours, with the edge rule: grouped where the fast
                // kernel groups them, else link by link in stencil order
                let grouped_force = grouped.filter(|g| g.at(i, j)).map(|g| {
                    g.force(potential(p), |di, dj| match neighbour(c.edge, w, h, i, j, di, dj) {
                        Neighbour::Phyxel(n) => potential(n),
                        Neighbour::Rest | Neighbour::Absent => rest_potential,
                    })
                });
                let mut acc = (0.0f32, 0.0f32);
                for (li, link) in c.links.stencil.links.iter().enumerate() {
                    if grouped_force.is_some() {
                        break;
                    }
                    let (zj, zpj) = match neighbour(c.edge, w, h, i, j, link.di, link.dj) {
                        Neighbour::Phyxel(n) => (s.z[n], s.zp[n]),
                        Neighbour::Rest => (l0, l0),
                        Neighbour::Absent => continue,
                    };
                    let (wk, wz) = c.link_weight(li, i as i64, j as i64);
                    if c.links.slope > 0.0 {
                        law::link::<true>(z, dz, zj, zj - zpj, wk, wz, c.links.slope, &mut acc);
                    } else {
                        law::link::<false>(z, dz, zj, zj - zpj, wk, wz, c.links.slope, &mut acc);
                    }
                }

                // 3. the ground
                let f = &c.fields;
                let g = GroundAt {
                    k0: f.k0.as_ref().map_or(c.ground.k0, |v| v[p]),
                    z0: f.z0.as_ref().map_or(c.ground.z0, |v| v[p]),
                    threshold: f.threshold.as_ref().map_or(c.ground.threshold, |v| v[p]),
                    mobile: f.mobile.as_ref().map_or(1.0, |v| v[p]),
                };
                let l = if c.ground.law == GroundLaw::Plastic {
                    law::plastic::<true>(z, s.l[p], l0, g.threshold, c.ground.recovery)
                } else {
                    l0
                };

                // 4. the new height
                let nb = grouped_force.unwrap_or_else(|| law::neighbours(kn, zn, acc));
                let z1 = law::integrate::<true>(z, zp, l, g, nb, marker_force);
                if !z1.is_finite() {
                    return Err(SimulationError { step: s.step + 1, i, j, value: z1 });
                }
                z_next[p] = c.quantiser.map_or(z1, |q| q.apply(z1));
                l_next[p] = l;
            }
        }
        let s = &mut self.state;
        s.zp = std::mem::replace(&mut s.z, z_next);
        s.l = l_next;
        s.step += 1;
        s.reactions.after_steps(&self.coef, &s.z, &s.zp, s.markers.as_slice());
        Ok(())
    }
}

impl Backend for ReferenceSimulation {
    fn coefficients(&self) -> &Coefficients {
        &self.coef
    }

    fn set_coefficients(&mut self, coef: Coefficients) -> Result<(), GridMismatch> {
        State::check_grid(&self.coef, &coef)?;
        self.coef = coef;
        Ok(())
    }

    fn set_markers(&mut self, markers: &[Marker]) {
        self.state.markers.update(markers, &self.coef);
    }

    fn step(&mut self) -> Result<(), SimulationError> {
        let mode = super::flush_subnormals();
        let r = self.step_flushed();
        super::restore_subnormals(mode);
        r
    }

    fn steps_done(&self) -> u64 {
        self.state.step
    }

    fn read_heights(&self, out: &mut Vec<f32>) {
        out.clear();
        out.extend_from_slice(&self.state.z);
    }

    fn read_rest_lengths(&self, out: &mut Vec<f32>) {
        out.clear();
        out.extend_from_slice(&self.state.l);
    }

    fn read_velocity(&self, out: &mut Vec<f32>) {
        out.clear();
        out.extend(self.state.z.iter().zip(&self.state.zp).map(|(a, b)| a - b));
    }

    fn set_heights(&mut self, z: &[f32]) -> Result<(), crate::simulation::FieldMismatch> {
        self.state.set_heights(z)
    }

    fn reset(&mut self) {
        let on = self.state.reactions.on;
        self.state = State::at_rest(&self.coef);
        self.state.reactions.on = on;
    }

    fn describe(&self) -> String {
        "reference (naive, 1 thread)".into()
    }

    fn set_reactions(&mut self, on: bool) {
        self.state.reactions.set(on);
    }

    fn reactions(&self) -> &[super::Reaction] {
        &self.state.reactions.last
    }
}
