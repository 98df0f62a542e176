//! The GPU backend against the CPU backend: every
//! built-in preset on a 128×128 grid with moving markers, 500 steps: the
//! largest difference within 1e-4 of the field's amplitude; the rest state
//! stays exactly at rest. Runs on any adapter, Mesa's software Vulkan
//! (llvmpipe) included; without one the tests are skipped with a notice,
//! or fail when `PHYXEL_REQUIRE_GPU=1` (as `.ci/run` sets).

use std::sync::Arc;

use phyxel::coefficients::Coefficients;
use phyxel::model::{presets, Model, Origin};
use phyxel::{Backend, CpuSimulation, Marker};
use phyxel_gpu::{AdapterChoice, Gpu, GpuSimulation};

fn gpu() -> Option<Arc<Gpu>> {
    match Gpu::new(AdapterChoice::Any) {
        Ok(g) => {
            eprintln!("GPU tests on {}", g.describe());
            Some(g)
        }
        Err(e) if std::env::var("PHYXEL_REQUIRE_GPU").is_ok_and(|v| v == "1") => {
            panic!("PHYXEL_REQUIRE_GPU=1 but {e}")
        }
        Err(e) => {
            eprintln!("NOTICE: GPU tests skipped: {e}");
            None
        }
    }
}

fn coef(m: &Model) -> Coefficients {
    Coefficients::new(m, &Origin::BuiltIn(m.name.clone())).unwrap()
}

fn max_diff(a: &[f32], b: &[f32]) -> f32 {
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0f32, f32::max)
}

#[test]
fn gpu_agrees_with_cpu_on_every_preset() {
    let Some(g) = gpu() else { return };
    // every variant of a preset that compares some; quantised storage turns
    // last-bit differences into whole levels at ties, so it has its own test
    let all = presets::BUILT_IN.iter().flat_map(|(name, _)| presets::built_in(name).unwrap().variants().unwrap());
    for (label, m) in all.filter(|(_, m)| m.storage.bits == 32) {
        let name = format!("{} ({label})", m.name);
        let m = m.resized(128, 128);
        let fr = phyxel::pipeline::scripted_frames(&m, 500);
        let refs: Vec<&[Marker]> = fr.iter().map(Vec::as_slice).collect();
        let mut cpu = CpuSimulation::new(coef(&m));
        let mut gpu = GpuSimulation::new(g.clone(), coef(&m)).unwrap();
        cpu.step_many(&refs).unwrap();
        gpu.step_many(&refs).unwrap();
        assert_eq!(gpu.steps_done(), 500);
        let (mut a, mut b) = (Vec::new(), Vec::new());
        cpu.read_deformation(&mut a);
        gpu.read_deformation(&mut b);
        let amp = a.iter().fold(0.0f32, |m, v| m.max(v.abs()));
        assert!(amp > 0.0, "{name}: nothing moved");
        let d = max_diff(&a, &b);
        assert!(d <= 1e-4 * amp, "{name}: GPU and CPU differ by {d} (amplitude {amp})");
        cpu.read_rest_lengths(&mut a);
        gpu.read_rest_lengths(&mut b);
        let d = max_diff(&a, &b);
        assert!(d <= 1e-4 * amp, "{name}: rest lengths differ by {d} (amplitude {amp})");
        eprintln!("{name}: max difference {:.2e} of the amplitude", d / amp);
    }
}

