//! The reaction pass (`reaction.wgsl`): what the markers of a submission's
//! last step feel in the state it ends in, dispatched after that step,
//! over each marker's footprint only. Its results come back with the status word,
//! in the same wait (16 bytes a marker).

use bytemuck::{Pod, Zeroable};
use phyxel::coefficients::Coefficients;
use phyxel::markers::ActiveMarker;
use phyxel::simulation::reaction::newtons_per_step_force;
use phyxel::simulation::Reaction;

use super::params::storage;

/// Markers per row of the dispatch grid (as `ROW` in the shader).
const ROW: u32 = 65535;

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable, Default)]
pub(super) struct ReactionInfo {
    pub z_cur: u32,
    pub z_prev: u32,
    pub marker_base: u32,
    pub count: u32,
}

pub(super) struct ReactionPass {
    pipeline: wgpu::ComputePipeline,
    layout: wgpu::BindGroupLayout,
    info: wgpu::Buffer,
    reach: wgpu::Buffer,
    felt: wgpu::Buffer,
    felt_read: wgpu::Buffer,
    group: Option<wgpu::BindGroup>,
    /// The footprints uploaded (4 words a marker) and the markers' ids.
    reaches: Vec<[u32; 4]>,
    ids: Vec<u32>,
    /// The markers of the pass encoded last (its results come back for them).
    count: usize,
}

