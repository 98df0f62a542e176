//! Which arithmetic form sums a phyxel's links, decided once for every
//! backend, so that the fast kernel, the reference kernel and the GPU give
//! the same bits (docs/model.md#precision-and-determinism).
//!
//! A 3×3 stencil with one axis weight and one diagonal weight, no slope
//! threshold and no per-link weights is summed in the *grouped* form: each
//! phyxel's link potential `y = Kn·z + Zn·Δz` ([`law::potential`]), then
//! `w·((y_W + y_E) + (y_N + y_S) − 4·y_i)` and the same over the diagonals
//! ([`law::group4`]). Every other phyxel sums link by link ([`law::link`]).
//! The two forms are the same force but round differently, and a model
//! with a discontinuity (a marker's sign at its centre height, a plastic or
//! slope threshold) turns one rounding into a visible difference: so every
//! kernel computes each phyxel in the form the fast kernel uses for it.

use super::LANES;
use crate::coefficients::Coefficients;
use crate::geometry::Stencil;
use crate::model::Edge;
use crate::simulation::law;

/// The grouped form of a model's links, where it applies.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GroupedLinks {
    /// Present directions in `Stencil::DIRS` order: 0x0F axis, 0xF0 diagonal, 0xFF Moore.
    pub mask: u8,
    /// The weight of the axis links and of the diagonal links.
    pub axis: f32,
    pub diagonal: f32,
    /// Every phyxel (the wavefront kernel: an edge whose outside is known,
    /// a grid a vector wide); else only the interior of a grid wide enough
    /// for whole vectors between its border columns.
    pub everywhere: bool,
    pub width: usize,
    pub height: usize,
}

/// The mask of [`GroupedLinks`] for a stencil, or 0 when its links are not
/// a whole axis, diagonal or Moore group of one weight per group.
pub fn group_mask(st: &Stencil) -> u8 {
    let dirs: Vec<(i32, i32)> = st.links.iter().map(|l| (l.di, l.dj)).collect();
    let want = |m: u8| -> Vec<(i32, i32)> { (0..8).filter(|k| m & (1 << k) != 0).map(|k| Stencil::DIRS[k]).collect() };
    // the grouped form sums a group's four links before weighting them, so
    // it needs one weight per group: a custom stencil whose N/S links weigh
    // other than its E/W links takes the link-by-link form
    let w = st.dir_weights();
    let uniform = w[0] == w[2] && w[4] == w[6];
    [0x0Fu8, 0xF0, 0xFF].into_iter().find(|&m| uniform && want(m) == dirs).unwrap_or(0)
}

impl GroupedLinks {
    /// The narrowest grid whose interior is grouped when the form does not
    /// cover every phyxel: whole vectors between the border columns.
    pub const MIN_INTERIOR_WIDTH: usize = 2 + LANES;

    /// The grouped form of a model, or `None` when every phyxel sums link by link.
    pub fn of(c: &Coefficients) -> Option<GroupedLinks> {
        let st = &c.links.stencil;
        let mask = group_mask(st);
        if mask == 0 || c.links.slope > 0.0 || c.fields.link_k.is_some() {
            return None;
        }
        let w = st.dir_weights();
        let (width, height) = (c.width(), c.height());
        Some(GroupedLinks {
            mask,
            axis: w[0],
            diagonal: w[4],
            everywhere: c.edge != Edge::Free && width >= LANES && height >= 2,
            width,
            height,
        })
    }

    /// Whether phyxel (i, j) is summed in the grouped form.
    pub fn at(&self, i: usize, j: usize) -> bool {
        self.everywhere
            || (self.width >= Self::MIN_INTERIOR_WIDTH
                && (1..self.height - 1).contains(&j)
                && (1..self.width - 1).contains(&i))
    }

    /// The neighbour force on a phyxel of potential `yi`, from the
    /// potentials `y(di, dj)` of its neighbours (the rest potential beyond a
    /// fixed edge, the wrapped phyxel's across a periodic one), in the
    /// order every kernel sums them.
    #[inline(always)]
    pub fn force(&self, yi: f32, y: impl Fn(i32, i32) -> f32) -> f32 {
        let yi4 = 4.0 * yi;
        // axis: (W + E) + (N + S); diagonal: (NW + NE) + (SW + SE)
        let axis = law::group4((y(-1, 0) + y(1, 0)) + (y(0, 1) + y(0, -1)), yi4, self.axis);
        let diagonal = law::group4((y(-1, 1) + y(1, 1)) + (y(-1, -1) + y(1, -1)), yi4, self.diagonal);
        match self.mask {
            0x0F => axis,
            0xF0 => diagonal,
            _ => axis + diagonal,
        }
    }
}
