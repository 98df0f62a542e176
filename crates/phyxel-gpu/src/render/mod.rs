//! The rendering pass: the heights buffer to pixels, offscreen, with the
//! GPU backend's own buffer as input (no copy) or one upload per frame for
//! the CPU backend. Each mode is a small fragment pass (`<mode>.wgsl` after
//! the shared `field.wgsl`): init (pipelines), update (the view uniform),
//! render (draw and read back).

use std::sync::Arc;

use bytemuck::{Pod, Zeroable};
pub use phyxel::output::RenderMode;

mod look;
pub use look::{Look, Palette, PictureMap, Window};
use wgpu::util::DeviceExt;

use crate::device::Gpu;

/// A lake bed: sand with pebbles (the default background of the water mode).
pub fn default_background(size: u32) -> image::RgbaImage {
    image::RgbaImage::from_fn(size, size, |x, y| {
        let h = |a: u32, b: u32| {
            let mut v = (a.wrapping_mul(374_761_393) ^ b.wrapping_mul(668_265_263)).wrapping_mul(2_246_822_519);
            v ^= v >> 13;
            (v & 0xFFFF) as f32 / 65535.0
        };
        // pebbles: a cell noise of radius-varying discs
        let (cx, cy) = (x / 16, y / 16);
        let (px, py) = (cx * 16 + (h(cx, cy) * 10.0) as u32 + 3, cy * 16 + (h(cy, cx) * 10.0) as u32 + 3);
        let r2 = (x as f32 - px as f32).powi(2) + (y as f32 - py as f32).powi(2);
        let pebble = r2 < 4.0 + 12.0 * h(cx + 7, cy + 3);
        let grain = 0.92 + 0.08 * h(x, y);
        let c = if pebble { [0.64, 0.60, 0.52] } else { [0.78, 0.71, 0.56] };
        image::Rgba([(c[0] * grain * 255.0) as u8, (c[1] * grain * 255.0) as u8, (c[2] * grain * 255.0) as u8, 255])
    })
}

