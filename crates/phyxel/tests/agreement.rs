//! The fast kernel against the naive reference kernel: every built-in preset, small grid, moving markers, 1000 steps:
//! the largest difference stays within 1e-5 of the field's amplitude (for a
//! preset that compares variants, each variant). Quantised storage turns
//! the kernels' last-bit differences into whole levels at ties, and the
//! deadband spreads them, so there the two agree on the noise they leave.
//! Also the instruction sets against each other (they must give the same bits).

use crate::common;

use common::*;
use phyxel::model::presets;
use phyxel::{Backend, CpuSimulation, Isa, Marker, Model, ReferenceSimulation};

/// The fast and the reference kernel after the same frames of markers.
fn run_both(m: &Model, frames: &[Vec<Marker>]) -> (CpuSimulation, ReferenceSimulation) {
    let (mut fast, mut slow) = (cpu(m), reference(m));
    let refs: Vec<&[Marker]> = frames.iter().map(Vec::as_slice).collect();
    fast.step_many(&refs).unwrap();
    slow.step_many(&refs).unwrap();
    (fast, slow)
}

fn max_difference(a: &[f32], b: &[f32]) -> f32 {
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0f32, f32::max)
}

#[test]
fn fast_kernel_agrees_with_reference_on_every_preset() {
    let all = presets::BUILT_IN.iter().flat_map(|(name, _)| presets::built_in(name).unwrap().variants().unwrap());
    for (label, m) in all.filter(|(_, m)| m.storage.bits == 32) {
        let name = format!("{} ({label})", m.name);
        let m = m.resized(48, 40);
        let fr = phyxel::pipeline::scripted_frames(&m, 1000);
        assert!(fr.iter().any(|f| !f.is_empty()), "{name}: no marker moves");
        let (fast, slow) = run_both(&m, &fr);
        let (a, b) = (deformation(&fast), deformation(&slow));
        let amp = amplitude(&b);
        assert!(amp > 0.0, "{name}: the reference did not move");
        let diff = max_difference(&a, &b);
        assert!(diff <= 1e-5 * amp, "{name}: fast and reference differ by {diff} (amplitude {amp})");
        let ldiff = max_difference(fast.rest_lengths(), slow.rest_lengths());
        assert!(ldiff <= 1e-5 * amp, "{name}: rest lengths differ by {ldiff}");
        // they sum in one order and form: the same bits
        let same = fast.heights().iter().zip(slow.heights()).all(|(x, y)| x.to_bits() == y.to_bits());
        assert!(same, "{name}: fast and reference are not bit-identical (largest difference {diff})");
    }
}

/// Grids narrower than one vector (and than one splat chunk) take the
/// scalar ends of every row: a marker crossing them must not trip a chunk
/// past the row's end.
#[test]
fn fast_kernel_agrees_with_reference_on_grids_narrower_than_a_vector() {
    for w in [3, 6, 13] {
        let m = presets::built_in("loose-soil-tracks").unwrap().resized(w, 40);
        let (fast, slow) = run_both(&m, &phyxel::pipeline::scripted_frames(&m, 300));
        let (a, b) = (deformation(&fast), deformation(&slow));
        let amp = amplitude(&b);
        let diff = max_difference(&a, &b);
        assert!(amp > 0.0, "{w} wide: no marker reached the grid");
        assert!(diff <= 1e-5 * amp, "{w} wide: fast and reference differ by {diff} (amplitude {amp})");
    }
}

#[test]
fn fast_kernel_agrees_with_reference_on_quantised_storage() {
    let (label, m) = presets::built_in("quantisation").unwrap().variants().unwrap().remove(0);
    let m = m.resized(64, 64);
    assert!(m.storage.bits < 32, "{label}");
    let fr = phyxel::pipeline::scripted_frames(&m, 3000);
    let refs: Vec<&[Marker]> = fr.iter().map(Vec::as_slice).collect();
    let mut fast = cpu(&m);
    let mut slow = reference(&m);
    fast.step_many(&refs).unwrap();
    slow.step_many(&refs).unwrap();
    let q = coef(&m).quantiser.unwrap();
    for z in fast.heights().iter().chain(slow.heights()) {
        let k = (z - q.lo) / q.step;
        assert!((k - k.round()).abs() < 1e-3, "{z} is not on a level");
    }
    // two realisations of the same deadband: the spread of a 64×64 field of
    // correlation length ~5 phyxels has ~160 independent samples, so its
    // standard deviation is known to ~6%; 25% is four of those
    let (a, b) = (std_dev(&deformation(&fast)), std_dev(&deformation(&slow)));
    assert!(b > 0.0 && (a - b).abs() <= 0.25 * b, "the noise differs: fast {a:.3e}, reference {b:.3e}");
}

fn std_dev(u: &[f32]) -> f64 {
    let m = u.iter().map(|&x| x as f64).sum::<f64>() / u.len() as f64;
    (u.iter().map(|&x| (x as f64 - m).powi(2)).sum::<f64>() / u.len() as f64).sqrt()
}

#[test]
fn instruction_sets_give_the_same_bits() {
    for name in ["ripples", "sandy-terrain", "oil-painting", "wide-waves", "pinscreen"] {
        let m = presets::built_in(name).unwrap().resized(64, 48);
        let fr = phyxel::pipeline::scripted_frames(&m, 200);
        let refs: Vec<&[Marker]> = fr.iter().map(Vec::as_slice).collect();
        let run = |isa: Isa| {
            let mut s = CpuSimulation::new(coef(&m));
            s.set_isa(isa);
            s.step_many(&refs).unwrap();
            s.heights().to_vec()
        };
        let base = run(Isa::Baseline);
        for isa in [Isa::Avx2, Isa::Avx512] {
            let other = run(isa);
            assert!(
                base.iter().zip(&other).all(|(a, b)| a.to_bits() == b.to_bits()),
                "{name}: {isa:?} differs from the baseline"
            );
        }
    }
}

