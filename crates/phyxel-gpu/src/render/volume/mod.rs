//! Drawing a volume (docs/gpu.md#drawing-a-volume), two passes after the
//! displacement buffer, which the GPU backend hands over in place:
//!
//! * `density.wgsl` (compute): every phyxel splatted at its displaced
//!   position into a grid of cells, with atomics in fixed point, the same
//!   numbers as `phyxel::volume::surface::density`;
//! * `march.wgsl` (fragment): a ray a pixel through that grid, as the
//!   material's surface, a ray-marched cloud of a channel or a slice, with
//!   the markers as spheres.
//!
//! [`VolumeRenderer`]: init (`new`), update (the parameters from a
//! [`VolumeLook`]), render (the two passes, then a read-back).

use std::sync::Arc;

use bytemuck::{Pod, Zeroable};
use phyxel::output::{VolumeChannel, VolumeView};
use phyxel::volume::surface::{DensityGrid, PAD};
use phyxel::volume::{VolumeCoefficients, VolumeState};

use super::look::Palette;
use super::target::{Target, FORMAT};
use crate::device::Gpu;

/// At most this many markers are drawn as spheres.
pub const MARKS: usize = 16;

/// What a volume's picture shows and from where.
#[derive(Debug, Clone, PartialEq)]
pub struct VolumeLook {
    pub view: VolumeView,
    pub channel: VolumeChannel,
    pub palette: Palette,
    /// The channel's range: a component over ±range, a size over [0, range] (world units).
    pub range: f32,
    /// The orbit camera: yaw and pitch (degrees), distance (in the block's half-diagonals).
    pub camera: [f32; 3],
    /// Towards the light (x, y, z; z up).
    pub light: [f32; 3],
    /// The slice: its axis (0 x, 1 y, 2 z) and where it cuts, 0 to 1 across the block.
    pub slice: (u8, f32),
    /// The ray-march's opacity per cell of full density.
    pub opacity: f32,
    /// Samples along a ray (fewer while the view moves, on a software renderer).
    pub steps: u32,
}

impl Default for VolumeLook {
    fn default() -> VolumeLook {
        VolumeLook {
            view: VolumeView::Surface,
            channel: VolumeChannel::Magnitude,
            palette: Palette::Named(phyxel::output::ColorMap::Viridis),
            range: 0.0,
            camera: [-35.0, 35.0, 2.2],
            light: [-0.4, -0.6, 1.0],
            slice: (1, 0.5),
            opacity: 0.35,
            steps: 192,
        }
    }
}

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct Params {
    eye: [f32; 4],
    fwd: [f32; 4],
    right: [f32; 4],
    up: [f32; 4],
    gorigin: [f32; 4],
    pitch: [f32; 4],
    lorigin: [f32; 4],
    light: [f32; 4],
    gdims: [u32; 4],
    ldims: [u32; 4],
    misc: [u32; 4],
    slice: [f32; 4],
    size: [f32; 4],
    marks: [[f32; 4]; MARKS],
}

/// An offscreen renderer of one volume's lattice at one picture size.
pub struct VolumeRenderer {
    gpu: Arc<Gpu>,
    coef: VolumeCoefficients,
    grid: DensityGrid,
    target: Target,
    params: wgpu::Buffer,
    density: wgpu::Buffer,
    lut: wgpu::Buffer,
    splat: wgpu::ComputePipeline,
    march: wgpu::RenderPipeline,
    splat_layout: wgpu::BindGroupLayout,
    march_layout: wgpu::BindGroupLayout,
    /// The CPU backend's displacements, uploaded once a frame.
    upload: Option<wgpu::Buffer>,
    marks: Vec<[f32; 4]>,
}

fn entry(binding: u32, read_only: bool, stages: wgpu::ShaderStages) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility: stages,
        ty: wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Storage { read_only },
            has_dynamic_offset: false,
            min_binding_size: None,
        },
        count: None,
    }
}

