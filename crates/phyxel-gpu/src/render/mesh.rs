//! The displacement mode's pass (`displacement.wgsl`): the grid as a
//! shaded mesh seen by an orbit camera, every `step`-th phyxel a vertex,
//! with a depth buffer.

use bytemuck::{Pod, Zeroable};

use super::look::Look;
use super::target::{Target, DEPTH, FORMAT};

/// Vertices per side of the displacement mesh at most (larger grids are decimated).
pub const MESH_MAX: usize = 512;

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
pub(super) struct CameraUniform {
    view_proj: [[f32; 4]; 4],
    eye: [f32; 4],
    mesh_w: u32,
    mesh_h: u32,
    step: u32,
    _pad: u32,
    extent: [f32; 2],
    height: f32,
    _pad2: f32,
}

type M4 = [[f32; 4]; 4];

fn mul(a: &M4, b: &M4) -> M4 {
    // column-major, as WGSL: (a·b)[c][r] = Σ a[k][r]·b[c][k]
    let mut m = [[0.0; 4]; 4];
    for c in 0..4 {
        for r in 0..4 {
            m[c][r] = (0..4).map(|k| a[k][r] * b[c][k]).sum();
        }
    }
    m
}

/// The orbit camera: yaw about the vertical, pitch above the plane,
/// distance (zoom), around a target point (pan); z up.
pub(super) fn orbit(camera: [f32; 3], target: [f32; 2], extent: [f32; 2], aspect: f32) -> (M4, [f32; 3]) {
    let (yaw, pitch) = (camera[0].to_radians(), camera[1].to_radians().clamp(-1.5, 1.5));
    let d = camera[2].max(0.1) * (extent[0].hypot(extent[1]));
    let c = [target[0] * extent[0], target[1] * extent[1], 0.0];
    let eye = [c[0] + d * pitch.cos() * yaw.sin(), c[1] - d * pitch.cos() * yaw.cos(), d * pitch.sin()];
    let norm = |v: [f32; 3]| {
        let l = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        [v[0] / l, v[1] / l, v[2] / l]
    };
    let cross =
        |a: [f32; 3], b: [f32; 3]| [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
    let dot = |a: [f32; 3], b: [f32; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    let f = norm([c[0] - eye[0], c[1] - eye[1], c[2] - eye[2]]);
    let s = norm(cross(f, [0.0, 0.0, 1.0]));
    let u = cross(s, f);
    let view = [
        [s[0], u[0], -f[0], 0.0],
        [s[1], u[1], -f[1], 0.0],
        [s[2], u[2], -f[2], 0.0],
        [-dot(s, eye), -dot(u, eye), dot(f, eye), 1.0],
    ];
    let (near, far) = (0.01 * d, 10.0 * d);
    let t = 1.0 / (20.0f32.to_radians()).tan();
    let proj = [
        [t / aspect, 0.0, 0.0, 0.0],
        [0.0, t, 0.0, 0.0],
        [0.0, 0.0, far / (near - far), -1.0],
        [0.0, 0.0, near * far / (near - far), 0.0],
    ];
    (mul(&proj, &view), eye)
}

/// The orbit camera's distance at which the whole surface, its relief of
/// ±`height` included, fits a picture of `size` (with a margin), seen from
/// `camera`'s yaw and pitch about the surface's centre: what F and Home fit
/// to in the displacement mode, and where it starts.
pub fn fit_camera(camera: [f32; 3], height: f32, grid: [usize; 2], size: [u32; 2]) -> [f32; 3] {
    let g = grid[0].max(grid[1]).max(1) as f32;
    let extent = [grid[0] as f32 / g, grid[1] as f32 / g];
    let aspect = size[0].max(1) as f32 / size[1].max(1) as f32;
    let z = height * extent[0];
    let fits = |d: f32| {
        let (m, _) = orbit([camera[0], camera[1], d], [0.0, 0.0], extent, aspect);
        [-1.0f32, 1.0].iter().all(|&sx| {
            [-1.0f32, 1.0].iter().all(|&sy| {
                [-z, z].iter().all(|&pz| {
                    let p = [sx * extent[0], sy * extent[1], pz, 1.0];
                    let clip: Vec<f32> = (0..4).map(|r| (0..4).map(|c| m[c][r] * p[c]).sum()).collect();
                    clip[3] > 0.0 && (clip[0] / clip[3]).abs() <= 0.92 && (clip[1] / clip[3]).abs() <= 0.92
                })
            })
        })
    };
    // the nearest distance that fits, to a thousandth (fitting is monotonic in the distance)
    let (mut near, mut far) = (0.1f32, 0.6f32);
    while !fits(far) && far < 100.0 {
        far *= 2.0;
    }
    for _ in 0..30 {
        let mid = 0.5 * (near + far);
        if fits(mid) {
            far = mid;
        } else {
            near = mid;
        }
    }
    [camera[0], camera[1], far]
}

pub(super) struct Mesh {
    pipeline: wgpu::RenderPipeline,
    indices: wgpu::Buffer,
    count: u32,
    /// Vertices across and up, and the phyxels between two of them.
    dims: [u32; 3],
}

impl Mesh {
    pub(super) fn new(d: &wgpu::Device, layout: &wgpu::PipelineLayout, field: &str, grid: [usize; 2]) -> Mesh {
        use wgpu::util::DeviceExt;
        let depth = wgpu::DepthStencilState {
            format: DEPTH,
            depth_write_enabled: Some(true),
            depth_compare: Some(wgpu::CompareFunction::Less),
            stencil: Default::default(),
            bias: Default::default(),
        };
        let src = format!("{field}\n{}", include_str!("displacement.wgsl"));
        let pipeline =
            super::pipeline(d, layout, "displacement", &src, ("vs_mesh", "fs_mesh"), FORMAT.into(), Some(depth));
        // every `step`-th phyxel, two triangles per cell
        let step = grid[0].max(grid[1]).div_ceil(MESH_MAX).max(1);
        let (mw, mh) = ((grid[0] - 1) / step + 1, (grid[1] - 1) / step + 1);
        let mut idx: Vec<u32> = Vec::with_capacity((mw - 1) * (mh - 1) * 6);
        for b in 0..mh - 1 {
            for a in 0..mw - 1 {
                let k = (b * mw + a) as u32;
                let (r, up) = (k + 1, k + mw as u32);
                idx.extend([k, r, up + 1, k, up + 1, up]);
            }
        }
        let indices = d.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("surface mesh"),
            contents: bytemuck::cast_slice(&idx),
            usage: wgpu::BufferUsages::INDEX,
        });
        Mesh { pipeline, indices, count: idx.len() as u32, dims: [mw as u32, mh as u32, step as u32] }
    }

    /// The camera of `look` over a grid of `grid` phyxels, in a picture of `size`.
    pub(super) fn camera(&self, look: &Look, grid: [u32; 2], size: [u32; 2]) -> CameraUniform {
        let g = grid[0].max(grid[1]) as f32;
        let extent = [grid[0] as f32 / g, grid[1] as f32 / g];
        let (view_proj, eye) = orbit(look.camera, look.target, extent, size[0] as f32 / size[1] as f32);
        CameraUniform {
            view_proj,
            eye: [eye[0], eye[1], eye[2], 1.0],
            mesh_w: self.dims[0],
            mesh_h: self.dims[1],
            step: self.dims[2],
            _pad: 0,
            extent,
            height: look.height,
            _pad2: 0.0,
        }
    }

    pub(super) fn draw(&self, enc: &mut wgpu::CommandEncoder, target: &Target, group: &wgpu::BindGroup) {
        let mut pass = enc.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("displacement"),
            color_attachments: &[Some(super::clear(&target.view))],
            depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                view: &target.depth,
                depth_ops: Some(wgpu::Operations { load: wgpu::LoadOp::Clear(1.0), store: wgpu::StoreOp::Discard }),
                stencil_ops: None,
            }),
            timestamp_writes: None,
            occlusion_query_set: None,
            multiview_mask: None,
        });
        pass.set_pipeline(&self.pipeline);
        pass.set_bind_group(0, group, &[]);
        pass.set_index_buffer(self.indices.slice(..), wgpu::IndexFormat::Uint32);
        pass.draw_indexed(0..self.count, 0, 0..1);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::layout::{assert_same, rust_layout, wgsl};

    /// The fitted camera sees the whole surface, and no nearer one does.
    #[test]
    fn the_fitted_camera_sees_the_whole_surface() {
        for (grid, size, cam) in [
            ([256, 256], [1500, 900], [-30.0, 35.0, 2.4]),
            ([400, 100], [600, 800], [0.0, 60.0, 1.0]),
            ([64, 128], [1000, 700], [45.0, 20.0, 5.0]),
        ] {
            let fitted = fit_camera(cam, 0.0, grid, size);
            assert_eq!((fitted[0], fitted[1]), (cam[0], cam[1]), "the angle is kept");
            let g = grid[0].max(grid[1]) as f32;
            let extent = [grid[0] as f32 / g, grid[1] as f32 / g];
            let aspect = size[0] as f32 / size[1] as f32;
            let widest = |d: f32| {
                let (m, _) = orbit([cam[0], cam[1], d], [0.0, 0.0], extent, aspect);
                let mut w = 0.0f32;
                for (sx, sy) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
                    let p = [sx * extent[0], sy * extent[1], 0.0, 1.0];
                    let c: Vec<f32> = (0..4).map(|r| (0..4).map(|k| m[k][r] * p[k]).sum()).collect();
                    w = w.max((c[0] / c[3]).abs()).max((c[1] / c[3]).abs());
                }
                w
            };
            assert!(widest(fitted[2]) <= 0.921, "{grid:?} in {size:?}: a corner at {}", widest(fitted[2]));
            assert!(widest(0.9 * fitted[2]) > 0.92, "{grid:?} in {size:?}: fitted too far");
        }
    }

    #[test]
    fn the_camera_uniform_has_one_layout_in_rust_and_wgsl() {
        let mesh = format!("{}\n{}", include_str!("field.wgsl"), include_str!("displacement.wgsl"));
        let camera = rust_layout!(CameraUniform; view_proj, eye, mesh_w, mesh_h, step, _pad, extent, height, _pad2);
        assert_same(camera, wgsl(&mesh, "Camera"), "Camera");
    }
}
