// Colour map (docs/gpu.md#the-renderer): u over ±range through a 256-entry table (a named
// map, or a straight axis between two colours).

@fragment
fn fs_main(in: VsOut) -> @location(0) vec4<f32> {
    let g = grid_pos(in.pos.xy);
    let u = bilinear(g, 0, 0);
    let t = clamp((u + V.range) / (2.0 * V.range), 0.0, 1.0);
    return vec4<f32>(shore(g, unpack(lut[u32(round(t * 255.0))]).rgb), 1.0);
}
