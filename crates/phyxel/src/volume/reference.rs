//! The naive volume kernel: one phyxel at a time, every marker tested
//! against every phyxel, the faces' rule looked up for every link. Written
//! to be read against docs/model.md#volumes-the-3d-dpcm; the fast kernel is
//! held to it bit for bit (it sums in the same order and form).

use super::state::{self, VolumeReaction, VolumeState};
use super::{step, VolumeBackend, VolumeCoefficients, VolumeError};
use crate::markers::Marker;

pub struct VolumeReference {
    coef: VolumeCoefficients,
    state: VolumeState,
    reactions: (bool, Vec<VolumeReaction>),
}

impl VolumeReference {
    pub fn new(coef: VolumeCoefficients) -> VolumeReference {
        VolumeReference { state: VolumeState::at_rest(&coef), coef, reactions: (false, Vec::new()) }
    }

    fn step_flushed(&mut self) -> Result<(), VolumeError> {
        let c = &self.coef;
        let s = &self.state;
        let (w, h, d) = (c.width(), c.height(), c.depth);
        let comps = VolumeState::components(c);
        let mut next: [Vec<f32>; 3] = std::array::from_fn(|a| vec![0.0; s.u[a].len()]);
        let mut l_next = s.l.clone();
        let mut order = Vec::new();
        s.markers.summation_order(&c.layer.calibration, &mut order);
        let markers = s.markers.as_slice();
        for k in 0..d {
            for j in 0..h {
                for i in 0..w {
                    let p = (k * h + j) * w + i;

                    // 1. markers
                    let mut fm = [0.0f32; 3];
                    for &o in &order {
                        let m = &markers[o as usize];
                        let (f, _, _) = state::marker_force(c, s, m, 1.0 / m.flattening, p, i, j, k);
                        for a in comps.clone() {
                            fm[a] += f[a];
                        }
                    }

                    let (v, l) = step::phyxel(c, s, fm, p, i, j, k);
                    for a in comps.clone() {
                        if !v[a].is_finite() {
                            return Err(VolumeError { step: s.step + 1, i, j, k, value: v[a] });
                        }
                        next[a][p] = v[a];
                        l_next[a][p] = l[a];
                    }
                }
            }
        }
        let s = &mut self.state;
        for ((u, up), next) in s.u.iter_mut().zip(s.up.iter_mut()).zip(next.iter_mut()) {
            *up = std::mem::replace(u, std::mem::take(next));
        }
        s.l = l_next;
        s.step += 1;
        s.measure_reach(&self.coef);
        if self.reactions.0 {
            state::reactions(&self.coef, s, &mut self.reactions.1);
        }
        Ok(())
    }
}

impl VolumeBackend for VolumeReference {
    fn as_any(&self) -> &dyn std::any::Any {
        self
    }

    fn coefficients(&self) -> &VolumeCoefficients {
        &self.coef
    }
    fn set_markers(&mut self, markers: &[Marker]) {
        self.state.markers.update(markers, &self.coef.layer);
    }
    fn step(&mut self) -> Result<(), VolumeError> {
        let mode = crate::simulation::flush_subnormals();
        let r = self.step_flushed();
        crate::simulation::restore_subnormals(mode);
        r
    }
    fn steps_done(&self) -> u64 {
        self.state.step
    }
    fn state(&self) -> &VolumeState {
        &self.state
    }
    fn reset(&mut self) {
        self.state = VolumeState::at_rest(&self.coef);
        self.reactions.1.clear();
    }
    fn set_displacement(&mut self, values: &[f32]) -> Result<(), crate::simulation::FieldMismatch> {
        self.state.set_displacement(&self.coef, values)
    }
    fn describe(&self) -> String {
        "volume reference (naive, 1 thread)".into()
    }
    fn set_reactions(&mut self, on: bool) {
        self.reactions = (on, Vec::new());
    }
    fn reactions(&self) -> &[VolumeReaction] {
        &self.reactions.1
    }
}
