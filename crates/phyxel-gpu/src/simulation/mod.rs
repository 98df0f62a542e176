//! The simulation pass on the GPU: `step.wgsl` driven by the same
//! [`Coefficients`] as the CPU backend. The state stays on the GPU (three
//! height buffers in rotation, two rest-length buffers); each step uploads
//! only its markers, binned on the CPU into 16×16 tiles so a workgroup only
//! visits the markers over it; many steps go in one submission; nothing is
//! read back but a 16-byte status word per submission, unless asked.

use std::sync::Arc;

use phyxel::coefficients::Coefficients;
use phyxel::model::GroundLaw;
use phyxel::simulation::MarkerSet;
use phyxel::simulation::{GridMismatch, Reaction};
use phyxel::{Backend, Marker, SimulationError};
use wgpu::util::DeviceExt;

use crate::device::{Gpu, GpuError};

mod params;
mod reaction;
use params::{check_size, model_data, storage, Params, StepInfo};
use reaction::{ReactionInfo, ReactionPass};

/// The step shader, as compiled: the parameters and marker law, the
/// lattice's wrap, the step.
pub(crate) const STEP_SHADER: &str =
    concat!(include_str!("common.wgsl"), "\n", include_str!("../wrap.wgsl"), "\n", include_str!("step.wgsl"));

/// Phyxels per side of a workgroup and of a marker tile.
pub const TILE: u32 = 16;
/// Steps encoded in one submission at most.
pub const MAX_BATCH: usize = 64;

/// The 16 bytes a step shader's status word is copied into, to be mapped.
pub(crate) fn status_readback(d: &wgpu::Device, label: &str) -> wgpu::Buffer {
    d.create_buffer(&wgpu::BufferDescriptor {
        label: Some(label),
        size: 16,
        usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    })
}

/// The buffer of each step's entry (`entry` bytes, up to MAX_BATCH of
/// them a submission, a dynamic offset picking one), its stride and its
/// bind group (binding 0 of `layout`): what every step shader reads per dispatch.
pub(crate) fn step_infos(
    gpu: &Gpu,
    layout: &wgpu::BindGroupLayout,
    entry: u64,
    label: &str,
) -> (wgpu::Buffer, u64, wgpu::BindGroup) {
    let d = &gpu.device;
    let stride = entry.max(gpu.limits.min_storage_buffer_offset_alignment as u64);
    let buffer = d.create_buffer(&wgpu::BufferDescriptor {
        label: Some(label),
        size: stride * MAX_BATCH as u64,
        usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    let group = d.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some(label),
        layout,
        entries: &[wgpu::BindGroupEntry {
            binding: 0,
            resource: wgpu::BindingResource::Buffer(wgpu::BufferBinding {
                buffer: &buffer,
                offset: 0,
                size: wgpu::BufferSize::new(entry),
            }),
        }],
    });
    (buffer, stride, group)
}

/// The DPCM on a GPU.
pub struct GpuSimulation {
    gpu: Arc<Gpu>,
    coef: Coefficients,
    markers: MarkerSet,
    step: u64,
    n: usize,
    tiles: [u32; 2],
    /// The step pipeline, specialised on the model's branches (`Params::branches`).
    pipeline: wgpu::ComputePipeline,
    specialised: [u32; 8],
    module: wgpu::ShaderModule,
    pipeline_layout: wgpu::PipelineLayout,
    layout0: wgpu::BindGroupLayout,
    params: wgpu::Buffer,
    model: wgpu::Buffer,
    heights: wgpu::Buffer,
    rest: wgpu::Buffer,
    marker_buf: wgpu::Buffer,
    status: wgpu::Buffer,
    status_read: wgpu::Buffer,
    step_info: wgpu::Buffer,
    step_stride: u64,
    group0: wgpu::BindGroup,
    group1: wgpu::BindGroup,
    words: Vec<u32>,
    tile_count: Vec<u32>,
    /// This step's markers in summation order (a buffer kept between steps).
    order: Vec<u32>,
    infos: Vec<u8>,
    /// Markers given by `set_markers` for the next `step`.
    pending: Option<Vec<Marker>>,
    /// The markers of the last step (held when a step comes without new ones).
    last_input: Vec<Marker>,
    /// The reaction pass, once reactions are asked for; whether it is on,
    /// whether its bind group names buffers made again since, and what the
    /// markers felt in the last step.
    reaction: Option<Box<ReactionPass>>,
    reactions_on: bool,
    rebind_reactions: bool,
    felt: Vec<Reaction>,
}