impl VolumeRenderer {
    pub fn new(gpu: Arc<Gpu>, coef: &VolumeCoefficients, size: [u32; 2]) -> VolumeRenderer {
        let d = &gpu.device;
        let grid = DensityGrid::of(coef);
        let storage = |label: &str, bytes: u64| {
            d.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: bytes.max(16),
                usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::COPY_SRC,
                mapped_at_creation: false,
            })
        };
        let params = storage("volume view", std::mem::size_of::<Params>() as u64);
        let density = storage("volume density", (grid.cells.len() * 4) as u64);
        let lut = storage("volume colour table", 1024);
        let c = wgpu::ShaderStages::COMPUTE;
        let f = wgpu::ShaderStages::FRAGMENT;
        let splat_layout = d.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("volume density"),
            entries: &[entry(0, true, c), entry(1, true, c), entry(2, false, c)],
        });
        let march_layout = d.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("volume march"),
            entries: &[entry(0, true, f), entry(1, true, f), entry(2, true, f), entry(3, true, f)],
        });
        let shader = |label: &str, src: &str| {
            let text = format!("{}\n{}", include_str!("params.wgsl"), src);
            d.create_shader_module(wgpu::ShaderModuleDescriptor {
                label: Some(label),
                source: wgpu::ShaderSource::Wgsl(text.into()),
            })
        };
        let layout = |label: &str, l: &wgpu::BindGroupLayout| {
            d.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
                label: Some(label),
                bind_group_layouts: &[Some(l)],
                immediate_size: 0,
            })
        };
        let splat_module = shader("volume density", include_str!("density.wgsl"));
        let splat = d.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some("volume density"),
            layout: Some(&layout("volume density", &splat_layout)),
            module: &splat_module,
            entry_point: Some("splat"),
            compilation_options: Default::default(),
            cache: None,
        });
        let march_module = shader("volume march", include_str!("march.wgsl"));
        let march = d.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("volume march"),
            layout: Some(&layout("volume march", &march_layout)),
            vertex: wgpu::VertexState {
                module: &march_module,
                entry_point: Some("vs_main"),
                compilation_options: Default::default(),
                buffers: &[],
            },
            fragment: Some(wgpu::FragmentState {
                module: &march_module,
                entry_point: Some("fs_main"),
                compilation_options: Default::default(),
                targets: &[Some(wgpu::ColorTargetState {
                    format: FORMAT,
                    blend: None,
                    write_mask: wgpu::ColorWrites::ALL,
                })],
            }),
            primitive: Default::default(),
            depth_stencil: None,
            multisample: Default::default(),
            multiview_mask: None,
            cache: None,
        });
        VolumeRenderer {
            target: Target::new(gpu.clone(), size),
            coef: coef.clone(),
            grid,
            params,
            density,
            lut,
            splat,
            march,
            splat_layout,
            march_layout,
            upload: None,
            marks: Vec::new(),
            gpu,
        }
    }

    pub fn size(&self) -> [u32; 2] {
        self.target.size
    }

    /// The markers drawn as spheres: world centres and radii (at most [`MARKS`]).
    pub fn set_markers(&mut self, marks: &[[f32; 4]]) {
        self.marks = marks.iter().take(MARKS).copied().collect();
    }

    /// The markers drawn as spheres, placed as the kernel places them
    /// (their height, or a 2D marker's; their radius, or the model's).
    pub fn set_markers_of(&mut self, markers: &[phyxel::Marker], coef: &VolumeCoefficients) {
        let marks: Vec<[f32; 4]> = markers
            .iter()
            .map(|m| {
                let r = coef.layer.markers.resolve(m);
                [r.p[0], r.p[1], r.p[2], r.radius]
            })
            .collect();
        self.set_markers(&marks);
    }

    /// The camera's basis for a look: eye, forward, right, up (z up), about the block's centre.
    fn camera(&self, look: &VolumeLook) -> [[f32; 3]; 4] {
        let g = &self.grid;
        let lo = [0, 1, 2].map(|a| g.origin[a] + (PAD as f32 - 0.5) * g.pitch[a]);
        let hi = [0, 1, 2].map(|a| g.origin[a] + (g.dims[a] as f32 - PAD as f32 - 0.5) * g.pitch[a]);
        let c = [0, 1, 2].map(|a| 0.5 * (lo[a] + hi[a]));
        let half = 0.5 * ((hi[0] - lo[0]).powi(2) + (hi[1] - lo[1]).powi(2) + (hi[2] - lo[2]).powi(2)).sqrt();
        let (yaw, pitch) = (look.camera[0].to_radians(), look.camera[1].to_radians().clamp(-1.55, 1.55));
        // a picture narrower than 16:10 sees less across: step back so that the block still fits
        let aspect = self.target.size[0] as f32 / self.target.size[1].max(1) as f32;
        let dist = look.camera[2].max(0.2) * half * (1.6 / aspect).max(1.0);
        let eye =
            [c[0] + dist * pitch.cos() * yaw.sin(), c[1] - dist * pitch.cos() * yaw.cos(), c[2] + dist * pitch.sin()];
        let norm = |v: [f32; 3]| {
            let l = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt().max(1e-30);
            [v[0] / l, v[1] / l, v[2] / l]
        };
        let cross = |a: [f32; 3], b: [f32; 3]| {
            [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
        };
        let fwd = norm([c[0] - eye[0], c[1] - eye[1], c[2] - eye[2]]);
        let right = norm(cross(fwd, [0.0, 0.0, 1.0]));
        let up = cross(right, fwd);
        [eye, fwd, right, up]
    }

    fn params(&self, look: &VolumeLook, offset: u32) -> Params {
        let (g, c) = (&self.grid, &self.coef);
        let cal = &c.layer.calibration;
        let [eye, fwd, right, up] = self.camera(look);
        let aspect = self.target.size[0] as f32 / self.target.size[1].max(1) as f32;
        let axis = look.slice.0.min(2) as usize;
        // where the slice cuts, from the block's first phyxel centre to its last
        let first = [cal.x(0), cal.y(0), c.layer_z(0)][axis];
        let last = [cal.x(c.width() - 1), cal.y(c.height() - 1), c.layer_z(c.depth - 1)][axis];
        let cut = first + look.slice.1.clamp(0.0, 1.0) * (last - first);
        let mut marks = [[0.0f32; 4]; MARKS];
        for (m, s) in marks.iter_mut().zip(&self.marks) {
            *m = *s;
        }
        let range = if look.range > 0.0 { look.range } else { 0.5 * g.pitch[0].max(g.pitch[1]).max(g.pitch[2]) };
        let view = match look.view {
            VolumeView::Raymarch => 0,
            VolumeView::Surface => 1,
            VolumeView::Slice => 2,
        };
        let comps = if c.motion == phyxel::model::Motion::Free { 3 } else { 1 };
        Params {
            eye: [eye[0], eye[1], eye[2], 0.0],
            fwd: [fwd[0], fwd[1], fwd[2], 0.0],
            right: [right[0], right[1], right[2], aspect],
            up: [up[0], up[1], up[2], (20.0f32).to_radians().tan()],
            gorigin: [g.origin[0], g.origin[1], g.origin[2], 0.5],
            pitch: [g.pitch[0], g.pitch[1], g.pitch[2], range],
            lorigin: [cal.x(0), cal.y(0), c.layer_z(0), c.layer.ground.rest_length],
            light: [look.light[0], look.light[1], look.light[2], look.opacity],
            gdims: [g.dims[0] as u32, g.dims[1] as u32, g.dims[2] as u32, view],
            ldims: [c.width() as u32, c.height() as u32, c.depth as u32, comps],
            misc: [offset, c.len() as u32, look.channel.index(), look.steps.clamp(8, 1024)],
            slice: [axis as f32, cut, self.marks.len() as f32, PAD as f32],
            size: [self.target.size[0] as f32, self.target.size[1] as f32, 0.0, 0.0],
            marks,
        }
    }

    /// Draw from a displacement buffer on this renderer's device (u[n] at
    /// `offset` floats, component c a further c·n: the GPU backend's own
    /// buffer) and read the picture back.
    pub fn render_buffer(&mut self, u: &wgpu::Buffer, offset: u32, look: &VolumeLook) -> image::RgbaImage {
        self.draw_buffer(u, offset, look);
        self.target.read()
    }

    /// Draw a CPU state (one upload of its displacements).
    pub fn render_state(&mut self, state: &VolumeState, look: &VolumeLook) -> image::RgbaImage {
        let data: Vec<f32> = state.u.iter().flat_map(|v| v.iter().copied()).collect();
        let bytes = (data.len() * 4) as u64;
        if self.upload.as_ref().is_none_or(|b| b.size() < bytes) {
            self.upload = Some(self.gpu.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("uploaded volume"),
                size: bytes.max(16),
                usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            }));
        }
        let buf = self.upload.take().unwrap();
        self.gpu.queue.write_buffer(&buf, 0, bytemuck::cast_slice(&data));
        self.draw_buffer(&buf, 0, look);
        self.upload = Some(buf);
        self.target.read()
    }

    /// The two passes into the picture, without reading it back.
    pub fn draw_buffer(&mut self, u: &wgpu::Buffer, offset: u32, look: &VolumeLook) {
        let (d, q) = (&self.gpu.device, &self.gpu.queue);
        q.write_buffer(&self.params, 0, bytemuck::bytes_of(&self.params(look, offset)));
        q.write_buffer(&self.lut, 0, bytemuck::cast_slice(&look.palette.table()));
        let group = |layout: &wgpu::BindGroupLayout, buffers: &[&wgpu::Buffer]| {
            let entries: Vec<wgpu::BindGroupEntry> = buffers
                .iter()
                .enumerate()
                .map(|(k, b)| wgpu::BindGroupEntry { binding: k as u32, resource: b.as_entire_binding() })
                .collect();
            d.create_bind_group(&wgpu::BindGroupDescriptor { label: Some("volume"), layout, entries: &entries })
        };
        let splat_group = group(&self.splat_layout, &[&self.params, u, &self.density]);
        let march_group = group(&self.march_layout, &[&self.params, u, &self.density, &self.lut]);
        let mut enc = d.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("volume view") });
        enc.clear_buffer(&self.density, 0, None);
        {
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some("volume density"),
                timestamp_writes: None,
            });
            pass.set_pipeline(&self.splat);
            pass.set_bind_group(0, &splat_group, &[]);
            let groups = (self.coef.len() as u32).div_ceil(64);
            pass.dispatch_workgroups(groups.min(65535), groups.div_ceil(65535), 1);
        }
        {
            let mut pass = enc.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("volume march"),
                color_attachments: &[Some(super::clear(&self.target.view))],
                depth_stencil_attachment: None,
                timestamp_writes: None,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            pass.set_pipeline(&self.march);
            pass.set_bind_group(0, &march_group, &[]);
            pass.draw(0..3, 0..1);
        }
        q.submit([enc.finish()]);
    }

    /// The density the last draw splatted, read back (tests hold it to the CPU's).
    pub fn read_density(&self) -> Vec<u32> {
        let (d, q) = (&self.gpu.device, &self.gpu.queue);
        let bytes = (self.grid.cells.len() * 4) as u64;
        let staging = d.create_buffer(&wgpu::BufferDescriptor {
            label: Some("volume density read-back"),
            size: bytes,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let mut enc = d.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("read density") });
        enc.copy_buffer_to_buffer(&self.density, 0, &staging, 0, bytes);
        q.submit([enc.finish()]);
        let slice = staging.slice(..);
        slice.map_async(wgpu::MapMode::Read, |_| {});
        let _ = d.poll(wgpu::PollType::wait_indefinitely());
        let out = match slice.get_mapped_range() {
            Ok(data) => bytemuck::cast_slice::<u8, u32>(&data).to_vec(),
            Err(_) => Vec::new(),
        };
        staging.unmap();
        out
    }

    /// The picture the last draw made, as a texture view to sample.
    pub fn picture_view(&self) -> wgpu::TextureView {
        self.target.view.clone()
    }
}