impl ReactionPass {
    pub fn new(d: &wgpu::Device) -> ReactionPass {
        let module = d.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("phyxel reactions"),
            source: wgpu::ShaderSource::Wgsl(
                concat!(include_str!("common.wgsl"), "\n", include_str!("reaction.wgsl")).into(),
            ),
        });
        let uniform = wgpu::BindGroupLayoutEntry {
            binding: 0,
            visibility: wgpu::ShaderStages::COMPUTE,
            ty: wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Uniform,
                has_dynamic_offset: false,
                min_binding_size: None,
            },
            count: None,
        };
        let layout = d.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("phyxel reactions"),
            entries: &[
                uniform,
                storage(1, true),
                storage(2, true),
                storage(3, true),
                storage(4, true),
                storage(5, false),
            ],
        });
        let pipeline_layout = d.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("phyxel reactions"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let pipeline = d.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some("phyxel reactions"),
            layout: Some(&pipeline_layout),
            module: &module,
            entry_point: Some("main"),
            compilation_options: Default::default(),
            cache: None,
        });
        let info = d.create_buffer(&wgpu::BufferDescriptor {
            label: Some("reaction info"),
            size: std::mem::size_of::<ReactionInfo>() as u64,
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let (reach, felt, felt_read) = Self::buffers(d, 64);
        ReactionPass {
            pipeline,
            layout,
            info,
            reach,
            felt,
            felt_read,
            group: None,
            reaches: Vec::new(),
            ids: Vec::new(),
            count: 0,
        }
    }

    /// The per-marker buffers for `markers` markers.
    fn buffers(d: &wgpu::Device, markers: usize) -> (wgpu::Buffer, wgpu::Buffer, wgpu::Buffer) {
        let bytes = 16 * markers.max(1) as u64;
        let make = |label: &str, usage: wgpu::BufferUsages| {
            d.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: bytes,
                usage,
                mapped_at_creation: false,
            })
        };
        let copy = wgpu::BufferUsages::COPY_SRC | wgpu::BufferUsages::COPY_DST;
        (
            make("marker footprints", wgpu::BufferUsages::STORAGE | copy),
            make("marker reactions", wgpu::BufferUsages::STORAGE | copy),
            make("marker reactions readback", wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST),
        )
    }

    /// Upload what the pass needs for the step `info` over the markers
    /// `ms` (their records at `info.marker_base`); the bind group is made
    /// again when a buffer it names changed (`rebind`).
    #[allow(clippy::too_many_arguments)]
    pub fn prepare(
        &mut self,
        d: &wgpu::Device,
        q: &wgpu::Queue,
        coef: &Coefficients,
        ms: &[ActiveMarker],
        info: ReactionInfo,
        params: &wgpu::Buffer,
        heights: &wgpu::Buffer,
        markers: &wgpu::Buffer,
        rebind: bool,
    ) {
        let pl = &coef.calibration;
        self.reaches.clear();
        self.ids.clear();
        for m in ms {
            let (cols, rows) = (pl.columns_within(m.p[0], m.radius), pl.rows_within(m.p[1], m.radius));
            let r = if cols.is_empty() || rows.is_empty() {
                [0; 4]
            } else {
                [cols.start as u32, rows.start as u32, cols.len() as u32, rows.len() as u32]
            };
            self.reaches.push(r);
            self.ids.push(m.id);
        }
        self.count = ms.len();
        let mut rebind = rebind || self.group.is_none();
        if (16 * ms.len()) as u64 > self.reach.size() {
            (self.reach, self.felt, self.felt_read) = Self::buffers(d, ms.len().next_power_of_two());
            rebind = true;
        }
        if rebind {
            fn e(binding: u32, b: &wgpu::Buffer) -> wgpu::BindGroupEntry<'_> {
                wgpu::BindGroupEntry { binding, resource: b.as_entire_binding() }
            }
            self.group = Some(d.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("phyxel reactions"),
                layout: &self.layout,
                entries: &[
                    e(0, params),
                    e(1, heights),
                    e(2, markers),
                    e(3, &self.info),
                    e(4, &self.reach),
                    e(5, &self.felt),
                ],
            }));
        }
        q.write_buffer(&self.info, 0, bytemuck::bytes_of(&info));
        if !self.reaches.is_empty() {
            q.write_buffer(&self.reach, 0, bytemuck::cast_slice(&self.reaches));
        }
    }

    /// Dispatch the pass (its pipeline and group; the caller sets its own again after).
    pub fn encode(&self, pass: &mut wgpu::ComputePass) {
        let (Some(group), n) = (&self.group, self.count as u32) else { return };
        if n == 0 {
            return;
        }
        pass.set_pipeline(&self.pipeline);
        pass.set_bind_group(0, group, &[]);
        pass.dispatch_workgroups(n.min(ROW), n.div_ceil(ROW), 1);
    }

    /// Copy the results where they are read back (after the pass).
    pub fn copy_out(&self, enc: &mut wgpu::CommandEncoder) {
        if self.count > 0 {
            enc.copy_buffer_to_buffer(&self.felt, 0, &self.felt_read, 0, 16 * self.count as u64);
        }
    }

    /// Ask for the results' mapping (completed by the caller's wait).
    pub fn map(&self) {
        if self.count > 0 {
            self.felt_read.slice(..16 * self.count as u64).map_async(wgpu::MapMode::Read, |_| {});
        }
    }

    /// The results, once mapped, in newtons (`out` emptied first).
    pub fn read(&self, coef: &Coefficients, out: &mut Vec<Reaction>) {
        out.clear();
        if self.count == 0 {
            return;
        }
        let to_newtons = newtons_per_step_force(coef);
        let slice = self.felt_read.slice(..16 * self.count as u64);
        match slice.get_mapped_range() {
            Ok(data) => {
                let w: &[[u32; 4]] = bytemuck::cast_slice(&data);
                out.extend(w.iter().zip(&self.ids).map(|(v, &id)| Reaction {
                    id,
                    force: -f32::from_bits(v[0]) * to_newtons,
                    depth: f32::from_bits(v[1]),
                    contacts: v[2],
                }));
            }
            Err(e) => tracing::error!("cannot read the markers' reactions back: {e}"),
        }
        self.felt_read.unmap();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::layout::{assert_same, rust_layout, wgsl};

    #[test]
    fn the_reaction_info_has_one_layout_in_rust_and_wgsl() {
        let src = concat!(include_str!("common.wgsl"), "\n", include_str!("reaction.wgsl"));
        let info = rust_layout!(ReactionInfo; z_cur, z_prev, marker_base, count);
        assert_same(info, wgsl(src, "ReactionInfo"), "ReactionInfo");
    }
}
