//! The three volume kernels over the 3D model space
//! (docs/model.md#volumes-the-3d-dpcm): each case draws a volume — every
//! ground law, every stencil (in-plane, faces, edges, all, radius,
//! stochastic, custom links across layers), the slope threshold, each face free, fixed, periodic or
//! absorbing, pins or free phyxels, the columns' maps (mask, K0, Z0, Kn,
//! threshold), solid phyxels (`maps.solid`, a .npy block or one image a layer), flattening ≠ 1, markers with their own parameters that
//! wander into the block, out of it and away — and runs the reference,
//! the fast CPU kernel and the GPU through the same steps. The fast
//! kernel gives the reference's bits; the GPU agrees within 1e-5 of the
//! amplitude (docs/model.md#precision-and-determinism), and on Mesa's
//! llvmpipe mostly the same bits too (a test below counts them).
//!
//! The cases are drawn in `phyxel_gpu::selftest::volume`, which `phyxel
//! selftest` runs too. A failing case prints its model as TOML, its maps
//! written beside it.

use phyxel_gpu::selftest::volume::{agree, Agreement};

use crate::random_models::gpu;
use proptest::prelude::*;

proptest! {
    // 32 cases in CI; PROPTEST_CASES=1000 for a long sweep
    #![proptest_config(ProptestConfig {
        cases: std::env::var("PROPTEST_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(32),
        failure_persistence: None,
        ..ProptestConfig::default()
    })]

    #[test]
    fn the_three_volume_kernels_agree_over_random_models(seed in any::<u64>()) {
        let g = gpu();
        match agree(g.as_ref(), seed, 60) {
            Ok(a) => prop_assume!(a != Agreement::Unstable),
            Err(e) => prop_assert!(false, "{}", e),
        }
    }
}

/// On llvmpipe (a CPU: IEEE division and square root) the GPU volume
/// gives the reference's bits, but for the cases where a decaying tail
/// runs through subnormal numbers, which the CPU kernels flush to zero
/// and llvmpipe's compute shaders keep (docs/model.md#precision-and-determinism):
/// 40 steps of twelve fixed draws, at least nine bit for bit. A kernel
/// that summed in another order or form would miss the bits in almost all.
#[test]
fn on_llvmpipe_the_gpu_volume_mostly_gives_the_references_bits() {
    let Some(g) = gpu() else { return };
    if !g.is_software() {
        return;
    }
    let (mut tried, mut same) = (0, 0);
    for seed in 0..12u64 {
        match agree(Some(&g), seed, 40).unwrap_or_else(|e| panic!("{e}")) {
            Agreement::Unstable => continue,
            Agreement::Agreed { bits } => {
                tried += 1;
                same += bits as usize;
                if !bits {
                    eprintln!("seed {seed}: not bit for bit (within the tolerance of the random suite)");
                }
            }
        }
    }
    eprintln!("the GPU volume on llvmpipe: {same} of {tried} draws bit for bit");
    assert!(tried >= 8 && 4 * same >= 3 * tried, "{same} of {tried} draws bit for bit");
}
