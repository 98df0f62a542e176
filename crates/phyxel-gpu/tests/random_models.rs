//! Randomized agreement over the whole model space, not the presets: each
//! case draws a valid, stable model — every ground law (plastic threshold
//! and recovery included), every topology (custom stencils with random
//! per-link weights, radius, stochastic), the slope threshold, each of the
//! four edges, mask and material maps, flattening ≠ 1, per-marker
//! parameters, 2D and 3D markers that enter the grid, cross its edge and
//! leave — and runs the fast CPU kernel, the reference kernel and the GPU
//! backend through the same steps. All three must agree within 1e-5 of the
//! amplitude (docs/model.md#precision-and-determinism).
//!
//! CI runs a bounded, seeded number of cases; a long sweep is
//! `PROPTEST_CASES=10000 cargo test --release -p phyxel-gpu --test suite random_models::`
//! (docs/gpu.md#tests-in-ci-on-mesas-llvmpipe). A failing case prints its model as TOML, with its
//! maps written beside it, so `phyxel run FILE --backend cpu|gpu` replays it.

use std::path::{Path, PathBuf};
use std::sync::{Arc, OnceLock};

use phyxel::coefficients::Coefficients;
use phyxel::model::{Model, Origin};
use phyxel::{Backend, CpuSimulation, Marker, ReferenceSimulation};
use phyxel_gpu::{AdapterChoice, Gpu, GpuSimulation};
use proptest::prelude::*;

/// The adapter shared by every case of the random suites, coats' and
/// volumes' (none: the GPU part is skipped, or fails under `PHYXEL_REQUIRE_GPU=1`).
pub(crate) fn gpu() -> Option<Arc<Gpu>> {
    static GPU: OnceLock<Option<Arc<Gpu>>> = OnceLock::new();
    GPU.get_or_init(|| match Gpu::new(AdapterChoice::Any) {
        Ok(g) => {
            eprintln!("random models on {}", g.describe());
            Some(g)
        }
        Err(e) if std::env::var("PHYXEL_REQUIRE_GPU").is_ok_and(|v| v == "1") => {
            panic!("PHYXEL_REQUIRE_GPU=1 but {e}")
        }
        Err(e) => {
            eprintln!("NOTICE: the GPU part of the random suites is skipped: {e}");
            None
        }
    })
    .clone()
}

/// A GL adapter, if there is one: its shaders go through another
/// translation (naga's GLSL), which once wrapped periodic edges wrongly.
fn gl() -> Option<Arc<Gpu>> {
    static GL: OnceLock<Option<Arc<Gpu>>> = OnceLock::new();
    GL.get_or_init(|| match Gpu::new_on(AdapterChoice::Any, wgpu::Backends::GL) {
        Ok(g) => Some(g),
        Err(e) if std::env::var("PHYXEL_REQUIRE_GPU").is_ok_and(|v| v == "1") => {
            panic!("PHYXEL_REQUIRE_GPU=1 but there is no GL adapter: {e}")
        }
        Err(e) => {
            eprintln!("NOTICE: the GL part of the random models is skipped: {e}");
            None
        }
    })
    .clone()
}

/// The case's own stream of draws (a proptest seed picks it).
pub(crate) struct Draw(pub(crate) u64);

impl Draw {
    pub(crate) fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [lo, hi).
    pub(crate) fn f(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
    pub(crate) fn chance(&mut self, p: f64) -> bool {
        self.f(0.0, 1.0) < p
    }
    pub(crate) fn pick<'a, T>(&mut self, of: &'a [T]) -> &'a T {
        &of[(self.next() % of.len() as u64) as usize]
    }
    pub(crate) fn int(&mut self, lo: i64, hi: i64) -> i64 {
        lo + (self.next() % (hi - lo + 1) as u64) as i64
    }
}

