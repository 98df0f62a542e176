//! The pictures the water and bump modes sample (`images.wgsl`): what is
//! seen through the surface and in it, with built-in defaults.

use wgpu::util::DeviceExt;

use crate::device::Gpu;

/// A lake bed: sand with pebbles (the default background of the water mode).
pub fn default_background(size: u32) -> image::RgbaImage {
    image::RgbaImage::from_fn(size, size, |x, y| {
        let h = |a: u32, b: u32| {
            let mut v = (a.wrapping_mul(374_761_393) ^ b.wrapping_mul(668_265_263)).wrapping_mul(2_246_822_519);
            v ^= v >> 13;
            (v & 0xFFFF) as f32 / 65535.0
        };
        // pebbles: a cell noise of radius-varying discs
        let (cx, cy) = (x / 16, y / 16);
        let (px, py) = (cx * 16 + (h(cx, cy) * 10.0) as u32 + 3, cy * 16 + (h(cy, cx) * 10.0) as u32 + 3);
        let r2 = (x as f32 - px as f32).powi(2) + (y as f32 - py as f32).powi(2);
        let pebble = r2 < 4.0 + 12.0 * h(cx + 7, cy + 3);
        let grain = 0.92 + 0.08 * h(x, y);
        let c = if pebble { [0.64, 0.60, 0.52] } else { [0.78, 0.71, 0.56] };
        image::Rgba([(c[0] * grain * 255.0) as u8, (c[1] * grain * 255.0) as u8, (c[2] * grain * 255.0) as u8, 255])
    })
}

/// A sky: blue above, pale at the horizon, a few soft clouds (the default reflection).
pub fn default_sky(size: u32) -> image::RgbaImage {
    image::RgbaImage::from_fn(size, size, |x, y| {
        let t = y as f32 / size as f32;
        let base = [0.35 + 0.45 * t, 0.55 + 0.35 * t, 0.85 + 0.12 * t];
        let (fx, fy) = (x as f32 / size as f32 * std::f32::consts::TAU, t * std::f32::consts::TAU);
        let cloud = ((fx * 2.0).sin() * (fy * 3.0 + 1.0).sin() + (fx * 5.0 + 2.0).sin() * 0.5).max(0.0) * 0.6;
        let c = base.map(|v| (v + cloud * (1.0 - v)).min(1.0));
        image::Rgba([(c[0] * 255.0) as u8, (c[1] * 255.0) as u8, (c[2] * 255.0) as u8, 255])
    })
}

/// The background and the reflection in one storage buffer: their sizes,
/// then their pixels (images.wgsl's layout).
pub(super) fn buffer(gpu: &Gpu, background: &image::RgbaImage, reflection: &image::RgbaImage) -> wgpu::Buffer {
    let mut words: Vec<u32> = vec![background.width(), background.height(), reflection.width(), reflection.height()];
    for img in [background, reflection] {
        words.extend(img.pixels().map(|p| u32::from_le_bytes(p.0)));
    }
    gpu.device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some("water and bump images"),
        contents: bytemuck::cast_slice(&words),
        usage: wgpu::BufferUsages::STORAGE,
    })
}
