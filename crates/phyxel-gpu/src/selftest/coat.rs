//! The coat's checks: every preset, the rest state, quantised storage and
//! random models drawn from the whole model space — every ground law
//! (plastic threshold and recovery included), every topology (custom
//! stencils with random per-link weights, radius, stochastic), the slope
//! threshold, each of the four edges, mask and material maps, flattening
//! ≠ 1, per-marker parameters, 2D and 3D markers that enter the grid,
//! cross its edge and leave — run through the reference kernel, the fast
//! CPU kernel and the GPU. All three agree within 1e-5 of the amplitude
//! (docs/model.md#precision-and-determinism); the fast kernel gives the
//! reference's bits.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use phyxel::coefficients::Coefficients;
use phyxel::model::{presets, Model, Origin};
use phyxel::{Backend, CpuSimulation, Marker, ReferenceSimulation};

use super::draw::{column_maps, Draw};
use crate::{Gpu, GpuSimulation};

/// Every built-in preset (each variant with 32-bit storage) on a
/// `size`² grid with its scripted markers for `steps` steps: the GPU within
/// 1e-4 of the field's amplitude of the CPU, in heights and rest lengths.
/// Says the largest difference found.
pub fn presets_agree(g: &Arc<Gpu>, size: usize, steps: usize) -> Result<String, String> {
    // quantised storage turns last-bit differences into whole levels at ties: [`quantised_storage_agrees`]
    let mut worst = (0.0f32, String::new());
    let mut count = 0;
    for (name, _) in presets::BUILT_IN {
        let variants = presets::built_in(name).map_err(|e| e.to_string())?.variants().map_err(|e| e.to_string())?;
        for (label, m) in variants.into_iter().filter(|(_, m)| m.storage.bits == 32) {
            let name = format!("{} ({label})", m.name);
            let m = m.resized(size, size);
            let fr = phyxel::pipeline::scripted_frames(&m, steps);
            let refs: Vec<&[Marker]> = fr.iter().map(Vec::as_slice).collect();
            let mut cpu = CpuSimulation::new(built_in(&m)?);
            let mut gpu = GpuSimulation::new(g.clone(), built_in(&m)?).map_err(|e| format!("{name}: {e}"))?;
            cpu.step_many(&refs).map_err(|e| format!("{name}: the CPU: {e}"))?;
            gpu.step_many(&refs).map_err(|e| format!("{name}: the GPU: {e}"))?;
            if gpu.steps_done() != steps as u64 {
                return Err(format!("{name}: the GPU did {} steps of {steps}", gpu.steps_done()));
            }
            let (mut a, mut b) = (Vec::new(), Vec::new());
            cpu.read_deformation(&mut a);
            gpu.read_deformation(&mut b);
            let amp = a.iter().fold(0.0f32, |m, v| m.max(v.abs()));
            if amp <= 0.0 {
                return Err(format!("{name}: nothing moved"));
            }
            let d = max_diff(&a, &b);
            if d > 1e-4 * amp {
                return Err(format!("{name}: GPU and CPU differ by {d} (amplitude {amp})"));
            }
            cpu.read_rest_lengths(&mut a);
            gpu.read_rest_lengths(&mut b);
            let dl = max_diff(&a, &b);
            if dl > 1e-4 * amp {
                return Err(format!("{name}: rest lengths differ by {dl} (amplitude {amp})"));
            }
            count += 1;
            if d / amp >= worst.0 {
                worst = (d / amp, name);
            }
        }
    }
    Ok(format!(
        "{count} presets and variants, {size}², {steps} steps: largest difference {:.2e} of the amplitude ({})",
        worst.0, worst.1
    ))
}

