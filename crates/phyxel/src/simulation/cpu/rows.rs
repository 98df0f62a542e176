//! The row kernels of the CPU simulation pass.
//!
//! A band of rows is computed row by row: first the marker forces of the
//! row (splat), then the interior phyxels in a loop over slices that the
//! compiler vectorises (one fused loop for the axis, diagonal and Moore
//! stencils; one pass per link for any other stencil), then the border
//! phyxels one by one with the edge rules. Every path calls the laws of
//! [`law`] in the same order, so their results agree to the bit.

use super::splat;
use super::LANES;
use crate::geometry::{neighbour, Calibration, Link, Neighbour, Stencil};
use crate::model::Edge;
use crate::simulation::law::{self, GroundAt};

/// The read-only inputs of one step, all whole-grid.
pub(super) struct Ctx<'a> {
    pub w: usize,
    pub h: usize,
    pub z: &'a [f32],
    pub zp: &'a [f32],
    pub l: &'a [f32],
    pub calibration: &'a Calibration,
    pub p: &'a Params,
    pub fields: &'a crate::coefficients::Fields,
}

/// Per-step scalars and the shape of the kernel to run.
#[derive(Debug, Clone)]
pub(super) struct Params {
    pub edge: Edge,
    pub l0: f32,
    pub kn: f32,
    pub zn: f32,
    pub slope: f32,
    pub recovery: f32,
    pub plastic: bool,
    pub ground: GroundAt,
    pub links: Vec<Link>,
    /// Present directions of a 3×3 stencil in `Stencil::DIRS` order
    /// (0x0F axis, 0xF0 diagonal, 0xFF Moore), or 0 for the general path.
    pub mask: u8,
    pub reach: usize,
    /// Whole-grid ground fields `[k0, z0, threshold, mobile]`, when any map is set.
    pub ground_fields: Option<[Vec<f32>; 4]>,
}

impl Ctx<'_> {
    /// Offset of row j in the state slices.
    #[inline(always)]
    fn state(&self, j: usize) -> usize {
        j * self.w
    }
}

impl Params {
    /// The link potential of a phyxel at rest (what lies beyond a fixed edge).
    pub fn rest_potential(&self) -> f32 {
        law::potential(self.kn, self.zn, self.l0, 0.0)
    }

    pub fn new(c: &crate::coefficients::Coefficients) -> Params {
        let st: &Stencil = &c.links.stencil;
        let mask = super::form::group_mask(st);
        let g = GroundAt { k0: c.ground.k0, z0: c.ground.z0, threshold: c.ground.threshold, mobile: 1.0 };
        let n = c.width() * c.height();
        let f = &c.fields;
        let ground_fields = f.ground_mapped().then(|| {
            [
                f.k0.clone().unwrap_or_else(|| vec![g.k0; n]),
                f.z0.clone().unwrap_or_else(|| vec![g.z0; n]),
                f.threshold.clone().unwrap_or_else(|| vec![g.threshold; n]),
                f.mobile.clone().unwrap_or_else(|| vec![1.0; n]),
            ]
        });
        Params {
            edge: c.edge,
            l0: c.ground.rest_length,
            kn: c.links.kn,
            zn: c.links.zn,
            slope: c.links.slope,
            recovery: c.ground.recovery,
            plastic: c.ground.law == crate::model::GroundLaw::Plastic,
            ground: g,
            links: st.links.clone(),
            mask,
            reach: st.reach().max(1),
            ground_fields,
        }
    }
}

/// Ground parameters of one row: uniform, or read from the fields.
pub(super) trait GroundRow<'a>: Copy {
    /// Whether some phyxels may be solid (mobility read per phyxel).
    const MASKED: bool;
    fn new(p: &'a Params, w: usize, off: usize) -> Self;
    fn at(&self, i: usize) -> GroundAt;
}

#[derive(Clone, Copy)]
pub(super) struct UniformGround(pub GroundAt);

