//! The benchmark of the paper's Table 1: steps per second of the full model
//! for several marker counts, against a bare stencil on the same grid.

use std::time::Instant;

use serde::Serialize;

use crate::coefficients::Coefficients;
use crate::markers::script::{PathSpec, Script};
use crate::markers::MarkerSource;
use crate::model::{presets, GroundLaw, Model, Origin};
use crate::simulation::{Backend, Isa};

/// Table 1 of the paper: markers → Hz on a GeForce 8800 GTX, 1100×1100.
pub const PAPER_TABLE_1: [(usize, f64); 5] = [(1, 690.0), (20, 220.0), (50, 104.0), (100, 55.0), (300, 23.0)];

pub fn paper_figure(markers: usize) -> Option<f64> {
    PAPER_TABLE_1.iter().find(|r| r.0 == markers).map(|r| r.1)
}

#[derive(Debug, Clone)]
pub struct BenchConfig {
    pub grid: [usize; 2],
    pub markers: Vec<usize>,
    pub steps: usize,
    pub warmup: usize,
    pub threads: Option<usize>,
}

#[derive(Debug, Clone, Serialize)]
pub struct BenchRow {
    pub markers: usize,
    pub steps_per_s: f64,
    pub ns_per_phyxel_step: f64,
    /// Phyxel–marker pairs within R a step (each needs one evaluation of the marker law).
    pub pairs_per_step: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct BenchReport {
    pub grid: [usize; 2],
    pub backend: String,
    /// The backend's own description ("cpu (avx512, 2 threads)", "gpu (NVIDIA H100 …)").
    pub describe: String,
    pub bare_steps_per_s: f64,
    pub results: Vec<BenchRow>,
}

/// The benchmark model: the `bench` preset at the asked size.
pub fn model(grid: [usize; 2]) -> Model {
    presets::built_in("bench").expect("built-in bench preset").resized(grid[0], grid[1])
}

/// The bare stencil: the same grid with only the plain 8-neighbour
/// visco-elastic update (no plastic, no markers).
pub fn bare_model(grid: [usize; 2]) -> Model {
    let mut m = model(grid);
    m.ground.law = GroundLaw::ViscoElastic;
    m.paths.clear();
    m
}

/// Makes a backend for a model's coefficients (the CPU one, the GPU one).
pub type MakeBackend<'a> = dyn FnMut(Coefficients) -> Box<dyn Backend> + 'a;

/// The bench's markers: `markers` seeded random walks of radius 10
/// phyxels over the grid, crossing it in about 2 s of simulated time.
pub fn random_walks(coef: &Coefficients, markers: usize) -> Script {
    let e = coef.calibration.extent();
    let o = coef.calibration.origin;
    let area = [o, [o[0] + e[0], o[1] + e[1]]];
    let r = 10.0 * coef.calibration.pitch[0];
    let speed = 0.5 * e[0].max(e[1]);
    let paths: Vec<PathSpec> = (0..markers).map(|k| PathSpec::random_walk(1 + k as u64, area, speed, r)).collect();
    Script::new(&paths, area)
}

/// Time `steps` steps of a model with `markers` markers on random paths
/// (radius 10 phyxels); `tick` is called after each step. Returns steps/s
/// (from the median time of the batches of [`crate::pipeline::BATCH`]
/// steps) and the backend's description.
pub fn time_steps(
    model: &Model,
    markers: usize,
    cfg: &BenchConfig,
    make: &mut MakeBackend,
    tick: &mut dyn FnMut(),
) -> (f64, String) {
    let coef = Coefficients::new(model, &Origin::BuiltIn(model.name.clone())).expect("bench model");
    let mut sim = make(coef.clone());
    let mut script = random_walks(&coef, markers);
    let block = crate::pipeline::BATCH;
    let mut frames: Vec<Vec<crate::markers::Marker>> = vec![Vec::new(); block];
    // one batch of steps: read the markers of each step, then simulate them
    let mut advance = |sim: &mut Box<dyn Backend>, n: usize| {
        let t0 = sim.steps_done();
        for (s, f) in frames[..n].iter_mut().enumerate() {
            script.markers_at((t0 + s as u64) as f64 * coef.tech, f);
        }
        let refs: Vec<&[crate::markers::Marker]> = frames[..n].iter().map(Vec::as_slice).collect();
        sim.step_many(&refs).expect("the bench model is stable");
    };
    let mut left = cfg.warmup;
    while left > 0 {
        let n = left.min(block);
        advance(&mut sim, n);
        left -= n;
    }
    // a backend that queues work (the GPU) finishes it before the clock starts and stops
    sim.finish();
    // each batch timed on its own: a shared machine that stops the process
    // now and then slows some batches, and the median ignores them
    let mut per_step = Vec::new();
    let mut left = cfg.steps;
    while left > 0 {
        let n = left.min(block);
        let t0 = Instant::now();
        advance(&mut sim, n);
        sim.finish();
        per_step.push(t0.elapsed().as_secs_f64() / n as f64);
        left -= n;
        for _ in 0..n {
            tick();
        }
    }
    (1.0 / median(&mut per_step), sim.describe())
}

/// The phyxel–marker pairs within R a step of the bench's `markers` random
/// walks, averaged over eight moments of their first two seconds: the work
/// no exact kernel can skip (the marker law's reach, docs/model.md).
pub fn pairs_per_step(coef: &Coefficients, markers: usize) -> f64 {
    let mut script = random_walks(coef, markers);
    let (w, h) = (coef.width() as i64, coef.height() as i64);
    let (o, p) = (coef.calibration.origin, coef.calibration.pitch);
    let mut f = Vec::new();
    let mut total = 0u64;
    for k in 0..8 {
        script.markers_at(0.25 * k as f64, &mut f);
        for m in &f {
            let r = m.radius.unwrap_or(coef.markers.radius);
            // phyxel i's centre is at o + (i + ½)·pitch
            let (ci, cj) = ((m.x - o[0]) / p[0] - 0.5, (m.y - o[1]) / p[1] - 0.5);
            let (ri, rj) = (r / p[0], r / p[1]);
            for j in ((cj - rj).floor() as i64).max(0)..=((cj + rj).ceil() as i64).min(h - 1) {
                for i in ((ci - ri).floor() as i64).max(0)..=((ci + ri).ceil() as i64).min(w - 1) {
                    let (dx, dy) = ((i as f32 - ci) * p[0], (j as f32 - cj) * p[1]);
                    total += (dx * dx + dy * dy < r * r) as u64;
                }
            }
        }
    }
    total as f64 / 8.0
}

/// The marker law (docs/model.md) over one row of packed lanes, every lane a
/// phyxel–marker pair, as the splat evaluates it: no waste at footprint
/// ends, no lists. Compiled for `isa`, as the kernels are ([`Isa::detect`]).
pub fn marker_law_lanes(isa: Isa, force: &mut [f32], x: &[f32], z: &[f32], zp: &[f32], px: f32) {
    #[inline(always)]
    fn row(force: &mut [f32], x: &[f32], z: &[f32], zp: &[f32], px: f32) {
        let n = force.len();
        let (x, z, zp) = (&x[..n], &z[..n], &zp[..n]);
        for i in 0..n {
            let dz = 0.2 + z[i] - 0.21;
            force[i] += crate::simulation::law::marker(x[i] - px, 0.1, dz, 1.0, 2.0, 0.2, 0.1, z[i] - zp[i], 0.001);
        }
    }
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn row_avx2(force: &mut [f32], x: &[f32], z: &[f32], zp: &[f32], px: f32) {
        row(force, x, z, zp, px)
    }
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f,avx512vl,avx512bw,avx512dq,avx2,fma")]
    unsafe fn row_avx512(force: &mut [f32], x: &[f32], z: &[f32], zp: &[f32], px: f32) {
        row(force, x, z, zp, px)
    }
    match isa {
        // SAFETY: `Isa::detect` gave these only where the CPU has the features
        #[cfg(target_arch = "x86_64")]
        Isa::Avx512 => unsafe { row_avx512(force, x, z, zp, px) },
        #[cfg(target_arch = "x86_64")]
        Isa::Avx2 => unsafe { row_avx2(force, x, z, zp, px) },
        _ => row(force, x, z, zp, px),
    }
}

/// Nanoseconds of one core per phyxel–marker pair at the least: the marker
/// law alone over 4,096 packed lanes ([`marker_law_lanes`]), the best of
/// several rounds. `cargo bench -p phyxel --bench kernel -- "marker law"`
/// times the same loop with criterion.
pub fn law_ns_per_pair() -> f64 {
    const LANES: usize = 4096;
    let x: Vec<f32> = (0..LANES).map(|i| i as f32 * 1e-3).collect();
    let z: Vec<f32> = (0..LANES).map(|i| 0.05 * (i as f32 * 0.37).sin()).collect();
    let zp: Vec<f32> = z.iter().map(|v| 0.99 * v).collect();
    let mut force = vec![0.0f32; LANES];
    let isa = Isa::detect();
    let mut best = f64::INFINITY;
    for _ in 0..20 {
        let t0 = Instant::now();
        for _ in 0..50 {
            marker_law_lanes(isa, std::hint::black_box(&mut force), &x, &z, &zp, 1.0);
        }
        best = best.min(t0.elapsed().as_secs_f64() * 1e9 / (50 * LANES) as f64);
    }
    std::hint::black_box(&force);
    best
}

/// The median of some timings (the upper one of an even count).
fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v.get(v.len() / 2).copied().unwrap_or(f64::INFINITY)
}