/// The quantised preset on the GPU: every height on a level, and the same
/// deadband's noise as the CPU (within a quarter: ties round either way).
pub fn quantised_storage_agrees(g: &Arc<Gpu>) -> Result<String, String> {
    let (label, m) =
        presets::built_in("quantisation").map_err(|e| e.to_string())?.variants().map_err(|e| e.to_string())?.remove(0);
    let m = m.resized(64, 64);
    if m.storage.bits >= 32 {
        return Err(format!("{label}: not quantised"));
    }
    let fr = phyxel::pipeline::scripted_frames(&m, 3000);
    let refs: Vec<&[Marker]> = fr.iter().map(Vec::as_slice).collect();
    let mut cpu = CpuSimulation::new(built_in(&m)?);
    let mut gpu = GpuSimulation::new(g.clone(), built_in(&m)?).map_err(|e| e.to_string())?;
    cpu.step_many(&refs).map_err(|e| e.to_string())?;
    gpu.step_many(&refs).map_err(|e| e.to_string())?;
    let q = built_in(&m)?.quantiser.ok_or("no quantiser")?;
    let (mut a, mut b) = (Vec::new(), Vec::new());
    gpu.read_heights(&mut b);
    for z in &b {
        let k = (z - q.lo) / q.step;
        if (k - k.round()).abs() >= 1e-3 {
            return Err(format!("the GPU stored {z}, not on a level"));
        }
    }
    cpu.read_deformation(&mut a);
    gpu.read_deformation(&mut b);
    let (sa, sb) = (std_dev(&a), std_dev(&b));
    if !(sa > 0.0 && (sa - sb).abs() <= 0.25 * sa) {
        return Err(format!("the noise differs: CPU {sa:.3e}, GPU {sb:.3e}"));
    }
    Ok(format!("{} levels; noise CPU {sa:.3e}, GPU {sb:.3e}", 1u64 << m.storage.bits))
}

fn std_dev(u: &[f32]) -> f64 {
    let m = u.iter().map(|&x| x as f64).sum::<f64>() / u.len() as f64;
    (u.iter().map(|&x| (x as f64 - m).powi(2)).sum::<f64>() / u.len() as f64).sqrt()
}

/// With no marker, a coat at rest stays exactly at rest on the GPU (every
/// height the rest length's bits after 2,000 steps).
pub fn rest_state_stays(g: &Arc<Gpu>) -> Result<String, String> {
    let names = ["ripples", "sandy-terrain", "oil-painting", "wide-waves"];
    for name in names {
        let m = presets::built_in(name).map_err(|e| e.to_string())?.resized(64, 64);
        let mut s = GpuSimulation::new(g.clone(), built_in(&m)?).map_err(|e| e.to_string())?;
        let empty: Vec<&[Marker]> = vec![&[]; 2000];
        s.step_many(&empty).map_err(|e| e.to_string())?;
        let mut z = Vec::new();
        s.read_heights(&mut z);
        let l0 = m.ground.rest_length;
        if let Some(p) = z.iter().position(|v| v.to_bits() != l0.to_bits()) {
            return Err(format!("{name}: the rest state moved (phyxel {p}: {} against {l0})", z[p]));
        }
    }
    Ok(format!("{} presets, 64², 2,000 steps: every height exactly at rest", names.len()))
}

/// `cases` random models (sizes 3–39, 100–299 steps, seeds from `seed`)
/// and the sizes that stress a workgroup's and a vector's edges; with no
/// GPU, the fast CPU kernel against the reference alone.
pub fn random_models_agree(gpu: Option<&Arc<Gpu>>, seed: u64, cases: usize) -> Result<String, String> {
    let mut d = Draw(seed);
    for _ in 0..cases {
        let (s, w, h, steps) = (d.word(), d.int(3, 39) as usize, d.int(3, 39) as usize, d.int(100, 299) as usize);
        agree_on(gpu.cloned(), s, w, h, steps)?;
    }
    for (k, (w, h)) in AWKWARD.into_iter().enumerate() {
        for edge_seed in 0..4u64 {
            agree_on(gpu.cloned(), 0xA5A5_0000 + (k as u64) * 16 + edge_seed, w, h, 200)?;
        }
    }
    Ok(format!("{cases} random models and {} awkward sizes × 4: all agree", AWKWARD.len()))
}

/// The sizes that stress the edges of a workgroup and of a vector: one
/// phyxel past a 16-wide tile, odd sizes, 72×50 (a size that once split a tile wrongly).
pub const AWKWARD: [(usize, usize); 5] = [(72, 50), (17, 3), (3, 17), (33, 31), (16, 16)];

