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
    /// resolution (a quarter of the pixels) and shown scaled; what goes to a
    /// file (a screenshot, a video frame) is drawn apart, at full resolution.
    software: bool,
    /// The renderer of file pictures, when the view's own is not full size.
    file: Option<Renderer>,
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
            file: None,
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

    /// Screen pixels per picture pixel: 2 on a software renderer, else 1.
    pub fn reduction(&self) -> u32 {
        if self.software {
            2
        } else {
            1
        }
    }

    /// The size of a file picture (a screenshot, a video) for a panel of
    /// `px` pixels: every pixel, in steps of 16, whatever the view draws.
    pub fn file_size(px: [u32; 2]) -> [u32; 2] {
        [px[0].clamp(16, 8192) / 16 * 16, px[1].clamp(16, 8192) / 16 * 16]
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
        paint(r, frame, coef, &look);
        self.texture
    }

    /// `frame` drawn at `size` pixels ([`View::file_size`]) in `look` (its
    /// window for that size) and read back, for a file: always full
    /// resolution, the view's own picture when that is what it drew.
    pub fn picture_for_file(
        &mut self,
        frame: &Snapshot,
        coef: &Coefficients,
        size: [u32; 2],
        look: &Look,
    ) -> Option<image::RgbaImage> {
        let look = phyxel_session::AutoRange::from_range(frame.auto_range).apply(look);
        let grid = [coef.width(), coef.height()];
        if frame.deformation.as_ref().is_some_and(|u| u.len() != grid[0] * grid[1]) {
            return None; // a frame of the previous grid
        }
        if !self.software && self.size == size && self.grid == grid {
            if let (Some(r), Some((steps, ..))) = (self.renderer.as_mut(), &self.drawn) {
                if *steps == frame.steps {
                    return Some(r.read_picture());
                }
            }
        }
        let fresh = self.file.as_ref().is_none_or(|r| r.size() != size || r.grid() != grid);
        if fresh {
            self.file = Some(Renderer::for_model(self.gpu.clone(), coef, size));
        }
        let r = self.file.as_mut()?;
        if !fresh {
            r.set_solid(coef.fields.mobile.as_deref());
        }
        paint(r, frame, coef, &look);
        Some(r.read_picture())
    }

    /// Let the file renderer go (the recording ended).
    pub fn drop_file_renderer(&mut self) {
        self.file = None;
    }

    pub fn size(&self) -> [u32; 2] {
        self.size
    }
}

/// Draw `frame` with `r`: the overlay's markers, then the field from the
/// GPU's heights buffer or the CPU's deformation.
fn paint(r: &mut Renderer, frame: &Snapshot, coef: &Coefficients, look: &Look) {
    if look.overlay {
        r.set_overlay_markers(&frame.markers, coef);
    }
    match (&frame.heights, &frame.deformation) {
        (Some((buf, off)), _) => r.draw_buffer(buf, *off, frame.rest_length, look),
        (None, Some(u)) => r.draw_field(u, look),
        (None, None) => {}
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gpu() -> Option<Arc<Gpu>> {
        match Gpu::new(phyxel_gpu::AdapterChoice::Any) {
            Ok(g) => Some(g),
            Err(e) if std::env::var("PHYXEL_REQUIRE_GPU").is_ok_and(|v| v == "1") => {
                panic!("PHYXEL_REQUIRE_GPU=1 but {e}")
            }
            Err(e) => {
                eprintln!("NOTICE: skipped: {e}");
                None
            }
        }
    }

    /// A screenshot or a video frame has every pixel of the panel, even where
    /// the screen's picture is drawn at half resolution (a software renderer).
    #[test]
    fn a_file_picture_is_full_resolution() {
        let Some(gpu) = gpu() else { return };
        let software = gpu.is_software();
        let mut view = View::new(gpu);
        let panel = [640, 480];
        let shown = view.picture_size(panel);
        assert_eq!(shown, if software { [320, 240] } else { [640, 480] });
        let (m, o) = phyxel::model::presets::resolve("ripples").unwrap();
        let coef = Coefficients::new(&m.resized(32, 24), &o).unwrap();
        let mut u = vec![0.0f32; 32 * 24];
        u[12 * 32 + 16] = -0.01;
        let frame = Snapshot {
            steps: 1,
            time: 0.001,
            deformation: Some(Arc::new(u)),
            heights: None,
            rest_length: coef.ground.rest_length,
            markers: Vec::new(),
            auto_range: Some(0.01),
            steps_per_s: 0.0,
            step_ms: 0.0,
            backend: "cpu".into(),
            failure: None,
            notice: None,
            heights_written: 0,
            markers_written: 0,
            outputs: Vec::new(),
            probe: None,
            heard: None,
        };
        let size = View::file_size(panel);
        let look = Look { range: 0.01, ..Look::default() };
        let img = view.picture_for_file(&frame, &coef, size, &look).unwrap();
        assert_eq!(img.dimensions(), (640, 480), "the file has the panel's every pixel");
        // the dent is in it, not a blank picture
        let (lo, hi) = img.pixels().fold((255u8, 0u8), |(lo, hi), p| (lo.min(p[0]), hi.max(p[0])));
        assert!(hi > lo + 40, "a flat picture: red in {lo}..{hi}");
    }
}
