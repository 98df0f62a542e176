// Bump map (docs/gpu.md#the-renderer): normals from central differences of u, a movable
// directional light, ambient + diffuse + specular (Blinn–Phong) over a base
// colour, or over an image (the renderer's background) when `base.w` > 1.

// (the image is images.wgsl's background)

@fragment
fn fs_main(in: VsOut) -> @location(0) vec4<f32> {
    let g = grid_pos(in.pos.xy);
    let n = normal_at(g);
    let l = normalize(V.light.xyz);
    let h = normalize(l + vec3<f32>(0.0, 0.0, 1.0));
    let diffuse = max(dot(n, l), 0.0);
    let specular = pow(max(dot(n, h), 0.0), V.shininess) * 0.5;
    var albedo = V.base.rgb;
    if (SWITCH.base.w > 1.0) {
        albedo = sample_image(BACKGROUND, in.pos.xy / vec2<f32>(V.view_w, V.view_h));
    }
    let c = albedo * (V.ambient + (1.0 - V.ambient) * diffuse) + vec3<f32>(specular);
    return vec4<f32>(shore(g, clamp(c, vec3<f32>(0.0), vec3<f32>(1.0))), 1.0);
}