/// Any order of the markers in a frame gives the same heights, bit for bit
/// (the set sorts markers by id, whatever the source sent, and forces are
/// summed in an order that follows from the markers alone).
mod order {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(12))]
        #[test]
        fn marker_order_does_not_matter(seed in 0u64..1000, n in 2usize..12) {
            let m = water(32, 32, "moore", "fixed", 0.01);
            let mut rng = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
            let mut next = || { rng ^= rng << 13; rng ^= rng >> 7; rng ^= rng << 17; (rng >> 40) as f32 / (1u64 << 24) as f32 };
            let markers: Vec<Marker> = (0..n).map(|k| Marker::new_2d(k as u32 * 7 + 1, 4.0 + 24.0 * next(), 4.0 + 24.0 * next())).collect();
            let mut shuffled = markers.clone();
            shuffled.reverse();
            shuffled.rotate_left(n / 2);
            let run = |ms: &[Marker]| {
                let mut s = cpu(&m);
                for _ in 0..30 { s.set_markers(ms); s.step().unwrap(); }
                s.heights().to_vec()
            };
            let (a, b) = (run(&markers), run(&shuffled));
            prop_assert!(a.iter().zip(&b).all(|(x, y)| x.to_bits() == y.to_bits()));
        }
    }
}

/// A custom 3×3 stencil whose links weigh by direction (N/S twice E/W,
/// NE/SW other than NW/SE) is summed link by link, not in the grouped form
/// with one weight per group (which was 20 % of the amplitude off). The
/// reference kernel shares the choice of form, so the check is against the
/// same model forced onto the per-link path by a neighbour-stiffness map of
/// exactly 1 (the same forces, another code path).
#[test]
fn direction_dependent_3x3_weights_are_not_grouped() {
    let dir = std::env::temp_dir().join(format!("phyxel-agreement-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    image::GrayImage::from_pixel(8, 8, image::Luma([255])).save(dir.join("one.png")).unwrap();
    for edge in ["fixed", "periodic", "free"] {
        let text = format!(
            "[grid]\nsize = [40, 36]\n[time]\nstep = 1.0\n[ground]\nstiffness = 0.001\nviscosity = 0.01\n\
             [neighbours]\ntopology = \"custom\"\nstiffness = 0.12\nviscosity = 0.01\n\
             stencil = [[1, 0, 0.5], [0, 1, 1.0], [1, 1, 0.3], [-1, 1, 0.6]]\n\
             [markers]\nradius = 3.0\nstiffness = 0.3\nheight_offset = 0.5\n[boundary]\nedge = \"{edge}\"\n\
             [[path]]\nkind = \"line\"\npoints = [[5, 5], [35, 30]]\nspeed = 0.1\n"
        );
        let per_link =
            format!("{text}[maps]\nneighbour_stiffness = {{ image = \"one.png\", low = 1.0, high = 1.0 }}\n");
        let src = phyxel::model::Origin::File(dir.join("m.toml"));
        let run = |t: &str| {
            let m = Model::from_toml(t, &src).unwrap();
            let c = phyxel::Coefficients::new(&m, &src).unwrap();
            let fr = phyxel::pipeline::scripted_frames(&m, 300);
            let refs: Vec<&[Marker]> = fr.iter().map(Vec::as_slice).collect();
            let mut s = CpuSimulation::new(c);
            s.step_many(&refs).unwrap();
            deformation(&s)
        };
        let (a, b) = (run(&text), run(&per_link));
        let amp = amplitude(&b);
        assert!(amp > 0.0);
        let diff = max_difference(&a, &b);
        assert!(
            diff <= 1e-4 * amp,
            "{edge}: the stencil's own path and the per-link path differ by {diff} (amplitude {amp})"
        );
    }
}

/// A field given with `set_heights` starts both kernels from the same state,
/// at rest: they agree after it as they do from rest, and a wrong size is refused.
#[test]
fn both_kernels_start_from_given_heights() {
    let m = presets::built_in("ripples").unwrap().resized(40, 32);
    let (mut fast, mut slow) = (cpu(&m), reference(&m));
    let mut z = Vec::new();
    fast.read_heights(&mut z);
    for (k, v) in z.iter_mut().enumerate() {
        *v += 0.02 * ((k % 40) as f32 * 0.3).sin() * ((k / 40) as f32 * 0.2).cos();
    }
    fast.set_heights(&z).unwrap();
    slow.set_heights(&z).unwrap();
    let mut v = Vec::new();
    fast.read_velocity(&mut v);
    assert!(v.iter().all(|&x| x == 0.0), "at rest");
    let frames = vec![Vec::new(); 200];
    let refs: Vec<&[Marker]> = frames.iter().map(Vec::as_slice).collect();
    fast.step_many(&refs).unwrap();
    slow.step_many(&refs).unwrap();
    let (a, b) = (deformation(&fast), deformation(&slow));
    assert!(max_difference(&a, &b) <= 1e-5 * amplitude(&b), "the given field evolves alike");
    assert!(amplitude(&b) > 0.0);
    let e = fast.set_heights(&z[..10]).unwrap_err();
    assert_eq!(e.to_string(), "10 values for a grid of 1280 phyxels");
}
