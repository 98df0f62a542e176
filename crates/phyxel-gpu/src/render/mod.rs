//! The rendering pass: the heights buffer to pixels, offscreen, with the
//! GPU backend's own buffer as input (no copy) or one upload per frame for
//! the CPU backend. One small unit per pass, its shader beside it, after the
//! shared `field.wgsl`:
//!
//! * [`inputs`] — what every pass reads (uniforms, colour table, pictures,
//!   overlay markers, solid mask) and its one bind group;
//! * [`pictures`] — the 2D modes (colour map, bump, water) and the overlay;
//! * [`mesh`] — the displacement mode's mesh under an orbit camera;
//! * [`target`] — the picture drawn into, and its read-back;
//! * [`volume`] — a volume's density, and its surface, cloud or slice.
//!
//! [`Renderer`] ties them: init (`new`), update (the uniforms from a
//! [`Look`]), render (one pass, then read back or shown as it is).

use std::sync::Arc;

pub use phyxel::output::RenderMode;

mod images;
mod inputs;
mod look;
mod mesh;
mod pictures;
mod target;
pub mod volume;

pub use images::{default_background, default_sky};
pub use look::{Look, Palette, PictureMap, Window};
pub use mesh::{fit_camera, MESH_MAX};

use crate::device::Gpu;

/// A render pipeline of the field's bind group: `src`'s entry points
/// `(vertex, fragment)` into one colour target, with depth or not.
fn pipeline(
    d: &wgpu::Device,
    layout: &wgpu::PipelineLayout,
    label: &str,
    src: &str,
    (vs, fs): (&str, &str),
    target: wgpu::ColorTargetState,
    depth: Option<wgpu::DepthStencilState>,
) -> wgpu::RenderPipeline {
    let module = d.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some(label),
        source: wgpu::ShaderSource::Wgsl(src.into()),
    });
    d.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
        label: Some(label),
        layout: Some(layout),
        vertex: wgpu::VertexState {
            module: &module,
            entry_point: Some(vs),
            compilation_options: Default::default(),
            buffers: &[],
        },
        fragment: Some(wgpu::FragmentState {
            module: &module,
            entry_point: Some(fs),
            compilation_options: Default::default(),
            targets: &[Some(target)],
        }),
        primitive: Default::default(),
        depth_stencil: depth,
        multisample: Default::default(),
        multiview_mask: None,
        cache: None,
    })
}

/// A colour attachment cleared to black, then kept.
fn clear(view: &wgpu::TextureView) -> wgpu::RenderPassColorAttachment<'_> {
    wgpu::RenderPassColorAttachment {
        view,
        depth_slice: None,
        resolve_target: None,
        ops: wgpu::Operations { load: wgpu::LoadOp::Clear(wgpu::Color::BLACK), store: wgpu::StoreOp::Store },
    }
}

/// An offscreen renderer of one grid size at one picture size.
pub struct Renderer {
    gpu: Arc<Gpu>,
    inputs: inputs::Inputs,
    pictures: pictures::Pictures,
    mesh: mesh::Mesh,
    target: target::Target,
    /// The CPU backend's field, uploaded once a frame.
    upload: Option<wgpu::Buffer>,
}

impl Renderer {
    /// The renderer of a model's pictures: its grid, its solid mask, a
    /// picture of `size` — what every front end (the CLI's `render`,
    /// Python's `render`, the app's view) starts from.
    pub fn for_model(gpu: Arc<Gpu>, coef: &phyxel::Coefficients, size: [u32; 2]) -> Renderer {
        let mut r = Renderer::new(gpu, [coef.width(), coef.height()], size);
        r.set_solid(coef.fields.mobile.as_deref());
        r
    }

