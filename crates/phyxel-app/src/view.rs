//! The rendering pass inside the window: phyxel-gpu's renderer draws the
//! newest frame into its picture on the app's own wgpu device (from the
//! simulation's heights buffer with the GPU backend, from one upload with the
//! CPU one), and egui shows that texture as it is — no copy back to the CPU
//! except for a screenshot or a video frame.

use std::sync::Arc;

use phyxel::Coefficients;
use phyxel_gpu::render::{Look, Renderer};
use phyxel_gpu::Gpu;

use crate::engine::Snapshot;

pub struct View {
    gpu: Arc<Gpu>,
    renderer: Option<Renderer>,
    texture: Option<egui::TextureId>,
    grid: [usize; 2],
    size: [u32; 2],
    /// The solid mask the renderer has (a new preset may bring another on the same grid).
    mask: Option<Vec<f32>>,
}

impl View {
    pub fn new(gpu: Arc<Gpu>) -> View {
        View { gpu, renderer: None, texture: None, grid: [0, 0], size: [0, 0], mask: None }
    }

    /// Draw `frame` at `size` pixels (rounded to steps of 16, so that a
    /// resize does not rebuild the renderer every pixel) and return the texture to show.
    pub fn draw(
        &mut self,
        rs: &egui_wgpu::RenderState,
        frame: &Snapshot,
        coef: &Coefficients,
        size: [u32; 2],
        look: &Look,
    ) -> Option<egui::TextureId> {
        let size = [size[0].clamp(16, 8192) / 16 * 16, size[1].clamp(16, 8192) / 16 * 16];
        let grid = [coef.width(), coef.height()];
        let n = grid[0] * grid[1];
        if frame.deformation.as_ref().is_some_and(|u| u.len() != n) {
            return self.texture; // a frame of the previous grid, until the new one arrives
        }
        if self.renderer.is_none() || self.grid != grid || self.size != size {
            let mut r = Renderer::new(self.gpu.clone(), grid, size);
            r.set_solid(coef.fields.mobile.as_deref());
            self.mask.clone_from(&coef.fields.mobile);
            let view = r.picture_view();
            let mut egui_r = rs.renderer.write();
            self.texture = Some(match self.texture {
                Some(id) => {
                    egui_r.update_egui_texture_from_wgpu_texture(&rs.device, &view, wgpu::FilterMode::Linear, id);
                    id
                }
                None => egui_r.register_native_texture(&rs.device, &view, wgpu::FilterMode::Linear),
            });
            self.renderer = Some(r);
            self.grid = grid;
            self.size = size;
        }
        let r = self.renderer.as_mut()?;
        if self.mask != coef.fields.mobile {
            r.set_solid(coef.fields.mobile.as_deref());
            self.mask.clone_from(&coef.fields.mobile);
        }
        // the automatic range is the session's (docs/gpu.md#the-renderer)
        let look = phyxel_session::AutoRange::from_range(frame.auto_range).apply(look);
        if look.overlay {
            r.set_overlay_markers(&frame.markers, coef);
        }
        match (&frame.heights, &frame.deformation) {
            (Some((buf, off)), _) => r.draw_buffer(buf, *off, frame.rest_length, &look),
            (None, Some(u)) => r.draw_field(u, &look),
            (None, None) => {}
        }
        self.texture
    }

    /// The picture last drawn, read back (a screenshot, a video frame).
    pub fn picture(&mut self) -> Option<image::RgbaImage> {
        self.renderer.as_mut().map(|r| r.read_picture())
    }

    pub fn size(&self) -> [u32; 2] {
        self.size
    }
}
