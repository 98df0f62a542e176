//! The row kernels of the CPU simulation pass.
//!
//! A band of rows is computed row by row: first the marker forces of the
//! row (splat), then the interior phyxels in a loop over slices that the
//! compiler vectorises (one fused loop for the axis, diagonal and Moore
//! stencils; one pass per link for any other stencil), then the border
//! phyxels one by one with the edge rules. Every path calls the laws of
//! [`law`] in the same order, so their results agree to the bit.

use super::splat;
use crate::geometry::{neighbour, Link, Neighbour, Placement, Stencil};
use crate::markers::ActiveMarker;
use crate::model::Edge;
use crate::simulation::law::{self, GroundAt};

/// The read-only inputs of one step.
pub(super) struct Ctx<'a> {
    pub w: usize,
    pub h: usize,
    pub z: &'a [f32],
    pub zp: &'a [f32],
    pub l: &'a [f32],
    pub placement: &'a Placement,
    pub markers: &'a [ActiveMarker],
    pub p: &'a Params,
    pub fields: &'a crate::model::Fields,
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

impl Params {
    pub fn new(c: &crate::model::Coefficients) -> Params {
        let st: &Stencil = &c.links.stencil;
        let dirs: Vec<(i32, i32)> = st.links.iter().map(|l| (l.di, l.dj)).collect();
        let want = |m: u8| -> Vec<(i32, i32)> { (0..8).filter(|k| m & (1 << k) != 0).map(|k| Stencil::DIRS[k]).collect() };
        let mask = [0x0Fu8, 0xF0, 0xFF].into_iter().find(|&m| want(m) == dirs).unwrap_or(0);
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
    fn new(ctx: &Ctx<'a>, off: usize) -> Self;
    fn at(&self, i: usize) -> GroundAt;
}

#[derive(Clone, Copy)]
pub(super) struct UniformGround(pub GroundAt);

impl<'a> GroundRow<'a> for UniformGround {
    #[inline(always)]
    fn new(ctx: &Ctx<'a>, _: usize) -> Self {
        UniformGround(ctx.p.ground)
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
    #[inline(always)]
    fn new(ctx: &Ctx<'a>, off: usize) -> Self {
        let [k0, z0, th, mob] = ctx.p.ground_fields.as_ref().expect("mapped ground without fields");
        let w = ctx.w;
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

/// Select the monomorphised band kernel for this model. `#[inline(always)]`
/// all the way down so that each instance is compiled inside the caller's
/// `#[target_feature]` (AVX-512, AVX2 or baseline).
#[inline(always)]
pub(super) fn band(ctx: &Ctx, j0: usize, out_z: &mut [f32], out_l: &mut [f32], bin: &[u32]) -> Option<usize> {
    match ctx.p.mask {
        0x0F => by_plastic::<0x0F>(ctx, j0, out_z, out_l, bin),
        0xF0 => by_plastic::<0xF0>(ctx, j0, out_z, out_l, bin),
        0xFF => by_plastic::<0xFF>(ctx, j0, out_z, out_l, bin),
        _ => by_plastic::<0>(ctx, j0, out_z, out_l, bin),
    }
}

#[inline(always)]
fn by_plastic<const M: u8>(ctx: &Ctx, j0: usize, oz: &mut [f32], ol: &mut [f32], bin: &[u32]) -> Option<usize> {
    match (ctx.p.plastic, ctx.p.slope > 0.0) {
        (true, true) => by_ground::<M, true, true>(ctx, j0, oz, ol, bin),
        (true, false) => by_ground::<M, true, false>(ctx, j0, oz, ol, bin),
        (false, true) => by_ground::<M, false, true>(ctx, j0, oz, ol, bin),
        (false, false) => by_ground::<M, false, false>(ctx, j0, oz, ol, bin),
    }
}

#[inline(always)]
fn by_ground<const M: u8, const P: bool, const S: bool>(ctx: &Ctx, j0: usize, oz: &mut [f32], ol: &mut [f32], bin: &[u32]) -> Option<usize> {
    let mapped = ctx.p.ground_fields.is_some();
    let per_link = ctx.fields.link_k.is_some();
    match (mapped, per_link) {
        (false, false) => band_impl::<M, P, S, UniformGround, UniformLinks>(ctx, j0, oz, ol, bin),
        (false, true) => band_impl::<M, P, S, UniformGround, PerLinks>(ctx, j0, oz, ol, bin),
        (true, false) => band_impl::<M, P, S, MappedGround, UniformLinks>(ctx, j0, oz, ol, bin),
        (true, true) => band_impl::<M, P, S, MappedGround, PerLinks>(ctx, j0, oz, ol, bin),
    }
}

/// Compute rows `j0 ..` (as many as `out_z` holds). Returns the index (in
/// the band) of the first non-finite result, if any.
#[inline(always)]
fn band_impl<'a, const M: u8, const PLASTIC: bool, const SLOPE: bool, G: GroundRow<'a>, L: LinkRow<'a>>(
    ctx: &Ctx<'a>,
    j0: usize,
    out_z: &mut [f32],
    out_l: &mut [f32],
    bin: &[u32],
) -> Option<usize> {
    let w = ctx.w;
    let rows = out_z.len() / w;
    let r = ctx.p.reach;
    let mut force = vec![0.0f32; w];
    let mut acc = if M == 0 { vec![(0.0f32, 0.0f32); w] } else { Vec::new() };
    for jr in 0..rows {
        let j = j0 + jr;
        let off = j * w;
        let oz = &mut out_z[jr * w..(jr + 1) * w];
        let ol: &mut [f32] = if PLASTIC { &mut out_l[jr * w..(jr + 1) * w] } else { &mut [] };
        splat::row_forces(&mut force, &ctx.z[off..off + w], &ctx.zp[off..off + w], j, ctx.placement, ctx.markers, bin);
        let interior_row = j >= r && j + r < ctx.h;
        let mut bad = false;
        if interior_row && w > 2 * r {
            let g = G::new(ctx, off);
            if M != 0 {
                bad |= fused_row::<M, PLASTIC, SLOPE, G, L>(ctx, j, &force, g, L::new(ctx, off), oz, ol);
            } else {
                bad |= general_row::<PLASTIC, SLOPE, G>(ctx, j, &force, g, L::PER_LINK, &mut acc, oz, ol);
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

/// Interior of a row with a 3×3 stencil: one fused loop over i, every
/// neighbour read through a slice pre-shifted to line up with the centre,
/// all of one known length, so the compiler drops the bounds checks and
/// vectorises the loop.
#[inline(always)]
fn fused_row<'a, const M: u8, const PLASTIC: bool, const SLOPE: bool, G: GroundRow<'a>, L: LinkRow<'a>>(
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
    // the slice of row j + dj starting at column 1 + di, n long
    let at = |b: &'a [f32], di: i32, dj: i32| -> &'a [f32] {
        let o = (j as i64 + dj as i64) as usize * w + (1 + di) as usize;
        &b[o..o + n]
    };
    let dirs = Stencil::DIRS;
    let nz: [&[f32]; 8] = std::array::from_fn(|k| at(ctx.z, dirs[k].0, dirs[k].1));
    let np: [&[f32]; 8] = std::array::from_fn(|k| at(ctx.zp, dirs[k].0, dirs[k].1));
    let zc = at(ctx.z, 0, 0);
    let pc = at(ctx.zp, 0, 0);
    let lr = if PLASTIC { at(ctx.l, 0, 0) } else { &[][..] };
    let p = ctx.p;
    let (kn, zn, slope, l0, rec) = (p.kn, p.zn, p.slope, p.l0, p.recovery);
    let oz = &mut oz[1..1 + n];
    let ol = if PLASTIC { &mut ol[1..1 + n] } else { &mut [][..] };
    let force = &force[1..1 + n];
    let mut bad = false;
    for x in 0..n {
        let i = x + 1;
        let zi = zc[x];
        let zpi = pc[x];
        let dzi = zi - zpi;
        let mut acc = (0.0f32, 0.0f32);
        let mut rank = 0;
        for k in 0..8 {
            if M & (1 << k) != 0 {
                let zj = nz[k][x];
                let dzj = zj - np[k][x];
                let (wk, wz) = links.at(rank, i);
                law::link::<SLOPE>(zi, dzi, zj, dzj, wk, wz, slope, &mut acc);
                rank += 1;
            }
        }
        let ga = g.at(i);
        let l = if PLASTIC { law::plastic(zi, lr[x], l0, ga.threshold, rec) } else { l0 };
        let z1 = law::integrate(zi, zpi, l, ga, kn, zn, acc, force[x]);
        oz[x] = z1;
        if PLASTIC {
            ol[x] = l;
        }
        bad |= z1 - z1 != 0.0;
    }
    bad
}

/// Interior of a row with any other stencil: one vectorised pass per link
/// accumulating into `acc`, then one pass for ground, markers and the step.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn general_row<'a, const PLASTIC: bool, const SLOPE: bool, G: GroundRow<'a>>(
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
    let (zc, pc) = (&ctx.z[off..off + w], &ctx.zp[off..off + w]);
    let acc = &mut acc[r..w - r];
    acc.fill((0.0, 0.0));
    let slope = ctx.p.slope;
    for (li, link) in ctx.p.links.iter().enumerate() {
        let o = ((j as i64 + link.dj as i64) as usize) * w;
        let s = (r as i64 + link.di as i64) as usize;
        let zn = &ctx.z[o + s..o + s + acc.len()];
        let pn = &ctx.zp[o + s..o + s + acc.len()];
        let (zi, pi) = (&zc[r..w - r], &pc[r..w - r]);
        if per_link {
            let wk = &ctx.fields.link_k.as_ref().unwrap()[li][off + r..off + w - r];
            let wz = &ctx.fields.link_z.as_ref().unwrap()[li][off + r..off + w - r];
            for x in 0..acc.len() {
                law::link::<SLOPE>(zi[x], zi[x] - pi[x], zn[x], zn[x] - pn[x], wk[x], wz[x], slope, &mut acc[x]);
            }
        } else {
            for x in 0..acc.len() {
                law::link::<SLOPE>(zi[x], zi[x] - pi[x], zn[x], zn[x] - pn[x], link.w, link.w, slope, &mut acc[x]);
            }
        }
    }
    let p = ctx.p;
    let lr = if PLASTIC { &ctx.l[off..off + w] } else { &[][..] };
    let mut bad = false;
    for i in r..w - r {
        let ga = g.at(i);
        let l = if PLASTIC { law::plastic(zc[i], lr[i], p.l0, ga.threshold, p.recovery) } else { p.l0 };
        let zn1 = law::integrate(zc[i], pc[i], l, ga, p.kn, p.zn, acc[i - r], force[i]);
        oz[i] = zn1;
        if PLASTIC {
            ol[i] = l;
        }
        bad |= zn1 - zn1 != 0.0;
    }
    bad
}

/// One phyxel with the edge rules, for the border ring (and rows too close
/// to the edge for the interior loops). Returns whether it is non-finite.
pub(super) fn border_phyxel(ctx: &Ctx, i: usize, j: usize, force: f32, out_z: &mut f32, out_l: Option<&mut f32>) -> bool {
    let p = ctx.p;
    let idx = j * ctx.w + i;
    let (zi, zpi) = (ctx.z[idx], ctx.zp[idx]);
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
    let l = if p.plastic { law::plastic(zi, ctx.l[idx], p.l0, g.threshold, p.recovery) } else { p.l0 };
    let z1 = law::integrate(zi, zpi, l, g, p.kn, p.zn, acc, force);
    *out_z = z1;
    if let Some(ol) = out_l {
        *ol = l;
    }
    !z1.is_finite()
}
