//! What every pass reads (`field.wgsl`'s bindings): the view uniform, the
//! heights, the colour table, the water's pictures, the camera, the
//! overlay's markers and the solid mask — one bind group, made again only
//! when a buffer it binds changes, so that a render of any length runs in
//! constant memory (docs/gpu.md#the-renderer).

use std::sync::Arc;

use bytemuck::{Pod, Zeroable};

use super::look::Look;
use super::mesh::{CameraUniform, Mesh};
use crate::device::Gpu;

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
pub(super) struct ViewUniform {
    grid_w: u32,
    grid_h: u32,
    offset: u32,
    use_kernel: u32,
    view_w: f32,
    view_h: f32,
    l0: f32,
    range: f32,
    kernel0: [f32; 4],
    kernel1: [f32; 4],
    kernel2: f32,
    relief: f32,
    shininess: f32,
    ambient: f32,
    light: [f32; 4],
    base: [f32; 4],
    solid: [u32; 4],
    window: [f32; 4],
}

pub(super) struct Inputs {
    gpu: Arc<Gpu>,
    pub(super) grid: [u32; 2],
    pub(super) layout: wgpu::BindGroupLayout,
    view: wgpu::Buffer,
    lut: wgpu::Buffer,
    camera: wgpu::Buffer,
    /// The water and bump modes' pictures (images.wgsl's layout).
    images: wgpu::Buffer,
    marks: wgpu::Buffer,
    /// The model's solid mask (1 mobile, 0 solid), drawn as rock in 2D modes.
    mobile: wgpu::Buffer,
    has_mask: bool,
    /// The bind group of the last draw and the heights buffer it binds.
    group: Option<(wgpu::Buffer, wgpu::BindGroup)>,
    /// What the view, camera and colour-table buffers hold now.
    written: [Vec<u8>; 3],
}

fn storage(d: &wgpu::Device, label: &str, size: u64) -> wgpu::Buffer {
    d.create_buffer(&wgpu::BufferDescriptor {
        label: Some(label),
        size,
        usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    })
}

fn entry(binding: u32, b: &wgpu::Buffer) -> wgpu::BindGroupEntry<'_> {
    wgpu::BindGroupEntry { binding, resource: b.as_entire_binding() }
}

