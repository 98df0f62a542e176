//! The GPU backend and the renderer in constant memory, in a process of
//! their own (the resident size is the whole process's, so no other test
//! may run beside them; the two tests here take turns through a lock).

use std::sync::Mutex;

use phyxel::coefficients::Coefficients;
use phyxel::model::{presets, Origin};
use phyxel::{Backend, Marker};
use phyxel_gpu::render::{Look, RenderMode, Renderer};
use phyxel_gpu::{AdapterChoice, Gpu, GpuSimulation};

static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());

const GRID: [usize; 2] = [64, 48];

fn field() -> Vec<f32> {
    let (w, h) = (GRID[0], GRID[1]);
    (0..w * h).map(|k| (((k % w) as f32 - 22.0).hypot((k / w) as f32 - 26.0) * 0.7).sin()).collect()
}

fn gpu() -> Option<std::sync::Arc<Gpu>> {
    match Gpu::new(AdapterChoice::Any) {
        Ok(g) => Some(g),
        Err(e) if std::env::var("PHYXEL_REQUIRE_GPU").is_ok_and(|v| v == "1") => panic!("PHYXEL_REQUIRE_GPU=1 but {e}"),
        Err(e) => {
            eprintln!("NOTICE: the memory test is skipped: {e}");
            None
        }
    }
}

/// This process's resident memory in bytes (Linux), else `None`.
fn resident_bytes() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let kb: u64 = s.lines().find(|l| l.starts_with("VmRSS:"))?.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

/// A render of any length runs in constant memory, in every mode. Mesa's
/// lavapipe compiles a new shader at every draw, and keeps it, when a
/// branch reads a uniform it can inline (~3 MB a frame on small grids; a
/// 4 s water render reached 840 MB): the shaders branch on storage reads
/// only (field.wgsl), and a draw makes no new resource.
#[test]
fn a_long_render_runs_in_constant_memory() {
    let _turn = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let Some(g) = gpu() else { return };
    let mut r = Renderer::new(g, GRID, [128, 96]);
    let u = field();
    let looks = [
        Look { mode: RenderMode::Water, ..Look::default() },
        Look { mode: RenderMode::Bump, base_image: true, ..Look::default() },
        Look { mode: RenderMode::Colormap, overlay: true, kernel: Some([1.0 / 9.0; 9]), ..Look::default() },
        Look { mode: RenderMode::Displacement, ..Look::default() },
    ];
    for look in looks {
        let (mode, look) = (look.mode, Look { range: 1.5, ..look });
        let mut shifted = u.clone();
        // warm up: pipelines compiled, buffers and the bind group made
        for _ in 0..20 {
            r.render_field(&shifted, &look);
        }
        let Some(before) = resident_bytes() else { return };
        for k in 0..150 {
            shifted.iter_mut().for_each(|v| *v += 1e-4 * k as f32);
            r.render_field(&shifted, &look);
        }
        let grown = resident_bytes().unwrap().saturating_sub(before);
        assert!(grown < 40 << 20, "{mode:?}: 150 frames grew the process by {} MB", grown >> 20);
    }
}

/// A long run on the GPU backend runs in constant memory: with its
/// parameters read as uniforms, lavapipe compiled (and kept) a shader per
/// dispatch, ~0.8 MB a step on a 64×64 grid (8,000 steps reached 6.9 GB).
#[test]
fn a_long_gpu_run_runs_in_constant_memory() {
    let _turn = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let Some(g) = gpu() else { return };
    for name in ["ripples", "sandy-terrain"] {
        let m = presets::built_in(name).unwrap().resized(64, 64);
        let coef = Coefficients::new(&m, &Origin::BuiltIn(m.name.clone())).unwrap();
        let mut s = GpuSimulation::new(g.clone(), coef).unwrap();
        let press = [Marker::new_2d(0, 0.3, 0.3)];
        let frames: Vec<&[Marker]> = vec![&press; 64];
        for _ in 0..4 {
            s.step_many(&frames).unwrap();
        }
        let Some(before) = resident_bytes() else { return };
        for _ in 0..30 {
            s.step_many(&frames).unwrap();
        }
        let mut z = Vec::new();
        s.read_heights(&mut z);
        let grown = resident_bytes().unwrap().saturating_sub(before);
        assert!(grown < 40 << 20, "{name}: 1,920 steps grew the process by {} MB", grown >> 20);
    }
}