/// Run the whole table on one backend.
pub fn run(cfg: &BenchConfig, backend: &str, make: &mut MakeBackend, tick: &mut dyn FnMut()) -> BenchReport {
    let full = model(cfg.grid);
    let (bare, describe) = time_steps(&bare_model(cfg.grid), 0, cfg, make, tick);
    let phyxels = (cfg.grid[0] * cfg.grid[1]) as f64;
    let coef = Coefficients::new(&full, &Origin::BuiltIn(full.name.clone())).expect("bench model");
    let results = cfg
        .markers
        .iter()
        .map(|&m| {
            let (sps, _) = time_steps(&full, m, cfg, make, tick);
            let pairs = pairs_per_step(&coef, m);
            BenchRow { markers: m, steps_per_s: sps, ns_per_phyxel_step: 1e9 / (sps * phyxels), pairs_per_step: pairs }
        })
        .collect();
    BenchReport { grid: cfg.grid, backend: backend.into(), describe, bare_steps_per_s: bare, results }
}

/// The volume benchmark (docs/model.md#volumes-the-3d-dpcm): a cube of
/// `n³` free phyxels 1 cm apart, face links (visco-elastic), a plastic
/// ground, its top free, pressed from above by markers of radius 3
/// phyxels on random walks over its top.
pub fn volume_model(n: usize) -> Model {
    let e = n as f32 * 0.01;
    let text = format!(
        r#"
        name = "bench-3d"
        [grid]
        size = [{n}, {n}, {n}]
        extent = [{e}, {e}, {e}]
        [time]
        step = 0.001
        mass = 0.001
        [ground]
        law = "plastic"
        stiffness = 20.0
        viscosity = 0.2
        threshold = 0.001
        [neighbours]
        topology = "faces"
        stiffness = 20.0
        viscosity = 0.05
        [markers]
        radius = 0.03
        stiffness = 300.0
        viscosity = 0.2
        [boundary.faces]
        top = "free"
        "#
    );
    Model::from_toml(&text, &Origin::BuiltIn("bench-3d".into())).expect("the volume bench model")
}