impl<'a> GroundRow<'a> for UniformGround {
    const MASKED: bool = false;
    #[inline(always)]
    fn new(p: &'a Params, _: usize, _: usize) -> Self {
        UniformGround(p.ground)
    }
    #[inline(always)]
    fn at(&self, _: usize) -> GroundAt {
        self.0
    }
}

#[derive(Clone, Copy)]
pub(super) struct MappedGround<'a> {
    k0: &'a [f32],
    z0: &'a [f32],
    th: &'a [f32],
    mobile: &'a [f32],
}

impl<'a> GroundRow<'a> for MappedGround<'a> {
    const MASKED: bool = true;
    #[inline(always)]
    fn new(p: &'a Params, w: usize, off: usize) -> Self {
        let [k0, z0, th, mob] = p.ground_fields.as_ref().expect("mapped ground without fields");
        MappedGround { k0: &k0[off..off + w], z0: &z0[off..off + w], th: &th[off..off + w], mobile: &mob[off..off + w] }
    }
    #[inline(always)]
    fn at(&self, i: usize) -> GroundAt {
        GroundAt { k0: self.k0[i], z0: self.z0[i], threshold: self.th[i], mobile: self.mobile[i] }
    }
}

/// Link weights of one row: uniform, or per link from the fields.
pub(super) trait LinkRow<'a>: Copy {
    /// Whether weights vary per link (read from the fields).
    const PER_LINK: bool;
    fn new(ctx: &Ctx<'a>, off: usize) -> Self;
    fn at(&self, rank: usize, i: usize) -> (f32, f32);
}

#[derive(Clone, Copy)]
pub(super) struct UniformLinks(pub [(f32, f32); 8]);

impl<'a> LinkRow<'a> for UniformLinks {
    const PER_LINK: bool = false;
    #[inline(always)]
    fn new(ctx: &Ctx<'a>, _: usize) -> Self {
        let mut u = [(0.0, 0.0); 8];
        for (k, l) in ctx.p.links.iter().take(8).enumerate() {
            u[k] = (l.w, l.w);
        }
        UniformLinks(u)
    }
    #[inline(always)]
    fn at(&self, rank: usize, _: usize) -> (f32, f32) {
        self.0[rank]
    }
}

#[derive(Clone, Copy)]
pub(super) struct PerLinks<'a> {
    k: [&'a [f32]; 8],
    z: [&'a [f32]; 8],
}

impl<'a> LinkRow<'a> for PerLinks<'a> {
    const PER_LINK: bool = true;
    #[inline(always)]
    fn new(ctx: &Ctx<'a>, off: usize) -> Self {
        let lk = ctx.fields.link_k.as_ref().expect("per-link weights");
        let lz = ctx.fields.link_z.as_ref().expect("per-link weights");
        let mut k: [&[f32]; 8] = [&[]; 8];
        let mut z: [&[f32]; 8] = [&[]; 8];
        for l in 0..lk.len().min(8) {
            k[l] = &lk[l][off..off + ctx.w];
            z[l] = &lz[l][off..off + ctx.w];
        }
        PerLinks { k, z }
    }
    #[inline(always)]
    fn at(&self, rank: usize, i: usize) -> (f32, f32) {
        (self.k[rank][i], self.z[rank][i])
    }
}

/// The band kernel's instances for one instruction set: each instance of
/// [`band_rows`] its own function, compiled with that set's
/// `#[target_feature]` (see `super::Avx512Rows`). One function per
/// instance, not all of them inlined into one per instruction set: that one
/// function took most of the crate's 5 minutes of optimisation on a single
/// thread (docs/performance.md#build-profiles).
pub(super) trait BandRows {
    #[allow(clippy::too_many_arguments)]
    fn run<'a, const M: u8, const P: u8, const S: bool, G: GroundRow<'a>, L: LinkRow<'a>>(
        ctx: &Ctx<'a>,
        j0: usize,
        out_z: &mut [f32],
        out_l: &mut [f32],
        step: &splat::StepMarkers,
        scratch: &mut Scratch,
    ) -> Option<usize>;
}

