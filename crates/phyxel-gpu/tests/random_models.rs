//! Randomized agreement over the whole model space, not the presets
//! (the cases are drawn in `phyxel_gpu::selftest::coat`, which `phyxel
//! selftest` runs too): each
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

use std::sync::{Arc, OnceLock};

use phyxel_gpu::selftest::coat;
use phyxel_gpu::{AdapterChoice, Gpu};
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

/// One case on every backend (the GPU's when there is one).
fn agree(seed: u64, w: usize, h: usize, steps: usize) -> Result<(), String> {
    coat::agree_on(gpu(), seed, w, h, steps)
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
    for (k, (w, h)) in coat::AWKWARD.into_iter().enumerate() {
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
        coat::agree_on(Some(g.clone()), 0x61_0000 + k, w, h, 150).unwrap_or_else(|e| panic!("{e}"));
    }
    for (k, (w, h)) in [(72, 50), (17, 3), (3, 17)].into_iter().enumerate() {
        coat::agree_on(Some(g.clone()), 0xA5A5_0000 + k as u64 * 16, w, h, 150).unwrap_or_else(|e| panic!("{e}"));
    }
}
