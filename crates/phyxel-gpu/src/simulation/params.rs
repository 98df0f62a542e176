//! What the step shader reads of a model: the parameter uniform, each
//! step's offsets and the model buffer (maps, per-link weights), derived
//! from the coefficients once; and the check that a model fits the adapter.

use bytemuck::{Pod, Zeroable};
use phyxel::coefficients::Coefficients;
use phyxel::model::{Edge, GroundLaw};
use phyxel::simulation::GroupedLinks;

use crate::device::GpuError;

use super::TILE;

/// A storage buffer of a compute bind group layout.
pub(super) fn storage(binding: u32, read_only: bool) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::COMPUTE,
        ty: wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Storage { read_only },
            has_dynamic_offset: false,
            min_binding_size: None,
        },
        count: None,
    }
}

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
pub(super) struct Params {
    pub(super) width: u32,
    pub(super) height: u32,
    pub(super) links: u32,
    pub(super) flags: u32,
    pub(super) edge: u32,
    pub(super) tiles_x: u32,
    pub(super) n: u32,
    /// Quantised storage: the highest level's index (0: float32).
    pub(super) q_max: u32,
    pub(super) k0: f32,
    pub(super) z0: f32,
    pub(super) l0: f32,
    pub(super) threshold: f32,
    pub(super) recovery: f32,
    pub(super) kn: f32,
    pub(super) zn: f32,
    pub(super) slope: f32,
    pub(super) origin_x: f32,
    pub(super) origin_y: f32,
    pub(super) pitch_x: f32,
    pub(super) pitch_y: f32,
    pub(super) plane: f32,
    /// Quantised storage: lowest level, level step and its inverse.
    pub(super) q_lo: f32,
    pub(super) q_step: f32,
    pub(super) q_inv: f32,
    pub(super) off_links: u32,
    pub(super) off_k0: u32,
    pub(super) off_z0: u32,
    pub(super) off_threshold: u32,
    pub(super) off_mobile: u32,
    pub(super) off_wk: u32,
    pub(super) off_wz: u32,
    /// The grouped link form (`phyxel::simulation::GroupedLinks`): its
    /// direction mask, plus `GROUPED_EVERYWHERE`; 0 when links are summed one by one.
    pub(super) grouped: u32,
    /// Its axis and diagonal weights.
    pub(super) grouped_axis: f32,
    pub(super) grouped_diagonal: f32,
    /// The interior the grouped form covers when not everywhere: columns
    /// and rows 1..W−1 × 1..H−1 of a grid at least this wide, else none.
    pub(super) grouped_min_width: u32,
    pub(super) _pad5: u32,
}

/// `Params::grouped`: the grouped form covers every phyxel.
const GROUPED_EVERYWHERE: u32 = 0x100;

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable, Default)]
pub(super) struct StepInfo {
    pub(super) z_cur: u32,
    pub(super) z_prev: u32,
    pub(super) z_next: u32,
    pub(super) l_cur: u32,
    pub(super) l_next: u32,
    pub(super) marker_base: u32,
    pub(super) tile_base: u32,
    pub(super) step: u32,
}

// `Params::flags` bits and `Params::edge` codes. step.wgsl spells them
// again; `SHADER_CONSTANTS` holds the two together (a test reads the
// shader's own with naga).
const PLASTIC: u32 = 1;
const SLOPE: u32 = 2;
const PER_LINK: u32 = 4;
const MAP_K0: u32 = 8;
const MAP_Z0: u32 = 16;
const MAP_THRESHOLD: u32 = 32;
const MAP_MOBILE: u32 = 64;
const EDGE_FIXED: u32 = 0;
const EDGE_FREE: u32 = 1;
const EDGE_PERIODIC: u32 = 2;
/// Absorbing edges are fixed ones with a damping map: the shader has no branch of its own.
const EDGE_ABSORBING: u32 = 3;

/// Every constant the step shader shares with this file, by its name there.
#[cfg(test)]
pub(super) const SHADER_CONSTANTS: &[(&str, u32)] = &[
    ("PLASTIC", PLASTIC),
    ("SLOPE", SLOPE),
    ("PER_LINK", PER_LINK),
    ("MAP_K0", MAP_K0),
    ("MAP_Z0", MAP_Z0),
    ("MAP_THRESHOLD", MAP_THRESHOLD),
    ("MAP_MOBILE", MAP_MOBILE),
    ("GROUPED_EVERYWHERE", GROUPED_EVERYWHERE),
    ("EDGE_FIXED", EDGE_FIXED),
    ("EDGE_FREE", EDGE_FREE),
    ("EDGE_PERIODIC", EDGE_PERIODIC),
];

/// The step shader's pipeline constants, in the order of [`Params::branches`].
pub(super) const BRANCH_NAMES: [&str; 8] =
    ["FLAGS", "EDGE", "GROUPED", "GROUPED_MIN_WIDTH", "WIDTH", "HEIGHT", "LINKS", "Q_MAX"];

impl Params {
    /// What the step shader's branches depend on: its pipeline constants.
    pub(super) fn branches(&self) -> [u32; 8] {
        [self.flags, self.edge, self.grouped, self.grouped_min_width, self.width, self.height, self.links, self.q_max]
    }
}