/// The instances compiled for the baseline instruction set.
pub(super) struct BaselineRows;

impl BandRows for BaselineRows {
    fn run<'a, const M: u8, const P: u8, const S: bool, G: GroundRow<'a>, L: LinkRow<'a>>(
        ctx: &Ctx<'a>,
        j0: usize,
        out_z: &mut [f32],
        out_l: &mut [f32],
        step: &splat::StepMarkers,
        scratch: &mut Scratch,
    ) -> Option<usize> {
        band_rows::<M, P, S, G, L>(ctx, j0, out_z, out_l, step, scratch)
    }
}

/// Select the monomorphised band kernel for this model, among `K`'s.
#[inline(always)]
pub(super) fn band<K: BandRows>(
    ctx: &Ctx,
    j0: usize,
    out_z: &mut [f32],
    out_l: &mut [f32],
    step: &splat::StepMarkers,
    sc: &mut Scratch,
) -> Option<usize> {
    match ctx.p.mask {
        0x0F => by_plastic::<K, 0x0F>(ctx, j0, out_z, out_l, step, sc),
        0xF0 => by_plastic::<K, 0xF0>(ctx, j0, out_z, out_l, step, sc),
        0xFF => by_plastic::<K, 0xFF>(ctx, j0, out_z, out_l, step, sc),
        _ => by_plastic::<K, 0>(ctx, j0, out_z, out_l, step, sc),
    }
}

#[inline(always)]
fn by_plastic<K: BandRows, const M: u8>(
    ctx: &Ctx,
    j0: usize,
    oz: &mut [f32],
    ol: &mut [f32],
    step: &splat::StepMarkers,
    sc: &mut Scratch,
) -> Option<usize> {
    // ground mode: 0 not plastic, 1 plastic, 2 plastic with recovery
    let mode = if !ctx.p.plastic {
        0
    } else if ctx.p.recovery > 0.0 {
        2
    } else {
        1
    };
    match (mode, ctx.p.slope > 0.0) {
        (0, false) => by_ground::<K, M, 0, false>(ctx, j0, oz, ol, step, sc),
        (0, true) => by_ground::<K, M, 0, true>(ctx, j0, oz, ol, step, sc),
        (1, false) => by_ground::<K, M, 1, false>(ctx, j0, oz, ol, step, sc),
        (1, true) => by_ground::<K, M, 1, true>(ctx, j0, oz, ol, step, sc),
        (_, false) => by_ground::<K, M, 2, false>(ctx, j0, oz, ol, step, sc),
        (_, true) => by_ground::<K, M, 2, true>(ctx, j0, oz, ol, step, sc),
    }
}

#[inline(always)]
fn by_ground<K: BandRows, const M: u8, const P: u8, const S: bool>(
    ctx: &Ctx,
    j0: usize,
    oz: &mut [f32],
    ol: &mut [f32],
    step: &splat::StepMarkers,
    sc: &mut Scratch,
) -> Option<usize> {
    let mapped = ctx.p.ground_fields.is_some();
    let per_link = ctx.fields.link_k.is_some();
    match (mapped, per_link) {
        (false, false) => K::run::<M, P, S, UniformGround, UniformLinks>(ctx, j0, oz, ol, step, sc),
        (false, true) => K::run::<M, P, S, UniformGround, PerLinks>(ctx, j0, oz, ol, step, sc),
        (true, false) => K::run::<M, P, S, MappedGround, UniformLinks>(ctx, j0, oz, ol, step, sc),
        (true, true) => K::run::<M, P, S, MappedGround, PerLinks>(ctx, j0, oz, ol, step, sc),
    }
}

