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
    /// On a software renderer the picture is drawn at half the panel's
    /// resolution (a quarter of the pixels) and shown scaled, unless a
    /// video wants every pixel (`full`).
    software: bool,
    pub full: bool,
    /// What the picture last drawn showed: a frame not newer, in the same
    /// look at the same size, is not drawn again.
    drawn: Option<Drawn>,
}

/// What a picture showed: the step, the markers, the look, the size, the model's time step and rest length.
type Drawn = (u64, usize, Look, [u32; 2], [u64; 2]);

impl View {
    pub fn new(gpu: Arc<Gpu>) -> View {
        let software = gpu.is_software();
        View {
            gpu,
            renderer: None,
            texture: None,
            grid: [0, 0],
            size: [0, 0],
            mask: None,
            software,
            full: false,
            drawn: None,
        }
    }

    /// The picture's size for a panel of `px` pixels: halved on a software
    /// renderer, rounded down to steps of 16 so that a resize does not
    /// rebuild the renderer every pixel.
    pub fn picture_size(&self, px: [u32; 2]) -> [u32; 2] {
        let k = self.reduction();
        [(px[0] / k).clamp(16, 8192) / 16 * 16, (px[1] / k).clamp(16, 8192) / 16 * 16]
    }

    /// Screen pixels per picture pixel: 2 on a software renderer (unless a video records), else 1.
    pub fn reduction(&self) -> u32 {
        if self.software && !self.full {
            2
        } else {
            1
        }
    }

    /// Draw `frame` at `size` pixels ([`View::picture_size`]) and return the texture to show.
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
            let r = Renderer::for_model(self.gpu.clone(), coef, size);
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
            self.drawn = None;
        }
        let r = self.renderer.as_mut()?;
        if self.mask != coef.fields.mobile {
            r.set_solid(coef.fields.mobile.as_deref());
            self.mask.clone_from(&coef.fields.mobile);
            self.drawn = None;
        }
        // the automatic range is the session's (docs/gpu.md#the-renderer)
        let look = phyxel_session::AutoRange::from_range(frame.auto_range).apply(look);
        // the display redraws far more often than a software renderer needs to
        let model = [coef.tech.to_bits(), frame.rest_length.to_bits() as u64];
        let what = (frame.steps, frame.markers.len(), look.clone(), size, model);
        if self.drawn.as_ref() == Some(&what) {
            return self.texture;
        }
        self.drawn = Some(what);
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