#[test]
fn gpu_agrees_with_cpu_on_quantised_storage() {
    let Some(g) = gpu() else { return };
    let (label, m) = presets::built_in("quantisation").unwrap().variants().unwrap().remove(0);
    let m = m.resized(64, 64);
    assert!(m.storage.bits < 32, "{label}");
    let fr = phyxel::pipeline::scripted_frames(&m, 3000);
    let refs: Vec<&[Marker]> = fr.iter().map(Vec::as_slice).collect();
    let mut cpu = CpuSimulation::new(coef(&m));
    let mut gpu = GpuSimulation::new(g, coef(&m)).unwrap();
    cpu.step_many(&refs).unwrap();
    gpu.step_many(&refs).unwrap();
    let q = coef(&m).quantiser.unwrap();
    let (mut a, mut b) = (Vec::new(), Vec::new());
    gpu.read_heights(&mut b);
    for z in &b {
        let k = (z - q.lo) / q.step;
        assert!((k - k.round()).abs() < 1e-3, "the GPU stored {z}, not on a level");
    }
    // the same deadband's noise (see the CPU kernels' test for the 25%)
    cpu.read_deformation(&mut a);
    gpu.read_deformation(&mut b);
    let (sa, sb) = (std_dev(&a), std_dev(&b));
    assert!(sa > 0.0 && (sa - sb).abs() <= 0.25 * sa, "the noise differs: CPU {sa:.3e}, GPU {sb:.3e}");
}

fn std_dev(u: &[f32]) -> f64 {
    let m = u.iter().map(|&x| x as f64).sum::<f64>() / u.len() as f64;
    (u.iter().map(|&x| (x as f64 - m).powi(2)).sum::<f64>() / u.len() as f64).sqrt()
}

#[test]
fn the_rest_state_stays_exactly_at_rest_on_the_gpu() {
    let Some(g) = gpu() else { return };
    for name in ["ripples", "sandy-terrain", "oil-painting", "wide-waves"] {
        let m = presets::built_in(name).unwrap().resized(64, 64);
        let mut s = GpuSimulation::new(g.clone(), coef(&m)).unwrap();
        let empty: Vec<&[Marker]> = vec![&[]; 2000];
        s.step_many(&empty).unwrap();
        let mut z = Vec::new();
        s.read_heights(&mut z);
        let l0 = m.ground.rest_length;
        assert!(z.iter().all(|v| v.to_bits() == l0.to_bits()), "{name}: the rest state moved");
    }
}

#[test]
fn a_non_finite_height_stops_at_its_step_keeping_the_last_finite_state() {
    let Some(g) = gpu() else { return };
    let mut m = presets::built_in("ripples").unwrap().resized(64, 64);
    m.neighbours.stiffness *= 400.0; // far past the stability limit
    let mut s = GpuSimulation::new(g, coef(&m)).unwrap();
    let press = [Marker::new_3d(0, 0.3, 0.3, 0.0)];
    let frames: Vec<&[Marker]> = vec![&press; 300];
    let e = s.step_many(&frames).unwrap_err();
    assert_eq!(s.steps_done(), e.step - 1);
    let mut z = Vec::new();
    s.read_heights(&mut z);
    assert!(z.iter().all(|v| v.is_finite()), "the kept state is finite");
    assert!(e.i < 64 && e.j < 64 && !e.value.is_finite());
}

#[test]
fn reset_and_single_steps() {
    let Some(g) = gpu() else { return };
    let m = presets::built_in("loose-soil-tracks").unwrap().resized(48, 40);
    let fr = phyxel::pipeline::scripted_frames(&m, 120);
    let mut cpu = CpuSimulation::new(coef(&m));
    let mut gpu = GpuSimulation::new(g, coef(&m)).unwrap();
    for f in &fr {
        cpu.set_markers(f);
        cpu.step().unwrap();
        gpu.set_markers(f);
        gpu.step().unwrap();
    }
    let (mut a, mut b) = (Vec::new(), Vec::new());
    cpu.read_velocity(&mut a);
    gpu.read_velocity(&mut b);
    let amp = a.iter().fold(0.0f32, |m, v| m.max(v.abs())).max(1e-12);
    assert!(max_diff(&a, &b) <= 1e-4 * amp + 1e-9);
    gpu.reset();
    assert_eq!(gpu.steps_done(), 0);
    gpu.read_heights(&mut b);
    assert!(b.iter().all(|v| *v == m.ground.rest_length));
}
