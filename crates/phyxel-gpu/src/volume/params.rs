//! What the volume step shader reads of a model: the parameter uniform,
//! each step's offsets, the model buffer (the stencil, the columns' maps,
//! the absorbing faces' viscosity per phyxel) and the pipeline constants,
//! derived from the [`VolumeCoefficients`] once.

use bytemuck::{Pod, Zeroable};
use phyxel::model::{Edge, GroundLaw, Motion};
use phyxel::simulation::GroupedLinks;
use phyxel::volume::VolumeCoefficients;

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
pub(super) struct Params {
    pub(super) width: u32,
    pub(super) height: u32,
    pub(super) depth: u32,
    pub(super) n: u32,
    pub(super) layer_n: u32,
    /// Never set: the shader's guard against fused products.
    pub(super) guard: u32,
    pub(super) _pad1: u32,
    pub(super) _pad2: u32,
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
    pub(super) dz: f32,
    pub(super) w_axis: f32,
    pub(super) w_diagonal: f32,
    pub(super) w_vertical: f32,
    pub(super) w_vertical_edges: f32,
    pub(super) w_corners: f32,
    pub(super) _pad3: f32,
    pub(super) off_links: u32,
    pub(super) off_k0: u32,
    pub(super) off_z0: u32,
    pub(super) off_threshold: u32,
    pub(super) off_mobile: u32,
    pub(super) off_wk: u32,
    pub(super) off_wz: u32,
    pub(super) _pad4: u32,
}

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable, Default)]
pub(super) struct StepInfo {
    pub(super) u_cur: u32,
    pub(super) u_prev: u32,
    pub(super) u_next: u32,
    pub(super) l_cur: u32,
    pub(super) l_next: u32,
    pub(super) marker_base: u32,
    pub(super) marker_count: u32,
    pub(super) step: u32,
}

// Flag bits, class bits and face codes; step.wgsl spells them again and
// `SHADER_CONSTANTS` holds the two together.
const PLASTIC: u32 = 1;
const SLOPE: u32 = 2;
const PER_LINK: u32 = 4;
const MAP_K0: u32 = 8;
const MAP_Z0_COLUMNS: u32 = 16;
const MAP_THRESHOLD: u32 = 32;
const MAP_MOBILE: u32 = 64;
const MAP_Z0_PHYXELS: u32 = 128;
const FREE: u32 = 256;
const MAP_MOBILE_PHYXELS: u32 = 512;
const GROUPED_EVERYWHERE: u32 = 0x100;
const FACE_FIXED: u32 = 0;
const FACE_FREE: u32 = 1;
const FACE_PERIODIC: u32 = 2;
/// The markers a workgroup culls by bit (step.wgsl's `CULLED`).
#[cfg(test)]
const CULLED: u32 = 8192;

#[cfg(test)]
pub(super) const SHADER_CONSTANTS: &[(&str, u32)] = &[
    ("PLASTIC", PLASTIC),
    ("SLOPE", SLOPE),
    ("PER_LINK", PER_LINK),
    ("MAP_K0", MAP_K0),
    ("MAP_Z0_COLUMNS", MAP_Z0_COLUMNS),
    ("MAP_THRESHOLD", MAP_THRESHOLD),
    ("MAP_MOBILE", MAP_MOBILE),
    ("MAP_Z0_PHYXELS", MAP_Z0_PHYXELS),
    ("FREE", FREE),
    ("MAP_MOBILE_PHYXELS", MAP_MOBILE_PHYXELS),
    ("AXIS", phyxel::volume::coefficients::AXIS as u32),
    ("DIAGONAL", phyxel::volume::coefficients::DIAGONAL as u32),
    ("VERTICAL", phyxel::volume::coefficients::VERTICAL as u32),
    ("VERTICAL_EDGES", phyxel::volume::coefficients::VERTICAL_EDGES as u32),
    ("CORNERS", phyxel::volume::coefficients::CORNERS as u32),
    ("GROUPED_EVERYWHERE", GROUPED_EVERYWHERE),
    ("FACE_FIXED", FACE_FIXED),
    ("FACE_FREE", FACE_FREE),
    ("FACE_PERIODIC", FACE_PERIODIC),
    ("CULLED", CULLED),
];

/// The shader's pipeline constants, in the order of [`Branches`].
pub(super) const BRANCH_NAMES: [&str; 8] =
    ["FLAGS", "FACES", "GROUPED", "GROUPED_MIN_WIDTH", "WIDTH", "HEIGHT", "DEPTH", "LINKS"];

