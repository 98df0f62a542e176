//! Pictures against reference pictures within a tolerance, as wgpu's own
//! examples test themselves: the renderer's tests and the app's screenshot
//! tests share this one comparator. `PHYXEL_UPDATE_GOLDEN=1` rewrites the
//! references; a picture that fails is saved beside its reference as
//! `NAME.actual.png`.

use std::path::Path;

/// How far a picture may stray from its reference.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tolerance {
    /// A pixel is "off" when a channel differs by more than this (0–255).
    pub channel: u32,
    /// The share of pixels that may be off.
    pub off_share: f64,
    /// The most the mean of each pixel's largest channel difference may be.
    pub mean: f64,
}

impl Tolerance {
    /// An offscreen render: the same shader and rasteriser give the same
    /// pixels but for rounding.
    pub const RENDER: Tolerance = Tolerance { channel: 3, off_share: 1.0 / 200.0, mean: 1.0 };
    /// A window's screenshot: fonts and the rasteriser are the same from run
    /// to run, the heads-up display's rates are not (a few hundred pixels of
    /// digits), nor is the exact moment a frame is read.
    pub const WINDOW: Tolerance = Tolerance { channel: 24, off_share: 1.0 / 50.0, mean: 3.0 };
}

/// How a picture compares with its reference.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Difference {
    /// Pixels off by more than the tolerance's channel difference.
    pub off: usize,
    pub pixels: usize,
    /// Mean of each pixel's largest channel difference.
    pub mean: f64,
}

impl Difference {
    pub fn of(reference: &image::RgbaImage, img: &image::RgbaImage, channel: u32) -> Difference {
        let (mut off, mut total) = (0usize, 0u64);
        for (a, b) in reference.pixels().zip(img.pixels()) {
            let d = (0..3).map(|c| (a[c] as i32 - b[c] as i32).unsigned_abs()).max().unwrap_or(0);
            total += d as u64;
            if d > channel {
                off += 1;
            }
        }
        let pixels = (img.width() * img.height()) as usize;
        Difference { off, pixels, mean: total as f64 / pixels.max(1) as f64 }
    }

    pub fn within(&self, t: &Tolerance) -> bool {
        self.off as f64 <= t.off_share * self.pixels as f64 && self.mean <= t.mean
    }
}

/// Compare `img` with the reference at `path`; `Err` says by how much, and
/// where the picture was saved. With `PHYXEL_UPDATE_GOLDEN=1`, write it as
/// the reference instead.
pub fn check(path: &Path, img: &image::RgbaImage, t: Tolerance) -> Result<(), String> {
    let name = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    if std::env::var("PHYXEL_UPDATE_GOLDEN").is_ok_and(|v| v == "1") {
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        }
        img.save(path).map_err(|e| format!("{}: {e}", path.display()))?;
        eprintln!("wrote {}", path.display());
        return Ok(());
    }
    let reference = image::open(path)
        .map_err(|e| format!("{}: {e} (PHYXEL_UPDATE_GOLDEN=1 writes it)", path.display()))?
        .to_rgba8();
    if reference.dimensions() != img.dimensions() {
        return Err(format!("{name}: size {:?}, the reference's {:?}", img.dimensions(), reference.dimensions()));
    }
    let d = Difference::of(&reference, img, t.channel);
    if d.within(&t) {
        return Ok(());
    }
    let failed = path.with_extension("actual.png");
    img.save(&failed).ok();
    Err(format!(
        "{name}: {} of {} pixels differ by more than {}, mean difference {:.2}; the image is in {}",
        d.off,
        d.pixels,
        t.channel,
        d.mean,
        failed.display()
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_few_off_pixels_pass_many_do_not() {
        let a = image::RgbaImage::from_pixel(20, 10, image::Rgba([100, 100, 100, 255]));
        let mut b = a.clone();
        b.put_pixel(0, 0, image::Rgba([200, 100, 100, 255]));
        let d = Difference::of(&a, &b, 3);
        assert_eq!((d.off, d.pixels), (1, 200));
        assert!(d.within(&Tolerance::RENDER), "1 of 200 off is RENDER's limit");
        b.put_pixel(1, 0, image::Rgba([200, 100, 100, 255]));
        let d = Difference::of(&a, &b, 3);
        assert!(!d.within(&Tolerance::RENDER), "2 of 200 are too many for a render");
        assert!(d.within(&Tolerance::WINDOW), "but not for a window (1/50, mean 1.0)");
    }
}
