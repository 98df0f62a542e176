// Shared by the 2D rendering passes: a full-screen triangle and the
// deformation field u = z − L0 sampled from the heights buffer, through the
// optional 3×3 combination kernel (docs/gpu.md#the-renderer), bilinearly, north up.

struct View {
    grid_w: u32,
    grid_h: u32,
    offset: u32,      // where z[n] starts in `heights` (floats)
    use_kernel: u32,
    view_w: f32,
    view_h: f32,
    l0: f32,
    range: f32,       // u is shown over ±range
    kernel0: vec4<f32>,
    kernel1: vec4<f32>,
    kernel2: f32,
    relief: f32,      // bump: slope exaggeration (per ±range)
    shininess: f32,
    ambient: f32,
    light: vec4<f32>, // direction towards the light (xyz)
    base: vec4<f32>,  // bump: base colour (rgb)
    solid: vec4<u32>, // x: 1 when `mobile` holds the solid mask
    window: vec4<f32>,// xy: the grid position at the picture's centre, z: pixels per phyxel (0: cover)
};

@group(0) @binding(0) var<uniform> V: View;
// The same buffer, read as storage where a branch depends on it: Mesa's
// lavapipe inlines uniforms that branches read into a new shader at every
// draw and keeps each one (~3 MB a frame), so no branch reads `V`.
@group(0) @binding(9) var<storage, read> SWITCH: View;
@group(0) @binding(1) var<storage, read> heights: array<f32>;
@group(0) @binding(2) var<storage, read> lut: array<u32, 256>;
// 1 for a mobile phyxel, 0 for a solid one (the model's mask), when V.solid.x
@group(0) @binding(8) var<storage, read> mobile: array<f32>;

struct VsOut {
    @builtin(position) pos: vec4<f32>,
};

@vertex
fn vs_main(@builtin(vertex_index) k: u32) -> VsOut {
    // one triangle covering the screen
    let x = f32((k << 1u) & 2u) * 2.0 - 1.0;
    let y = f32(k & 2u) * 2.0 - 1.0;
    var o: VsOut;
    o.pos = vec4<f32>(x, y, 0.0, 1.0);
    return o;
}

fn raw(i: i32, j: i32) -> f32 {
    let ii = clamp(i, 0, i32(V.grid_w) - 1);
    let jj = clamp(j, 0, i32(V.grid_h) - 1);
    return heights[V.offset + u32(jj) * V.grid_w + u32(ii)] - V.l0;
}

fn weight(k: u32) -> f32 {
    if (k < 4u) { return V.kernel0[k]; }
    if (k < 8u) { return V.kernel1[k - 4u]; }
    return V.kernel2;
}

// u at phyxel (i, j), after the kernel when there is one
fn u_at(i: i32, j: i32) -> f32 {
    if (SWITCH.use_kernel == 0u) {
        return raw(i, j);
    }
    var s = 0.0;
    for (var b = -1; b <= 1; b = b + 1) {
        for (var a = -1; a <= 1; a = a + 1) {
            s = s + weight(u32((b + 1) * 3 + (a + 1))) * raw(i + a, j + b);
        }
    }
    return s;
}

// pixels per phyxel: without a window the grid covers the picture, centred,
// its aspect kept (a square grid in a 16:9 video loses its top and bottom,
// never its shape); a window (the app's zoom and pan) says it. The mapping
// is PictureMap's in look.rs. (selects, not branches: see SWITCH above)
fn pixels_per_phyxel() -> f32 {
    let cover = max(V.view_w / f32(V.grid_w), V.view_h / f32(V.grid_h));
    return select(cover, V.window.z, V.window.z > 0.0);
}

// the grid position at the picture's centre
fn view_centre() -> vec2<f32> {
    let middle = vec2<f32>(0.5 * f32(V.grid_w) - 0.5, 0.5 * f32(V.grid_h) - 0.5);
    return select(middle, V.window.xy, vec2<bool>(V.window.z > 0.0));
}

// the grid position (in phyxels, fractional) under a pixel, north up
fn grid_pos(frag: vec2<f32>) -> vec2<f32> {
    let s = pixels_per_phyxel();
    let c = view_centre();
    return vec2<f32>((frag.x - 0.5 * V.view_w) / s + c.x, (0.5 * V.view_h - frag.y) / s + c.y);
}

// beyond the grid's outer edges (only a window shows any)
fn off_grid(g: vec2<f32>) -> bool {
    return g.x < -0.5 || g.y < -0.5 || g.x > f32(V.grid_w) - 0.5 || g.y > f32(V.grid_h) - 0.5;
}

// what a picture shows off the grid: the app's own background
const BACKDROP: vec3<f32> = vec3<f32>(0.07, 0.07, 0.08);

fn bilinear(g: vec2<f32>, di: i32, dj: i32) -> f32 {
    let i = i32(floor(g.x));
    let j = i32(floor(g.y));
    let f = g - floor(g);
    let a = u_at(i + di, j + dj);
    let b = u_at(i + 1 + di, j + dj);
    let c = u_at(i + di, j + 1 + dj);
    let d = u_at(i + 1 + di, j + 1 + dj);
    return mix(mix(a, b, f.x), mix(c, d, f.x), f.y);
}

fn unpack(c: u32) -> vec4<f32> {
    return vec4<f32>(f32(c & 255u), f32((c >> 8u) & 255u), f32((c >> 16u) & 255u), 255.0) / 255.0;
}

// The surface normal under grid position g: central differences of u,
// exaggerated by `relief` per ±range (bump and water).
fn normal_at(g: vec2<f32>) -> vec3<f32> {
    let dx = (bilinear(g, 1, 0) - bilinear(g, -1, 0)) * 0.5;
    let dy = (bilinear(g, 0, 1) - bilinear(g, 0, -1)) * 0.5;
    let k = V.relief / V.range;
    return normalize(vec3<f32>(-dx * k, -dy * k, 1.0));
}

fn mobile_at(i: i32, j: i32) -> f32 {
    let ii = clamp(i, 0, i32(V.grid_w) - 1);
    let jj = clamp(j, 0, i32(V.grid_h) - 1);
    return mobile[u32(jj) * V.grid_w + u32(ii)];
}

// Every 2D mode's last word on a pixel: the backdrop off the grid, rock on
// solid phyxels, else the mode's colour.
fn shore(g: vec2<f32>, c: vec3<f32>) -> vec3<f32> {
    return select(rock_over(g, c), BACKDROP, vec3<bool>(off_grid(g)));
}

// Solid phyxels (a coast, an island, a wall) drawn as rock: a sandy stone
// with a grain fixed to the grid, its edge smoothed bilinearly. Nothing
// changes without a mask.
fn rock_over(g: vec2<f32>, c: vec3<f32>) -> vec3<f32> {
    if (SWITCH.solid.x == 0u) {
        return c;
    }
    let i = i32(floor(g.x));
    let j = i32(floor(g.y));
    let f = g - floor(g);
    let m = mix(mix(mobile_at(i, j), mobile_at(i + 1, j), f.x), mix(mobile_at(i, j + 1), mobile_at(i + 1, j + 1), f.x), f.y);
    let land = smoothstep(0.65, 0.35, m);
    let h = fract(sin(dot(floor(g * 3.0), vec2<f32>(12.9898, 78.233))) * 43758.5453);
    let rock = vec3<f32>(0.70, 0.64, 0.52) * (0.85 + 0.15 * h);
    return mix(c, rock, land);
}
