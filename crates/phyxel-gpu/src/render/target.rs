//! Where a picture is drawn: the colour target (sampled as it is by the
//! app), the depth buffer of the mesh pass, and the read-back of a picture.

use std::sync::Arc;

use crate::device::Gpu;

pub(super) const FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8Unorm;
pub(super) const DEPTH: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;

pub(super) struct Target {
    gpu: Arc<Gpu>,
    pub(super) size: [u32; 2],
    texture: wgpu::Texture,
    /// The view every draw renders into (made once: a view per frame is a
    /// resource per frame for the driver to keep up with).
    pub(super) view: wgpu::TextureView,
    pub(super) depth: wgpu::TextureView,
    readback: wgpu::Buffer,
    row_bytes: u32,
}

impl Target {
    pub(super) fn new(gpu: Arc<Gpu>, size: [u32; 2]) -> Target {
        let d = &gpu.device;
        let extent = wgpu::Extent3d { width: size[0], height: size[1], depth_or_array_layers: 1 };
        let texture = d.create_texture(&wgpu::TextureDescriptor {
            label: Some("frame"),
            size: extent,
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
        let depth = d
            .create_texture(&wgpu::TextureDescriptor {
                label: Some("depth"),
                size: extent,
                mip_level_count: 1,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D2,
                format: DEPTH,
                usage: wgpu::TextureUsages::RENDER_ATTACHMENT,
                view_formats: &[],
            })
            .create_view(&Default::default());
        let row_bytes = (size[0] * 4).div_ceil(256) * 256;
        let readback = d.create_buffer(&wgpu::BufferDescriptor {
            label: Some("frame readback"),
            size: (row_bytes * size[1]) as u64,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let view = texture.create_view(&Default::default());
        Target { gpu, size, texture, view, depth, readback, row_bytes }
    }

    /// The picture drawn last, read back.
    pub(super) fn read(&mut self) -> image::RgbaImage {
        let d = &self.gpu.device;
        let mut enc = d.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("read picture") });
        enc.copy_texture_to_buffer(
            self.texture.as_image_copy(),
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
}
