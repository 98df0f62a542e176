//! Neighbour topologies as stencils of symmetric links.

use crate::model::{Neighbours, TopologyKind};

/// One directed link of a stencil: phyxel (i, j) ↔ (i + di, j + dj), weight w.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Link {
    pub di: i32,
    pub dj: i32,
    pub w: f32,
}

impl Link {
    /// A link is "forward" when it points up, or right along its row. Every
    /// undirected link is stored once, at its backward end, as a forward link.
    pub fn is_forward(&self) -> bool {
        self.dj > 0 || (self.dj == 0 && self.di > 0)
    }
}

/// The directed links of every phyxel, mirrored so that `w_ij = w_ji`.
///
/// Order matters: both kernels sum forces in this order. For stencils
/// within 3×3 the order is always the eight directions of [`Stencil::DIRS`].
#[derive(Debug, Clone, PartialEq)]
pub struct Stencil {
    pub links: Vec<Link>,
}

impl Stencil {
    /// The eight directions of a 3×3 stencil: E, W, N, S, NE, SW, NW, SE.
    /// Even indices are forward, `k + 1` is the reverse of `k`.
    pub const DIRS: [(i32, i32); 8] = [(1, 0), (-1, 0), (0, 1), (0, -1), (1, 1), (-1, -1), (-1, 1), (1, -1)];

    /// Build the stencil of a neighbour description.
    pub fn from_neighbours(n: &Neighbours) -> Stencil {
        let wd = n.diagonal_weight;
        match n.topology {
            TopologyKind::None => Stencil { links: vec![] },
            TopologyKind::Axis => Stencil::dirs3x3([1.0, 0.0]),
            TopologyKind::Diagonal => Stencil::dirs3x3([0.0, wd]),
            TopologyKind::Moore => Stencil::dirs3x3([1.0, wd]),
            // a volume's stencils, within one layer (crate::volume adds the layers' links)
            TopologyKind::Faces => Stencil::dirs3x3([1.0, 0.0]),
            TopologyKind::Edges | TopologyKind::All => Stencil::dirs3x3([1.0, wd]),
            TopologyKind::Stochastic => {
                let base = Neighbours { topology: n.base.unwrap_or(TopologyKind::Moore), ..n.clone() };
                Stencil::from_neighbours(&base)
            }
            TopologyKind::Radius => {
                let r = n.radius.unwrap_or(1.0);
                let reach = r.floor() as i32;
                let mut links = Vec::new();
                for dj in -reach..=reach {
                    for di in -reach..=reach {
                        let d2 = (di * di + dj * dj) as f32;
                        if d2 == 0.0 || d2 > r * r {
                            continue;
                        }
                        let diagonal = di != 0 && dj != 0;
                        links.push(Link {
                            di,
                            dj,
                            w: if diagonal && di.abs() == 1 && dj.abs() == 1 { wd } else { 1.0 },
                        });
                    }
                }
                Stencil::canonical(links)
            }
            TopologyKind::Custom => {
                let mut links: Vec<Link> = Vec::new();
                for e in n.stencil.as_deref().unwrap_or(&[]) {
                    let l = Link { di: e[0] as i32, dj: e[1] as i32, w: e[2] };
                    // mirror, keeping the larger weight if both were given
                    for m in [l, Link { di: -l.di, dj: -l.dj, w: l.w }] {
                        match links.iter_mut().find(|x| x.di == m.di && x.dj == m.dj) {
                            Some(x) => x.w = x.w.max(m.w),
                            None => links.push(m),
                        }
                    }
                }
                Stencil::canonical(links)
            }
        }
    }

    /// Axis links weigh `w[0]`, diagonal ones `w[1]`, in the order of `DIRS`.
    fn dirs3x3(w: [f32; 2]) -> Stencil {
        let links = Self::DIRS
            .iter()
            .map(|&(di, dj)| Link { di, dj, w: if di != 0 && dj != 0 { w[1] } else { w[0] } })
            .filter(|l| l.w > 0.0)
            .collect();
        Stencil::canonical(links)
    }

    /// Put a stencil in canonical order: 3×3 ones in `DIRS` order (with the
    /// zero-weight directions dropped), others by distance then angle, each
    /// forward link followed by its reverse.
    fn canonical(mut links: Vec<Link>) -> Stencil {
        links.retain(|l| l.w > 0.0);
        let key = |l: &Link| {
            let dir = Self::DIRS.iter().position(|&d| d == (l.di, l.dj)).unwrap_or(8);
            let (fi, fj) = if l.is_forward() { (l.di, l.dj) } else { (-l.di, -l.dj) };
            (dir, fi * fi + fj * fj, fj, fi, !l.is_forward())
        };
        links.sort_by_key(key);
        Stencil { links }
    }

    /// The largest |di| or |dj|.
    pub fn reach(&self) -> usize {
        self.links.iter().map(|l| l.di.unsigned_abs().max(l.dj.unsigned_abs()) as usize).max().unwrap_or(0)
    }

    /// Weight of each of the eight `DIRS` (0 where absent), for stencils of reach ≤ 1.
    pub fn dir_weights(&self) -> [f32; 8] {
        let mut w = [0.0; 8];
        for l in &self.links {
            if let Some(k) = Self::DIRS.iter().position(|&d| d == (l.di, l.dj)) {
                w[k] = l.w;
            }
        }
        w
    }

    /// Sum of link weights of axis and of diagonal links, and of all links.
    pub fn weight_sums(&self) -> (f32, f32, f32) {
        let mut axis = 0.0;
        let mut diag = 0.0;
        let mut all = 0.0;
        for l in &self.links {
            all += l.w;
            if l.di.abs() + l.dj.abs() == 1 {
                axis += l.w;
            } else if l.di.abs() == 1 && l.dj.abs() == 1 {
                diag += l.w;
            }
        }
        (axis, diag, all)
    }
}

/// Whether the stochastic topology keeps the undirected link whose forward
/// end is (i, j) in direction (di, dj). A hash of the link, so that every
/// backend and every thread agrees without sharing state.
pub fn stochastic_keep(seed: u64, probability: f32, i: i64, j: i64, di: i32, dj: i32) -> bool {
    let mut h = seed ^ 0x9E37_79B9_7F4A_7C15;
    for v in [i as u64, j as u64, di as i64 as u64, dj as i64 as u64] {
        h = splitmix(h ^ v);
    }
    ((h >> 40) as f32) / ((1u64 << 24) as f32) < probability
}

fn splitmix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn moore_is_in_dirs_order_and_symmetric() {
        let s = Stencil::from_neighbours(&Neighbours::default());
        let got: Vec<_> = s.links.iter().map(|l| (l.di, l.dj)).collect();
        assert_eq!(got, Stencil::DIRS.to_vec());
        assert_eq!(s.reach(), 1);
    }

    #[test]
    fn radius_two_has_twelve_links() {
        let n = Neighbours { topology: TopologyKind::Radius, radius: Some(2.0), ..Default::default() };
        let s = Stencil::from_neighbours(&n);
        assert_eq!(s.links.len(), 12);
        for l in &s.links {
            assert!(s.links.iter().any(|m| m.di == -l.di && m.dj == -l.dj && m.w == l.w));
        }
        assert_eq!(s.reach(), 2);
    }
}
