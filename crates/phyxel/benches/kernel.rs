//! Micro-benchmarks of one simulation step (the full `phyxel bench` table
//! is the CLI's job; this tracks the kernel alone on a mid-size grid), and
//! of the marker law alone over packed lanes: the floor under the cost of
//! many markers (every phyxel–marker pair within R needs one evaluation).

use criterion::{criterion_group, criterion_main, Criterion};
use phyxel::markers::script::{PathSpec, Script};
use phyxel::markers::MarkerSource;
use phyxel::model::{presets, Origin};
use phyxel::{Backend, Coefficients, CpuSimulation};

fn step(c: &mut Criterion) {
    let model = presets::built_in("bench").unwrap().resized(512, 512);
    let coef = Coefficients::new(&model, &Origin::BuiltIn("bench".into())).unwrap();
    for markers in [0usize, 100] {
        let mut sim = CpuSimulation::new(coef.clone());
        let e = coef.calibration.extent();
        let paths: Vec<_> = (0..markers).map(|k| PathSpec::random_walk(k as u64, [[0.0, 0.0], e], 0.3, 0.01)).collect();
        let mut script = Script::new(&paths, [[0.0, 0.0], e]);
        let mut buf = Vec::new();
        let mut t = 0.0;
        c.bench_function(&format!("step 512x512, {markers} markers"), |b| {
            b.iter(|| {
                script.markers_at(t, &mut buf);
                sim.set_markers(&buf);
                sim.step().unwrap();
                t += 0.001;
            })
        });
    }
}

/// The marker law alone over one row of packed lanes, every lane a
/// phyxel–marker pair (`phyxel::bench::marker_law_lanes`, the loop
/// `phyxel bench` measures its floor with): the least any exact kernel can
/// spend per pair on this CPU.
fn marker_law(c: &mut Criterion) {
    const LANES: usize = 4096;
    let x: Vec<f32> = (0..LANES).map(|i| i as f32 * 1e-3).collect();
    let z: Vec<f32> = (0..LANES).map(|i| 0.05 * (i as f32 * 0.37).sin()).collect();
    let zp: Vec<f32> = z.iter().map(|v| 0.99 * v).collect();
    let mut force = vec![0.0f32; LANES];
    let isa = phyxel::simulation::Isa::detect();
    let mut group = c.benchmark_group("marker law");
    group.throughput(criterion::Throughput::Elements(LANES as u64));
    group.bench_function("4096 pairs, best instruction set", |b| {
        b.iter(|| phyxel::bench::marker_law_lanes(isa, &mut force, &x, &z, &zp, 1.0))
    });
    group.finish();
}

criterion_group!(benches, step, marker_law);
criterion_main!(benches);