impl Inputs {
    pub(super) fn new(gpu: Arc<Gpu>, grid: [u32; 2]) -> Inputs {
        let d = &gpu.device;
        let entry = |binding: u32, ty: wgpu::BufferBindingType| wgpu::BindGroupLayoutEntry {
            binding,
            visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
            ty: wgpu::BindingType::Buffer { ty, has_dynamic_offset: false, min_binding_size: None },
            count: None,
        };
        let read = wgpu::BufferBindingType::Storage { read_only: true };
        let layout = d.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("render field"),
            entries: &[
                entry(0, wgpu::BufferBindingType::Uniform),
                entry(1, read),
                entry(2, read),
                entry(3, read),
                entry(6, wgpu::BufferBindingType::Uniform),
                entry(7, read),
                entry(8, read),
                entry(9, read),
            ],
        });
        let view = d.create_buffer(&wgpu::BufferDescriptor {
            label: Some("render view"),
            size: std::mem::size_of::<ViewUniform>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let camera = d.create_buffer(&wgpu::BufferDescriptor {
            label: Some("camera"),
            size: std::mem::size_of::<CameraUniform>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let images = super::images::buffer(&gpu, &super::default_background(256), &super::default_sky(256));
        Inputs {
            layout,
            view,
            lut: storage(d, "colour table", 1024),
            camera,
            images,
            marks: storage(d, "overlay markers", 16),
            // no mask until one is set: one word, unread
            mobile: storage(d, "solid mask", 16),
            has_mask: false,
            group: None,
            written: Default::default(),
            grid,
            gpu,
        }
    }

    pub(super) fn set_solid(&mut self, mobile: Option<&[f32]>) {
        let Some(m) = mobile else {
            self.has_mask = false;
            return;
        };
        assert_eq!(m.len(), (self.grid[0] * self.grid[1]) as usize, "one mask value per phyxel");
        let bytes = (m.len() * 4) as u64;
        if self.mobile.size() != bytes {
            self.group = None;
            self.mobile = storage(&self.gpu.device, "solid mask", bytes);
        }
        self.gpu.queue.write_buffer(&self.mobile, 0, bytemuck::cast_slice(m));
        self.has_mask = true;
    }

    pub(super) fn set_overlay(&mut self, markers: &[[f32; 3]]) {
        let mut words: Vec<f32> = markers.iter().flat_map(|m| [m[0], m[1], m[2], 0.0]).collect();
        if words.is_empty() {
            words.extend([0.0; 4]); // one marker of radius 0: nothing drawn
        }
        let bytes = (words.len() * 4) as u64;
        if self.marks.size() != bytes {
            self.group = None;
            self.marks = storage(&self.gpu.device, "overlay markers", bytes);
        }
        self.gpu.queue.write_buffer(&self.marks, 0, bytemuck::cast_slice(&words));
    }

    pub(super) fn set_images(&mut self, background: &image::RgbaImage, reflection: &image::RgbaImage) {
        self.images = super::images::buffer(&self.gpu, background, reflection);
        self.group = None;
    }

    /// The uniforms and colour table for `look` at picture size `size`
    /// (written only when they change: no copy for a frame like the last).
    pub(super) fn update(&mut self, look: &Look, size: [u32; 2], offset: u32, l0: f32, mesh: &Mesh) {
        let k = look.kernel.unwrap_or([0.0; 9]);
        let v = ViewUniform {
            grid_w: self.grid[0],
            grid_h: self.grid[1],
            offset,
            use_kernel: look.kernel.is_some() as u32,
            view_w: size[0] as f32,
            view_h: size[1] as f32,
            l0,
            range: if look.range > 0.0 { look.range } else { 1.0 },
            kernel0: [k[0], k[1], k[2], k[3]],
            kernel1: [k[4], k[5], k[6], k[7]],
            kernel2: k[8],
            relief: look.relief,
            shininess: look.shininess,
            ambient: look.ambient,
            light: [look.light[0], look.light[1], look.light[2], 0.0],
            base: [look.base[0], look.base[1], look.base[2], if look.base_image { 2.0 } else { 1.0 }],
            solid: [self.has_mask as u32, 0, 0, 0],
            window: match look.window {
                Some(w) => [w.centre[0], w.centre[1], w.scale, 0.0],
                None => [0.0; 4],
            },
        };
        let q = &self.gpu.queue;
        let changed = |last: &mut Vec<u8>, now: &[u8]| {
            let c = last.as_slice() != now;
            if c {
                last.clear();
                last.extend_from_slice(now);
            }
            c
        };
        if changed(&mut self.written[0], bytemuck::bytes_of(&v)) {
            q.write_buffer(&self.view, 0, bytemuck::bytes_of(&v));
        }
        let cam = mesh.camera(look, self.grid, size);
        if changed(&mut self.written[1], bytemuck::bytes_of(&cam)) {
            q.write_buffer(&self.camera, 0, bytemuck::bytes_of(&cam));
        }
        let lut = look.palette.table();
        if changed(&mut self.written[2], bytemuck::cast_slice(&lut)) {
            q.write_buffer(&self.lut, 0, bytemuck::cast_slice(&lut));
        }
    }

    /// The bind group over `heights` (the same as the last draw's while nothing it binds changed).
    pub(super) fn bind(&mut self, heights: &wgpu::Buffer) -> &wgpu::BindGroup {
        if self.group.as_ref().is_none_or(|(h, _)| h != heights) {
            let group = self.gpu.device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("render field"),
                layout: &self.layout,
                entries: &[
                    entry(0, &self.view),
                    entry(1, heights),
                    entry(2, &self.lut),
                    entry(3, &self.images),
                    entry(6, &self.camera),
                    entry(7, &self.marks),
                    entry(8, &self.mobile),
                    // the view again, as storage, for the shaders' branches (field.wgsl)
                    entry(9, &self.view),
                ],
            });
            self.group = Some((heights.clone(), group));
        }
        &self.group.as_ref().expect("made above").1
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::layout::{assert_same, rust_layout, wgsl};

    #[test]
    fn the_view_uniform_has_one_layout_in_rust_and_wgsl() {
        let view = rust_layout!(ViewUniform;
            grid_w, grid_h, offset, use_kernel, view_w, view_h, l0, range, kernel0, kernel1, kernel2, relief,
            shininess, ambient, light, base, solid, window);
        assert_same(view, wgsl(include_str!("field.wgsl"), "View"), "View");
    }
}
