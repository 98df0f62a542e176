//! The lattice's lowest modes, from the model's per-step coefficients
//! (docs/audio.md#modes): what a struck coat rings at, and how fast each
//! mode dies away.
//!
//! A uniform lattice (no maps, no mask, no stochastic links) with a
//! mirror-symmetric stencil and fixed or periodic edges has the plane waves
//! of wave numbers (u, v) as its modes. Fixed edges keep the rest state
//! beyond the grid, so mode (p, q) is `sin(p·π·(i+1)/(W+1))·sin(q·π·(j+1)/(H+1))`
//! with `u = p·π/(W+1)`, `v = q·π/(H+1)`, p = 1…W, q = 1…H. Periodic edges give
//! `u = 2π·p/W`, `v = 2π·q/H`, p = 0…W−1, q = 0…H−1. The link operator's
//! eigenvalue for the mode is
//! `μ = Σ over the stencil's directed links of w·(1 − cos(di·u + dj·v))`,
//! and one step of the mode's amplitude x is the scheme's
//! `x[n+1] = 2x[n] − x[n−1] − λK·x[n] − λZ·(x[n] − x[n−1])`, with
//! `λK = K0 + Kn·μ` and `λZ = Z0 + Zn·μ`. Its roots `ρ·e^{±iθ}` give the
//! frequency `θ·rate/2π` and the decay, `ρ = √(1 − λZ)` a step, exactly (no
//! continuous-time approximation).

use crate::coefficients::Coefficients;
use crate::model::Edge;

/// One mode of the lattice.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mode {
    /// Its wave numbers' indices (p, q).
    pub p: usize,
    pub q: usize,
    /// Frequency in Hz (0: it does not oscillate, overdamped or a rigid mode).
    pub hz: f64,
    /// The amplitude's decay time to 1/e, seconds (∞ when undamped).
    pub tau: f64,
    /// The amplitude's factor a step, `ρ`.
    pub rho: f64,
}

/// The `count` lowest modes of the model's lattice, by frequency (modes of
/// the same frequency each listed), or why they are not computed here.
pub fn lowest_modes(c: &Coefficients, count: usize) -> Result<Vec<Mode>, String> {
    let f = &c.fields;
    if f.k0.is_some() || f.z0.is_some() || f.mobile.is_some() || f.link_k.is_some() || f.link_z.is_some() {
        return Err("the lattice is not uniform (maps, a mask, an absorbing band or stochastic links)".into());
    }
    let links = &c.links.stencil.links;
    let mirrored = links.iter().all(|a| links.iter().any(|b| b.di == a.di && b.dj == -a.dj && b.w == a.w));
    let (w, h) = (c.width(), c.height());
    let wave = |k: usize, n: usize| -> f64 {
        match c.edge {
            Edge::Periodic => 2.0 * std::f64::consts::PI * k as f64 / n as f64,
            _ => std::f64::consts::PI * k as f64 / (n + 1) as f64,
        }
    };
    let range = |n: usize| match c.edge {
        Edge::Periodic => 0..n,
        _ => 1..n + 1,
    };
    match c.edge {
        Edge::Fixed if !mirrored => {
            return Err("the stencil is not mirror-symmetric: its modes are not sine products".into())
        }
        Edge::Fixed | Edge::Periodic => {}
        e => return Err(format!("{e:?} edges: the modes are computed for fixed and periodic edges").to_lowercase()),
    }
    let rate = 1.0 / c.tech;
    let (k0, z0, kn, zn) = (c.ground.k0 as f64, c.ground.z0 as f64, c.links.kn as f64, c.links.zn as f64);
    // the lowest modes have the smallest wave numbers: a few dozen of each
    // axis hold them (the operator grows with u and v for positive weights)
    let reach = |n: usize| range(n).take(count.max(1) * 4 + 8);
    let mut modes = Vec::new();
    for p in reach(w) {
        for q in reach(h) {
            let (u, v) = (wave(p, w), wave(q, h));
            let mu: f64 = links.iter().map(|l| l.w as f64 * (1.0 - (l.di as f64 * u + l.dj as f64 * v).cos())).sum();
            let (lk, lz) = (k0 + kn * mu, z0 + zn * mu);
            modes.push(mode(p, q, lk, lz, rate));
        }
    }
    modes.sort_by(|a, b| a.hz.total_cmp(&b.hz).then(a.p.cmp(&b.p)).then(a.q.cmp(&b.q)));
    // a rigid mode (periodic, no ground) neither rings nor is heard
    modes.retain(|m| m.hz > 0.0);
    modes.truncate(count);
    Ok(modes)
}

/// The mode of the scheme with these per-step terms.
fn mode(p: usize, q: usize, lk: f64, lz: f64, rate: f64) -> Mode {
    // r² − (2 − λK − λZ)·r + (1 − λZ) = 0
    let (b, c) = (2.0 - lk - lz, 1.0 - lz);
    let disc = b * b - 4.0 * c;
    if disc >= 0.0 || c <= 0.0 {
        let r = ((b.abs() + disc.max(0.0).sqrt()) / 2.0).max(1e-300);
        return Mode { p, q, hz: 0.0, tau: -1.0 / (rate * r.ln()), rho: r };
    }
    let rho = c.sqrt();
    let theta = (b / (2.0 * rho)).clamp(-1.0, 1.0).acos();
    let tau = if rho < 1.0 { -1.0 / (rate * rho.ln()) } else { f64::INFINITY };
    Mode { p, q, hz: theta * rate / (2.0 * std::f64::consts::PI), tau, rho }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// With no damping and a small λK, the mode is the continuous
    /// oscillator's, `√λK·rate/2π`, to second order.
    #[test]
    fn an_undamped_mode_is_the_oscillator_s_frequency() {
        let m = mode(1, 1, 1e-4, 0.0, 48000.0);
        let want = 1e-2 * 48000.0 / (2.0 * std::f64::consts::PI);
        assert!((m.hz - want).abs() < 1e-5 * want, "{} against {want}", m.hz);
        assert_eq!(m.rho, 1.0);
        assert!(m.tau.is_infinite());
        // damped: the amplitude loses √(1 − λZ) a step
        let m = mode(1, 1, 1e-4, 1e-3, 48000.0);
        assert!((m.rho - (1.0f64 - 1e-3).sqrt()).abs() < 1e-15);
    }
}
