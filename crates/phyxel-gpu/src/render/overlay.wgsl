// Overlay (docs/gpu.md#the-renderer, the calibration view): markers as shaded spheres of
// their radius R, the grid's outline and its axes (x red, y green, from
// the origin corner), blended over a 2D mode.

struct OverlayMarker {
    // grid position (phyxels, fractional) and radius R in phyxels
    i: f32,
    j: f32,
    r: f32,
    _pad: f32,
};

@group(0) @binding(7) var<storage, read> marks: array<OverlayMarker>;

@fragment
fn fs_overlay(in: VsOut) -> @location(0) vec4<f32> {
    let g = grid_pos(in.pos.xy);
    // phyxels per pixel, to draw lines of constant width
    let px = 1.0 / pixels_per_phyxel();
    let l = normalize(V.light.xyz);
    var out = vec4<f32>(0.0);
    for (var k = 0u; k < arrayLength(&marks); k = k + 1u) {
        let m = marks[k];
        if (m.r <= 0.0) {
            continue;
        }
        let d = (g - vec2<f32>(m.i, m.j)) / m.r;
        let d2 = dot(d, d);
        if (d2 < 1.0) {
            let n = vec3<f32>(d.x, d.y, sqrt(1.0 - d2));
            let shade = 0.35 + 0.65 * max(dot(n, l), 0.0) + pow(max(n.z, 0.0), 40.0) * 0.3;
            out = vec4<f32>(vec3<f32>(0.92, 0.36, 0.22) * shade, 0.85);
        }
    }
    // the outline of the grid, along its outer edge (1.5 pixels each side)
    let w = f32(V.grid_w) - 0.5;
    let h = f32(V.grid_h) - 0.5;
    let edge = min(min(g.x + 0.5, w - g.x), min(g.y + 0.5, h - g.y));
    // (selects, not branches, on what the view uniform gives: see field.wgsl's SWITCH)
    out = select(out, vec4<f32>(1.0, 1.0, 1.0, 0.9), abs(edge) < 1.5 * px);
    // the axes from the origin corner, a fifth of the grid long
    let ox = g.x + 0.5;
    let oy = g.y + 0.5;
    out = select(out, vec4<f32>(0.9, 0.15, 0.15, 1.0), abs(oy) < 3.0 * px && ox < 0.2 * f32(V.grid_w) && ox > 0.0);
    out = select(out, vec4<f32>(0.2, 0.85, 0.25, 1.0), abs(ox) < 3.0 * px && oy < 0.2 * f32(V.grid_h) && oy > 0.0);
    return out;
}
