//! The interaction laws of docs/model.md, per phyxel, in the one order of
//! operations every kernel uses (so the fast kernel, its border code and the
//! reference kernel agree to the bit where they see the same inputs).
//!
//! All values are per-step (forces already divided by m/Tech²).
//!
//! Each law is a function of one phyxel's numbers; the CPU kernels call
//! them in plain loops over a row's columns, which the compiler vectorises
//! (written as loops over slices, not as hand-made vector values: LLVM's
//! loop vectorizer turns them into clean wide code where its SLP
//! vectorizer, given fixed-size lane arrays, mixed in shuffles).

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
pub fn potential(kn: f32, zn: f32, z: f32, dz: f32) -> f32 {
    kn * z + zn * dz
}

/// The force of four links of weight `w` from the pairwise sum of their
/// potentials `s = (y_a + y_b) + (y_c + y_d)`: `w·(s − 4·y_i)`. At rest
/// every potential is the same number, each pairwise sum is exactly four
/// times it and the force is exactly 0, so the rest state stays at rest to
/// the bit (docs/model.md, the paper's Fig. 6).
#[inline(always)]
pub fn group4(s: f32, yi4: f32, w: f32) -> f32 {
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
pub struct GroundAt {
    pub k0: f32,
    pub z0: f32,
    pub threshold: f32,
    pub mobile: f32,
}

/// The plastic update of the rest length, `L ← L + sign(e)·(|e| − S)` when
/// `|e| = |z − L| > S`: the rest length follows the phyxel so that it stays
/// exactly S away, i.e. `L` clamped to `[z − S, z + S]` (the form computed,
/// two comparisons). Then, when `RECOVERY`, recovery toward `L0`; with
/// `recovery = 0` both forms give the same bits.
#[inline(always)]
pub fn plastic<const RECOVERY: bool>(z: f32, l: f32, l0: f32, threshold: f32, recovery: f32) -> f32 {
    let (lo, hi) = (z - threshold, z + threshold);
    let l = if l < lo { lo } else { l };
    let l = if hi < l { hi } else { l };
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
pub fn integrate<const MASKED: bool>(z: f32, zp: f32, l: f32, g: GroundAt, neighbour: f32, marker: f32) -> f32 {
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
pub fn marker(
    dx: f32,
    dy: f32,
    dz: f32,
    inv_flattening: f32,
    radius: f32,
    km: f32,
    zm: f32,
    dz_phyxel: f32,
    dz_marker: f32,
) -> f32 {
    let t = dz * inv_flattening;
    let d = (dx * dx + dy * dy + t * t).sqrt();
    // s·Km with s = ±1, exactly: a select, not a product
    let s_km = if 0.0 < dz { km } else { -km };
    // computed before the test, so that the test is a select, not a branch
    // (a branch keeps the compiler from vectorising the splat's lanes)
    let f = s_km * (radius - d) - zm * (dz_phyxel - dz_marker);
    if d < radius {
        f
    } else {
        0.0
    }
}

/// Whether a phyxel tip is within a marker's reach (`d < R`, the test of
/// [`marker`]) and by how much, `R − d`: a contact and its penetration.
#[inline(always)]
pub fn marker_reach(dx: f32, dy: f32, dz: f32, inv_flattening: f32, radius: f32) -> (bool, f32) {
    let t = dz * inv_flattening;
    let d = (dx * dx + dy * dy + t * t).sqrt();
    (d < radius, radius - d)
}
