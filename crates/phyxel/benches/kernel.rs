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

/// The marker law (docs/model.md) over one row of packed lanes, every lane a
/// phyxel–marker pair, as the splat evaluates it: no waste at footprint
/// ends, no lists; the time per lane is the least any exact kernel can
/// spend per pair on this CPU.
fn marker_law(c: &mut Criterion) {
    use phyxel::simulation::law;
    const LANES: usize = 4096;
    let x: Vec<f32> = (0..LANES).map(|i| i as f32 * 1e-3).collect();
    let z: Vec<f32> = (0..LANES).map(|i| 0.05 * (i as f32 * 0.37).sin()).collect();
    let zp: Vec<f32> = z.iter().map(|v| 0.99 * v).collect();
    let mut force = vec![0.0f32; LANES];
    #[inline(always)]
    fn row(force: &mut [f32], x: &[f32], z: &[f32], zp: &[f32], px: f32) {
        let n = force.len();
        let (x, z, zp) = (&x[..n], &z[..n], &zp[..n]);
        for i in 0..n {
            let dz = 0.2 + z[i] - 0.21;
            force[i] += law::marker(x[i] - px, 0.1, dz, 1.0, 2.0, 0.2, 0.1, z[i] - zp[i], 0.001);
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
    let mut group = c.benchmark_group("marker law");
    group.throughput(criterion::Throughput::Elements(LANES as u64));
    group.bench_function("4096 pairs, baseline", |b| b.iter(|| row(&mut force, &x, &z, &zp, 1.0)));
    #[cfg(target_arch = "x86_64")]
    if is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma") {
        // SAFETY: the CPU has the features
        group.bench_function("4096 pairs, avx2", |b| b.iter(|| unsafe { row_avx2(&mut force, &x, &z, &zp, 1.0) }));
    }
    #[cfg(target_arch = "x86_64")]
    if is_x86_feature_detected!("avx512f")
        && is_x86_feature_detected!("avx512vl")
        && is_x86_feature_detected!("avx512bw")
        && is_x86_feature_detected!("avx512dq")
    {
        // SAFETY: the CPU has the features
        group.bench_function("4096 pairs, avx512", |b| b.iter(|| unsafe { row_avx512(&mut force, &x, &z, &zp, 1.0) }));
    }
    group.finish();
}

criterion_group!(benches, step, marker_law);
criterion_main!(benches);
