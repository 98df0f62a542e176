// Displacement (docs/gpu.md#the-renderer): the grid as a lit 3D surface, one vertex per
// phyxel (or per `step` phyxels on large grids), seen by an orbit camera,
// coloured by the colour map and lit like the bump mode.

struct Camera {
    view_proj: mat4x4<f32>,
    eye: vec4<f32>,
    mesh_w: u32,
    mesh_h: u32,
    step: u32,
    _pad: u32,
    extent: vec2<f32>,   // the surface's half-size in x and y
    height: f32,         // world height of u = ±range
    _pad2: f32,
};

@group(0) @binding(6) var<uniform> C: Camera;

struct MeshOut {
    @builtin(position) pos: vec4<f32>,
    @location(0) normal: vec3<f32>,
    @location(1) world: vec3<f32>,
    @location(2) u: f32,
};

// u over a mesh cell: the mean of 3×3 samples half a mesh step apart, so
// that a vertex standing for step×step phyxels does not pick one phyxel's
// extreme (a dug grain) and raise a needle
fn cell_u(i: i32, j: i32) -> f32 {
    let h = i32(C.step) / 2;
    var sum = 0.0;
    for (var b = -1; b <= 1; b = b + 1) {
        for (var a = -1; a <= 1; a = a + 1) {
            sum = sum + u_at(i + a * h, j + b * h);
        }
    }
    return sum / 9.0;
}

// The surface's height: u within ±1.5 ranges (beyond the colour map's
// saturation a deeper dig would only stretch the mesh into spikes)
fn surface(i: i32, j: i32) -> f32 {
    return clamp(cell_u(i, j), -1.5 * V.range, 1.5 * V.range) / V.range * C.height;
}

@vertex
fn vs_mesh(@builtin(vertex_index) k: u32) -> MeshOut {
    let a = k % C.mesh_w;
    let b = k / C.mesh_w;
    let i = min(i32(a * C.step), i32(V.grid_w) - 1);
    let j = min(i32(b * C.step), i32(V.grid_h) - 1);
    let fx = f32(i) / f32(V.grid_w - 1u) * 2.0 - 1.0;
    let fy = f32(j) / f32(V.grid_h - 1u) * 2.0 - 1.0;
    let s = i32(C.step);
    let h = surface(i, j);
    // central differences over one mesh step, in world units
    let dx = (surface(i + s, j) - surface(i - s, j)) / (4.0 * f32(s) / f32(V.grid_w - 1u) * C.extent.x);
    let dy = (surface(i, j + s) - surface(i, j - s)) / (4.0 * f32(s) / f32(V.grid_h - 1u) * C.extent.y);
    let world = vec3<f32>(fx * C.extent.x, fy * C.extent.y, h);
    var o: MeshOut;
    o.pos = C.view_proj * vec4<f32>(world, 1.0);
    o.normal = normalize(vec3<f32>(-dx, -dy, 1.0));
    o.world = world;
    o.u = cell_u(i, j);
    return o;
}

@fragment
fn fs_mesh(in: MeshOut) -> @location(0) vec4<f32> {
    let t = clamp((in.u + V.range) / (2.0 * V.range), 0.0, 1.0);
    let albedo = unpack(lut[u32(round(t * 255.0))]).rgb;
    let n = normalize(in.normal);
    let l = normalize(V.light.xyz);
    let v = normalize(C.eye.xyz - in.world);
    let h = normalize(l + v);
    let diffuse = max(dot(n, l), 0.0);
    let specular = pow(max(dot(n, h), 0.0), V.shininess) * 0.3;
    let c = albedo * (V.ambient + (1.0 - V.ambient) * diffuse) + vec3<f32>(specular);
    return vec4<f32>(clamp(c, vec3<f32>(0.0), vec3<f32>(1.0)), 1.0);
}
