//! The vector laws of a volume (docs/model.md#volumes-the-3d-dpcm), per
//! phyxel, in the one order of operations every volume kernel uses. A
//! volume of pins uses the 2D laws of [`crate::simulation::law`] on z.
//! All values are per step.

/// The norm of `e` computed scaled, and `e` divided by it: with
/// `m = max |e_c|` and `q = e/m`, `|e| = m·√(q·q)` and `ê = q/√(q·q)`, so
/// that a vector along one axis gives that component's magnitude and ±1
/// exactly (and tiny vectors do not underflow). `None` for the zero vector.
#[inline(always)]
pub fn norm(e: [f32; 3]) -> Option<(f32, [f32; 3])> {
    let m = e[0].abs().max(e[1].abs()).max(e[2].abs());
    if !(m > 0.0) {
        return None;
    }
    let q = [e[0] / m, e[1] / m, e[2] / m];
    let s = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2]).sqrt();
    Some((m * s, [q[0] / s, q[1] / s, q[2] / s]))
}

/// The plastic update of a free phyxel's rest displacement: when
/// `|u − L| > S`, `L ← u − S·ê`; then recovery toward `L0`, per component.
#[inline(always)]
pub fn plastic(u: [f32; 3], l: [f32; 3], l0: [f32; 3], threshold: f32, recovery: f32) -> [f32; 3] {
    let e = [u[0] - l[0], u[1] - l[1], u[2] - l[2]];
    let mut l = l;
    // most phyxels are well within the threshold: a plain squared norm
    // says so without the scaled norm's divisions (its rounding, and an
    // underflow to 0, cannot turn a yield into none with this margin)
    let n2 = e[0] * e[0] + e[1] * e[1] + e[2] * e[2];
    let within = n2 < threshold * threshold * 0.9999;
    if let Some((n, dir)) = if within { None } else { norm(e) } {
        if n > threshold {
            l = [u[0] - threshold * dir[0], u[1] - threshold * dir[1], u[2] - threshold * dir[2]];
        }
    }
    if recovery > 0.0 {
        for c in 0..3 {
            l[c] += recovery * (l0[c] - l[c]);
        }
    }
    l
}

/// A link's elastic term with the slope threshold `s` on the difference's
/// norm: `d·(1 − s/|d|)` beyond it, 0 within.
#[inline(always)]
pub fn slope(d: [f32; 3], s: f32) -> [f32; 3] {
    match norm(d) {
        Some((n, _)) if n > s => {
            let f = 1.0 - s / n;
            [d[0] * f, d[1] * f, d[2] * f]
        }
        _ => [0.0; 3],
    }
}

/// The force of one marker on a free phyxel at offset `r = (p0 + u) − c`
/// from its centre: `(Km·(R − d) − Zm·vn)·n` with `t = (rx, ry, rz/f)`,
/// `d = |t|`, `n = t/d` (`(0, 0, −1)` at `d = 0`), `vn = n·(Δu − Δc)`;
/// 0 beyond R. Takes `1/f`. Also says whether the phyxel is reached and
/// by how much (`R − d`).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub fn marker(
    r: [f32; 3],
    inv_flattening: f32,
    radius: f32,
    km: f32,
    zm: f32,
    du: [f32; 3],
    dc: [f32; 3],
) -> ([f32; 3], bool, f32) {
    let t = r[2] * inv_flattening;
    let d = (r[0] * r[0] + r[1] * r[1] + t * t).sqrt();
    if !(d < radius) {
        return ([0.0; 3], false, radius - d);
    }
    let n = if d > 0.0 { [r[0] / d, r[1] / d, t / d] } else { [0.0, 0.0, -1.0] };
    let vn = n[0] * (du[0] - dc[0]) + n[1] * (du[1] - dc[1]) + n[2] * (du[2] - dc[2]);
    let mag = km * (radius - d) - zm * vn;
    ([mag * n[0], mag * n[1], mag * n[2]], true, radius - d)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Along one axis the scaled norm is that component's magnitude and
    /// its direction ±1, exactly: a pin's plastic rule is the 2D clamp.
    #[test]
    fn one_axis_vectors_have_exact_norms() {
        for x in [1e-30f32, 3e-7, 0.1, 1.7, -2.5e3, -1e-25] {
            let (n, d) = norm([0.0, 0.0, x]).unwrap();
            assert_eq!(n, x.abs());
            assert_eq!(d, [0.0, 0.0, x.signum()]);
            let l = plastic([0.0, 0.0, x], [0.0; 3], [0.0; 3], 0.01, 0.0);
            let clamp = 0.0f32.clamp(x - 0.01, x + 0.01);
            assert_eq!(l[2], clamp, "{x}");
        }
        assert_eq!(norm([0.0; 3]), None);
        let (n, _) = norm([3.0, 4.0, 0.0]).unwrap();
        assert!((n - 5.0).abs() < 1e-6);
    }

    /// A marker pushes a phyxel away from its centre, and its viscous term
    /// brakes only the motion along that direction.
    #[test]
    fn a_marker_pushes_along_the_line_from_its_centre() {
        let (f, reached, depth) = marker([0.3, 0.4, 0.0], 1.0, 1.0, 2.0, 0.0, [0.0; 3], [0.0; 3]);
        assert!(reached && (depth - 0.5).abs() < 1e-6);
        assert!((f[0] - 0.6).abs() < 1e-6 && (f[1] - 0.8).abs() < 1e-6 && f[2] == 0.0);
        let (f, _, _) = marker([0.0, 0.5, 0.0], 1.0, 1.0, 0.0, 1.0, [0.2, 0.0, 0.0], [0.0; 3]);
        assert_eq!(f, [0.0; 3], "motion across the direction is not braked");
        let (f, _, _) = marker([0.0; 3], 1.0, 1.0, 1.0, 0.0, [0.0; 3], [0.0; 3]);
        assert_eq!(f, [0.0, 0.0, -1.0], "a phyxel at the centre is pushed down");
        assert!(!marker([1.0, 0.0, 0.0], 1.0, 1.0, 1.0, 1.0, [0.0; 3], [0.0; 3]).1);
    }
}
