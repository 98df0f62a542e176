// The density pass (docs/model.md#the-material-and-its-surface): every phyxel
// splatted at its displaced position into the 8 cells around it, trilinear
// weights in fixed point (1 = 65536) added with atomics, so that the sum is
// the same in any order, and the same as phyxel::volume::surface::density's.

@group(0) @binding(2) var<storage, read_write> density: array<atomic<u32>>;

const ONE: f32 = 65536.0;

@compute @workgroup_size(64)
fn splat(@builtin(global_invocation_id) id: vec3<u32>) {
    let n = P.misc.y;
    let p = id.x + id.y * 65535u * 64u;
    if (p >= n) {
        return;
    }
    let w = P.ldims.x;
    let h = P.ldims.y;
    let i = p % w;
    let j = (p / w) % h;
    let k = p / (w * h);
    let off = P.misc.x;
    let l0 = P.lorigin.w;
    var d = vec3<f32>(0.0, 0.0, 0.0);
    if (P.ldims.w == 3u) {
        d = vec3<f32>(u[off + p], u[off + n + p], u[off + 2u * n + p] - l0);
    } else {
        d.z = u[off + p] - l0;
    }
    let pad = P.slice.w;
    let q = vec3<f32>(f32(i) + pad + d.x / P.pitch.x, f32(j) + pad + d.y / P.pitch.y, f32(k) + pad + d.z / P.pitch.z);
    let b = floor(q);
    let f = q - b;
    let dims = vec3<i32>(P.gdims.xyz);
    for (var c = 0u; c < 8u; c = c + 1u) {
        let o = vec3<u32>(c & 1u, (c >> 1u) & 1u, (c >> 2u) & 1u);
        let wx = select(1.0 - f.x, f.x, o.x == 1u);
        let wy = select(1.0 - f.y, f.y, o.y == 1u);
        let wz = select(1.0 - f.z, f.z, o.z == 1u);
        let cell = vec3<i32>(b) + vec3<i32>(o);
        if (all(cell >= vec3<i32>(0)) && all(cell < dims)) {
            let idx = (u32(cell.z) * P.gdims.y + u32(cell.y)) * P.gdims.x + u32(cell.x);
            atomicAdd(&density[idx], u32(round((wx * wy) * wz * ONE)));
        }
    }
}
