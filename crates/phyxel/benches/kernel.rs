//! Micro-benchmarks of one simulation step (the full `phyxel bench` table
//! is the CLI's job; this tracks the kernel alone on a mid-size grid).

use criterion::{criterion_group, criterion_main, Criterion};
use phyxel::markers::script::{PathSpec, Script};
use phyxel::markers::MarkerSource;
use phyxel::model::{presets, Source};
use phyxel::{Backend, Coefficients, CpuSimulation};

fn step(c: &mut Criterion) {
    let model = presets::built_in("bench").unwrap().resized(512, 512);
    let coef = Coefficients::new(&model, &Source::BuiltIn("bench".into())).unwrap();
    for markers in [0usize, 100] {
        let mut sim = CpuSimulation::new(coef.clone());
        let e = coef.placement.extent();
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

criterion_group!(benches, step);
criterion_main!(benches);