fn built_in(m: &Model) -> Result<Coefficients, String> {
    Coefficients::new(m, &Origin::BuiltIn(m.name.clone())).map_err(|e| format!("{}: {e}", m.name))
}

/// A valid model drawn from the whole space, its maps written into `dir`,
/// scaled into the stable region.
pub fn draw_model(seed: u64, w: usize, h: usize, dir: &Path) -> Model {
    let mut d = Draw(seed);
    let mut t = String::new();
    let pitch = *d.pick(&[1.0, 0.5, 2.0, 0.37]);
    let origin = [d.f(-5.0, 5.0), d.f(-5.0, 5.0)];
    t += &format!(
        "name = \"random-{seed:016x}\"\n[grid]\nsize = [{w}, {h}]\norigin = [{}, {}]\nextent = [{}, {}]\nplane = {}\n",
        origin[0],
        origin[1],
        w as f64 * pitch,
        h as f64 * pitch,
        d.f(-1.0, 1.0)
    );
    t += "[time]\nstep = 1.0\nmass = 1.0\n";
    let law = *d.pick(&["elastic", "viscous", "visco-elastic", "plastic"]);
    t += &format!(
        "[ground]\nlaw = \"{law}\"\nstiffness = {}\nviscosity = {}\nrest_length = {}\n",
        d.f(0.0, 0.3),
        d.f(0.0, 0.2),
        d.f(-0.5, 0.5)
    );
    if law == "plastic" {
        t += &format!("threshold = {}\n", d.f(0.0, 0.05));
        if d.chance(0.5) {
            t += &format!("recovery = {}\n", d.f(0.0, 0.02));
        }
    }
    let topology = *d.pick(&["none", "axis", "diagonal", "moore", "radius", "stochastic", "custom", "custom3x3"]);
    t += &format!(
        "[neighbours]\ntopology = \"{}\"\nstiffness = {}\nviscosity = {}\n",
        if topology == "custom3x3" { "custom" } else { topology },
        d.f(0.0, 0.3),
        d.f(0.0, 0.1)
    );
    if d.chance(0.5) {
        t += &format!("diagonal_weight = {}\n", d.f(0.0, 2.0));
    }
    match topology {
        "radius" => t += &format!("radius = {}\n", d.f(1.0, 3.0)),
        "stochastic" => {
            t += &format!(
                "base = \"{}\"\nprobability = {}\nseed = {}\n",
                d.pick(&["axis", "diagonal", "moore"]),
                d.f(0.0, 1.0),
                d.word() % 1000
            )
        }
        "custom" => {
            let n = d.int(1, 6);
            let links: Vec<String> = (0..n)
                .map(|_| {
                    let (mut di, dj) = (d.int(-2, 2), d.int(-2, 2));
                    if di == 0 && dj == 0 {
                        di = 1;
                    }
                    format!("[{di}, {dj}, {}]", d.f(0.1, 2.0))
                })
                .collect();
            t += &format!("stencil = [{}]\n", links.join(", "));
        }
        "custom3x3" => {
            // all eight directions, each pair with its own weight (N/S ≠ E/W)
            let links: Vec<String> = [(1, 0), (0, 1), (1, 1), (-1, 1)]
                .iter()
                .map(|(di, dj)| format!("[{di}, {dj}, {}]", d.f(0.1, 2.0)))
                .collect();
            t += &format!("stencil = [{}]\n", links.join(", "));
        }
        _ => {}
    }
    if d.chance(0.3) {
        t += &format!("slope_threshold = {}\n", d.f(0.0, 0.02));
    }
    let radius = d.f(0.6, 5.0) * pitch;
    t += &format!(
        "[markers]\nradius = {radius}\nstiffness = {}\nviscosity = {}\nflattening = {}\nheight_offset = {}\n",
        d.f(0.0, 0.5),
        d.f(0.0, 0.2),
        if d.chance(0.5) { 1.0 } else { d.f(0.3, 2.0) },
        d.f(-0.2, 0.5) * radius
    );
    let edge = *d.pick(&["fixed", "free", "periodic", "absorbing"]);
    t += &format!("[boundary]\nedge = \"{edge}\"\n");
    if edge == "absorbing" {
        let band = d.int(1, ((w.min(h) - 1) / 2).max(1) as i64);
        t += &format!("band = {band}\nband_viscosity = {}\n", d.f(0.0, 0.3));
    }
    let mut maps = column_maps(&mut d, dir, w, h);
    if d.chance(0.2) {
        // a coat may start in a relief (docs/model.md): up and down about the rest length
        let file = super::draw::write_map(&mut d, dir, "relief", w, h, false);
        let a = d.f(0.0, 0.5) * radius;
        maps += &format!("relief = {{ image = \"{file}\", low = {}, high = {a} }}\n", -a);
    }
    if !maps.is_empty() {
        t += &format!("[maps]\n{maps}");
    }
    // paths from outside the grid (or inside) to elsewhere: entering,
    // crossing an edge, leaving; 2D or 3D; some with their own parameters
    let (x0, y0, ew, eh) = (origin[0], origin[1], w as f64 * pitch, h as f64 * pitch);
    let point = |d: &mut Draw| [x0 + d.f(-0.3, 1.3) * ew, y0 + d.f(-0.3, 1.3) * eh];
    for k in 0..d.int(1, 4) {
        let (a, b) = (point(&mut d), point(&mut d));
        t += &format!(
            "[[path]]\nkind = \"line\"\npoints = [[{}, {}], [{}, {}]]\nspeed = {}\nend = \"{}\"\ncount = {}\nspacing = {}\n",
            a[0],
            a[1],
            b[0],
            b[1],
            d.f(0.05, 0.6) * pitch,
            d.pick(&["once", "loop", "bounce"]),
            d.int(1, 3),
            d.f(5.0, 40.0)
        );
        if k > 0 && d.chance(0.5) {
            let start = d.f(0.0, 100.0);
            t += &format!("start = {start}\nstop = {}\n", start + d.f(20.0, 200.0));
        }
        if d.chance(0.5) {
            t += &format!("z = {}\n", d.f(-0.5, 1.0) * radius);
            if d.chance(0.4) {
                t += &format!("bob = [{}, {}]\n", d.f(0.0, 0.5) * radius, d.f(0.0, 0.05));
            }
        }
        for key in ["radius", "stiffness", "viscosity", "flattening"] {
            if d.chance(0.25) {
                let v = match key {
                    "radius" => d.f(0.6, 5.0) * pitch,
                    "stiffness" => d.f(0.0, 0.5),
                    "viscosity" => d.f(0.0, 0.2),
                    _ => d.f(0.3, 2.0),
                };
                t += &format!("{key} = {v}\n");
            }
        }
    }
    let file = dir.join("model.toml");
    let mut m = Model::from_toml(&t, &Origin::File(file.clone())).unwrap_or_else(|e| panic!("{e}\n{t}"));
    // into the stable region, with room: every stiffness and viscosity
    // scales the margin's terms linearly
    let s = coef(&m, &file).stability();
    let total = s.lambda_k + 2.0 * s.lambda_z;
    if total > 3.5 {
        let f = 3.5 / total;
        m.ground.stiffness *= f;
        m.ground.viscosity *= f;
        m.neighbours.stiffness *= f;
        m.neighbours.viscosity *= f;
        m.markers.stiffness *= f;
        m.markers.viscosity *= f;
        m.boundary.band_viscosity = m.boundary.band_viscosity.map(|b| b * f);
        for p in &mut m.paths {
            p.stiffness = p.stiffness.map(|k| k * f);
            p.viscosity = p.viscosity.map(|b| b * f);
        }
    }
    std::fs::write(&file, toml::to_string(&m).unwrap()).unwrap();
    m
}

