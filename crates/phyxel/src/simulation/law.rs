//! The interaction laws of SPEC §1, per phyxel, in the one order of
//! operations every kernel uses (so the fast kernel, its border code and the
//! reference kernel agree to the bit where they see the same inputs).
//!
//! All values are per-step (forces already divided by m/Tech²).

/// Add link j's force terms on phyxel i: the elastic term, with the slope
/// threshold `s` when `SLOPE` (`Δh − sign(Δh)·s` beyond it, 0 within), and
/// the viscous term. `d = z_j − z_i` so that the sums are the forces on i.
#[inline(always)]
pub fn link<const SLOPE: bool>(zi: f32, dzi: f32, zj: f32, dzj: f32, wk: f32, wz: f32, slope: f32, acc: &mut (f32, f32)) {
    let d = zj - zi;
    let e = if SLOPE {
        if d > slope {
            d - slope
        } else if d < -slope {
            d + slope
        } else {
            0.0
        }
    } else {
        d
    };
    acc.0 += wk * e;
    acc.1 += wz * (dzj - dzi);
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

/// The plastic update of the rest length, then recovery toward `L0`.
#[inline(always)]
pub fn plastic(z: f32, l: f32, l0: f32, threshold: f32, recovery: f32) -> f32 {
    let e = z - l;
    let over = e.abs() - threshold;
    let l = if over > 0.0 { l + over.copysign(e) } else { l };
    l + recovery * (l0 - l)
}

/// Ground force, the neighbour sums scaled by Kn and Zn, the marker force,
/// then the explicit step `z[n+1] = 2·z[n] − z[n−1] + F`. Returns
/// `(z[n+1], L)`; `l` must already be the plastic-updated rest length.
#[inline(always)]
pub fn integrate(z: f32, zp: f32, l: f32, g: GroundAt, kn: f32, zn: f32, acc: (f32, f32), marker: f32) -> f32 {
    let dz = z - zp;
    let ground = -g.k0 * (z - l) - g.z0 * dz;
    let f = (ground + (kn * acc.0 + zn * acc.1) + marker) * g.mobile;
    2.0 * z - zp + f
}

/// The force of one marker on a phyxel tip at horizontal offset (dx, dy)
/// and height offset `dz = q.z − p.z`, or 0 beyond its radius:
/// `s·Km·(R − d) − Zm·(Δz_phyxel − Δz_marker)`, `s = sign(dz)` (−1 at 0).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub fn marker(dx: f32, dy: f32, dz: f32, flattening: f32, radius: f32, km: f32, zm: f32, dz_phyxel: f32, dz_marker: f32) -> f32 {
    let t = dz / flattening;
    let d = (dx * dx + dy * dy + t * t).sqrt();
    let s = if dz > 0.0 { 1.0 } else { -1.0 };
    if d < radius {
        s * km * (radius - d) - zm * (dz_phyxel - dz_marker)
    } else {
        0.0
    }
}
