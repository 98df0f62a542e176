//! The simulation pass of a volume on the GPU: `volume/step.wgsl` driven by
//! the same [`VolumeCoefficients`] as the CPU volume kernels
//! (docs/model.md#volumes-the-3d-dpcm). The block stays on the GPU (three
//! displacement slots in rotation, two of plastic rest); each step uploads
//! only its markers, in summation order; many steps go in one submission;
//! nothing is read back but a 16-byte status word per submission, unless
//! the state or what the markers feel is asked for.

use std::cell::OnceCell;
use std::sync::Arc;

use phyxel::markers::Marker;
use phyxel::model::GroundLaw;
use phyxel::simulation::{FieldMismatch, MarkerSet};
use phyxel::volume::{state, VolumeBackend, VolumeCoefficients, VolumeError, VolumeReaction, VolumeState};
use wgpu::util::DeviceExt;

use crate::device::{Gpu, GpuError};
use crate::simulation::{status_readback, step_infos, MAX_BATCH};

mod params;
use params::{model_data, StepInfo, BRANCH_NAMES};

/// The volume step shader, as compiled: the lattice's wrap, then the step.
const STEP_SHADER: &str = concat!(include_str!("../wrap.wgsl"), "\n", include_str!("step.wgsl"));

/// Phyxels of a workgroup along x, y and z (step.wgsl's `@workgroup_size`).
pub const WORKGROUP: [u32; 3] = [16, 4, 4];

/// A volume of phyxels on a GPU.
pub struct GpuVolume {
    gpu: Arc<Gpu>,
    coef: VolumeCoefficients,
    markers: MarkerSet,
    step: u64,
    /// Phyxels, and the components stepped (3, or 1 for pins).
    n: usize,
    comps: usize,
    pipeline: wgpu::ComputePipeline,
    layout0: wgpu::BindGroupLayout,
    params: wgpu::Buffer,
    model: wgpu::Buffer,
    /// u at three steps, `(slot·C + c)·n + p`.
    state: wgpu::Buffer,
    /// L at two steps, the same layout.
    rest: wgpu::Buffer,
    marker_buf: wgpu::Buffer,
    status: wgpu::Buffer,
    status_read: wgpu::Buffer,
    step_info: wgpu::Buffer,
    step_stride: u64,
    group0: wgpu::BindGroup,
    group1: wgpu::BindGroup,
    records: Vec<f32>,
    order: Vec<u32>,
    infos: Vec<u8>,
    /// The state read back, once asked for after a step (the CPU kernels'
    /// own type, so every reader of a volume reads one thing).
    mirror: OnceCell<VolumeState>,
    reactions_on: bool,
    felt: Vec<VolumeReaction>,
}