    pub fn new(gpu: Arc<Gpu>, grid: [usize; 2], size: [u32; 2]) -> Renderer {
        let d = &gpu.device;
        let inputs = inputs::Inputs::new(gpu.clone(), [grid[0] as u32, grid[1] as u32]);
        let layout = d.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("render"),
            bind_group_layouts: &[Some(&inputs.layout)],
            immediate_size: 0,
        });
        let field = concat!(include_str!("field.wgsl"), "\n", include_str!("images.wgsl"));
        Renderer {
            pictures: pictures::Pictures::new(d, &layout, field),
            mesh: mesh::Mesh::new(d, &layout, field, grid),
            target: target::Target::new(gpu.clone(), size),
            inputs,
            upload: None,
            gpu,
        }
    }

    pub fn size(&self) -> [u32; 2] {
        self.target.size
    }

    /// The grid (phyxels across and up) it draws.
    pub fn grid(&self) -> [usize; 2] {
        [self.inputs.grid[0] as usize, self.inputs.grid[1] as usize]
    }

    /// The model's solid mask (`Fields::mobile`: 1 mobile, 0 solid, one per
    /// phyxel), drawn as rock by the 2D modes; `None` draws every phyxel as
    /// the surface.
    pub fn set_solid(&mut self, mobile: Option<&[f32]>) {
        self.inputs.set_solid(mobile)
    }

    /// The overlay's spheres from a step's markers, placed by the model's
    /// calibration (each marker's radius, or the model's R).
    pub fn set_overlay_markers(&mut self, markers: &[phyxel::Marker], coef: &phyxel::Coefficients) {
        let p = &coef.calibration;
        let marks: Vec<[f32; 3]> = markers
            .iter()
            .map(|m| {
                let r = m.radius.unwrap_or(coef.markers.radius);
                [(m.x - p.origin[0]) / p.pitch[0] - 0.5, (m.y - p.origin[1]) / p.pitch[1] - 0.5, r / p.pitch[0]]
            })
            .collect();
        self.set_overlay(&marks);
    }

    /// The markers the overlay draws: `(i, j, R)` in phyxels (fractional
    /// grid position, radius), as `Calibration` gives them.
    pub fn set_overlay(&mut self, markers: &[[f32; 3]]) {
        self.inputs.set_overlay(markers)
    }

    /// The water mode's pictures: what is seen through the surface and in it.
    pub fn set_water_images(&mut self, background: &image::RgbaImage, reflection: &image::RgbaImage) {
        self.inputs.set_images(background, reflection)
    }

    /// Draw from a heights buffer on this renderer's device (`offset` floats
    /// in, `l0` the rest length: u = z − L0) and read the picture back.
    pub fn render_buffer(&mut self, heights: &wgpu::Buffer, offset: u32, l0: f32, look: &Look) -> image::RgbaImage {
        self.draw_buffer(heights, offset, l0, look);
        self.read_picture()
    }

    /// Draw into the renderer's picture without reading it back (the app
    /// shows [`Renderer::picture_view`] as it is).
    pub fn draw_buffer(&mut self, heights: &wgpu::Buffer, offset: u32, l0: f32, look: &Look) {
        self.inputs.update(look, self.target.size, offset, l0, &self.mesh);
        let group = self.inputs.bind(heights);
        let mut enc = self.gpu.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("render") });
        match look.mode {
            RenderMode::Displacement => self.mesh.draw(&mut enc, &self.target, group),
            mode => self.pictures.draw(&mut enc, &self.target, group, mode, look.overlay),
        }
        self.gpu.queue.submit([enc.finish()]);
    }

    /// The picture the last draw made, as a texture view to sample.
    pub fn picture_view(&self) -> wgpu::TextureView {
        self.target.view.clone()
    }

    /// The picture the last draw made, read back.
    pub fn read_picture(&mut self) -> image::RgbaImage {
        self.target.read()
    }

    /// Draw a deformation field given on the CPU (one upload).
    pub fn render_field(&mut self, u: &[f32], look: &Look) -> image::RgbaImage {
        self.draw_field(u, look);
        self.read_picture()
    }

    /// Draw a deformation field given on the CPU, without reading it back.
    pub fn draw_field(&mut self, u: &[f32], look: &Look) {
        let bytes = (u.len() * 4) as u64;
        if self.upload.as_ref().is_none_or(|b| b.size() < bytes) {
            self.upload = Some(self.gpu.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("uploaded field"),
                size: bytes,
                usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            }));
        }
        let buf = self.upload.take().unwrap();
        self.gpu.queue.write_buffer(&buf, 0, bytemuck::cast_slice(u));
        self.draw_buffer(&buf, 0, 0.0, look);
        self.upload = Some(buf);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_picture_map_goes_there_and_back() {
        let m = PictureMap::new([640.0, 360.0], [100, 100]);
        assert_eq!(m.scale(), 6.4, "a square grid covers a wide picture: its width fits");
        for g in [[0.0, 0.0], [99.0, 99.0], [12.5, 70.25]] {
            let p = m.picture_at(g);
            let back = m.grid_at(p);
            assert!((back[0] - g[0]).abs() < 1e-4 && (back[1] - g[1]).abs() < 1e-4, "{g:?} -> {p:?} -> {back:?}");
        }
        let c = m.grid_at([320.0, 180.0]);
        assert_eq!(c, [49.5, 49.5], "the picture's centre is the grid's");
        assert!(m.picture_at([50.0, 60.0])[1] < 180.0, "north up: a higher row is higher on screen");
    }
}
