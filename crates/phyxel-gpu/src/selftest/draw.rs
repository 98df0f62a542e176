//! The random cases' stream of draws and the maps they write: one stream
//! per seed, so a failing case is replayed from its seed alone.

use std::path::Path;

/// The case's own stream of draws (a proptest seed picks it).
pub struct Draw(pub u64);

impl Draw {
    pub fn word(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [lo, hi).
    pub fn f(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * (self.word() >> 11) as f64 / (1u64 << 53) as f64
    }
    pub fn chance(&mut self, p: f64) -> bool {
        self.f(0.0, 1.0) < p
    }
    pub fn pick<'a, T>(&mut self, of: &'a [T]) -> &'a T {
        &of[(self.word() % of.len() as u64) as usize]
    }
    pub fn int(&mut self, lo: i64, hi: i64) -> i64 {
        lo + (self.word() % (hi - lo + 1) as u64) as i64
    }
}

/// A random greyscale map of the grid's size, written as `name.png` in `dir`.
pub fn write_map(d: &mut Draw, dir: &Path, name: &str, w: usize, h: usize, solid: bool) -> String {
    let (cx, cy, r) = (d.f(0.0, w as f64), d.f(0.0, h as f64), d.f(1.0, (w.max(h) as f64) / 2.0));
    let img = image::GrayImage::from_fn(w as u32, h as u32, |x, y| {
        let inside = ((x as f64 - cx).powi(2) + (y as f64 - cy).powi(2)).sqrt() < r;
        let g = if solid {
            // mostly mobile, a disc of rock
            if inside {
                0
            } else {
                255
            }
        } else {
            ((x * 37 + y * 91) % 256) as u8 / if inside { 2 } else { 1 }
        };
        image::Luma([g])
    });
    let file = format!("{name}.png");
    img.save(dir.join(&file)).unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
    file
}

/// A random case's `[maps]` entries for a `w × h` layer, their images
/// written into `dir`: a solid mask now and then, and each material map.
pub fn column_maps(d: &mut Draw, dir: &Path, w: usize, h: usize) -> String {
    let mut maps = String::new();
    if d.chance(0.25) {
        maps += &format!("mask = \"{}\"\n", write_map(d, dir, "mask", w, h, true));
    }
    for key in ["ground_stiffness", "ground_viscosity", "neighbour_stiffness", "threshold"] {
        if d.chance(0.2) {
            let file = write_map(d, dir, key, w, h, false);
            maps += &format!("{key} = {{ image = \"{file}\", low = {}, high = {} }}\n", d.f(0.0, 1.0), d.f(1.0, 2.0));
        }
    }
    maps
}