impl GpuVolume {
    pub fn new(gpu: Arc<Gpu>, coef: VolumeCoefficients) -> Result<GpuVolume, GpuError> {
        let d = &gpu.device;
        let (params, data, branches) = model_data(&coef);
        let comps = VolumeState::components(&coef).len();
        let n = coef.len();
        check_size(&gpu, &coef, comps, 4 * data.len() as u64)?;
        let module = d.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("phyxel volume step"),
            source: wgpu::ShaderSource::Wgsl(STEP_SHADER.into()),
        });
        let entry = |binding: u32, ty: wgpu::BufferBindingType, dynamic: bool| wgpu::BindGroupLayoutEntry {
            binding,
            visibility: wgpu::ShaderStages::COMPUTE,
            ty: wgpu::BindingType::Buffer { ty, has_dynamic_offset: dynamic, min_binding_size: None },
            count: None,
        };
        let storage =
            |binding: u32, read_only: bool| entry(binding, wgpu::BufferBindingType::Storage { read_only }, false);
        let layout0 = d.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("phyxel volume state"),
            entries: &[
                entry(0, wgpu::BufferBindingType::Uniform, false),
                storage(1, true),
                storage(2, false),
                storage(3, false),
                storage(4, true),
                storage(5, false),
            ],
        });
        let layout1 = d.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("phyxel volume step info"),
            entries: &[entry(0, wgpu::BufferBindingType::Storage { read_only: true }, true)],
        });
        let pipeline_layout = d.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("phyxel volume step"),
            bind_group_layouts: &[Some(&layout0), Some(&layout1)],
            immediate_size: 0,
        });
        // what the shader branches on is compiled in (see GpuSimulation::pipeline)
        let constants: Vec<(&str, f64)> = BRANCH_NAMES.iter().zip(branches).map(|(k, v)| (*k, v as f64)).collect();
        let pipeline = d.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some("phyxel volume step"),
            layout: Some(&pipeline_layout),
            module: &module,
            entry_point: Some("main"),
            compilation_options: wgpu::PipelineCompilationOptions { constants: &constants, ..Default::default() },
            cache: None,
        });
        let init = |label: &str, contents: &[u8], usage: wgpu::BufferUsages| {
            d.create_buffer_init(&wgpu::util::BufferInitDescriptor { label: Some(label), contents, usage })
        };
        let copy = wgpu::BufferUsages::COPY_SRC | wgpu::BufferUsages::COPY_DST;
        let storage_use = wgpu::BufferUsages::STORAGE | copy;
        let params_buf = init("volume params", bytemuck::bytes_of(&params), wgpu::BufferUsages::UNIFORM | copy);
        let model = init("volume model", bytemuck::cast_slice(&data), storage_use);
        let at_rest = VolumeState::at_rest(&coef);
        let state = init("volume displacements", bytemuck::cast_slice(&slots(&at_rest.u, 3)), storage_use);
        let rest = init("volume plastic rest", bytemuck::cast_slice(&slots(&at_rest.l, 2)), storage_use);
        let marker_buf = init("volume markers", &[0u8; 1024], storage_use);
        let status = init("volume status", &[0u8; 16], storage_use);
        let status_read = status_readback(d, "volume status readback");
        let (step_info, step_stride, group1) =
            step_infos(&gpu, &layout1, std::mem::size_of::<StepInfo>() as u64, "volume step info");
        let group0 = state_group(d, &layout0, [&params_buf, &model, &state, &rest, &marker_buf, &status]);
        Ok(GpuVolume {
            gpu: gpu.clone(),
            markers: MarkerSet::new(),
            step: 0,
            n,
            comps,
            pipeline,
            layout0,
            params: params_buf,
            model,
            state,
            rest,
            marker_buf,
            status,
            status_read,
            step_info,
            step_stride,
            group0,
            group1,
            records: Vec::new(),
            order: Vec::new(),
            infos: Vec::new(),
            mirror: OnceCell::new(),
            reactions_on: false,
            felt: Vec::new(),
            coef,
        })
    }

    pub fn gpu(&self) -> &Arc<Gpu> {
        &self.gpu
    }

    /// The buffer of displacements and where u[n] starts in it (floats;
    /// component c lies c·n further): what a renderer reads in place.
    pub fn displacement_buffer(&self) -> (&wgpu::Buffer, u32) {
        (&self.state, ((self.step % 3) as usize * self.comps * self.n) as u32)
    }

    /// This step's markers (already in `self.markers`) as records in
    /// summation order; returns the first record's float offset.
    fn pack_markers(&mut self) -> u32 {
        let base = self.records.len() as u32;
        self.markers.summation_order(&self.coef.layer.calibration, &mut self.order);
        let ms = self.markers.as_slice();
        for &o in &self.order {
            let m = &ms[o as usize];
            self.records.extend([
                m.p[0],
                m.p[1],
                m.p[2],
                m.radius,
                m.km,
                m.zm,
                1.0 / m.flattening,
                m.p[0] - m.prev[0],
                m.p[1] - m.prev[1],
                m.p[2] - m.prev[2],
                0.0,
                0.0,
            ]);
        }
        base
    }

    /// Encode and submit one batch of steps (≤ MAX_BATCH), each with its
    /// frame of markers, then read the status word. No frames: one step
    /// with the markers as they were set.
    fn batch(&mut self, frames: &[&[Marker]]) -> Result<(), VolumeError> {
        self.records.clear();
        self.infos.clear();
        self.mirror = OnceCell::new();
        let block = (self.comps * self.n) as u32;
        let steps = frames.len().max(1);
        for s in 0..steps {
            if let Some(f) = frames.get(s) {
                self.markers.update(f, &self.coef.layer);
            }
            let marker_base = self.pack_markers();
            let k = self.step + s as u64;
            let info = StepInfo {
                u_cur: (k % 3) as u32 * block,
                u_prev: ((k + 2) % 3) as u32 * block,
                u_next: ((k + 1) % 3) as u32 * block,
                l_cur: (k % 2) as u32 * block,
                l_next: ((k + 1) % 2) as u32 * block,
                marker_base,
                marker_count: self.markers.len() as u32,
                step: (k + 1) as u32,
            };
            self.infos.extend_from_slice(bytemuck::bytes_of(&info));
            self.infos.resize((s + 1) * self.step_stride as usize, 0);
        }
        let bytes = (self.records.len() * 4) as u64;
        if bytes > self.marker_buf.size() {
            self.marker_buf = self.gpu.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("volume markers"),
                size: bytes.next_power_of_two(),
                usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
            self.group0 = state_group(
                &self.gpu.device,
                &self.layout0,
                [&self.params, &self.model, &self.state, &self.rest, &self.marker_buf, &self.status],
            );
        }
        let (d, q) = (&self.gpu.device, &self.gpu.queue);
        if !self.records.is_empty() {
            q.write_buffer(&self.marker_buf, 0, bytemuck::cast_slice(&self.records));
        }
        q.write_buffer(&self.step_info, 0, &self.infos);
        let c = &self.coef;
        let groups = [
            (c.width() as u32).div_ceil(WORKGROUP[0]),
            (c.height() as u32).div_ceil(WORKGROUP[1]),
            (c.depth as u32).div_ceil(WORKGROUP[2]),
        ];
        let mut enc = d.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("volume steps") });
        {
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some("volume steps"),
                timestamp_writes: None,
            });
            pass.set_pipeline(&self.pipeline);
            pass.set_bind_group(0, &self.group0, &[]);
            for s in 0..steps {
                pass.set_bind_group(1, &self.group1, &[(s as u64 * self.step_stride) as u32]);
                pass.dispatch_workgroups(groups[0], groups[1], groups[2]);
            }
        }
        enc.copy_buffer_to_buffer(&self.status, 0, &self.status_read, 0, 16);
        q.submit([enc.finish()]);
        let status = read_words(d, &self.status_read);
        if status[0] != 0 {
            // the failed step is status[0]; the state before it is intact
            let failed = status[0] as u64;
            self.step = failed - 1;
            q.write_buffer(&self.status, 0, &[0u8; 16]);
            let p = status[1] as usize;
            let (w, h) = (c.width(), c.height());
            return Err(VolumeError {
                step: failed,
                i: p % w,
                j: (p / w) % h,
                k: p / (w * h),
                value: f32::from_bits(status[2]),
            });
        }
        self.step += steps as u64;
        if self.reactions_on {
            // what the markers feel, from the state read back (the CPU kernels' sum)
            let mut felt = std::mem::take(&mut self.felt);
            state::reactions(&self.coef, self.state(), &mut felt);
            self.felt = felt;
        }
        Ok(())
    }

    /// `len` floats at float offset `at` of a buffer.
    fn read(&self, buf: &wgpu::Buffer, at: usize, len: usize) -> Vec<f32> {
        let d = &self.gpu.device;
        let bytes = (len * 4) as u64;
        let staging = d.create_buffer(&wgpu::BufferDescriptor {
            label: Some("volume readback"),
            size: bytes.max(4),
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let mut enc = d.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("volume readback") });
        enc.copy_buffer_to_buffer(buf, (at * 4) as u64, &staging, 0, bytes);
        self.gpu.queue.submit([enc.finish()]);
        let slice = staging.slice(..);
        slice.map_async(wgpu::MapMode::Read, |_| {});
        let _ = d.poll(wgpu::PollType::wait_indefinitely());
        let out = match slice.get_mapped_range() {
            Ok(data) => bytemuck::cast_slice::<u8, f32>(&data)[..len].to_vec(),
            Err(e) => {
                tracing::error!("cannot read the GPU's volume back: {e}");
                vec![0.0; len]
            }
        };
        staging.unmap();
        out
    }

    /// The state as the CPU kernels keep it, read back.
    fn read_state(&self) -> VolumeState {
        let c = &self.coef;
        let mut s = VolumeState::at_rest(c);
        let block = self.comps * self.n;
        let cur = self.read(&self.state, (self.step % 3) as usize * block, block);
        let prev = self.read(&self.state, ((self.step + 2) % 3) as usize * block, block);
        let plastic = c.layer.ground.law == GroundLaw::Plastic;
        let rest = plastic.then(|| self.read(&self.rest, (self.step % 2) as usize * block, block));
        for (x, a) in VolumeState::components(c).enumerate() {
            let part = x * self.n..(x + 1) * self.n;
            s.u[a].copy_from_slice(&cur[part.clone()]);
            s.up[a].copy_from_slice(&prev[part.clone()]);
            if let Some(r) = &rest {
                s.l[a].copy_from_slice(&r[part]);
            }
        }
        s.step = self.step;
        s.markers = self.markers.clone();
        s.measure_reach(c);
        s
    }

    /// Write displacements `u` (the components stepped) into a slot.
    fn upload(&self, buf: &wgpu::Buffer, slot: u64, u: &[Vec<f32>; 3]) {
        let block = self.comps * self.n;
        let mut flat = Vec::with_capacity(block);
        for a in VolumeState::components(&self.coef) {
            flat.extend_from_slice(&u[a]);
        }
        self.gpu.queue.write_buffer(buf, slot * (block * 4) as u64, bytemuck::cast_slice(&flat));
    }
}