impl GpuSimulation {
    pub fn new(gpu: Arc<Gpu>, coef: Coefficients) -> Result<GpuSimulation, GpuError> {
        let d = &gpu.device;
        let n = coef.width() * coef.height();
        let (params, data) = model_data(&coef);
        let grid = [coef.width(), coef.height()];
        check_size(&gpu.limits, &gpu.info.name, gpu.is_software(), grid, 4 * data.len() as u64)?;
        let module = d.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("phyxel step"),
            source: wgpu::ShaderSource::Wgsl(STEP_SHADER.into()),
        });
        // the parameters a uniform (no branch reads it: `pipeline`), the
        // step's offsets a storage buffer (its loop bounds come from them)
        let read_params = |binding: u32, dynamic: bool| wgpu::BindGroupLayoutEntry {
            binding,
            visibility: wgpu::ShaderStages::COMPUTE,
            ty: wgpu::BindingType::Buffer {
                ty: if dynamic {
                    wgpu::BufferBindingType::Storage { read_only: true }
                } else {
                    wgpu::BufferBindingType::Uniform
                },
                has_dynamic_offset: dynamic,
                min_binding_size: None,
            },
            count: None,
        };
        let layout0 = d.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("phyxel state"),
            entries: &[
                read_params(0, false),
                storage(1, true),
                storage(2, false),
                storage(3, false),
                storage(4, true),
                storage(5, false),
            ],
        });
        let layout1 = d.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("phyxel step info"),
            entries: &[read_params(0, true)],
        });
        let pipeline_layout = d.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("phyxel step"),
            bind_group_layouts: &[Some(&layout0), Some(&layout1)],
            immediate_size: 0,
        });
        let pipeline = Self::pipeline(d, &module, &pipeline_layout, &params);
        let start = coef.starting_heights();
        let init = |label: &str, contents: &[u8], usage: wgpu::BufferUsages| {
            d.create_buffer_init(&wgpu::util::BufferInitDescriptor { label: Some(label), contents, usage })
        };
        let copy = wgpu::BufferUsages::COPY_SRC | wgpu::BufferUsages::COPY_DST;
        let params_buf = init("params", bytemuck::bytes_of(&params), wgpu::BufferUsages::UNIFORM | copy);
        let model = init("model", bytemuck::cast_slice(&data), wgpu::BufferUsages::STORAGE | copy);
        let heights = init("heights", bytemuck::cast_slice(&start.repeat(3)), wgpu::BufferUsages::STORAGE | copy);
        let rest = init(
            "rest lengths",
            bytemuck::cast_slice(&coef.starting_rest_lengths().repeat(2)),
            wgpu::BufferUsages::STORAGE | copy,
        );
        let tiles = [(coef.width() as u32).div_ceil(TILE), (coef.height() as u32).div_ceil(TILE)];
        let marker_buf = init("markers", &[0u8; 1024], wgpu::BufferUsages::STORAGE | copy);
        let status = init("status", &[0u8; 16], wgpu::BufferUsages::STORAGE | copy);
        let status_read = status_readback(d, "status readback");
        let (step_info, step_stride, group1) =
            step_infos(&gpu, &layout1, std::mem::size_of::<StepInfo>() as u64, "step info");
        let group0 = Self::state_group(d, &layout0, &params_buf, &model, &heights, &rest, &marker_buf, &status);
        Ok(GpuSimulation {
            gpu: gpu.clone(),
            coef,
            markers: MarkerSet::new(),
            step: 0,
            n,
            tiles,
            pipeline,
            specialised: params.branches(),
            module,
            pipeline_layout,
            layout0,
            params: params_buf,
            model,
            heights,
            rest,
            marker_buf,
            status,
            status_read,
            step_info,
            step_stride,
            group0,
            group1,
            words: Vec::new(),
            tile_count: Vec::new(),
            order: Vec::new(),
            infos: Vec::new(),
            pending: None,
            last_input: Vec::new(),
            reaction: None,
            reactions_on: false,
            rebind_reactions: true,
            felt: Vec::new(),
        })
    }

    #[allow(clippy::too_many_arguments)]
    fn state_group(
        d: &wgpu::Device,
        layout: &wgpu::BindGroupLayout,
        params: &wgpu::Buffer,
        model: &wgpu::Buffer,
        heights: &wgpu::Buffer,
        rest: &wgpu::Buffer,
        markers: &wgpu::Buffer,
        status: &wgpu::Buffer,
    ) -> wgpu::BindGroup {
        fn e(binding: u32, b: &wgpu::Buffer) -> wgpu::BindGroupEntry<'_> {
            wgpu::BindGroupEntry { binding, resource: b.as_entire_binding() }
        }
        d.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("phyxel state"),
            layout,
            entries: &[e(0, params), e(1, model), e(2, heights), e(3, rest), e(4, markers), e(5, status)],
        })
    }

    /// The state bind group again, after a buffer was replaced.
    /// The step pipeline for `params`: what the shader branches on (the
    /// flags, the edge, the grouped form, the grid, the links, quantised
    /// storage) are pipeline constants, compiled in, not read per phyxel.
    /// Besides the speed, no branch then reads the parameter uniform: Mesa's
    /// lavapipe compiles a new shader at every dispatch, and keeps it, when a
    /// branch reads a uniform (~0.8 MB a step; docs/gpu.md#memory).
    fn pipeline(
        d: &wgpu::Device,
        module: &wgpu::ShaderModule,
        layout: &wgpu::PipelineLayout,
        params: &Params,
    ) -> wgpu::ComputePipeline {
        let names = params::BRANCH_NAMES;
        let constants: Vec<(&str, f64)> = names.iter().zip(params.branches()).map(|(n, v)| (*n, v as f64)).collect();
        d.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some("phyxel step"),
            layout: Some(layout),
            module,
            entry_point: Some("main"),
            compilation_options: wgpu::PipelineCompilationOptions { constants: &constants, ..Default::default() },
            cache: None,
        })
    }

    fn rebuild_group(&mut self) {
        self.rebind_reactions = true;
        self.group0 = Self::state_group(
            &self.gpu.device,
            &self.layout0,
            &self.params,
            &self.model,
            &self.heights,
            &self.rest,
            &self.marker_buf,
            &self.status,
        );
    }

    pub fn gpu(&self) -> &Arc<Gpu> {
        &self.gpu
    }

    /// The buffer holding the heights and where z[n] starts in it (floats):
    /// what the renderer draws from, without a copy.
    pub fn heights_buffer(&self) -> (&wgpu::Buffer, u32) {
        (&self.heights, ((self.step % 3) as usize * self.n) as u32)
    }

    /// This step's markers (already in `self.markers`) as words: records,
    /// then per-tile offsets, then per-tile lists of record indices in id order.
    fn pack_markers(&mut self) -> (u32, u32) {
        let c = &self.coef;
        let ms = self.markers.as_slice();
        let base = self.words.len() as u32;
        for m in ms {
            self.words.extend([
                m.p[0].to_bits(),
                m.p[1].to_bits(),
                m.p[2].to_bits(),
                m.radius.to_bits(),
                m.km.to_bits(),
                m.zm.to_bits(),
                (1.0 / m.flattening).to_bits(),
                m.dz().to_bits(),
            ]);
        }
        let [tx, ty] = self.tiles;
        let nt = (tx * ty) as usize;
        // count, then fill: a CSR of marker indices per tile (the counts'
        // buffer is kept between steps, and turns into the fill cursors)
        let mut count = std::mem::take(&mut self.tile_count);
        count.clear();
        count.resize(nt + 1, 0);
        // the tiles a marker's footprint overlaps
        let tiles_of = |k: usize| {
            let m = &ms[k];
            let cols = c.calibration.columns_within(m.p[0], m.radius);
            let rows = c.calibration.rows_within(m.p[1], m.radius);
            let (ti, tj) = if cols.is_empty() || rows.is_empty() {
                (0..0, 0..0)
            } else {
                (
                    cols.start as u32 / TILE..(cols.end as u32 - 1) / TILE + 1,
                    rows.start as u32 / TILE..(rows.end as u32 - 1) / TILE + 1,
                )
            };
            tj.flat_map(move |j| ti.clone().map(move |i| (j * tx + i) as usize))
        };
        // every tile's list in the order all kernels sum the markers in
        let mut order = std::mem::take(&mut self.order);
        self.markers.summation_order(&c.calibration, &mut order);
        for k in 0..ms.len() {
            for t in tiles_of(k) {
                count[t + 1] += 1;
            }
        }
        for t in 0..nt {
            count[t + 1] += count[t];
        }
        let tile_base = self.words.len() as u32;
        let lists = tile_base + nt as u32 + 1;
        self.words.extend(count.iter().map(|c| lists + c));
        let start = self.words.len();
        self.words.resize(start + count[nt] as usize, 0);
        for &k in &order {
            for t in tiles_of(k as usize) {
                self.words[start + count[t] as usize] = k;
                count[t] += 1;
            }
        }
        self.tile_count = count;
        self.order = order;
        (base, tile_base)
    }

    /// Encode and submit one batch of steps (≤ MAX_BATCH), then read the status word.
    fn batch(&mut self, frames: &[&[Marker]]) -> Result<(), SimulationError> {
        self.words.clear();
        self.infos.clear();
        let n = self.n as u32;
        let mut react = None;
        for (s, f) in frames.iter().enumerate() {
            self.markers.update(f, &self.coef);
            let (marker_base, tile_base) = self.pack_markers();
            let k = self.step + s as u64;
            let info = StepInfo {
                z_cur: (k % 3) as u32 * n,
                z_prev: ((k + 2) % 3) as u32 * n,
                z_next: ((k + 1) % 3) as u32 * n,
                l_cur: (k % 2) as u32 * n,
                l_next: ((k + 1) % 2) as u32 * n,
                marker_base,
                tile_base,
                step: (k + 1) as u32,
            };
            if self.reactions_on && s + 1 == frames.len() {
                let count = self.markers.len() as u32;
                // after the last step: its new heights are the state the batch ends in
                react = Some(ReactionInfo { z_cur: info.z_next, z_prev: info.z_cur, marker_base, count });
            }
            self.infos.extend_from_slice(bytemuck::bytes_of(&info));
            self.infos.resize((s + 1) * self.step_stride as usize, 0);
        }
        let bytes = (self.words.len() * 4) as u64;
        if bytes > self.marker_buf.size() {
            self.marker_buf = self.gpu.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("markers"),
                size: bytes.next_power_of_two(),
                usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
            self.rebuild_group();
        }
        let d = &self.gpu.device;
        let q = &self.gpu.queue;
        if !self.words.is_empty() {
            q.write_buffer(&self.marker_buf, 0, bytemuck::cast_slice(&self.words));
        }
        q.write_buffer(&self.step_info, 0, &self.infos);
        if let (Some(info), Some(pass)) = (react, self.reaction.as_mut()) {
            let ms = self.markers.as_slice();
            pass.prepare(
                d,
                q,
                &self.coef,
                ms,
                info,
                &self.params,
                &self.heights,
                &self.marker_buf,
                self.rebind_reactions,
            );
            self.rebind_reactions = false;
        }
        let reaction = self.reaction.as_deref().filter(|_| react.is_some());
        let mut enc = d.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("phyxel steps") });
        {
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some("phyxel steps"),
                timestamp_writes: None,
            });
            pass.set_pipeline(&self.pipeline);
            pass.set_bind_group(0, &self.group0, &[]);
            for s in 0..frames.len() {
                pass.set_bind_group(1, &self.group1, &[(s as u64 * self.step_stride) as u32]);
                pass.dispatch_workgroups(self.tiles[0], self.tiles[1], 1);
            }
            if let Some(r) = reaction {
                r.encode(&mut pass);
            }
        }
        enc.copy_buffer_to_buffer(&self.status, 0, &self.status_read, 0, 16);
        if let Some(r) = reaction {
            r.copy_out(&mut enc);
        }
        q.submit([enc.finish()]);
        let status = self.read_status(reaction);
        if let Some(r) = reaction {
            r.read(&self.coef, &mut self.felt);
        }
        if status[0] != 0 {
            // the failed step is status[0]; the state before it is intact
            let failed = status[0] as u64;
            self.step = failed - 1;
            q.write_buffer(&self.status, 0, &[0u8; 16]);
            let p = status[1] as usize;
            let w = self.coef.width();
            return Err(SimulationError { step: failed, i: p % w, j: p / w, value: f32::from_bits(status[2]) });
        }
        self.step += frames.len() as u64;
        Ok(())
    }

    /// The status word (and the reactions' results mapped in the same wait).
    fn read_status(&self, reaction: Option<&ReactionPass>) -> [u32; 4] {
        let slice = self.status_read.slice(..);
        slice.map_async(wgpu::MapMode::Read, |_| {});
        if let Some(r) = reaction {
            r.map();
        }
        let _ = self.gpu.device.poll(wgpu::PollType::wait_indefinitely());
        let v = match slice.get_mapped_range() {
            Ok(data) => {
                let w: &[u32] = bytemuck::cast_slice(&data);
                [w[0], w[1], w[2], w[3]]
            }
            Err(e) => {
                tracing::error!("cannot read the GPU's status word: {e}");
                [0; 4]
            }
        };
        self.status_read.unmap();
        v
    }

    /// Read `len` floats at float offset `at` of a state buffer.
    fn read(&self, buf: &wgpu::Buffer, at: usize, out: &mut Vec<f32>) {
        let d = &self.gpu.device;
        let bytes = (self.n * 4) as u64;
        let staging = d.create_buffer(&wgpu::BufferDescriptor {
            label: Some("readback"),
            size: bytes,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let mut enc = d.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("readback") });
        enc.copy_buffer_to_buffer(buf, (at * 4) as u64, &staging, 0, bytes);
        self.gpu.queue.submit([enc.finish()]);
        let slice = staging.slice(..);
        slice.map_async(wgpu::MapMode::Read, |_| {});
        let _ = d.poll(wgpu::PollType::wait_indefinitely());
        out.clear();
        match slice.get_mapped_range() {
            Ok(data) => out.extend_from_slice(bytemuck::cast_slice(&data)),
            Err(e) => tracing::error!("cannot read the GPU's state back: {e}"),
        }
        staging.unmap();
    }
}