/// A worker thread's buffers for one band, kept between calls so that a
/// step allocates nothing.
#[derive(Default)]
pub(super) struct Scratch {
    force: Vec<f32>,
    xs: Vec<f32>,
    lists: splat::RowLists,
    acc: Vec<(f32, f32)>,
    ring: Ring,
}

/// Compute rows `j0 ..` (as many as `out_z` holds). Returns the index (in
/// the band) of the first non-finite result, if any.
#[inline(always)]
pub(super) fn band_rows<'a, const M: u8, const P: u8, const SLOPE: bool, G: GroundRow<'a>, L: LinkRow<'a>>(
    ctx: &Ctx<'a>,
    j0: usize,
    out_z: &mut [f32],
    out_l: &mut [f32],
    step: &splat::StepMarkers,
    scratch: &mut Scratch,
) -> Option<usize> {
    let w = ctx.w;
    let rows = out_z.len() / w;
    let r = ctx.p.reach;
    let plastic = P != 0;
    // the grouped form needs whole vectors inside the border columns
    let grouped = M != 0 && !SLOPE && !L::PER_LINK && w >= 2 + LANES;
    let Scratch { force, xs, lists, acc, ring } = scratch;
    force.clear();
    force.resize(w, 0.0);
    splat::column_xs(ctx.calibration, xs, w);
    let mut dirty = 0..0;
    lists.start(j0);
    // the link-by-link passes of `general_row`: any stencil, and a 3×3 one with a
    // slope threshold (fused into one loop, that one compiles to scalar code)
    let by_link = M == 0 || SLOPE;
    if by_link {
        acc.resize(w, (0.0, 0.0));
    }
    // grouped path: potentials y and their horizontal pair sums of rows j−1, j, j+1, by j mod 3
    let exists = |jj: isize| (0..ctx.h as isize).contains(&jj);
    if grouped {
        ring.reset(w);
        for jj in (j0 as isize - 1)..=(j0 as isize) {
            if exists(jj) {
                ring.fill(ctx, jj as usize);
            }
        }
    }
    for jr in 0..rows {
        let j = j0 + jr;
        let off = j * w;
        let so = ctx.state(j);
        let oz = &mut out_z[jr * w..(jr + 1) * w];
        let ol: &mut [f32] = if plastic { &mut out_l[jr * w..(jr + 1) * w] } else { &mut [] };
        force[dirty].fill(0.0);
        dirty =
            splat::row_forces(force, xs, &ctx.z[so..so + w], &ctx.zp[so..so + w], j, ctx.calibration, step, lists, jr);
        if grouped && exists(j as isize + 1) {
            ring.fill(ctx, j + 1);
        }
        let interior_row = j >= r && j + r < ctx.h;
        let mut bad = false;
        if interior_row && w >= 2 * r + LANES {
            let g = G::new(ctx.p, ctx.w, off);
            if grouped {
                bad |= grouped_row::<M, P, G>(ctx, j, 1..w - 1, force, g, L::new(ctx, off), ring, oz, ol);
            } else if !by_link {
                bad |= fused_row::<M, P, SLOPE, G, L>(ctx, j, force, g, L::new(ctx, off), oz, ol);
            } else {
                bad |= general_row::<P, SLOPE, G>(ctx, j, force, g, L::PER_LINK, acc, oz, ol);
            }
            for i in (0..r).chain(w - r..w) {
                bad |= border_phyxel(ctx, i, j, force[i], &mut oz[i], ol.get_mut(i));
            }
        } else {
            for i in 0..w {
                bad |= border_phyxel(ctx, i, j, force[i], &mut oz[i], ol.get_mut(i));
            }
        }
        if bad {
            let i = oz.iter().position(|v| !v.is_finite()).unwrap_or(0);
            return Some(jr * w + i);
        }
    }
    None
}