/// Three (or two) slots of the stepped components of a field, for a buffer's first contents.
fn slots(f: &[Vec<f32>; 3], count: usize) -> Vec<f32> {
    let mut out = Vec::new();
    for _ in 0..count {
        for v in f.iter().filter(|v| !v.is_empty()) {
            out.extend_from_slice(v);
        }
    }
    out
}

fn state_group(d: &wgpu::Device, layout: &wgpu::BindGroupLayout, buffers: [&wgpu::Buffer; 6]) -> wgpu::BindGroup {
    let entries: Vec<wgpu::BindGroupEntry> = buffers
        .iter()
        .enumerate()
        .map(|(k, b)| wgpu::BindGroupEntry { binding: k as u32, resource: b.as_entire_binding() })
        .collect();
    d.create_bind_group(&wgpu::BindGroupDescriptor { label: Some("phyxel volume state"), layout, entries: &entries })
}

/// The four status words, mapped.
fn read_words(d: &wgpu::Device, buf: &wgpu::Buffer) -> [u32; 4] {
    let slice = buf.slice(..);
    slice.map_async(wgpu::MapMode::Read, |_| {});
    let _ = d.poll(wgpu::PollType::wait_indefinitely());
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
    buf.unmap();
    v
}

/// Refuse, before allocating, a volume the adapter cannot hold: each
/// buffer within its largest binding, and on a software adapter (whose
/// memory is the host's) all of them within the memory available.
fn check_size(gpu: &Gpu, c: &VolumeCoefficients, comps: usize, model_bytes: u64) -> Result<(), GpuError> {
    let n = c.len() as u64;
    let human = phyxel::model::human_bytes;
    let max = gpu.limits.max_storage_buffer_binding_size.min(gpu.limits.max_buffer_size);
    let size = format!("{}×{}×{} phyxels", c.width(), c.height(), c.depth);
    let state = 3 * 4 * comps as u64 * n;
    let rest = 2 * 4 * comps as u64 * n;
    for (what, bytes) in [("displacements", state), ("plastic rest", rest), ("model", model_bytes)] {
        if bytes > max {
            return Err(GpuError::TooLarge(format!(
                "{size}: its {what} need {} in one buffer, the adapter `{}` allows {}",
                human(bytes),
                gpu.info.name,
                human(max)
            )));
        }
    }
    if gpu.is_software() {
        if let Some(available) = phyxel::model::available_memory() {
            let total = state + rest + model_bytes;
            if total > available {
                return Err(GpuError::TooLarge(format!(
                    "{size} need {} of GPU memory, and the software adapter `{}` has the host's {} available",
                    human(total),
                    gpu.info.name,
                    human(available)
                )));
            }
        }
    }
    Ok(())
}

