// What each marker feels (`phyxel::simulation::reaction`,
// docs/model.md#what-a-marker-feels): the sum of the forces it applies
// over its footprint to the heights a submission ends in, the phyxels
// within its reach and the deepest penetration. One 64-wide workgroup per
// marker walks the marker's footprint only, after the submission's last
// step. Compiled after `common.wgsl`.

// The step the reactions are of, then 4 words a marker: its footprint's
// first column and row, and its numbers of columns and rows.
struct ReactionInfo {
    z_cur: u32,
    z_prev: u32,
    marker_base: u32,
    count: u32,
};

@group(0) @binding(0) var<uniform> P: Params;
@group(0) @binding(1) var<storage, read> heights: array<f32>;
@group(0) @binding(2) var<storage, read> markers: array<u32>;
@group(0) @binding(3) var<storage, read> info: ReactionInfo;
@group(0) @binding(4) var<storage, read> reach: array<vec4<u32>>;
// 4 words a marker: the summed force (per step, on the phyxels), the
// deepest R − d, the contacts, 0
@group(0) @binding(5) var<storage, read_write> felt: array<vec4<u32>>;

const WIDE: u32 = 64u;
// markers per row of the dispatch grid (a dispatch dimension's limit)
const ROW: u32 = 65535u;

var<workgroup> sums: array<f32, 64>;
var<workgroup> deepest: array<f32, 64>;
var<workgroup> counts: array<u32, 64>;

@compute @workgroup_size(64, 1, 1)
fn main(@builtin(workgroup_id) wg: vec3<u32>, @builtin(local_invocation_index) t: u32) {
    let k = wg.y * ROW + wg.x;
    // the whole workgroup leaves together (k is the workgroup's)
    if (k >= info.count) {
        return;
    }
    let m = marker_at(info.marker_base + k * 8u);
    let r = reach[k];
    let cells = r.z * r.w;
    var f = 0.0;
    var deep = 0.0;
    var n = 0u;
    for (var c = t; c < cells; c = c + WIDE) {
        let i = r.x + c % r.z;
        let j = r.y + c / r.z;
        let p = j * P.width + i;
        let z = heights[info.z_cur + p];
        let dz = z - heights[info.z_prev + p];
        let dzm = P.plane + z - m.z;
        let d = marker_distance(phyxel_x(i) - m.x, phyxel_y(j) - m.y, dzm, m.inv_f);
        if (d < m.radius) {
            f = f + marker_law(m, d, dzm, dz);
            deep = max(deep, m.radius - d);
            n = n + 1u;
        }
    }
    sums[t] = f;
    deepest[t] = deep;
    counts[t] = n;
    workgroupBarrier();
    for (var half = WIDE / 2u; half > 0u; half = half / 2u) {
        if (t < half) {
            sums[t] = sums[t] + sums[t + half];
            deepest[t] = max(deepest[t], deepest[t + half]);
            counts[t] = counts[t] + counts[t + half];
        }
        workgroupBarrier();
    }
    if (t == 0u) {
        felt[k] = vec4<u32>(bitcast<u32>(sums[0]), bitcast<u32>(deepest[0]), counts[0], 0u);
    }
}