/// Link potentials `y` ([`law::potential`]) and their horizontal pair sums
/// `y[i−1] + y[i+1]` for three consecutive rows, each computed once and
/// read by the three rows around it. Rows carry one virtual column on each
/// side. This is the grouped kernel of a free edge, whose border phyxels
/// lack links and go through [`border_phyxel`]; every other edge runs the
/// same rows in [`super::wavefront`], border included.
#[derive(Default)]
pub(super) struct Ring {
    y: Vec<f32>,
    pairs: Vec<f32>,
    w: usize,
}

impl Ring {
    fn reset(&mut self, w: usize) {
        self.w = w;
        self.y.resize(3 * (w + 2), 0.0);
        self.pairs.resize(3 * w, 0.0);
    }

    /// Compute row j of the grid.
    #[inline(always)]
    fn fill(&mut self, ctx: &Ctx, j: usize) {
        let w = self.w;
        let s = j % 3;
        let so = ctx.state(j);
        let y = &mut self.y[s * (w + 2)..(s + 1) * (w + 2)];
        potentials(ctx.p, &ctx.z[so..so + w], &ctx.zp[so..so + w], y);
        pair_sums(y, &mut self.pairs[s * w..(s + 1) * w]);
    }

    /// Potentials and pair sums of row j, for columns 0..W.
    #[inline(always)]
    fn row(&self, j: isize) -> (&[f32], &[f32]) {
        let (w, s) = (self.w, j.rem_euclid(3) as usize);
        (&self.y[s * (w + 2) + 1..][..w], &self.pairs[s * w..][..w])
    }
}

/// Potentials of a row of heights at m and m−1 into `y[1..W+1]`, and its
/// virtual columns by the edge rule.
#[inline(always)]
pub(super) fn potentials(p: &Params, z: &[f32], zp: &[f32], y: &mut [f32]) {
    let (kn, zn, w) = (p.kn, p.zn, z.len());
    let (zp, out) = (&zp[..w], &mut y[1..w + 1]);
    for i in 0..w {
        out[i] = law::potential(kn, zn, z[i], z[i] - zp[i]);
    }
    virtual_columns(p, y);
}

/// The potentials beyond the row's ends: the wrapped columns on a periodic
/// edge, the rest potential on any other.
#[inline(always)]
pub(super) fn virtual_columns(p: &Params, y: &mut [f32]) {
    let w = y.len() - 2;
    (y[0], y[w + 1]) = if p.edge == Edge::Periodic { (y[w], y[1]) } else { (p.rest_potential(), p.rest_potential()) };
}

/// `pairs[x] = y[x−1] + y[x+1]` over the columns of a padded potential row.
#[inline(always)]
pub(super) fn pair_sums(y: &[f32], pairs: &mut [f32]) {
    let w = pairs.len();
    let y = &y[..w + 2];
    for i in 0..w {
        pairs[i] = y[i] + y[i + 2];
    }
}