impl VolumeBackend for GpuVolume {
    fn as_any(&self) -> &dyn std::any::Any {
        self
    }

    fn coefficients(&self) -> &VolumeCoefficients {
        &self.coef
    }

    fn set_markers(&mut self, markers: &[Marker]) {
        self.markers.update(markers, &self.coef.layer);
    }

    fn step(&mut self) -> Result<(), VolumeError> {
        self.batch(&[])
    }

    fn step_many(&mut self, frames: &[&[Marker]]) -> Result<(), VolumeError> {
        for chunk in frames.chunks(MAX_BATCH) {
            self.batch(chunk)?;
        }
        Ok(())
    }

    fn steps_done(&self) -> u64 {
        self.step
    }

    fn state(&self) -> &VolumeState {
        self.mirror.get_or_init(|| self.read_state())
    }

    fn reset(&mut self) {
        let at_rest = VolumeState::at_rest(&self.coef);
        let q = &self.gpu.queue;
        q.write_buffer(&self.state, 0, bytemuck::cast_slice(&slots(&at_rest.u, 3)));
        q.write_buffer(&self.rest, 0, bytemuck::cast_slice(&slots(&at_rest.l, 2)));
        q.write_buffer(&self.status, 0, &[0u8; 16]);
        self.step = 0;
        self.markers.clear();
        self.mirror = OnceCell::new();
        self.felt.clear();
    }

