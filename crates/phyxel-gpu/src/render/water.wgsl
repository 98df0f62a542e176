// Water (docs/gpu.md#the-renderer, the paper's §8.2 lake): the normals of the surface bend a
// background seen through it (refraction) and a sky seen in it
// (reflection), mixed by Schlick's Fresnel term.

// (images.wgsl holds both pictures.)

@fragment
fn fs_main(in: VsOut) -> @location(0) vec4<f32> {
    let g = grid_pos(in.pos.xy);
    let n = normal_at(g);
    // the bed and the sky are fixed to the grid (the picture may crop it), image rows going down
    let uv = vec2<f32>((g.x + 0.5) / f32(V.grid_w), 1.0 - (g.y + 0.5) / f32(V.grid_h));
    // screen y points down, the normal's y up
    let bend = vec2<f32>(n.x, -n.y);
    let below = sample_image(BACKGROUND, uv + bend * 0.06);
    let above = sample_image(REFLECTION, uv + bend * 0.25);
    let f0 = 0.04;
    let fresnel = f0 + (1.0 - f0) * pow(1.0 - max(n.z, 0.0), 5.0);
    // the light's glint on the crests
    let h = normalize(normalize(V.light.xyz) + vec3<f32>(0.0, 0.0, 1.0));
    let glint = pow(max(dot(n, h), 0.0), V.shininess * 4.0) * 0.6;
    let c = mix(below * V.base.rgb, above, clamp(fresnel * 6.0, 0.0, 1.0)) + vec3<f32>(glint);
    return vec4<f32>(shore(g, clamp(c, vec3<f32>(0.0), vec3<f32>(1.0))), 1.0);
}