/// Interior of a row with uniform axis, diagonal or Moore links and no
/// slope threshold: the links summed from the potentials of the ring,
/// pairwise, in the grouped form of [`law::group4`].
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn grouped_row<'a, 'r, const M: u8, const P: u8, G: GroundRow<'a>>(
    ctx: &Ctx<'a>,
    j: usize,
    cols: std::ops::Range<usize>,
    force: &[f32],
    g: G,
    links: impl LinkRow<'a>,
    ring: &'r Ring,
    oz: &mut [f32],
    ol: &mut [f32],
) -> bool {
    let (c0, n) = (cols.start, cols.len());
    let so = ctx.state(j) + c0;
    let (zc, pc) = (&ctx.z[so..so + n], &ctx.zp[so..so + n]);
    let lr = if P != 0 { &ctx.l[so..so + n] } else { &[][..] };
    let j = j as isize;
    let cut = |(y, h): (&'r [f32], &'r [f32])| (&y[cols.clone()], &h[cols.clone()]);
    let (ys, hs) = cut(ring.row(j - 1));
    let (yc, hc) = cut(ring.row(j));
    let (yn, hn) = cut(ring.row(j + 1));
    let (wa, wd) = (links.at(0, 0).0, links.at(if M & 0x0F != 0 { 4 } else { 0 }, 0).0);
    let oz = &mut oz[c0..c0 + n];
    let force = &force[c0..c0 + n];
    let ol = if P != 0 { &mut ol[c0..c0 + n] } else { &mut [][..] };
    let (ys, hs, yc, hc, yn, hn) = (&ys[..n], &hs[..n], &yc[..n], &hc[..n], &yn[..n], &hn[..n]);
    let mut bad = false;
    // whole vectors only: the last one moved back to end the row, so no
    // phyxel falls to a slow scalar remainder (recomputed ones give the same bits)
    for (x0, x1) in vector_spans(0, n) {
        for x in x0..x1 {
            let i = x + c0;
            let (zi, zpi) = (zc[x], pc[x]);
            let yi4 = 4.0 * yc[x];
            // axis: (E + W) + (N + S); diagonal: (NE + NW) + (SE + SW)
            let axis = law::group4(hc[x] + (yn[x] + ys[x]), yi4, wa);
            let diagonal = law::group4(hn[x] + hs[x], yi4, wd);
            let nb = match M {
                0x0F => axis,
                0xF0 => diagonal,
                _ => axis + diagonal,
            };
            bad |= finish::<P, G>(ctx.p, &g, i, x, (zi, zpi, nb, force[x]), lr, oz, ol);
        }
    }
    bad
}

/// Interior of a row with a 3×3 stencil and per-link weights or a slope
/// threshold: one fused loop over i, the neighbours read through slices
/// pre-shifted to line up with the centre, all of one known length, so the
/// compiler drops the bounds checks and vectorises the loop.
#[inline(always)]
fn fused_row<'a, const M: u8, const P: u8, const SLOPE: bool, G: GroundRow<'a>, L: LinkRow<'a>>(
    ctx: &Ctx<'a>,
    j: usize,
    force: &[f32],
    g: G,
    links: L,
    oz: &mut [f32],
    ol: &mut [f32],
) -> bool {
    let w = ctx.w;
    let n = w - 2;
    // row j + dj shifted by di: element x is phyxel (x + 1 + di, j + dj); all n long
    let at = |b: &'a [f32], di: usize, dj: i32| -> &'a [f32] {
        let o = (j as i64 + dj as i64) as usize * w + di;
        &b[o..o + n]
    };
    let (zsw, zs, zse) = (at(ctx.z, 0, -1), at(ctx.z, 1, -1), at(ctx.z, 2, -1));
    let (zw, zc, ze) = (at(ctx.z, 0, 0), at(ctx.z, 1, 0), at(ctx.z, 2, 0));
    let (znw, zn, zne) = (at(ctx.z, 0, 1), at(ctx.z, 1, 1), at(ctx.z, 2, 1));
    let (psw, ps, pse) = (at(ctx.zp, 0, -1), at(ctx.zp, 1, -1), at(ctx.zp, 2, -1));
    let (pw, pc, pe) = (at(ctx.zp, 0, 0), at(ctx.zp, 1, 0), at(ctx.zp, 2, 0));
    let (pnw, pn, pne) = (at(ctx.zp, 0, 1), at(ctx.zp, 1, 1), at(ctx.zp, 2, 1));
    // in the order of Stencil::DIRS: E, W, N, S, NE, SW, NW, SE
    let nz = [ze, zw, zn, zs, zne, zsw, znw, zse];
    let np = [pe, pw, pn, ps, pne, psw, pnw, pse];
    let lr = if P != 0 { at(ctx.l, 1, 0) } else { &[][..] };
    let p = ctx.p;
    let slope = p.slope;
    let oz = &mut oz[1..1 + n];
    let force = &force[1..1 + n];
    let ol = if P != 0 { &mut ol[1..1 + n] } else { &mut [][..] };
    let mut bad = false;
    // whole vectors only: the last one moved back to end the row, so no
    // phyxel falls to a slow scalar remainder (recomputed ones give the same bits)
    for (x0, x1) in vector_spans(0, n) {
        for x in x0..x1 {
            let i = x + 1;
            let zi = zc[x];
            let zpi = pc[x];
            let dzi = zi - zpi;
            let nb = {
                let mut acc = (0.0f32, 0.0f32);
                // unrolled by hand: every direction and rank a constant, so the
                // loop over x vectorises whatever the body's size
                macro_rules! dir {
                    ($($k:literal)*) => {$(
                        if M & (1 << $k) != 0 {
                            let zj = nz[$k][x];
                            let (wk, wz) = links.at(rank_of(M, $k), i);
                            law::link::<SLOPE>(zi, dzi, zj, zj - np[$k][x], wk, wz, slope, &mut acc);
                        }
                    )*};
                }
                dir!(0 1 2 3 4 5 6 7);
                law::neighbours(p.kn, p.zn, acc)
            };
            bad |= finish::<P, G>(ctx.p, &g, i, x, (zi, zpi, nb, force[x]), lr, oz, ol);
        }
    }
    bad
}