    fn set_displacement(&mut self, values: &[f32]) -> Result<(), FieldMismatch> {
        let mut s = VolumeState::at_rest(&self.coef);
        s.set_displacement(&self.coef, values)?;
        // u[n] and u[n−1], where the next step reads them
        for slot in [self.step % 3, (self.step + 2) % 3] {
            self.upload(&self.state, slot, &s.u);
        }
        self.mirror = OnceCell::new();
        Ok(())
    }

    fn describe(&self) -> String {
        format!("volume gpu ({})", self.gpu.describe())
    }

    fn set_reactions(&mut self, on: bool) {
        self.reactions_on = on;
        self.felt.clear();
    }

    fn reactions(&self) -> &[VolumeReaction] {
        &self.felt
    }
}

#[cfg(test)]
mod tests {
    use super::params::{Params, SHADER_CONSTANTS};
    use super::*;
    use crate::layout::{assert_same, rust_layout, wgsl};

    /// The flag bits, class bits, face codes and pipeline constants are
    /// written in Rust and again in step.wgsl: the shader's own values are
    /// Rust's, and every upper-case constant of the shader is in the table.
    #[test]
    fn the_volume_shader_constants_are_the_rust_ones() {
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
        for (name, v) in SHADER_CONSTANTS {
            assert_eq!(in_shader.get(*name), Some(v), "{name}: the shader's value (left) against Rust's");
        }
        for name in in_shader.keys().filter(|n| *n != "NEVER") {
            assert!(SHADER_CONSTANTS.iter().any(|c| c.0 == name), "step.wgsl's `{name}` has no Rust counterpart");
        }
        let overrides: Vec<String> = module.overrides.iter().filter_map(|(_, o)| o.name.clone()).collect();
        assert_eq!(overrides, BRANCH_NAMES, "the pipeline constants, in model_data's order");
        let size = module.entry_points[0].workgroup_size;
        assert_eq!(size, WORKGROUP, "the workgroup size");
    }

    #[test]
    fn the_volume_uniforms_have_one_layout_in_rust_and_wgsl() {
        let src = STEP_SHADER;
        let params = rust_layout!(Params;
            width, height, depth, n, layer_n, guard, _pad1, _pad2, k0, z0, l0, threshold, recovery, kn, zn,
            slope, origin_x, origin_y, pitch_x, pitch_y, plane, dz, w_axis, w_diagonal, w_vertical,
            w_vertical_edges, w_corners, _pad3, off_links, off_k0, off_z0, off_threshold, off_mobile, off_wk,
            off_wz, _pad4);
        assert_same(params, wgsl(src, "Params"), "volume Params");
        let info = rust_layout!(StepInfo;
            u_cur, u_prev, u_next, l_cur, l_next, marker_base, marker_count, step);
        assert_same(info, wgsl(src, "StepInfo"), "volume StepInfo");
    }
}