/// Everything derived from the coefficients: the uniform and the model buffer's contents.
pub(super) fn model_data(c: &Coefficients) -> (Params, Vec<f32>) {
    let n = c.width() * c.height();
    let mut data = Vec::new();
    let off_links = data.len() as u32;
    for l in &c.links.stencil.links {
        data.extend([l.di as f32, l.dj as f32, l.w, 0.0]);
    }
    let mut flags = 0;
    let mut put = |flag: u32, v: &Option<Vec<f32>>, data: &mut Vec<f32>| -> u32 {
        match v {
            Some(v) => {
                flags |= flag;
                let off = data.len() as u32;
                data.extend_from_slice(v);
                off
            }
            None => 0,
        }
    };
    let f = &c.fields;
    let off_k0 = put(MAP_K0, &f.k0, &mut data);
    let off_z0 = put(MAP_Z0, &f.z0, &mut data);
    let off_threshold = put(MAP_THRESHOLD, &f.threshold, &mut data);
    let off_mobile = put(MAP_MOBILE, &f.mobile, &mut data);
    let (mut off_wk, mut off_wz) = (0, 0);
    if let (Some(lk), Some(lz)) = (&f.link_k, &f.link_z) {
        flags |= PER_LINK;
        off_wk = data.len() as u32;
        lk.iter().for_each(|v| data.extend_from_slice(v));
        off_wz = data.len() as u32;
        lz.iter().for_each(|v| data.extend_from_slice(v));
    }
    if c.ground.law == GroundLaw::Plastic {
        flags |= PLASTIC;
    }
    if c.links.slope > 0.0 {
        flags |= SLOPE;
    }
    data.resize(data.len().max(4), 0.0);
    let grouped = GroupedLinks::of(c);
    let g = &c.ground;
    let params = Params {
        width: c.width() as u32,
        height: c.height() as u32,
        links: c.links.stencil.links.len() as u32,
        flags,
        edge: match c.edge {
            Edge::Fixed => EDGE_FIXED,
            Edge::Free => EDGE_FREE,
            Edge::Periodic => EDGE_PERIODIC,
            Edge::Absorbing => EDGE_ABSORBING,
        },
        tiles_x: (c.width() as u32).div_ceil(TILE),
        n: n as u32,
        q_max: c.quantiser.map_or(0, |q| q.max as u32),
        k0: g.k0,
        z0: g.z0,
        l0: g.rest_length,
        threshold: g.threshold,
        recovery: if g.law == GroundLaw::Plastic { g.recovery } else { 0.0 },
        kn: c.links.kn,
        zn: c.links.zn,
        slope: c.links.slope,
        origin_x: c.calibration.origin[0],
        origin_y: c.calibration.origin[1],
        pitch_x: c.calibration.pitch[0],
        pitch_y: c.calibration.pitch[1],
        plane: c.calibration.plane,
        q_lo: c.quantiser.map_or(0.0, |q| q.lo),
        q_step: c.quantiser.map_or(0.0, |q| q.step),
        q_inv: c.quantiser.map_or(0.0, |q| q.inv),
        off_links,
        off_k0,
        off_z0,
        off_threshold,
        off_mobile,
        off_wk,
        off_wz,
        grouped: grouped.map_or(0, |g| g.mask as u32 | if g.everywhere { GROUPED_EVERYWHERE } else { 0 }),
        grouped_axis: grouped.map_or(0.0, |g| g.axis),
        grouped_diagonal: grouped.map_or(0.0, |g| g.diagonal),
        grouped_min_width: match grouped {
            Some(g) if !g.everywhere => GroupedLinks::MIN_INTERIOR_WIDTH as u32,
            _ => u32::MAX,
        },
        _pad5: 0,
    };
    (params, data)
}

/// Refuse, before allocating, a model whose buffers the adapter cannot
/// hold: each within the adapter's largest buffer and binding, and, on
/// a software adapter (whose memory is the host's), all of them within
/// the memory available. The message names the need and the limit.
pub(super) fn check_size(
    limits: &wgpu::Limits,
    adapter: &str,
    software: bool,
    grid: [usize; 2],
    model_bytes: u64,
) -> Result<(), GpuError> {
    let n = (grid[0] * grid[1]) as u64;
    let max = limits.max_storage_buffer_binding_size.min(limits.max_buffer_size);
    let human = phyxel::model::human_bytes;
    let size = format!("{}×{} phyxels", grid[0], grid[1]);
    for (what, bytes) in [("heights", 12 * n), ("rest lengths", 8 * n), ("model", model_bytes)] {
        if bytes > max {
            return Err(GpuError::TooLarge(format!(
                "{size}: its {what} need {} in one buffer, the adapter `{adapter}` allows {}",
                human(bytes),
                human(max)
            )));
        }
    }
    // the state, the model, and a picture's worth of readback
    let total = 12 * n + 8 * n + model_bytes + 4 * n;
    if software {
        if let Some(available) = phyxel::model::available_memory() {
            // the CPU side (coefficients, markers) is already counted by `Coefficients::new`
            if total > available {
                return Err(GpuError::TooLarge(format!(
                    "{size} need {} of GPU memory, and the software adapter `{adapter}` has the host's {} available",
                    human(total),
                    human(available)
                )));
            }
        }
    }
    Ok(())
}