/// Interior of a row with any other stencil: one vectorised pass per link
/// accumulating into `acc`, then one pass for ground, markers and the step.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn general_row<'a, const P: u8, const SLOPE: bool, G: GroundRow<'a>>(
    ctx: &Ctx<'a>,
    j: usize,
    force: &[f32],
    g: G,
    per_link: bool,
    acc: &mut [(f32, f32)],
    oz: &mut [f32],
    ol: &mut [f32],
) -> bool {
    let (w, r) = (ctx.w, ctx.p.reach);
    let off = j * w;
    let so = ctx.state(j);
    let (zc, pc) = (&ctx.z[so..so + w], &ctx.zp[so..so + w]);
    let acc = &mut acc[r..w - r];
    acc.fill((0.0, 0.0));
    let slope = ctx.p.slope;
    for (li, link) in ctx.p.links.iter().enumerate() {
        let o = (j as i64 + link.dj as i64) as usize * w;
        let s = (r as i64 + link.di as i64) as usize;
        let zn = &ctx.z[o + s..o + s + acc.len()];
        let pn = &ctx.zp[o + s..o + s + acc.len()];
        let (zi, pi) = (&zc[r..w - r], &pc[r..w - r]);
        if per_link {
            let wk = &ctx.fields.link_k.as_ref().unwrap()[li][off + r..off + w - r];
            let wz = &ctx.fields.link_z.as_ref().unwrap()[li][off + r..off + w - r];
            // accumulates: a plain loop (an overlapping last vector would add twice)
            for x in 0..acc.len() {
                law::link::<SLOPE>(zi[x], zi[x] - pi[x], zn[x], zn[x] - pn[x], wk[x], wz[x], slope, &mut acc[x]);
            }
        } else {
            // accumulates: a plain loop (an overlapping last vector would add twice)
            for x in 0..acc.len() {
                law::link::<SLOPE>(zi[x], zi[x] - pi[x], zn[x], zn[x] - pn[x], link.w, link.w, slope, &mut acc[x]);
            }
        }
    }
    let p = ctx.p;
    let lr = if P != 0 { &ctx.l[so..so + w] } else { &[][..] };
    let mut bad = false;
    // whole vectors only: the last one moved back to end the row, so no
    // phyxel falls to a slow scalar remainder (recomputed ones give the same bits)
    for (i0, i1) in vector_spans(r, w - r) {
        for i in i0..i1 {
            let nb = law::neighbours(p.kn, p.zn, acc[i - r]);
            bad |= finish::<P, G>(p, &g, i, i, (zc[i], pc[i], nb, force[i]), lr, oz, ol);
        }
    }
    bad
}

