//! Helpers shared by the integration tests: models from TOML snippets,
//! marker pulses, measurements.
#![allow(dead_code)]

use phyxel::model::{Model, Origin};
use phyxel::{Backend, Coefficients, CpuSimulation, Marker, ReferenceSimulation};

/// A model from TOML text (panics with the loader's message if invalid).
pub fn model(toml: &str) -> Model {
    Model::from_toml(toml, &Origin::BuiltIn("test".into())).unwrap_or_else(|e| panic!("{e}"))
}

pub fn coef(m: &Model) -> Coefficients {
    Coefficients::new(m, &Origin::BuiltIn(m.name.clone())).unwrap()
}

pub fn cpu(m: &Model) -> CpuSimulation {
    CpuSimulation::new(coef(m))
}

pub fn reference(m: &Model) -> ReferenceSimulation {
    ReferenceSimulation::new(coef(m))
}

/// A water-like surface: `W×H` phyxels of pitch 1, Moore links, a given edge.
pub fn water(w: usize, h: usize, topology: &str, edge: &str, damping: f64) -> Model {
    model(&format!(
        r#"
        [grid]
        size = [{w}, {h}]
        [time]
        step = 1.0
        [ground]
        stiffness = 0.001
        viscosity = {damping}
        [neighbours]
        topology = "{topology}"
        stiffness = 0.25
        viscosity = {damping}
        [markers]
        radius = 3.0
        stiffness = 0.5
        viscosity = 0.05
        [boundary]
        edge = "{edge}"
        band = 16
        "#
    ))
}

/// Step with a marker at (x, y) for `press` steps, then none for `after` steps.
pub fn pulse(sim: &mut impl Backend, x: f32, y: f32, press: usize, after: usize) {
    let m = [Marker::new_2d(0, x, y)];
    for _ in 0..press {
        sim.set_markers(&m);
        sim.step().unwrap();
    }
    for _ in 0..after {
        sim.set_markers(&[]);
        sim.step().unwrap();
    }
}

pub fn deformation(sim: &impl Backend) -> Vec<f32> {
    let mut u = Vec::new();
    sim.read_deformation(&mut u);
    u
}

pub fn amplitude(u: &[f32]) -> f32 {
    u.iter().fold(0.0f32, |a, v| a.max(v.abs()))
}

/// Kinetic plus ground and link potential energy (per-step units), over the
/// phyxels whose index satisfies `keep`.
pub fn energy(sim: &impl Backend, keep: impl Fn(usize, usize) -> bool) -> f64 {
    let c = sim.coefficients();
    let (w, h) = (c.width(), c.height());
    let (mut z, mut v) = (Vec::new(), Vec::new());
    sim.read_heights(&mut z);
    sim.read_velocity(&mut v);
    let l0 = c.ground.rest_length;
    let mut e = 0.0f64;
    for j in 0..h {
        for i in 0..w {
            if !keep(i, j) {
                continue;
            }
            let p = j * w + i;
            let u = (z[p] - l0) as f64;
            e += 0.5 * (v[p] as f64).powi(2) + 0.5 * c.ground.k0 as f64 * u * u;
            for l in &c.links.stencil.links {
                let (x, y) = (i as i64 + l.di as i64, j as i64 + l.dj as i64);
                if x >= 0 && y >= 0 && (x as usize) < w && (y as usize) < h {
                    let d = (z[p] - z[y as usize * w + x as usize]) as f64;
                    // each link seen from both ends: a quarter each
                    e += 0.25 * c.links.kn as f64 * l.w as f64 * d * d;
                }
            }
        }
    }
    e
}
