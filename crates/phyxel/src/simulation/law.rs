//! The interaction laws of SPEC §1, per phyxel, in the one order of
//! operations every kernel uses (so the fast kernel, its border code and the
//! reference kernel agree to the bit where they see the same inputs).
//!
//! All values are per-step (forces already divided by m/Tech²).
//!
//! The laws a vectorised kernel evaluates are generic over [`Real`]: one
//! phyxel (`f32`, for the reference kernel and the border code) or one
//! chunk of lanes (the CPU kernels' vector type), by the same expressions.

use std::ops::{Add, Mul, Neg, Sub};

/// A number the laws compute with: `f32`, or several `f32` lanes computed
/// alike (each operation lane by lane, with the same IEEE rounding).
pub trait Real: Copy + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self> + Neg<Output = Self> {
    fn splat(x: f32) -> Self;
    /// `if a < b { x } else { y }`, lane by lane.
    fn lt_select(a: Self, b: Self, x: Self, y: Self) -> Self;
    fn sqrt(self) -> Self;
}

impl Real for f32 {
    #[inline(always)]
    fn splat(x: f32) -> f32 {
        x
    }
    #[inline(always)]
    fn lt_select(a: f32, b: f32, x: f32, y: f32) -> f32 {
        if a < b {
            x
        } else {
            y
        }
    }
    #[inline(always)]
    fn sqrt(self) -> f32 {
        f32::sqrt(self)
    }
}

/// Add link j's force terms on phyxel i: the elastic term, with the slope
/// threshold `s` when `SLOPE` (`Δh − sign(Δh)·s` beyond it, 0 within), and
/// the viscous term. `d = z_j − z_i` so that the sums are the forces on i.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub fn link<const SLOPE: bool>(
    zi: f32,
    dzi: f32,
    zj: f32,
    dzj: f32,
    wk: f32,
    wz: f32,
    slope: f32,
    acc: &mut (f32, f32),
) {
    let (k, z) = link_terms::<SLOPE>(zi, dzi, zj, dzj, wk, wz, slope);
    acc.0 += k;
    acc.1 += z;
}

/// The two terms [`link`] adds: `wk·e` (elastic, after the slope threshold)
/// and `wz·(Δz_j − Δz_i)` (viscous).
#[inline(always)]
pub fn link_terms<const SLOPE: bool>(zi: f32, dzi: f32, zj: f32, dzj: f32, wk: f32, wz: f32, slope: f32) -> (f32, f32) {
    let d = zj - zi;
    let e = if SLOPE {
        // d − clamp(d, −s, s): d − s beyond s, d + s below −s, exactly 0 within
        let c = if d < -slope { -slope } else { d };
        let c = if c > slope { slope } else { c };
        d - c
    } else {
        d
    };
    (wk * e, wz * (dzj - dzi))
}

/// The link "potential" of a phyxel for uniform links: `y = Kn·z + Zn·Δz`.
/// With uniform weights a link's force is `w·(y_j − y_i)` (its elastic and
/// viscous terms together), so a kernel can compute `y` once per phyxel and
/// sum it over the stencil.
#[inline(always)]
pub fn potential<T: Real>(kn: T, zn: T, z: T, dz: T) -> T {
    kn * z + zn * dz
}

/// The force of four links of weight `w` from the pairwise sum of their
/// potentials `s = (y_a + y_b) + (y_c + y_d)`: `w·(s − 4·y_i)`. At rest
/// every potential is the same number, each pairwise sum is exactly four
/// times it and the force is exactly 0, so the rest state stays at rest to
/// the bit (SPEC §1, the paper's Fig. 6).
#[inline(always)]
pub fn group4<T: Real>(s: T, yi4: T, w: T) -> T {
    w * (s - yi4)
}

/// The neighbour force from the link sums of [`link`].
#[inline(always)]
pub fn neighbours(kn: f32, zn: f32, acc: (f32, f32)) -> f32 {
    kn * acc.0 + zn * acc.1
}

/// Per-phyxel ground parameters: K0, Z0, plastic threshold S, mobility
/// (1 mobile, 0 solid).
#[derive(Debug, Clone, Copy)]
pub struct GroundAt<T = f32> {
    pub k0: T,
    pub z0: T,
    pub threshold: T,
    pub mobile: T,
}

/// The plastic update of the rest length, `L ← L + sign(e)·(|e| − S)` when
/// `|e| = |z − L| > S`: the rest length follows the phyxel so that it stays
/// exactly S away, i.e. `L` clamped to `[z − S, z + S]` (the form computed,
/// two comparisons). Then, when `RECOVERY`, recovery toward `L0`; with
/// `recovery = 0` both forms give the same bits.
#[inline(always)]
pub fn plastic<const RECOVERY: bool, T: Real>(z: T, l: T, l0: T, threshold: T, recovery: T) -> T {
    let (lo, hi) = (z - threshold, z + threshold);
    let l = T::lt_select(l, lo, lo, l);
    let l = T::lt_select(hi, l, hi, l);
    if RECOVERY {
        l + recovery * (l0 - l)
    } else {
        l
    }
}

/// Ground force, plus the neighbour and marker forces, then the explicit
/// step `z[n+1] = 2·z[n] − z[n−1] + F`; `l` must already be the
/// plastic-updated rest length. `MASKED`: multiply F by the mobility (0 on
/// solid phyxels); without a mask the mobility is 1 and the product is skipped.
#[inline(always)]
pub fn integrate<const MASKED: bool, T: Real>(z: T, zp: T, l: T, g: GroundAt<T>, neighbour: T, marker: T) -> T {
    let dz = z - zp;
    let ground = -g.k0 * (z - l) - g.z0 * dz;
    let f = ground + neighbour + marker;
    let f = if MASKED { f * g.mobile } else { f };
    (z + dz) + f
}

/// Whether a new height is NaN or infinite, as one subtraction and one
/// comparison that vectorise (`x − x` is 0 exactly for every finite x).
#[inline(always)]
#[allow(clippy::eq_op)]
pub fn non_finite(x: f32) -> bool {
    x - x != 0.0
}

/// The force of one marker on a phyxel tip at horizontal offset (dx, dy)
/// and height offset `dz = q.z − p.z`, or 0 beyond its radius:
/// `s·Km·(R − d) − Zm·(Δz_phyxel − Δz_marker)`, `s = sign(dz)` (−1 at 0),
/// `d = |(dx, dy, dz/f)|`. Takes `1/f` (a product, not a division per phyxel).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub fn marker<T: Real>(
    dx: T,
    dy: T,
    dz: T,
    inv_flattening: T,
    radius: T,
    km: T,
    zm: T,
    dz_phyxel: T,
    dz_marker: T,
) -> T {
    let t = dz * inv_flattening;
    let d = (dx * dx + dy * dy + t * t).sqrt();
    let (zero, one) = (T::splat(0.0), T::splat(1.0));
    let s = T::lt_select(zero, dz, one, -one);
    T::lt_select(d, radius, s * km * (radius - d) - zm * (dz_phyxel - dz_marker), zero)
}