/// The ground, the plastic memory and the step of one phyxel whose
/// neighbour force `nb` is known — the tail every interior loop shares.
/// Reads its rest length from `lr[x]` and writes `oz[x]` (and `ol[x]`) when
/// plastic; returns whether the new height is non-finite.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn finish<'a, const P: u8, G: GroundRow<'a>>(
    p: &Params,
    g: &G,
    i: usize,
    x: usize,
    (z, zp, nb, force): (f32, f32, f32, f32),
    lr: &[f32],
    oz: &mut [f32],
    ol: &mut [f32],
) -> bool {
    let ga = g.at(i);
    let l = match P {
        0 => p.l0,
        1 => law::plastic::<false>(z, lr[x], p.l0, ga.threshold, p.recovery),
        _ => law::plastic::<true>(z, lr[x], p.l0, ga.threshold, p.recovery),
    };
    let z1 = if G::MASKED {
        law::integrate::<true>(z, zp, l, ga, nb, force)
    } else {
        law::integrate::<false>(z, zp, l, ga, nb, force)
    };
    oz[x] = z1;
    if P != 0 {
        ol[x] = l;
    }
    law::non_finite(z1)
}

/// Rank of direction k among the directions present in mask m.
#[inline(always)]
const fn rank_of(m: u8, k: u32) -> usize {
    (m & ((1u8 << k) - 1)).count_ones() as usize
}

/// `lo..hi` as two spans that the vectorised loops cover without a scalar
/// remainder: whole vectors, then one last vector ending at `hi` (which
/// overlaps and recomputes a few columns, to the same bits).
#[inline(always)]
fn vector_spans(lo: usize, hi: usize) -> [(usize, usize); 2] {
    let n = hi - lo;
    let whole = lo + n / LANES * LANES;
    if n >= LANES && whole < hi {
        [(lo, whole), (hi - LANES, hi)]
    } else {
        [(lo, hi), (hi, hi)]
    }
}

/// One phyxel with the edge rules, for the border ring (and rows too close
/// to the edge for the interior loops). Returns whether it is non-finite.
pub(super) fn border_phyxel(
    ctx: &Ctx,
    i: usize,
    j: usize,
    force: f32,
    out_z: &mut f32,
    out_l: Option<&mut f32>,
) -> bool {
    let p = ctx.p;
    let idx = j * ctx.w + i;
    let sidx = ctx.state(j) + i;
    let (zi, zpi) = (ctx.z[sidx], ctx.zp[sidx]);
    let dzi = zi - zpi;
    let mut acc = (0.0f32, 0.0f32);
    for (li, link) in p.links.iter().enumerate() {
        let (zj, zpj) = match neighbour(p.edge, ctx.w, ctx.h, i, j, link.di, link.dj) {
            Neighbour::Phyxel(n) => (ctx.z[n], ctx.zp[n]),
            Neighbour::Rest => (p.l0, p.l0),
            Neighbour::Absent => continue,
        };
        let (wk, wz) = match (&ctx.fields.link_k, &ctx.fields.link_z) {
            (Some(k), Some(z)) => (k[li][idx], z[li][idx]),
            _ => (link.w, link.w),
        };
        if p.slope > 0.0 {
            law::link::<true>(zi, dzi, zj, zj - zpj, wk, wz, p.slope, &mut acc);
        } else {
            law::link::<false>(zi, dzi, zj, zj - zpj, wk, wz, p.slope, &mut acc);
        }
    }
    let g = match &p.ground_fields {
        Some([k0, z0, th, mob]) => GroundAt { k0: k0[idx], z0: z0[idx], threshold: th[idx], mobile: mob[idx] },
        None => p.ground,
    };
    let l = if p.plastic { law::plastic::<true>(zi, ctx.l[sidx], p.l0, g.threshold, p.recovery) } else { p.l0 };
    let z1 = law::integrate::<true>(zi, zpi, l, g, law::neighbours(p.kn, p.zn, acc), force);
    *out_z = z1;
    if let Some(ol) = out_l {
        *ol = l;
    }
    !z1.is_finite()
}
