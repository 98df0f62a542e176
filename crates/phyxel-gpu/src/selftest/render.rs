//! The renderer against its reference pictures (`tests/golden/`, built into
//! the binary so that `phyxel selftest --gpu` needs no source tree): a fixed
//! field drawn in each mode, compared within [`Tolerance::RENDER`].

use std::sync::Arc;

use phyxel::output::ColorMap;

use crate::golden::{Difference, Tolerance};
use crate::render::{Look, Palette, RenderMode, Renderer};
use crate::Gpu;

/// The field's grid and the pictures' size.
pub const GRID: [usize; 2] = [64, 48];
pub const PICTURE: [u32; 2] = [128, 96];

/// A dent (a marker's imprint) with a raised rim and a ring wave around it.
pub fn field() -> Vec<f32> {
    let (w, h) = (GRID[0], GRID[1]);
    let mut u = vec![0.0f32; w * h];
    for j in 0..h {
        for i in 0..w {
            let (x, y) = (i as f32 - 22.0, j as f32 - 26.0);
            let r = (x * x + y * y).sqrt();
            let dent = -(-(r / 5.0).powi(2)).exp();
            let ring = 0.3 * (r * 0.9).sin() * (-(r - 14.0).powi(2) / 30.0).exp();
            u[j * w + i] = dent + ring + 0.002 * i as f32;
        }
    }
    u
}

/// One look per mode, each with its reference picture's name and bytes.
pub fn references() -> Vec<(&'static str, Look, &'static [u8])> {
    let viridis = Palette::Named(ColorMap::Viridis);
    let colormap = Look { mode: RenderMode::Colormap, range: 1.0, palette: viridis, ..Look::default() };
    let bump = Look { mode: RenderMode::Bump, range: 1.0, ..Look::default() };
    let water = Look { mode: RenderMode::Water, range: 1.0, base: [0.78, 0.88, 0.92], relief: 6.0, ..Look::default() };
    let displacement = Look { mode: RenderMode::Displacement, range: 1.0, palette: viridis, ..Look::default() };
    let orbited = Look { camera: [60.0, 20.0, 2.0], height: 0.25, ..displacement.clone() };
    vec![
        ("colormap-viridis", colormap, include_bytes!("../../tests/golden/colormap-viridis.png")),
        ("bump", bump, include_bytes!("../../tests/golden/bump.png")),
        ("water", water, include_bytes!("../../tests/golden/water.png")),
        ("displacement", displacement, include_bytes!("../../tests/golden/displacement.png")),
        ("displacement-orbited", orbited, include_bytes!("../../tests/golden/displacement-orbited.png")),
    ]
}

/// Every mode of [`references`] drawn and compared with its picture.
pub fn renders_match(g: &Arc<Gpu>) -> Result<String, String> {
    let mut r = Renderer::new(g.clone(), GRID, PICTURE);
    let u = field();
    let mut worst = 0.0f64;
    let refs = references();
    for (name, look, png) in &refs {
        let img = r.render_field(&u, look);
        let reference = image::load_from_memory(png).map_err(|e| format!("{name}: {e}"))?.to_rgba8();
        if reference.dimensions() != img.dimensions() {
            return Err(format!("{name}: size {:?}, the reference's {:?}", img.dimensions(), reference.dimensions()));
        }
        let t = Tolerance::RENDER;
        let d = Difference::of(&reference, &img, t.channel);
        if !d.within(&t) {
            return Err(format!(
                "{name}: {} of {} pixels differ by more than {}, mean difference {:.2}",
                d.off, d.pixels, t.channel, d.mean
            ));
        }
        worst = worst.max(d.mean);
    }
    Ok(format!("{} modes match their references (largest mean difference {worst:.2} of 255)", refs.len()))
}