/// One row of the volume benchmark.
#[derive(Debug, Clone, Serialize)]
pub struct VolumeBenchRow {
    pub size: [usize; 3],
    pub markers: usize,
    pub steps_per_s: f64,
    pub ns_per_phyxel_step: f64,
}

/// Time a cube of `n³` phyxels with `markers` markers on the kernel
/// `make` builds: the median step time of batches of 16 steps (one
/// `step_many` each, as a GPU encodes them), after a warm-up, over `steps`
/// steps or `seconds` of timing, whichever ends first (at least three batches).
pub fn time_volume(
    n: usize,
    markers: usize,
    steps: usize,
    seconds: f64,
    make: &mut dyn FnMut(crate::volume::VolumeCoefficients) -> Box<dyn crate::volume::VolumeBackend>,
) -> (VolumeBenchRow, String) {
    use crate::volume::VolumeCoefficients;
    let model = volume_model(n);
    let coef = VolumeCoefficients::new(&model, &Origin::BuiltIn(model.name.clone())).expect("the volume bench model");
    let tech = coef.layer.tech;
    let mut script = random_walks(&coef.layer, markers);
    let mut sim = make(coef);
    let block = 16;
    let mut frames = vec![Vec::new(); block];
    let mut batch = |sim: &mut dyn crate::volume::VolumeBackend, count: usize| {
        let t0 = sim.steps_done();
        for (k, frame) in frames.iter_mut().take(count).enumerate() {
            script.markers_at((t0 + k as u64) as f64 * tech, frame);
            // radius 3 phyxels, not the 2D bench's 10
            for m in frame.iter_mut() {
                m.radius = Some(0.03);
            }
        }
        let refs: Vec<&[crate::markers::Marker]> = frames[..count].iter().map(|f| f.as_slice()).collect();
        sim.step_many(&refs).expect("the volume bench model is stable");
    };
    for _ in 0..(steps / 10).clamp(3, 50).div_ceil(block) {
        batch(sim.as_mut(), block);
    }
    let (mut per_step, mut done) = (Vec::new(), 0);
    let started = Instant::now();
    while done < steps && (per_step.len() < 3 || started.elapsed().as_secs_f64() < seconds) {
        let t0 = Instant::now();
        // (a GPU's step_many returns once its status word is read: the batch is done)
        batch(sim.as_mut(), block);
        per_step.push(t0.elapsed().as_secs_f64() / block as f64);
        done += block;
    }
    let sps = 1.0 / median(&mut per_step);
    let row = VolumeBenchRow {
        size: [n, n, n],
        markers,
        steps_per_s: sps,
        ns_per_phyxel_step: 1e9 / (sps * (n * n * n) as f64),
    };
    (row, sim.describe())
}
