//! Sound from the same model (docs/audio.md): a fixed-edge membrane stepped
//! at 48 kHz rings at the lattice's analytic modes
//! ([`phyxel::audio::lowest_modes`]), its modes die away as the viscosities
//! say, and undamped it keeps its energy to rounding.

use phyxel::audio::analysis::{self, cents};
use phyxel::audio::{lowest_modes, ListenSpec, Listener, Quantity};
use phyxel::{Backend, CpuSimulation, Model};

use crate::common::{coef, model};

const RATE: f64 = 48000.0;

/// A fixed-edge `n × n` membrane of axis links at 48 kHz: per-step link
/// stiffness `kn` and viscosity `zn` (physical values are these × rate² and × rate, m = 1).
fn membrane(n: usize, kn: f64, zn: f64) -> Model {
    model(&format!(
        "[grid]\nsize = [{n}, {n}]\n[time]\nrate = {RATE}\n[ground]\nlaw = \"visco-elastic\"\n\
         [neighbours]\ntopology = \"axis\"\nstiffness = {}\nviscosity = {}\n[boundary]\nedge = \"fixed\"\n",
        kn * RATE * RATE,
        zn * RATE
    ))
}

/// A struck membrane: a bump off the centre (every mode but the few with a node there).
fn strike(sim: &mut CpuSimulation, n: usize) {
    let (ci, cj) = (n as f32 * 0.31, n as f32 * 0.42);
    let z: Vec<f32> = (0..n * n)
        .map(|p| {
            let (i, j) = ((p % n) as f32 - ci, (p / n) as f32 - cj);
            1e-3 * (-(i * i + j * j) / 2.0).exp()
        })
        .collect();
    sim.set_heights(&z).unwrap();
}

/// `samples` steps heard at one phyxel's displacement, through a listener.
fn listen(sim: &mut CpuSimulation, at: [usize; 2], samples: usize) -> Vec<f32> {
    let n = sim.coefficients().width();
    let mut l = Listener::new(&[ListenSpec::phyxel(at[0], at[1], Quantity::Displacement)], n, n, 1, RATE).unwrap();
    let mut out = Vec::with_capacity(samples);
    for _ in 0..samples {
        sim.step().unwrap();
        l.sample(sim.heights(), sim.previous_heights(), n, 0.0, &[], &mut out);
    }
    out
}

fn magnitude(x: &[f32], f: f64) -> f64 {
    analysis::magnitude(x, f, RATE)
}

fn peak_near(x: &[f32], f: f64, span: f64) -> f64 {
    analysis::peak_near(x, f, span, RATE)
}

/// The five lowest distinct modes of a struck 24×24 membrane, heard at an
/// off-centre phyxel, against the lattice's analytic frequencies.
#[test]
fn a_struck_membrane_rings_at_the_lattice_s_modes() {
    let n = 24;
    let m = membrane(n, 0.2, 0.0);
    let c = coef(&m);
    let mut modes: Vec<f64> = lowest_modes(&c, 12).unwrap().iter().map(|m| m.hz).collect();
    modes.dedup_by(|a, b| (*a - *b).abs() < 1e-6 * *b);
    let modes = &modes[..5];
    let mut sim = CpuSimulation::new(c);
    strike(&mut sim, n);
    let heard = listen(&mut sim, [7, 5], 1 << 16);
    let bin = RATE / heard.len() as f64;
    let mut worst = 0.0f64;
    for &f in modes {
        let got = peak_near(&heard, f, 2.0 * bin);
        let off = cents(got, f);
        eprintln!("mode at {f:.4} Hz heard at {got:.4} Hz: {off:+.5} cents");
        worst = worst.max(off.abs());
        // a peak, not a valley: well above the spectrum a few bins away
        assert!(magnitude(&heard, got) > 10.0 * magnitude(&heard, got + 3.5 * bin), "{f} Hz is not a peak");
    }
    assert!(worst < 0.001, "a mode is {worst:.4} cents off its analytic frequency");
}

