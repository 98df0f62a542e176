//! The backends' agreement checks as a library, so that the test suite and
//! the binary (`phyxel selftest --gpu`) run the same code: a lent machine
//! with a card and no crate registry checks a release binary, no cargo
//! needed (docs/gpu.md#measuring-a-card).
//!
//! * [`coat`] — the presets, the rest state, quantised storage and random
//!   coats, on the reference, the fast CPU kernel and the GPU;
//! * [`volume`] — random volumes on the three volume kernels;
//! * [`render`] — each rendering mode against its reference picture;
//! * [`memory`] — long runs and renders in constant memory.
//!
//! Each check returns what it measured, or what failed and where.

use std::sync::Arc;
use std::time::Instant;

use crate::Gpu;

pub mod coat;
pub mod draw;
pub mod memory;
pub mod render;
pub mod volume;

/// How much to check.
#[derive(Debug, Clone, Copy)]
pub struct Options {
    /// Random coats (each on the reference, the fast kernel and the GPU).
    pub coats: usize,
    /// Random volumes.
    pub volumes: usize,
    /// The first seed of the random cases (the same seed, the same cases).
    pub seed: u64,
}

impl Default for Options {
    fn default() -> Self {
        Options { coats: 300, volumes: 32, seed: 0x5EED_D9C3 }
    }
}

/// One check's result.
#[derive(Debug, Clone)]
pub struct Outcome {
    pub check: &'static str,
    /// What it measured, or what failed.
    pub result: Result<String, String>,
    pub seconds: f64,
}

/// What [`run`] says as it goes.
pub enum Event<'a> {
    /// Check `index` of `total` begins.
    Starting {
        check: &'static str,
        index: usize,
        total: usize,
    },
    Done(&'a Outcome),
}

/// Run every check that `gpu` allows (with none, the CPU kernels against
/// the reference only), telling `each` as each begins and ends.
pub fn run(gpu: Option<&Arc<Gpu>>, o: &Options, each: &mut dyn FnMut(Event)) -> Vec<Outcome> {
    type Check<'a> = (&'static str, Box<dyn Fn() -> Result<String, String> + 'a>);
    let mut checks: Vec<Check> = Vec::new();
    if let Some(g) = gpu {
        checks.push(("every preset: the GPU against the CPU", Box::new(|| coat::presets_agree(g, 128, 500))));
        checks.push(("quantised storage on the GPU", Box::new(|| coat::quantised_storage_agrees(g))));
        checks.push(("the rest state stays at rest on the GPU", Box::new(|| coat::rest_state_stays(g))));
    }
    checks.push(("random coats: the three kernels", Box::new(|| coat::random_models_agree(gpu, o.seed, o.coats))));
    checks
        .push(("random volumes: the three kernels", Box::new(|| volume::random_volumes_agree(gpu, o.seed, o.volumes))));
    if let Some(g) = gpu {
        checks.push(("rendering against the reference pictures", Box::new(|| render::renders_match(g))));
        // last: the process's resident size is theirs alone
        checks.push(("a long GPU run in constant memory", Box::new(|| memory::long_run_is_constant(g))));
        checks.push(("a long render in constant memory", Box::new(|| memory::long_render_is_constant(g))));
    }
    let mut outcomes = Vec::new();
    let total = checks.len();
    for (index, (check, f)) in checks.into_iter().enumerate() {
        each(Event::Starting { check, index, total });
        let t = Instant::now();
        // a check that panics (a file it could not write) fails; the others still run
        let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(&f)).unwrap_or_else(|p| {
            let what = p.downcast_ref::<String>().cloned().or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()));
            Err(format!("panicked: {}", what.unwrap_or_default()))
        });
        let out = Outcome { check, result, seconds: t.elapsed().as_secs_f64() };
        each(Event::Done(&out));
        outcomes.push(out);
    }
    outcomes
}
