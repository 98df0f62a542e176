//! A wind field: a uniform velocity plus a divergence-free swirl (the curl
//! of a few travelling sine waves of a stream function), so the smoke
//! curls without gaining or losing volume.

use crate::scene;

#[derive(Debug, Clone)]
pub struct Wind {
    uniform: [f64; 3],
    /// (amplitude, κx, κy, phase, angular frequency) per mode.
    modes: Vec<[f64; 5]>,
}

impl Wind {
    pub fn new(w: &scene::Wind, dims: usize) -> Wind {
        let mut uniform = w.velocity;
        if dims == 2 {
            uniform[2] = 0.0;
        }
        let mut modes = Vec::new();
        if w.swirl > 0.0 && w.wavelength > 0.0 {
            let mut s = w.seed ^ 0x5DEE_CE66_D1CE_4E5B;
            let mut r = || {
                s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                (s >> 11) as f64 / (1u64 << 53) as f64
            };
            let kappa = std::f64::consts::TAU / w.wavelength;
            let n = 3;
            for _ in 0..n {
                let theta = r() * std::f64::consts::TAU;
                let amp = w.swirl / (kappa * (n as f64).sqrt());
                let omega = std::f64::consts::TAU / w.period.max(1e-6) * (0.5 + r());
                modes.push([amp, kappa * theta.cos(), kappa * theta.sin(), r() * std::f64::consts::TAU, omega]);
            }
        }
        Wind { uniform, modes }
    }

    /// The wind's velocity (m/s) at `p` and time `t`, in the horizontal plane (x, y).
    pub fn velocity(&self, p: [f64; 3], t: f64) -> [f64; 3] {
        let mut v = self.uniform;
        for &[a, kx, ky, ph, om] in &self.modes {
            // ψ = a·sin(κ·x + φ + ωt): u = ∂ψ/∂y, v = −∂ψ/∂x
            let c = (kx * p[0] + ky * p[1] + ph + om * t).cos();
            v[0] += a * ky * c;
            v[1] -= a * kx * c;
        }
        v
    }
}