/// One mode excited alone (its own shape) dies away at the rate its
/// viscosity gives: the recurrence's invariant `x² − b·x·x₋₁ + c·x₋₁²`
/// shrinks by `c = 1 − λZ` a step, so the amplitude by `ρ = √c`.
#[test]
fn a_mode_decays_as_its_viscosities_say() {
    let n = 16;
    let m = membrane(n, 0.2, 0.004);
    let c = coef(&m);
    let lowest = lowest_modes(&c, 1).unwrap()[0];
    let (u, v) = (std::f64::consts::PI / (n + 1) as f64, std::f64::consts::PI / (n + 1) as f64);
    let shape: Vec<f32> =
        (0..n * n).map(|p| (1e-3 * ((p % n + 1) as f64 * u).sin() * ((p / n + 1) as f64 * v).sin()) as f32).collect();
    let mut sim = CpuSimulation::new(c);
    sim.set_heights(&shape).unwrap();
    // the mode's amplitude: the state projected on its shape
    let project = |z: &[f32]| -> f64 {
        let s2: f64 = shape.iter().map(|&s| s as f64 * s as f64).sum();
        z.iter().zip(&shape).map(|(&a, &s)| a as f64 * s as f64).sum::<f64>() / s2
    };
    let mut x = vec![project(sim.heights())];
    let steps = 24000;
    for _ in 0..steps {
        sim.step().unwrap();
        x.push(project(sim.heights()));
    }
    let rho = lowest.rho;
    let c2 = rho * rho;
    let b = 2.0 * rho * (2.0 * std::f64::consts::PI * lowest.hz / RATE).cos();
    let inv = |k: usize| x[k] * x[k] - b * x[k] * x[k - 1] + c2 * x[k - 1] * x[k - 1];
    let measured = (inv(steps) / inv(1)).powf(1.0 / (steps - 1) as f64).sqrt();
    let tau = -1.0 / (RATE * measured.ln());
    eprintln!("mode (1,1) at {:.3} Hz: τ = {tau:.5} s heard, {:.5} s from the viscosity", lowest.hz, lowest.tau);
    assert!((tau / lowest.tau - 1.0).abs() < 1e-4, "τ {tau} s against {} s", lowest.tau);
}

/// The discrete energy `|x[n+1] − x[n]|² + x[n+1]ᵀ·A·x[n]` (A the
/// scheme's stiffness operator) of an undamped struck membrane stays what it
/// was, to rounding, over a second at 48 kHz; with viscous links it only falls.
#[test]
fn an_undamped_membrane_keeps_its_energy_and_a_damped_one_loses_it() {
    let n = 20;
    for (zn, undamped) in [(0.0, true), (0.002, false)] {
        let kn = 0.2;
        let mut sim = CpuSimulation::new(coef(&membrane(n, kn, zn)));
        strike(&mut sim, n);
        // A·x for axis links with the rest state beyond the fixed edges
        let stiffness = |x: &[f32]| -> Vec<f64> {
            (0..n * n)
                .map(|p| {
                    let (i, j) = (p % n, p / n);
                    let at = |ii: isize, jj: isize| {
                        if ii < 0 || jj < 0 || ii >= n as isize || jj >= n as isize {
                            0.0
                        } else {
                            x[jj as usize * n + ii as usize] as f64
                        }
                    };
                    let (i, j) = (i as isize, j as isize);
                    kn * (4.0 * at(i, j) - at(i - 1, j) - at(i + 1, j) - at(i, j - 1) - at(i, j + 1))
                })
                .collect()
        };
        let energy = |sim: &CpuSimulation| -> f64 {
            let (z1, z0) = (sim.heights(), sim.previous_heights());
            let kinetic: f64 = z1.iter().zip(z0).map(|(a, b)| (*a as f64 - *b as f64).powi(2)).sum();
            let potential: f64 = stiffness(z0).iter().zip(z1).map(|(a, b)| a * *b as f64).sum();
            kinetic + potential
        };
        sim.step().unwrap();
        let first = energy(&sim);
        let (mut lowest, mut highest, mut last) = (first, first, first);
        for _ in 0..48000 {
            sim.step().unwrap();
            let e = energy(&sim);
            (lowest, highest) = (lowest.min(e), highest.max(e));
            if !undamped {
                assert!(e <= last * (1.0 + 1e-6), "a damped membrane gained energy: {e} after {last}");
            }
            last = e;
        }
        let drift = (highest - lowest) / first;
        eprintln!("zn {zn}: energy {first:.6e} → {last:.6e}, spread {drift:.2e} of the first");
        if undamped {
            assert!(drift < 2e-5, "the undamped membrane's energy moved by {drift:.2e} of itself");
        } else {
            assert!(last < 0.5 * first, "the damped membrane kept {:.2} of its energy", last / first);
        }
    }
}
