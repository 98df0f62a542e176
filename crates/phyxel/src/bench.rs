//! The benchmark of the paper's Table 1: steps per second of the full model
//! for several marker counts, against a bare stencil on the same grid.

use std::time::Instant;

use serde::Serialize;

use crate::markers::script::{PathSpec, Script};
use crate::markers::MarkerSource;
use crate::model::{presets, Coefficients, GroundLaw, Model, Origin};
use crate::simulation::Backend;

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
    let e = coef.placement.extent();
    let o = coef.placement.origin;
    let area = [o, [o[0] + e[0], o[1] + e[1]]];
    let r = 10.0 * coef.placement.pitch[0];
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
    let results = cfg
        .markers
        .iter()
        .map(|&m| {
            let (sps, _) = time_steps(&full, m, cfg, make, tick);
            BenchRow { markers: m, steps_per_s: sps, ns_per_phyxel_step: 1e9 / (sps * phyxels) }
        })
        .collect();
    BenchReport { grid: cfg.grid, backend: backend.into(), describe, bare_steps_per_s: bare, results }
}
