//! The GPU backend and the renderer in constant memory. The resident size
//! is the whole process's, so these run where nothing else does: in a test
//! binary of their own, or last in `phyxel selftest --gpu`.

use std::sync::Arc;

use phyxel::coefficients::Coefficients;
use phyxel::model::{presets, Origin};
use phyxel::{Backend, Marker};

use super::render::{field, GRID, PICTURE};
use crate::render::{Look, RenderMode, Renderer};
use crate::{Gpu, GpuSimulation};

/// The most a long run may grow the process.
const GROWTH: u64 = 40 << 20;

/// This process's resident memory in bytes (Linux), else `None`.
pub fn resident_bytes() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let kb: u64 = s.lines().find(|l| l.starts_with("VmRSS:"))?.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

/// A render of any length runs in constant memory, in every mode. Mesa's
/// lavapipe compiles a new shader at every draw, and keeps it, when a
/// branch reads a uniform it can inline (~3 MB a frame on small grids; a
/// 4 s water render reached 840 MB): the shaders branch on storage reads
/// only (field.wgsl), and a draw makes no new resource.
pub fn long_render_is_constant(g: &Arc<Gpu>) -> Result<String, String> {
    let mut r = Renderer::new(g.clone(), GRID, PICTURE);
    let u = field();
    let looks = [
        Look { mode: RenderMode::Water, ..Look::default() },
        Look { mode: RenderMode::Bump, base_image: true, ..Look::default() },
        Look { mode: RenderMode::Colormap, overlay: true, kernel: Some([1.0 / 9.0; 9]), ..Look::default() },
        Look { mode: RenderMode::Displacement, ..Look::default() },
    ];
    let mut most = 0;
    for look in looks {
        let (mode, look) = (look.mode, Look { range: 1.5, ..look });
        let mut shifted = u.clone();
        // warm up: pipelines compiled, buffers and the bind group made
        for _ in 0..20 {
            r.render_field(&shifted, &look);
        }
        let Some(before) = resident_bytes() else { return Ok("not measured (no /proc/self/status)".into()) };
        for k in 0..150 {
            shifted.iter_mut().for_each(|v| *v += 1e-4 * k as f32);
            r.render_field(&shifted, &look);
        }
        let grown = resident_bytes().unwrap_or(before).saturating_sub(before);
        if grown >= GROWTH {
            return Err(format!("{mode:?}: 150 frames grew the process by {} MB", grown >> 20));
        }
        most = most.max(grown);
    }
    Ok(format!("150 frames in each of 4 modes: grew by {:.1} MB at most", most as f64 / 1e6))
}

/// A long run on the GPU backend runs in constant memory: with its
/// parameters read as uniforms, lavapipe compiled (and kept) a shader per
/// dispatch, ~0.8 MB a step on a 64×64 grid (8,000 steps reached 6.9 GB).
pub fn long_run_is_constant(g: &Arc<Gpu>) -> Result<String, String> {
    let mut most = 0;
    for name in ["ripples", "sandy-terrain"] {
        let m = presets::built_in(name).map_err(|e| e.to_string())?.resized(64, 64);
        let coef = Coefficients::new(&m, &Origin::BuiltIn(m.name.clone())).map_err(|e| e.to_string())?;
        let mut s = GpuSimulation::new(g.clone(), coef).map_err(|e| e.to_string())?;
        let press = [Marker::new_2d(0, 0.3, 0.3)];
        let frames: Vec<&[Marker]> = vec![&press; 64];
        for _ in 0..4 {
            s.step_many(&frames).map_err(|e| e.to_string())?;
        }
        let Some(before) = resident_bytes() else { return Ok("not measured (no /proc/self/status)".into()) };
        for _ in 0..30 {
            s.step_many(&frames).map_err(|e| e.to_string())?;
        }
        let mut z = Vec::new();
        s.read_heights(&mut z);
        let grown = resident_bytes().unwrap_or(before).saturating_sub(before);
        if grown >= GROWTH {
            return Err(format!("{name}: 1,920 steps grew the process by {} MB", grown >> 20));
        }
        most = most.max(grown);
    }
    Ok(format!("2 presets × 1,920 steps: grew by {:.1} MB at most", most as f64 / 1e6))
}
