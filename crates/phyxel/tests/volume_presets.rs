//! The built-in volumes, each held to its description (docs/model.md#volumes-the-3d-dpcm).

use phyxel::model::presets;
use phyxel::volume::surface::density;
use phyxel::volume::{VolumeBackend, VolumeCoefficients, VolumeCpu};

fn run(name: &str, steps: usize, mut each: impl FnMut(&VolumeCpu)) -> (VolumeCoefficients, VolumeCpu) {
    let m = presets::built_in(name).unwrap();
    let c = VolumeCoefficients::new(&m, &phyxel::model::Origin::BuiltIn(name.into())).unwrap();
    let mut sim = VolumeCpu::new(c.clone());
    for f in &phyxel::pipeline::path_frames(&m, steps) {
        sim.set_markers(f);
        sim.step().unwrap();
        each(&sim);
    }
    (c, sim)
}

// promise: carved-clay
// The tool leaves a tunnel behind it that does not close: the density along
// its path stays below ½, a second after the tool has passed, while the clay
// away from it is whole.
#[test]
fn carved_clay_keeps_its_tunnel() {
    // the tool crosses the 48 cm block in 2.2 s; a second more
    let (c, sim) = run("carved-clay", 3200, |_| {});
    let g = density(&c, sim.state());
    let at = |x: f32, y: f32, z: f32| {
        let q = [x, y, z];
        let i = [0, 1, 2].map(|a| ((q[a] - g.origin[a]) / g.pitch[a]).round() as usize);
        g.at(i[0], i[1], i[2])
    };
    let along: Vec<f32> = (5..=40).map(|k| at(0.01 * k as f32, 0.16, -0.05)).collect();
    let most = along.iter().fold(0.0f32, |a, &v| a.max(v));
    let whole = at(0.24, 0.03, -0.12);
    eprintln!("the tunnel's density: {most:.3} at most along 35 cm; the clay beside it {whole:.3}");
    assert!(most < 0.5, "the tunnel closed: {along:?}");
    assert!((whole - 1.0).abs() < 0.05, "the clay away from the tool is not whole: {whole}");
}

// promise: jelly
// Pressed and let go, the jelly wobbles at the lattice's lowest mode (10 Hz)
// and settles back to rest in about a second, as its link viscosity says.
#[test]
fn the_jelly_wobbles_at_its_lowest_mode_and_settles() {
    let (w, h, d) = (16usize, 16usize, 8usize);
    let p = ((d - 1) * h + 7) * w + 7; // the top, by the press
    let mut uz = Vec::new();
    let (c, sim) = run("jelly", 3000, |s| uz.push((s.state().u[2][p] - 0.0) as f64));
    let l0 = c.layer.ground.rest_length as f64;
    uz.iter_mut().for_each(|v| *v -= l0);
    // the lowest mode: sines across the fixed sides, fixed bottom and free top (2D + 1 layers in z)
    let q = |n: usize| std::f64::consts::PI / (n as f64 + 1.0);
    let qz = std::f64::consts::PI / (2.0 * d as f64 + 1.0);
    let mu = 2.0 * (1.0 - q(w).cos()) + 2.0 * (1.0 - q(h).cos()) + 2.0 * (1.0 - qz.cos());
    let (lk, lz) = (c.layer.links.kn as f64 * mu, c.layer.links.zn as f64 * mu);
    // x[n+1] = (2 − λK − λZ)·x[n] − (1 − λZ)·x[n−1]: roots ρ·e^{±iθ}
    let rho = (1.0 - lz).sqrt();
    let theta = ((2.0 - lk - lz) / (2.0 * rho)).acos();
    let (hz, tau) = (theta / (2.0 * std::f64::consts::PI) * 1000.0, -1.0 / (1000.0 * rho.ln()));
    // the period from the zero crossings after the press (higher modes gone by 0.4 s)
    let crossings: Vec<f64> = (400..uz.len() - 1)
        .filter(|&n| uz[n] > 0.0 && uz[n + 1] <= 0.0)
        .map(|n| n as f64 + uz[n] / (uz[n] - uz[n + 1]))
        .collect();
    let period = (crossings.last().unwrap() - crossings[0]) / (crossings.len() - 1) as f64 / 1000.0;
    // the decay: the peaks' logarithm against time
    let peaks: Vec<(f64, f64)> = (401..uz.len() - 1)
        .filter(|&n| uz[n].abs() >= uz[n - 1].abs() && uz[n].abs() > uz[n + 1].abs() && uz[n] > 0.0)
        .map(|n| (n as f64 / 1000.0, uz[n].ln()))
        .collect();
    let (mt, ml) = (
        peaks.iter().map(|p| p.0).sum::<f64>() / peaks.len() as f64,
        peaks.iter().map(|p| p.1).sum::<f64>() / peaks.len() as f64,
    );
    let slope = peaks.iter().map(|p| (p.0 - mt) * (p.1 - ml)).sum::<f64>()
        / peaks.iter().map(|p| (p.0 - mt).powi(2)).sum::<f64>();
    eprintln!(
        "lowest mode {hz:.3} Hz (τ {tau:.3} s); measured {:.3} Hz over {} periods, τ {:.3} s; largest press {:.2} mm",
        1.0 / period,
        crossings.len() - 1,
        -1.0 / slope,
        1e3 * uz.iter().fold(0.0f64, |a, v| a.max(v.abs()))
    );
    assert!((1.0 / period - hz).abs() < 0.01 * hz, "the wobble is at {:.3} Hz, the mode at {hz:.3}", 1.0 / period);
    assert!(((-1.0 / slope) - tau).abs() < 0.1 * tau, "it settles in {:.3} s, the mode in {tau:.3}", -1.0 / slope);
    assert!(uz.last().unwrap().abs() < 0.05 * uz.iter().fold(0.0f64, |a, v| a.max(v.abs())), "not back to rest");
    let _ = sim;
}