/// A sky: blue above, pale at the horizon, a few soft clouds (the default reflection).
pub fn default_sky(size: u32) -> image::RgbaImage {
    image::RgbaImage::from_fn(size, size, |x, y| {
        let t = y as f32 / size as f32;
        let base = [0.35 + 0.45 * t, 0.55 + 0.35 * t, 0.85 + 0.12 * t];
        let (fx, fy) = (x as f32 / size as f32 * std::f32::consts::TAU, t * std::f32::consts::TAU);
        let cloud = ((fx * 2.0).sin() * (fy * 3.0 + 1.0).sin() + (fx * 5.0 + 2.0).sin() * 0.5).max(0.0) * 0.6;
        let c = base.map(|v| (v + cloud * (1.0 - v)).min(1.0));
        image::Rgba([(c[0] * 255.0) as u8, (c[1] * 255.0) as u8, (c[2] * 255.0) as u8, 255])
    })
}

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct ViewUniform {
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

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct CameraUniform {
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
fn orbit(camera: [f32; 3], target: [f32; 2], extent: [f32; 2], aspect: f32) -> (M4, [f32; 3]) {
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

const FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8Unorm;
const DEPTH: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;
/// Vertices per side of the displacement mesh at most (larger grids are decimated).
pub const MESH_MAX: usize = 512;

/// An offscreen renderer of one grid size at one picture size.
pub struct Renderer {
    gpu: Arc<Gpu>,
    grid: [u32; 2],
    size: [u32; 2],
    layout: wgpu::BindGroupLayout,
    pipelines: Vec<(RenderMode, wgpu::RenderPipeline)>,
    view: wgpu::Buffer,
    lut: wgpu::Buffer,
    upload: Option<wgpu::Buffer>,
    target: wgpu::Texture,
    /// The view every draw renders into (made once: a view per frame is a
    /// resource per frame for the driver to keep up with).
    target_view: wgpu::TextureView,
    /// The bind group of the last draw and the heights buffer it binds:
    /// reused while nothing it binds changes, so that a render of any
    /// length runs in constant memory (docs/gpu.md#the-renderer).
    group: Option<(wgpu::Buffer, wgpu::BindGroup)>,
    /// What the view, camera and colour-table buffers hold now.
    written: [Vec<u8>; 3],
    readback: wgpu::Buffer,
    row_bytes: u32,
    /// The water and bump modes' pictures (images.wgsl's layout).
    images: wgpu::Buffer,
    camera: wgpu::Buffer,
    overlay: wgpu::RenderPipeline,
    marks: wgpu::Buffer,
    /// The model's solid mask (1 mobile, 0 solid), drawn as rock in 2D modes.
    mobile: wgpu::Buffer,
    has_mask: bool,
    depth: wgpu::TextureView,
    mesh: wgpu::Buffer,
    mesh_dims: [u32; 3],
    mesh_indices: u32,
}

impl Renderer {
    pub fn new(gpu: Arc<Gpu>, grid: [usize; 2], size: [u32; 2]) -> Renderer {
        let d = &gpu.device;
        let entry = |binding: u32, ty: wgpu::BufferBindingType| wgpu::BindGroupLayoutEntry {
            binding,
            visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
            ty: wgpu::BindingType::Buffer { ty, has_dynamic_offset: false, min_binding_size: None },
            count: None,
        };
        let layout = d.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("render field"),
            entries: &[
                entry(0, wgpu::BufferBindingType::Uniform),
                entry(1, wgpu::BufferBindingType::Storage { read_only: true }),
                entry(2, wgpu::BufferBindingType::Storage { read_only: true }),
                entry(3, wgpu::BufferBindingType::Storage { read_only: true }),
                entry(6, wgpu::BufferBindingType::Uniform),
                entry(7, wgpu::BufferBindingType::Storage { read_only: true }),
                entry(8, wgpu::BufferBindingType::Storage { read_only: true }),
                entry(9, wgpu::BufferBindingType::Storage { read_only: true }),
            ],
        });
        let pl = d.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("render"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let field = concat!(include_str!("field.wgsl"), "\n", include_str!("images.wgsl"));
        let pipelines = RenderMode::ALL
            .iter()
            .map(|&mode| {
                let pass = match mode {
                    RenderMode::Colormap => include_str!("colormap.wgsl"),
                    RenderMode::Bump => include_str!("bump.wgsl"),
                    RenderMode::Water => include_str!("water.wgsl"),
                    RenderMode::Displacement => include_str!("displacement.wgsl"),
                };
                let mesh = mode == RenderMode::Displacement;
                let module = d.create_shader_module(wgpu::ShaderModuleDescriptor {
                    label: Some(mode.name()),
                    source: wgpu::ShaderSource::Wgsl(format!("{field}\n{pass}").into()),
                });
                let p = d.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                    label: Some(mode.name()),
                    layout: Some(&pl),
                    vertex: wgpu::VertexState {
                        module: &module,
                        entry_point: Some(if mesh { "vs_mesh" } else { "vs_main" }),
                        compilation_options: Default::default(),
                        buffers: &[],
                    },
                    fragment: Some(wgpu::FragmentState {
                        module: &module,
                        entry_point: Some(if mesh { "fs_mesh" } else { "fs_main" }),
                        compilation_options: Default::default(),
                        targets: &[Some(FORMAT.into())],
                    }),
                    primitive: Default::default(),
                    depth_stencil: mesh.then(|| wgpu::DepthStencilState {
                        format: DEPTH,
                        depth_write_enabled: Some(true),
                        depth_compare: Some(wgpu::CompareFunction::Less),
                        stencil: Default::default(),
                        bias: Default::default(),
                    }),
                    multisample: Default::default(),
                    multiview_mask: None,
                    cache: None,
                });
                (mode, p)
            })
            .collect();
        let overlay_module = d.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("overlay"),
            source: wgpu::ShaderSource::Wgsl(format!("{field}\n{}", include_str!("overlay.wgsl")).into()),
        });
        let overlay = d.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("overlay"),
            layout: Some(&pl),
            vertex: wgpu::VertexState {
                module: &overlay_module,
                entry_point: Some("vs_main"),
                compilation_options: Default::default(),
                buffers: &[],
            },
            fragment: Some(wgpu::FragmentState {
                module: &overlay_module,
                entry_point: Some("fs_overlay"),
                compilation_options: Default::default(),
                targets: &[Some(wgpu::ColorTargetState {
                    format: FORMAT,
                    blend: Some(wgpu::BlendState::ALPHA_BLENDING),
                    write_mask: wgpu::ColorWrites::ALL,
                })],
            }),
            primitive: Default::default(),
            depth_stencil: None,
            multisample: Default::default(),
            multiview_mask: None,
            cache: None,
        });
        let marks = d.create_buffer(&wgpu::BufferDescriptor {
            label: Some("overlay markers"),
            size: 16,
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        // no mask until one is set: one word, unread
        let mobile = d.create_buffer(&wgpu::BufferDescriptor {
            label: Some("solid mask"),
            size: 16,
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let view = d.create_buffer(&wgpu::BufferDescriptor {
            label: Some("render view"),
            size: std::mem::size_of::<ViewUniform>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let lut = d.create_buffer(&wgpu::BufferDescriptor {
            label: Some("colour table"),
            size: 1024,
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let target = d.create_texture(&wgpu::TextureDescriptor {
            label: Some("frame"),
            size: wgpu::Extent3d { width: size[0], height: size[1], depth_or_array_layers: 1 },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: FORMAT,
            // sampled too: the app shows it as it is, without a copy
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT
                | wgpu::TextureUsages::COPY_SRC
                | wgpu::TextureUsages::TEXTURE_BINDING,
            view_formats: &[],
        });
        let row_bytes = (size[0] * 4).div_ceil(256) * 256;
        let readback = d.create_buffer(&wgpu::BufferDescriptor {
            label: Some("frame readback"),
            size: (row_bytes * size[1]) as u64,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let camera = d.create_buffer(&wgpu::BufferDescriptor {
            label: Some("camera"),
            size: std::mem::size_of::<CameraUniform>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let depth = d
            .create_texture(&wgpu::TextureDescriptor {
                label: Some("depth"),
                size: wgpu::Extent3d { width: size[0], height: size[1], depth_or_array_layers: 1 },
                mip_level_count: 1,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D2,
                format: DEPTH,
                usage: wgpu::TextureUsages::RENDER_ATTACHMENT,
                view_formats: &[],
            })
            .create_view(&Default::default());
        // the mesh: every `step`-th phyxel, two triangles per cell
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
        let mesh = d.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("surface mesh"),
            contents: bytemuck::cast_slice(&idx),
            usage: wgpu::BufferUsages::INDEX,
        });
        let images = Self::images(&gpu, &default_background(256), &default_sky(256));
        let target_view = target.create_view(&Default::default());
        Renderer {
            target_view,
            group: None,
            written: Default::default(),
            images,
            camera,
            overlay,
            marks,
            mobile,
            has_mask: false,
            depth,
            mesh,
            mesh_dims: [mw as u32, mh as u32, step as u32],
            mesh_indices: idx.len() as u32,
            gpu,
            grid: [grid[0] as u32, grid[1] as u32],
            size,
            layout,
            pipelines,
            view,
            lut,
            upload: None,
            target,
            readback,
            row_bytes,
        }
    }

    pub fn size(&self) -> [u32; 2] {
        self.size
    }

    /// The background and the reflection in one storage buffer: their
    /// sizes, then their pixels (images.wgsl).
    fn images(gpu: &Gpu, background: &image::RgbaImage, reflection: &image::RgbaImage) -> wgpu::Buffer {
        let mut words: Vec<u32> =
            vec![background.width(), background.height(), reflection.width(), reflection.height()];
        for img in [background, reflection] {
            words.extend(img.pixels().map(|p| u32::from_le_bytes(p.0)));
        }
        gpu.device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("water and bump images"),
            contents: bytemuck::cast_slice(&words),
            usage: wgpu::BufferUsages::STORAGE,
        })
    }

    /// The markers the overlay draws: `(i, j, R)` in phyxels (fractional
    /// grid position, radius), as `Placement` gives them.
    /// The model's solid mask (`Fields::mobile`: 1 mobile, 0 solid, one per
    /// phyxel), drawn as rock by the 2D modes; `None` draws every phyxel as
    /// the surface.
    pub fn set_solid(&mut self, mobile: Option<&[f32]>) {
        let Some(m) = mobile else {
            self.has_mask = false;
            return;
        };
        assert_eq!(m.len(), (self.grid[0] * self.grid[1]) as usize, "one mask value per phyxel");
        let bytes = (m.len() * 4) as u64;
        if self.mobile.size() != bytes {
            self.group = None;
            self.mobile = self.gpu.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("solid mask"),
                size: bytes,
                usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
        }
        self.gpu.queue.write_buffer(&self.mobile, 0, bytemuck::cast_slice(m));
        self.has_mask = true;
    }

    /// The overlay's spheres from a step's markers, placed by the model's
    /// calibration (each marker's radius, or the model's R).
    pub fn set_overlay_markers(&mut self, markers: &[phyxel::Marker], coef: &phyxel::Coefficients) {
        let p = &coef.placement;
        let marks: Vec<[f32; 3]> = markers
            .iter()
            .map(|m| {
                let r = m.radius.unwrap_or(coef.markers.radius);
                [(m.x - p.origin[0]) / p.pitch[0] - 0.5, (m.y - p.origin[1]) / p.pitch[1] - 0.5, r / p.pitch[0]]
            })
            .collect();
        self.set_overlay(&marks);
    }

    pub fn set_overlay(&mut self, markers: &[[f32; 3]]) {
        let mut words: Vec<f32> = markers.iter().flat_map(|m| [m[0], m[1], m[2], 0.0]).collect();
        if words.is_empty() {
            words.extend([0.0; 4]); // one marker of radius 0: nothing drawn
        }
        let bytes = (words.len() * 4) as u64;
        if self.marks.size() != bytes {
            self.group = None;
            self.marks = self.gpu.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("overlay markers"),
                size: bytes,
                usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
        }
        self.gpu.queue.write_buffer(&self.marks, 0, bytemuck::cast_slice(&words));
    }

    /// The water mode's pictures: what is seen through the surface and in it.
    pub fn set_water_images(&mut self, background: &image::RgbaImage, reflection: &image::RgbaImage) {
        self.images = Self::images(&self.gpu, background, reflection);
        self.group = None;
    }

    /// Draw from a heights buffer on this renderer's device (`offset` floats
    /// in, `l0` the rest length: u = z − L0) and read the picture back.
    pub fn render_buffer(&mut self, heights: &wgpu::Buffer, offset: u32, l0: f32, look: &Look) -> image::RgbaImage {
        let enc = self.encode(heights, offset, l0, look);
        self.gpu.queue.submit([enc.finish()]);
        self.read_picture()
    }

    /// Draw into the renderer's picture without reading it back (the app
    /// shows [`Renderer::picture_view`] as it is).
    pub fn draw_buffer(&mut self, heights: &wgpu::Buffer, offset: u32, l0: f32, look: &Look) {
        let enc = self.encode(heights, offset, l0, look);
        self.gpu.queue.submit([enc.finish()]);
    }

    /// The picture the last draw made, as a texture view to sample.
    pub fn picture_view(&self) -> wgpu::TextureView {
        self.target_view.clone()
    }

    /// The picture the last draw made, read back.
    pub fn read_picture(&mut self) -> image::RgbaImage {
        let d = &self.gpu.device;
        let mut enc = d.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("read picture") });
        enc.copy_texture_to_buffer(
            self.target.as_image_copy(),
            wgpu::TexelCopyBufferInfo {
                buffer: &self.readback,
                layout: wgpu::TexelCopyBufferLayout {
                    offset: 0,
                    bytes_per_row: Some(self.row_bytes),
                    rows_per_image: Some(self.size[1]),
                },
            },
            wgpu::Extent3d { width: self.size[0], height: self.size[1], depth_or_array_layers: 1 },
        );
        self.gpu.queue.submit([enc.finish()]);
        let slice = self.readback.slice(..);
        slice.map_async(wgpu::MapMode::Read, |_| {});
        let _ = d.poll(wgpu::PollType::wait_indefinitely());
        let mut img = image::RgbaImage::new(self.size[0], self.size[1]);
        if let Ok(data) = slice.get_mapped_range() {
            for y in 0..self.size[1] as usize {
                let row = &data[y * self.row_bytes as usize..][..self.size[0] as usize * 4];
                img.as_mut()[y * self.size[0] as usize * 4..][..row.len()].copy_from_slice(row);
            }
        }
        self.readback.unmap();
        img
    }

    /// The draw of one picture, encoded.
    fn encode(&mut self, heights: &wgpu::Buffer, offset: u32, l0: f32, look: &Look) -> wgpu::CommandEncoder {
        let k = look.kernel.unwrap_or([0.0; 9]);
        let v = ViewUniform {
            grid_w: self.grid[0],
            grid_h: self.grid[1],
            offset,
            use_kernel: look.kernel.is_some() as u32,
            view_w: self.size[0] as f32,
            view_h: self.size[1] as f32,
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
        // written only when they change (no copy for a frame that is like the last)
        if changed(&mut self.written[0], bytemuck::bytes_of(&v)) {
            q.write_buffer(&self.view, 0, bytemuck::bytes_of(&v));
        }
        let g = self.grid[0].max(self.grid[1]) as f32;
        let extent = [self.grid[0] as f32 / g, self.grid[1] as f32 / g];
        let (view_proj, eye) = orbit(look.camera, look.target, extent, self.size[0] as f32 / self.size[1] as f32);
        let cam = CameraUniform {
            view_proj,
            eye: [eye[0], eye[1], eye[2], 1.0],
            mesh_w: self.mesh_dims[0],
            mesh_h: self.mesh_dims[1],
            step: self.mesh_dims[2],
            _pad: 0,
            extent,
            height: look.height,
            _pad2: 0.0,
        };
        if changed(&mut self.written[1], bytemuck::bytes_of(&cam)) {
            q.write_buffer(&self.camera, 0, bytemuck::bytes_of(&cam));
        }
        let lut = look.palette.table();
        if changed(&mut self.written[2], bytemuck::cast_slice(&lut)) {
            q.write_buffer(&self.lut, 0, bytemuck::cast_slice(&lut));
        }
        let d = &self.gpu.device;
        if self.group.as_ref().is_none_or(|(h, _)| h != heights) {
            let group = d.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("render field"),
                layout: &self.layout,
                entries: &[
                    wgpu::BindGroupEntry { binding: 0, resource: self.view.as_entire_binding() },
                    wgpu::BindGroupEntry { binding: 1, resource: heights.as_entire_binding() },
                    wgpu::BindGroupEntry { binding: 2, resource: self.lut.as_entire_binding() },
                    wgpu::BindGroupEntry { binding: 3, resource: self.images.as_entire_binding() },
                    wgpu::BindGroupEntry { binding: 6, resource: self.camera.as_entire_binding() },
                    wgpu::BindGroupEntry { binding: 7, resource: self.marks.as_entire_binding() },
                    wgpu::BindGroupEntry { binding: 8, resource: self.mobile.as_entire_binding() },
                    // the view again, as storage, for the shaders' branches (field.wgsl)
                    wgpu::BindGroupEntry { binding: 9, resource: self.view.as_entire_binding() },
                ],
            });
            self.group = Some((heights.clone(), group));
        }
        let group = &self.group.as_ref().expect("made above").1;
        let view = &self.target_view;
        let mut enc = d.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("render") });
        {
            let mut pass = enc.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some(look.mode.name()),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view,
                    depth_slice: None,
                    resolve_target: None,
                    ops: wgpu::Operations {
                        load: wgpu::LoadOp::Clear(wgpu::Color::BLACK),
                        store: wgpu::StoreOp::Store,
                    },
                })],
                depth_stencil_attachment: (look.mode == RenderMode::Displacement).then_some(
                    wgpu::RenderPassDepthStencilAttachment {
                        view: &self.depth,
                        depth_ops: Some(wgpu::Operations {
                            load: wgpu::LoadOp::Clear(1.0),
                            store: wgpu::StoreOp::Discard,
                        }),
                        stencil_ops: None,
                    },
                ),
                timestamp_writes: None,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            let p = &self.pipelines.iter().find(|(m, _)| *m == look.mode).expect("a pipeline per mode").1;
            pass.set_pipeline(p);
            pass.set_bind_group(0, group, &[]);
            if look.mode == RenderMode::Displacement {
                pass.set_index_buffer(self.mesh.slice(..), wgpu::IndexFormat::Uint32);
                pass.draw_indexed(0..self.mesh_indices, 0, 0..1);
            } else {
                pass.draw(0..3, 0..1);
                if look.overlay {
                    pass.set_pipeline(&self.overlay);
                    pass.draw(0..3, 0..1);
                }
            }
        }
        enc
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
    use crate::layout::{assert_same, rust_layout, wgsl};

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

    #[test]
    fn the_uniforms_have_one_layout_in_rust_and_wgsl() {
        let field = include_str!("field.wgsl");
        let view = rust_layout!(ViewUniform;
            grid_w, grid_h, offset, use_kernel, view_w, view_h, l0, range, kernel0, kernel1, kernel2, relief,
            shininess, ambient, light, base, solid, window);
        assert_same(view, wgsl(field, "View"), "View");
        let mesh = format!("{field}\n{}", include_str!("displacement.wgsl"));
        let camera = rust_layout!(CameraUniform; view_proj, eye, mesh_w, mesh_h, step, _pad, extent, height, _pad2);
        assert_same(camera, wgsl(&mesh, "Camera"), "Camera");
    }
}
