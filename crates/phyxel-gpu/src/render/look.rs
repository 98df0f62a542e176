//! What a picture shows and where: the look (method, palette, range, light,
//! camera) and the mapping between the picture and the grid.

use phyxel::output::ColorMap;

use super::RenderMode;

/// Which part of the grid a 2D picture shows: the grid position at the
/// picture's centre and the scale, in picture pixels per phyxel (a view
/// zoomed and panned). Off the grid the picture shows a plain backdrop.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Window {
    pub centre: [f32; 2],
    pub scale: f32,
}

/// Where the grid lands in a picture — the mapping `field.wgsl`'s
/// `grid_pos` draws with, here for whoever maps a pointer onto the grid or
/// a phyxel onto the screen. Without a [`Window`] the grid covers the
/// picture, centred, its aspect kept, north up (a video crops a grid of
/// another shape, never stretches it); with one, the window says where.
/// Grid coordinates are in phyxels, phyxel (i, j)'s centre at (i, j).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PictureMap {
    /// The picture's size (any unit: pixels, points).
    pub picture: [f32; 2],
    pub grid: [usize; 2],
    pub window: Option<Window>,
}

impl PictureMap {
    pub fn new(picture: [f32; 2], grid: [usize; 2]) -> PictureMap {
        PictureMap { picture, grid, window: None }
    }

    pub fn with_window(self, window: Option<Window>) -> PictureMap {
        PictureMap { window, ..self }
    }

    /// Picture units per phyxel.
    pub fn scale(&self) -> f32 {
        match self.window {
            Some(w) => w.scale,
            None => (self.picture[0] / self.grid[0] as f32).max(self.picture[1] / self.grid[1] as f32),
        }
    }

    /// The grid position at the picture's centre.
    pub fn centre(&self) -> [f32; 2] {
        match self.window {
            Some(w) => w.centre,
            None => [0.5 * self.grid[0] as f32 - 0.5, 0.5 * self.grid[1] as f32 - 0.5],
        }
    }

    /// The grid position under a point of the picture (from its top-left corner).
    pub fn grid_at(&self, p: [f32; 2]) -> [f32; 2] {
        let (s, c) = (self.scale(), self.centre());
        [(p[0] - 0.5 * self.picture[0]) / s + c[0], (0.5 * self.picture[1] - p[1]) / s + c[1]]
    }

    /// The point of the picture a grid position is drawn at.
    pub fn picture_at(&self, g: [f32; 2]) -> [f32; 2] {
        let (s, c) = (self.scale(), self.centre());
        [(g[0] - c[0]) * s + 0.5 * self.picture[0], 0.5 * self.picture[1] - (g[1] - c[1]) * s]
    }
}

/// The colours of the colour-map mode.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Palette {
    Named(ColorMap),
    /// A straight axis from the lowest to the highest deformation (white → black is Alexeïeff's pinscreen).
    Axis([u8; 3], [u8; 3]),
}

impl Palette {
    /// The colour at `x` ∈ [0, 1] (low to high deformation), as the shader's table has it.
    pub fn rgb(self, x: f32) -> [u8; 3] {
        let x = x.clamp(0.0, 1.0);
        match self {
            Palette::Named(m) => m.rgb(x),
            Palette::Axis(lo, hi) => {
                let m = |a: u8, b: u8| (a as f32 + (b as f32 - a as f32) * x + 0.5) as u8;
                [m(lo[0], hi[0]), m(lo[1], hi[1]), m(lo[2], hi[2])]
            }
        }
    }

    pub(super) fn table(self) -> [u32; 256] {
        let mut t = [0u32; 256];
        for (k, e) in t.iter_mut().enumerate() {
            let [r, g, b] = self.rgb(k as f32 / 255.0);
            *e = r as u32 | (g as u32) << 8 | (b as u32) << 16 | 255 << 24;
        }
        t
    }
}

/// Everything a frame's look depends on.
#[derive(Debug, Clone, PartialEq)]
pub struct Look {
    pub mode: RenderMode,
    pub palette: Palette,
    /// u is shown over ±range (world units).
    pub range: f32,
    /// The 3×3 combination kernel (row by row, bottom row first), if any.
    pub kernel: Option<[f32; 9]>,
    /// Bump and water: direction towards the light, base colour (the water's
    /// tint), slope exaggeration, ambient share, shininess.
    pub light: [f32; 3],
    pub base: [f32; 3],
    /// Bump: light the background image (see [`Renderer::set_water_images`]) instead of the base colour.
    pub base_image: bool,
    pub relief: f32,
    pub ambient: f32,
    pub shininess: f32,
    /// Displacement: the orbit camera `[yaw°, pitch°, distance]` (distance in
    /// half-diagonals of the surface) and the height of u = ±range, as a
    /// fraction of the surface's half-width.
    pub camera: [f32; 3],
    /// Displacement: where the camera looks, as a fraction of the surface's
    /// half-size from its centre (pan).
    pub target: [f32; 2],
    pub height: f32,
    /// Draw the overlay (markers set by [`Renderer::set_overlay`], the grid's
    /// outline and axes) over a 2D mode.
    pub overlay: bool,
    /// 2D modes: the part of the grid shown (zoom and pan); `None`, the
    /// grid covers the picture.
    pub window: Option<Window>,
}

impl Default for Look {
    fn default() -> Self {
        Look {
            mode: RenderMode::Colormap,
            palette: Palette::Named(ColorMap::Pinscreen),
            range: 1.0,
            kernel: None,
            light: [-0.5, 0.6, 0.8],
            base: [0.82, 0.74, 0.60],
            base_image: false,
            relief: 4.0,
            ambient: 0.25,
            shininess: 40.0,
            camera: [-30.0, 35.0, 2.4],
            target: [0.0, 0.0],
            height: 0.12,
            overlay: false,
            window: None,
        }
    }
}

impl Look {
    /// The look a model's preview hints ask for, over the defaults: its
    /// method (with that method's own tint and relief), colour map, range
    /// (0: automatic), light, camera and overlay. Every front end starts here.
    pub fn for_preview(p: &phyxel::model::Preview) -> Look {
        let mut look = Look {
            palette: Palette::Named(p.colormap.unwrap_or_default()),
            range: p.range.unwrap_or(0.0),
            overlay: p.overlay,
            ..Look::default()
        };
        look.set_mode(p.mode.unwrap_or_default());
        if let Some(l) = p.light {
            look.light = l;
        }
        if let Some(c) = p.camera {
            look.camera = c;
        }
        look
    }

    /// Another method, with its own base colour and relief (the water is
    /// tinted and its slopes exaggerated more than a bump map's).
    pub fn set_mode(&mut self, mode: RenderMode) {
        let d = Look::default();
        self.mode = mode;
        (self.base, self.relief) = match mode {
            RenderMode::Water => ([0.78, 0.88, 0.92], 6.0),
            _ => (d.base, d.relief),
        };
    }
}
