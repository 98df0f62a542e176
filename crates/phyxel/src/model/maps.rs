//! Greyscale maps resampled onto the grid.
//!
//! Convention (also for every image phyxel writes): the image's top row is
//! the grid's last row (j = H − 1), so a picture looks upright with y up.

use std::path::Path;

/// Read a greyscale (or colour, converted to luma) image and resample it
/// bilinearly to `width × height` phyxels, values in [0, 1], row-major by j.
pub fn load_grey(path: &Path, width: usize, height: usize) -> Result<Vec<f32>, String> {
    let img = image::open(path).map_err(|e| format!("cannot read image {}: {e}", path.display()))?;
    let g = img.to_luma32f();
    Ok(resample(g.as_raw(), g.width() as usize, g.height() as usize, width, height))
}

/// The same from an encoded image in memory (the built-in presets' maps).
pub fn load_grey_bytes(bytes: &[u8], name: &str, width: usize, height: usize) -> Result<Vec<f32>, String> {
    let img = image::load_from_memory(bytes).map_err(|e| format!("cannot decode image {name}: {e}"))?;
    let g = img.to_luma32f();
    Ok(resample(g.as_raw(), g.width() as usize, g.height() as usize, width, height))
}

/// Bilinear resampling of a row-major image (top row first) onto a grid (j = 0 at the bottom).
pub fn resample(src: &[f32], sw: usize, sh: usize, width: usize, height: usize) -> Vec<f32> {
    let mut out = vec![0.0; width * height];
    for j in 0..height {
        // grid row j (from the bottom) samples image row from the top
        let v = ((height - 1 - j) as f32 + 0.5) / height as f32 * sh as f32 - 0.5;
        let y0 = v.floor().clamp(0.0, (sh - 1) as f32) as usize;
        let y1 = (y0 + 1).min(sh - 1);
        let fy = (v - y0 as f32).clamp(0.0, 1.0);
        for i in 0..width {
            let u = (i as f32 + 0.5) / width as f32 * sw as f32 - 0.5;
            let x0 = u.floor().clamp(0.0, (sw - 1) as f32) as usize;
            let x1 = (x0 + 1).min(sw - 1);
            let fx = (u - x0 as f32).clamp(0.0, 1.0);
            let a = src[y0 * sw + x0] * (1.0 - fx) + src[y0 * sw + x1] * fx;
            let b = src[y1 * sw + x0] * (1.0 - fx) + src[y1 * sw + x1] * fx;
            out[j * width + i] = a * (1.0 - fy) + b * fy;
        }
    }
    out
}