/// A random greyscale map of the grid's size, written as `name.png` in `dir`.
fn write_map(d: &mut Draw, dir: &Path, name: &str, w: usize, h: usize, solid: bool) -> String {
    let (cx, cy, r) = (d.f(0.0, w as f64), d.f(0.0, h as f64), d.f(1.0, (w.max(h) as f64) / 2.0));
    let img = image::GrayImage::from_fn(w as u32, h as u32, |x, y| {
        let inside = ((x as f64 - cx).powi(2) + (y as f64 - cy).powi(2)).sqrt() < r;
        let g = if solid {
            // mostly mobile, a disc of rock
            if inside {
                0
            } else {
                255
            }
        } else {
            ((x * 37 + y * 91) % 256) as u8 / if inside { 2 } else { 1 }
        };
        image::Luma([g])
    });
    let file = format!("{name}.png");
    img.save(dir.join(&file)).unwrap();
    file
}

/// A valid model drawn from the whole space, its maps written into `dir`,
/// scaled into the stable region.
fn draw_model(seed: u64, w: usize, h: usize, dir: &Path) -> Model {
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
                d.next() % 1000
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
    let mut maps = String::new();
    if d.chance(0.25) {
        maps += &format!("mask = \"{}\"\n", write_map(&mut d, dir, "mask", w, h, true));
    }
    for key in ["ground_stiffness", "ground_viscosity", "neighbour_stiffness", "threshold"] {
        if d.chance(0.2) {
            let file = write_map(&mut d, dir, key, w, h, false);
            maps += &format!("{key} = {{ image = \"{file}\", low = {}, high = {} }}\n", d.f(0.0, 1.0), d.f(1.0, 2.0));
        }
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

/// Run one case; on disagreement, the message carries the model's TOML and
/// where its files are kept.
fn agree(seed: u64, w: usize, h: usize, steps: usize) -> Result<(), String> {
    agree_on(gpu(), seed, w, h, steps)
}

fn agree_on(gpu: Option<Arc<Gpu>>, seed: u64, w: usize, h: usize, steps: usize) -> Result<(), String> {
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

fn tempdir(seed: u64) -> PathBuf {
    let d = std::env::temp_dir().join(format!("phyxel-random-{}-{seed:016x}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Seeded and bounded for CI (300 cases, ~30 s on llvmpipe in a debug
/// build); `PROPTEST_CASES` and `PROPTEST_RNG_SEED` run another sweep.
fn config() -> ProptestConfig {
    let mut c = ProptestConfig { failure_persistence: None, ..ProptestConfig::default() };
    if std::env::var_os("PROPTEST_CASES").is_none() {
        c.cases = 300;
    }
    if std::env::var_os("PROPTEST_RNG_SEED").is_none() {
        c.rng_seed = proptest::test_runner::RngSeed::Fixed(0x5EED_D9C3);
    }
    c
}

proptest! {
    #![proptest_config(config())]
    #[test]
    fn every_backend_agrees_on_random_models(seed in any::<u64>(), w in 3usize..40, h in 3usize..40, steps in 100usize..300) {
        if let Err(e) = agree(seed, w, h, steps) {
            prop_assert!(false, "{}", e);
        }
    }
}

/// The sizes that stress the edges of a workgroup and of a vector: one
/// phyxel past a 16-wide tile, odd sizes, 72×50 (a size that once split a tile wrongly).
#[test]
fn every_backend_agrees_on_awkward_sizes() {
    for (k, (w, h)) in [(72, 50), (17, 3), (3, 17), (33, 31), (16, 16)].into_iter().enumerate() {
        for edge_seed in 0..4u64 {
            agree(0xA5A5_0000 + (k as u64) * 16 + edge_seed, w, h, 200).unwrap_or_else(|e| panic!("{e}"));
        }
    }
}

/// The same on the GL backend: every edge (periodic ones wrap across the
/// grid), a few dozen random models and the awkward sizes.
#[test]
fn the_gl_backend_agrees_too() {
    let Some(g) = gl() else { return };
    eprintln!("GL models on {}", g.describe());
    for k in 0..40u64 {
        let (w, h) = (3 + (k as usize * 7) % 37, 3 + (k as usize * 11) % 37);
        agree_on(Some(g.clone()), 0x61_0000 + k, w, h, 150).unwrap_or_else(|e| panic!("{e}"));
    }
    for (k, (w, h)) in [(72, 50), (17, 3), (3, 17)].into_iter().enumerate() {
        agree_on(Some(g.clone()), 0xA5A5_0000 + k as u64 * 16, w, h, 150).unwrap_or_else(|e| panic!("{e}"));
    }
}
