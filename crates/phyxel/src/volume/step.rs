//! One phyxel's step after its markers' force (docs/model.md#one-step):
//! the links, grouped or link by link, the ground and the integration.
//! The reference kernel runs it for every phyxel, the fast kernel for the
//! phyxels its vector loops leave out: one code, the same bits.

use super::law as law3;
use super::state::{neighbour, Neighbour3, VolumeState};
use super::VolumeCoefficients;
use crate::model::{GroundLaw, Motion};
use crate::simulation::law::{self, GroundAt};

/// The ground of phyxel p (column `col`): K0, Z0, threshold, mobility.
#[inline(always)]
pub fn ground_at(c: &VolumeCoefficients, p: usize, col: usize) -> GroundAt {
    let (g0, fields) = (&c.layer.ground, &c.layer.fields);
    GroundAt {
        k0: fields.k0.as_ref().map_or(g0.k0, |v| v[col]),
        z0: c.z0_at(p),
        threshold: fields.threshold.as_ref().map_or(g0.threshold, |v| v[col]),
        mobile: c.mobile_at(p),
    }
}

/// The new rest displacement of phyxel p: the plastic rule, or L0.
#[inline(always)]
pub fn rest(c: &VolumeCoefficients, s: &VolumeState, p: usize, threshold: f32) -> [f32; 3] {
    let g0 = &c.layer.ground;
    let l0v = [0.0, 0.0, g0.rest_length];
    if g0.law != GroundLaw::Plastic {
        l0v
    } else if c.motion == Motion::Pins {
        [0.0, 0.0, law::plastic::<true>(s.u[2][p], s.l[2][p], g0.rest_length, threshold, g0.recovery)]
    } else {
        let u = [s.u[0][p], s.u[1][p], s.u[2][p]];
        law3::plastic(u, [s.l[0][p], s.l[1][p], s.l[2][p]], l0v, threshold, g0.recovery)
    }
}

/// The displacement at n+1 and the rest displacement of phyxel p at
/// (i, j, k), given its markers' force `fm` (components a pin lacks are 0).
pub fn phyxel(
    c: &VolumeCoefficients,
    s: &VolumeState,
    fm: [f32; 3],
    p: usize,
    i: usize,
    j: usize,
    k: usize,
) -> ([f32; 3], [f32; 3]) {
    let comps = VolumeState::components(c);
    let (kn, zn, slope) = (c.layer.links.kn, c.layer.links.zn, c.layer.links.slope);
    let potential = |a: usize, n: usize| law::potential(kn, zn, s.u[a][n], s.u[a][n] - s.up[a][n]);
    let col = j * c.width() + i;
    // 2. links: grouped, or link by link in stencil order
    let mut fnb = [0.0f32; 3];
    if let Some(g) = c.grouped.filter(|g| g.at(i, j, k)) {
        for a in comps.clone() {
            let rest = law::potential(kn, zn, VolumeState::l0(c, a), 0.0);
            fnb[a] = g.force(potential(a, p), |di, dj, dk| match neighbour(c, i, j, k, di, dj, dk) {
                Neighbour3::Phyxel(n) => potential(a, n),
                Neighbour3::Rest | Neighbour3::Absent => rest,
            });
        }
    } else {
        let mut acc = [(0.0f32, 0.0f32); 3];
        for (li, link) in c.links.iter().enumerate() {
            let at = |a: usize| match neighbour(c, i, j, k, link.di, link.dj, link.dk) {
                Neighbour3::Phyxel(n) => Some((s.u[a][n], s.u[a][n] - s.up[a][n])),
                Neighbour3::Rest => Some((VolumeState::l0(c, a), 0.0)),
                Neighbour3::Absent => None,
            };
            if at(2).is_none() {
                continue;
            }
            let (wk, wz) = c.link_weight(li, i, j);
            if slope > 0.0 && c.motion == Motion::Free {
                let dvec: [f32; 3] = std::array::from_fn(|a| at(a).unwrap().0 - s.u[a][p]);
                let e = law3::slope(dvec, slope);
                for a in 0..3 {
                    let (_, dzj) = at(a).unwrap();
                    acc[a].0 += wk * e[a];
                    acc[a].1 += wz * (dzj - (s.u[a][p] - s.up[a][p]));
                }
            } else {
                for a in comps.clone() {
                    let (zj, dzj) = at(a).unwrap();
                    let (zi, dzi) = (s.u[a][p], s.u[a][p] - s.up[a][p]);
                    if slope > 0.0 {
                        law::link::<true>(zi, dzi, zj, dzj, wk, wz, slope, &mut acc[a]);
                    } else {
                        law::link::<false>(zi, dzi, zj, dzj, wk, wz, slope, &mut acc[a]);
                    }
                }
            }
        }
        for a in comps.clone() {
            fnb[a] = law::neighbours(kn, zn, acc[a]);
        }
    }

    // 3. the ground
    let g = ground_at(c, p, col);
    let l = rest(c, s, p, g.threshold);

    // 4. integration
    let mut v = [0.0f32; 3];
    for a in comps {
        v[a] = law::integrate::<true>(s.u[a][p], s.up[a][p], l[a], g, fnb[a], fm[a]);
    }
    (v, l)
}
