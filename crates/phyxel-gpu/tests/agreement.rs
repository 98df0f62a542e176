//! The GPU backend against the CPU backend (the checks themselves are in
//! `phyxel_gpu::selftest::coat`, which `phyxel selftest --gpu` runs too):
//! every built-in preset on a 128×128 grid with moving markers, 500 steps:
//! the largest difference within 1e-4 of the field's amplitude; the rest
//! state stays exactly at rest. Runs on any adapter, Mesa's software Vulkan
//! (llvmpipe) included; without one the tests are skipped with a notice,
//! or fail when `PHYXEL_REQUIRE_GPU=1` (as `.ci/run` sets).

use std::sync::Arc;

use phyxel::coefficients::Coefficients;
use phyxel::model::{presets, Model, Origin};
use phyxel::{Backend, CpuSimulation, Marker};
use phyxel_gpu::selftest::coat;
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
    eprintln!("{}", coat::presets_agree(&g, 128, 500).unwrap_or_else(|e| panic!("{e}")));
}

#[test]
fn gpu_agrees_with_cpu_on_quantised_storage() {
    let Some(g) = gpu() else { return };
    coat::quantised_storage_agrees(&g).unwrap_or_else(|e| panic!("{e}"));
}

#[test]
fn the_rest_state_stays_exactly_at_rest_on_the_gpu() {
    let Some(g) = gpu() else { return };
    coat::rest_state_stays(&g).unwrap_or_else(|e| panic!("{e}"));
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