/// The values of [`BRANCH_NAMES`] for one model.
pub(super) type Branches = [u32; 8];

/// The uniform, the model buffer's contents and the pipeline constants of a volume.
pub(super) fn model_data(c: &VolumeCoefficients) -> (Params, Vec<f32>, Branches) {
    let layer_n = c.width() * c.height();
    let mut data = Vec::new();
    let off_links = data.len() as u32;
    // per link: di, dj, dk, w, the layer link (−1: none)
    for l in &c.links {
        data.extend([l.di as f32, l.dj as f32, l.dk as f32, l.w, l.layer_link.map_or(-1.0, |x| x as f32)]);
    }
    let mut flags = 0;
    let mut put = |flag: u32, v: Option<&Vec<f32>>, data: &mut Vec<f32>| -> u32 {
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
    let f = &c.layer.fields;
    let off_k0 = put(MAP_K0, f.k0.as_ref(), &mut data);
    // the absorbing faces' viscosity per phyxel (the columns' map within it), else the columns' map
    let off_z0 = match &c.z0 {
        Some(z) => put(MAP_Z0_PHYXELS, Some(z), &mut data),
        None => put(MAP_Z0_COLUMNS, f.z0.as_ref(), &mut data),
    };
    let off_threshold = put(MAP_THRESHOLD, f.threshold.as_ref(), &mut data);
    // a volume's solid phyxels (the columns' mask within them), else the columns' mask
    let off_mobile = match &c.mobile {
        Some(m) => put(MAP_MOBILE_PHYXELS, Some(m), &mut data),
        None => put(MAP_MOBILE, f.mobile.as_ref(), &mut data),
    };
    let (mut off_wk, mut off_wz) = (0, 0);
    if let (Some(lk), Some(lz)) = (&f.link_k, &f.link_z) {
        flags |= PER_LINK;
        off_wk = data.len() as u32;
        lk.iter().for_each(|v| data.extend_from_slice(v));
        off_wz = data.len() as u32;
        lz.iter().for_each(|v| data.extend_from_slice(v));
    }
    let g = &c.layer.ground;
    if g.law == GroundLaw::Plastic {
        flags |= PLASTIC;
    }
    if c.layer.links.slope > 0.0 {
        flags |= SLOPE;
    }
    if c.motion == Motion::Free {
        flags |= FREE;
    }
    data.resize(data.len().max(4), 0.0);
    let faces = c.faces.iter().enumerate().fold(0u32, |acc, (k, e)| {
        let code = match e {
            Edge::Free => FACE_FREE,
            Edge::Periodic => FACE_PERIODIC,
            Edge::Fixed | Edge::Absorbing => FACE_FIXED,
        };
        acc | code << (2 * k)
    });
    let grouped = c.grouped;
    let w = grouped.map_or([0.0; 5], |g| g.w);
    let pl = &c.layer.calibration;
    let params = Params {
        width: c.width() as u32,
        height: c.height() as u32,
        depth: c.depth as u32,
        n: c.len() as u32,
        layer_n: layer_n as u32,
        guard: 0,
        _pad1: 0,
        _pad2: 0,
        k0: g.k0,
        z0: g.z0,
        l0: g.rest_length,
        threshold: g.threshold,
        recovery: if g.law == GroundLaw::Plastic { g.recovery } else { 0.0 },
        kn: c.layer.links.kn,
        zn: c.layer.links.zn,
        slope: c.layer.links.slope,
        origin_x: pl.origin[0],
        origin_y: pl.origin[1],
        pitch_x: pl.pitch[0],
        pitch_y: pl.pitch[1],
        plane: pl.plane,
        dz: c.dz,
        w_axis: w[0],
        w_diagonal: w[1],
        w_vertical: w[2],
        w_vertical_edges: w[3],
        w_corners: w[4],
        _pad3: 0.0,
        off_links,
        off_k0,
        off_z0,
        off_threshold,
        off_mobile,
        off_wk,
        off_wz,
        _pad4: 0,
    };
    let branches = [
        flags,
        faces,
        grouped.map_or(0, |g| g.mask as u32 | if g.everywhere { GROUPED_EVERYWHERE } else { 0 }),
        GroupedLinks::MIN_INTERIOR_WIDTH as u32,
        params.width,
        params.height,
        params.depth,
        c.links.len() as u32,
    ];
    (params, data, branches)
}