impl Backend for GpuSimulation {
    fn coefficients(&self) -> &Coefficients {
        &self.coef
    }

    fn set_coefficients(&mut self, coef: Coefficients) -> Result<(), GridMismatch> {
        if coef.width() != self.coef.width() || coef.height() != self.coef.height() {
            return Err(GridMismatch {
                old: [self.coef.width(), self.coef.height()],
                new: [coef.width(), coef.height()],
            });
        }
        let (params, data) = model_data(&coef);
        if params.branches() != self.specialised {
            // a change of law, form or edge: the pipeline of those branches
            self.pipeline = Self::pipeline(&self.gpu.device, &self.module, &self.pipeline_layout, &params);
            self.specialised = params.branches();
        }
        let q = &self.gpu.queue;
        q.write_buffer(&self.params, 0, bytemuck::bytes_of(&params));
        if (data.len() * 4) as u64 > self.model.size() {
            self.model = self.gpu.device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("model"),
                contents: bytemuck::cast_slice(&data),
                usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
            });
            self.rebuild_group();
        } else {
            q.write_buffer(&self.model, 0, bytemuck::cast_slice(&data));
        }
        self.coef = coef;
        Ok(())
    }

    fn set_markers(&mut self, markers: &[Marker]) {
        // markers are taken per step in `step_many`; a lone `set_markers` is the next step's
        self.pending = Some(markers.to_vec());
    }

    fn step(&mut self) -> Result<(), SimulationError> {
        let m = self.pending.take().unwrap_or_else(|| self.last_input.clone());
        self.last_input.clone_from(&m);
        self.batch(&[&m])
    }

    fn step_many(&mut self, frames: &[&[Marker]]) -> Result<(), SimulationError> {
        for chunk in frames.chunks(MAX_BATCH) {
            self.batch(chunk)?;
        }
        if let Some(last) = frames.last() {
            self.last_input = last.to_vec();
        }
        self.pending = None;
        Ok(())
    }

    fn finish(&self) {
        let _ = self.gpu.device.poll(wgpu::PollType::wait_indefinitely());
    }

    fn steps_done(&self) -> u64 {
        self.step
    }

    fn read_heights(&self, out: &mut Vec<f32>) {
        self.read(&self.heights, (self.step % 3) as usize * self.n, out);
    }

    fn read_rest_lengths(&self, out: &mut Vec<f32>) {
        if self.coef.ground.law == GroundLaw::Plastic {
            self.read(&self.rest, (self.step % 2) as usize * self.n, out);
        } else {
            out.clear();
            out.resize(self.n, self.coef.ground.rest_length);
        }
    }

    fn read_velocity(&self, out: &mut Vec<f32>) {
        let mut prev = Vec::new();
        self.read(&self.heights, (self.step % 3) as usize * self.n, out);
        self.read(&self.heights, ((self.step + 2) % 3) as usize * self.n, &mut prev);
        out.iter_mut().zip(&prev).for_each(|(z, p)| *z -= p);
    }

    fn set_heights(&mut self, z: &[f32]) -> Result<(), phyxel::simulation::FieldMismatch> {
        if z.len() != self.n {
            return Err(phyxel::simulation::FieldMismatch { expected: self.n, got: z.len() });
        }
        // z[n] and z[n−1], where the next step reads them
        let q = &self.gpu.queue;
        for slot in [self.step % 3, (self.step + 2) % 3] {
            q.write_buffer(&self.heights, (slot as usize * self.n * 4) as u64, bytemuck::cast_slice(z));
        }
        Ok(())
    }

    fn reset(&mut self) {
        let start = self.coef.starting_heights();
        let q = &self.gpu.queue;
        q.write_buffer(&self.heights, 0, bytemuck::cast_slice(&start.repeat(3)));
        q.write_buffer(&self.rest, 0, bytemuck::cast_slice(&self.coef.starting_rest_lengths().repeat(2)));
        q.write_buffer(&self.status, 0, &[0u8; 16]);
        self.step = 0;
        self.markers.clear();
        self.pending = None;
        self.last_input.clear();
        self.felt.clear();
    }

    fn describe(&self) -> String {
        format!("gpu ({})", self.gpu.describe())
    }

    fn set_reactions(&mut self, on: bool) {
        if on && self.reaction.is_none() {
            self.reaction = Some(Box::new(ReactionPass::new(&self.gpu.device)));
            self.rebind_reactions = true;
        }
        self.reactions_on = on;
        // turned on again: what the last step felt stays (as on the CPU)
        if !on {
            self.felt.clear();
        }
    }

    fn reactions(&self) -> &[Reaction] {
        &self.felt
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::layout::{assert_same, rust_layout, wgsl};

    /// The flag bits, edge codes and pipeline-constant names are written in
    /// Rust and again in step.wgsl: the shader's own values (naga's reading)
    /// are Rust's, and every upper-case constant of the shader is in the table.
    #[test]
    fn the_shader_constants_are_the_rust_ones() {
        let src = STEP_SHADER;
        let module = naga::front::wgsl::parse_str(src).unwrap_or_else(|e| panic!("{}", e.emit_to_string(src)));
        let mut in_shader = std::collections::BTreeMap::new();
        for (_, c) in module.constants.iter() {
            if let (Some(name), naga::Expression::Literal(naga::Literal::U32(v))) =
                (&c.name, &module.global_expressions[c.init])
            {
                in_shader.insert(name.clone(), *v);
            }
        }
        for (name, v) in super::params::SHADER_CONSTANTS {
            assert_eq!(in_shader.get(*name), Some(v), "{name}: the shader's value (left) against Rust's");
        }
        let shared: Vec<&str> = super::params::SHADER_CONSTANTS.iter().map(|c| c.0).collect();
        // common.wgsl's own (shared by the reaction pass) are not the step's
        let common = include_str!("common.wgsl");
        let in_common = |n: &str| common.contains(&format!("const {n}:"));
        for name in in_shader.keys().filter(|n| !in_common(n)) {
            assert!(
                shared.contains(&name.as_str()),
                "step.wgsl's `{name}` has no Rust counterpart in SHADER_CONSTANTS"
            );
        }
        let overrides: Vec<String> = module.overrides.iter().filter_map(|(_, o)| o.name.clone()).collect();
        assert_eq!(overrides, super::params::BRANCH_NAMES, "the pipeline constants, in Params::branches' order");
    }

    #[test]
    fn the_uniforms_have_one_layout_in_rust_and_wgsl() {
        let src = STEP_SHADER;
        let params = rust_layout!(Params;
            width, height, links, flags, edge, tiles_x, n, q_max, k0, z0, l0, threshold, recovery, kn, zn,
            slope, origin_x, origin_y, pitch_x, pitch_y, plane, q_lo, q_step, q_inv, off_links, off_k0,
            off_z0, off_threshold, off_mobile, off_wk, off_wz, grouped, grouped_axis, grouped_diagonal,
            grouped_min_width, _pad5);
        assert_same(params, wgsl(src, "Params"), "Params");
        let info = rust_layout!(StepInfo; z_cur, z_prev, z_next, l_cur, l_next, marker_base, tile_base, step);
        assert_same(info, wgsl(src, "StepInfo"), "StepInfo");
    }

    #[test]
    fn a_model_past_the_adapter_is_refused_naming_need_and_limit() {
        let limits = wgpu::Limits { max_buffer_size: 1 << 20, ..wgpu::Limits::default() };
        let e = check_size(&limits, "test adapter", false, [512, 512], 1024).unwrap_err().to_string();
        assert!(e.contains("512×512") && e.contains("heights need 3.0 MiB") && e.contains("allows 1.0 MiB"), "{e}");
        assert!(check_size(&limits, "test adapter", false, [128, 128], 1024).is_ok());
        let e = check_size(&wgpu::Limits::default(), "llvmpipe", true, [60_000, 60_000], 0);
        // 60,000² phyxels need 86 GB; this machine's memory is checked if it can be read
        if phyxel::model::available_memory().is_some_and(|a| a < 80 << 30) {
            let e = e.unwrap_err().to_string();
            assert!(e.contains("GPU memory") || e.contains("one buffer"), "{e}");
        }
    }
}
