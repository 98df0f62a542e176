// What both volume passes read (docs/gpu.md#drawing-a-volume): the camera, the
// density grid and the lattice, the look. A storage buffer, not a uniform:
// branches read it (see field.wgsl on Mesa's lavapipe).

struct Params {
    eye: vec4<f32>,
    fwd: vec4<f32>,
    right: vec4<f32>,   // w: the picture's aspect
    up: vec4<f32>,      // w: tan of half the field of view
    gorigin: vec4<f32>, // world position of density cell (0, 0, 0); w: the surface's density (½)
    pitch: vec4<f32>,   // cell size = the lattice's pitch; w: the channel's range
    lorigin: vec4<f32>, // world position of phyxel (0, 0, 0) at rest; w: L0
    light: vec4<f32>,   // towards the light; w: the ray-march's opacity per cell
    gdims: vec4<u32>,   // density cells across, up, deep; w: the mode (0 ray-march, 1 surface, 2 slice)
    ldims: vec4<u32>,   // phyxels W, H, D; w: components stored (3 free, 1 pins)
    misc: vec4<u32>,    // where u[n] starts in `u`; phyxels; the channel; samples along a ray
    slice: vec4<f32>,   // the slice's axis (0 x, 1 y, 2 z), its world coordinate, markers, the pad of the grid
    size: vec4<f32>,    // the picture's size in pixels
    marks: array<vec4<f32>, 16>, // the markers: world centre, radius
};

@group(0) @binding(0) var<storage, read> P: Params;
@group(0) @binding(1) var<storage, read> u: array<f32>;