fn coef(m: &Model, file: &Path) -> Coefficients {
    Coefficients::new(m, &Origin::File(file.to_path_buf())).unwrap_or_else(|e| panic!("{e}"))
}

fn max_diff(a: &[f32], b: &[f32]) -> f32 {
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0f32, f32::max)
}

/// Run one case on the reference, the fast CPU kernel and (given one) the
/// GPU; on disagreement, the message carries the model's TOML and where
/// its files are kept.
pub fn agree_on(gpu: Option<Arc<Gpu>>, seed: u64, w: usize, h: usize, steps: usize) -> Result<(), String> {
    let dir = tempdir(seed);
    let m = draw_model(seed, w, h, &dir);
    let file = dir.join("model.toml");
    let fr = phyxel::pipeline::path_frames(&m, steps);
    let refs: Vec<&[Marker]> = fr.iter().map(Vec::as_slice).collect();
    let mut reference = ReferenceSimulation::new(coef(&m, &file));
    reference.set_reactions(true);
    reference.step_many(&refs).map_err(|e| report(&m, &file, steps, &format!("the reference kernel failed: {e}")))?;
    let mut expected = Vec::new();
    reference.read_deformation(&mut expected);
    let amp = expected.iter().fold(0.0f32, |a, v| a.max(v.abs()));
    let tol = 1e-5 * amp;
    let mut expected_l = Vec::new();
    reference.read_rest_lengths(&mut expected_l);
    let felt = reference.reactions().to_vec();
    let compare = |name: &str, sim: &mut dyn Backend, exact: bool| -> Result<(), String> {
        sim.set_reactions(true);
        sim.step_many(&refs).map_err(|e| report(&m, &file, steps, &format!("{name} failed: {e}")))?;
        let (mut u, mut l) = (Vec::new(), Vec::new());
        sim.read_deformation(&mut u);
        sim.read_rest_lengths(&mut l);
        let (du, dl) = (max_diff(&u, &expected), max_diff(&l, &expected_l));
        if du > tol || dl > tol {
            let at = u.iter().zip(&expected).position(|(a, b)| (a - b).abs() == du).unwrap_or(0);
            return Err(report(
                &m,
                &file,
                steps,
                &format!(
                    "{name} differs from the reference by {du:.3e} in heights (at phyxel ({}, {})), {dl:.3e} in rest lengths; amplitude {amp:.3e}",
                    at % w,
                    at / w
                ),
            ));
        }
        let fail =
            |what: String| Err(report(&m, &file, steps, &format!("{name}: the reactions of the last step {what}")));
        let got = sim.reactions();
        if got.len() != felt.len() || got.iter().zip(&felt).any(|(a, b)| a.id != b.id) {
            return fail(format!("are of other markers: {got:?} against {felt:?}"));
        }
        if exact {
            if got.iter().zip(&felt).any(|(a, b)| a.force.to_bits() != b.force.to_bits() || a != b) {
                return fail(format!("are not the reference's bits: {got:?} against {felt:?}"));
            }
        } else {
            // summed in another order (a reduction), over heights that agree to `tol`
            let big = felt.iter().fold(0.0f32, |a, r| a.max(r.force.abs()));
            for (a, b) in got.iter().zip(&felt) {
                let near = a.contacts.abs_diff(b.contacts) <= 1 + b.contacts / 50;
                let depth = (a.depth - b.depth).abs() <= 1e-4 * b.depth.max(tol) + tol;
                let force = a.contacts != b.contacts || (a.force - b.force).abs() <= 1e-3 * big + 1e-30;
                if !(near && depth && force) {
                    return fail(format!("differ: {a:?} against {b:?} (largest force {big:e})"));
                }
            }
        }
        Ok(())
    };
    compare("the fast CPU kernel", &mut CpuSimulation::new(coef(&m, &file)), true)?;
    if let Some(g) = gpu {
        let name = format!("the GPU backend ({})", g.describe());
        let mut s = GpuSimulation::new(g, coef(&m, &file)).map_err(|e| format!("GPU: {e}"))?;
        compare(&name, &mut s, false)?;
    }
    let _ = std::fs::remove_dir_all(&dir);
    Ok(())
}

fn report(m: &Model, file: &Path, steps: usize, what: &str) -> String {
    format!(
        "{what}\nafter {steps} steps; replay with `phyxel run {} --steps {steps} --format npy` (maps beside it):\n{}",
        file.display(),
        toml::to_string(m).unwrap_or_default()
    )
}

pub fn tempdir(seed: u64) -> PathBuf {
    let d = std::env::temp_dir().join(format!("phyxel-random-{}-{seed:016x}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}
