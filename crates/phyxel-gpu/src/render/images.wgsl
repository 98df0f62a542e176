// The pictures the water and bump modes show through or on the surface
// (docs/gpu.md#the-renderer): two RGBA8 images in one storage buffer, read
// bilinearly with mirrored repeat. Buffers, not textures: measured on
// Mesa's lavapipe, texture reads here brought on its per-draw shader growth
// (see SWITCH in field.wgsl) on grids where buffer reads do not, and a
// render must run in constant memory.
//
// Layout in words: w0, h0, w1, h1, then image 0's w0·h0 pixels row by row
// (top row first), then image 1's.

@group(0) @binding(3) var<storage, read> images: array<u32>;

const BACKGROUND: u32 = 0u;
const REFLECTION: u32 = 1u;

// Mirrored repeat of texel index i over n texels: …, 1, 0 | 0, 1, …, n−1 | n−1, …
fn mirror(i: i32, n: i32) -> i32 {
    let p = 2 * n;
    let k = ((i % p) + p) % p;
    return select(k, p - 1 - k, k >= n);
}

fn texel(k: u32, i: i32, j: i32) -> vec3<f32> {
    let w = i32(images[2u * k]);
    let h = i32(images[2u * k + 1u]);
    var start = 4u;
    if (k == 1u) {
        start = 4u + images[0] * images[1];
    }
    let x = mirror(i, w);
    let y = mirror(j, h);
    return unpack4x8unorm(images[start + u32(y * w + x)]).rgb;
}

// Image k at uv ∈ [0, 1]² (v down), bilinear between texel centres.
fn sample_image(k: u32, uv: vec2<f32>) -> vec3<f32> {
    let size = vec2<f32>(f32(images[2u * k]), f32(images[2u * k + 1u]));
    let p = uv * size - vec2<f32>(0.5);
    let f = fract(p);
    let i = vec2<i32>(floor(p));
    let top = mix(texel(k, i.x, i.y), texel(k, i.x + 1, i.y), f.x);
    let bottom = mix(texel(k, i.x, i.y + 1), texel(k, i.x + 1, i.y + 1), f.x);
    return mix(top, bottom, f.y);
}
