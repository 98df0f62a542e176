// One DPCM step for every phyxel: the laws of docs/model.md in the order and
// form of `phyxel::simulation::law` (markers, links, ground, integration), so
// the GPU and CPU backends agree to the bit. One invocation per phyxel; a 16×16
// workgroup is one marker tile. Compiled after `common.wgsl` (Params, the
// marker law) and `wrap.wgsl`.

// Per dispatch (a dynamic offset picks the step's entry).
struct StepInfo {
    // offsets (in floats) of z[n], z[n−1], z[n+1] in `heights`, of L[n], L[n+1] in `rest`
    z_cur: u32,
    z_prev: u32,
    z_next: u32,
    l_cur: u32,
    l_next: u32,
    // where this step's markers and tile lists start in `markers` (in words)
    marker_base: u32,
    tile_base: u32,
    // the step number this dispatch computes (for the failure report)
    step: u32,
};

const PLASTIC: u32 = 1u;
const SLOPE: u32 = 2u;
const PER_LINK: u32 = 4u;
const MAP_K0: u32 = 8u;
const MAP_Z0: u32 = 16u;
const MAP_THRESHOLD: u32 = 32u;
const MAP_MOBILE: u32 = 64u;

const GROUPED_EVERYWHERE: u32 = 0x100u;

const EDGE_FIXED: u32 = 0u;
const EDGE_FREE: u32 = 1u;
const EDGE_PERIODIC: u32 = 2u;

@group(0) @binding(0) var<uniform> P: Params;
@group(0) @binding(1) var<storage, read> model: array<f32>;
@group(0) @binding(2) var<storage, read_write> heights: array<f32>;
@group(0) @binding(3) var<storage, read_write> rest: array<f32>;
@group(0) @binding(4) var<storage, read> markers: array<u32>;
@group(0) @binding(5) var<storage, read_write> status: array<atomic<u32>, 4>;
@group(1) @binding(0) var<storage, read> S: StepInfo;

// What the branches depend on, as pipeline constants (the same values as
// P's flags, edge, grouped form, grid size, link count, quantised levels):
// specialised once per model. No branch reads the uniform P, directly or
// through arithmetic (clamps and selects instead): GpuSimulation::pipeline
// says why.
override FLAGS: u32 = 0u;
override EDGE: u32 = 0u;
override GROUPED: u32 = 0u;
override GROUPED_MIN_WIDTH: u32 = 0u;
override WIDTH: u32 = 1u;
override HEIGHT: u32 = 1u;
override LINKS: u32 = 0u;
override Q_MAX: u32 = 0u;

fn has(f: u32) -> bool {
    return (FLAGS & f) != 0u;
}

// The neighbour at (i + di, j + dj): its index, −1 for the rest height
// beyond a fixed or absorbing edge, −2 for none (a free edge).
fn neighbour(i: i32, j: i32, di: i32, dj: i32) -> i32 {
    let w = i32(WIDTH);
    let h = i32(HEIGHT);
    var x = i + di;
    var y = j + dj;
    if (x >= 0 && x < w && y >= 0 && y < h) {
        return y * w + x;
    }
    if (EDGE == EDGE_PERIODIC) {
        // wrapped by adding or taking whole sides, not by `%`: WGSL's `%` of
        // a negative number is exact, but the GLSL that naga writes for the
        // GL backend leaves it undefined, and Mesa's GL gave other phyxels
        x = wrap(x, w);
        y = wrap(y, h);
        return y * w + x;
    }
    if (EDGE == EDGE_FREE) {
        return -2;
    }
    return -1;
}

fn marker_force(i: u32, j: u32, z: f32, dz: f32, tile: u32) -> f32 {
    let px = phyxel_x(i);
    let py = phyxel_y(j);
    let first = markers[S.tile_base + tile];
    let last = markers[S.tile_base + tile + 1u];
    var f = 0.0;
    for (var k = first; k < last; k = k + 1u) {
        let m = marker_at(S.marker_base + markers[k] * 8u);
        let dzm = P.plane + z - m.z;
        let d = marker_distance(px - m.x, py - m.y, dzm, m.inv_f);
        if (d < m.radius) {
            f = f + marker_law(m, d, dzm, dz);
        }
    }
    return f;
}

// A phyxel's link potential y = Kn·z + Zn·Δz (`law::potential`); the rest
// potential beyond a fixed or absorbing edge.
fn potential(n: i32) -> f32 {
    if (n < 0) {
        return rounded(P.kn * P.l0) + rounded(P.zn * 0.0);
    }
    let z = heights[S.z_cur + u32(n)];
    let zp = heights[S.z_prev + u32(n)];
    return rounded(P.kn * z) + rounded(P.zn * (z - zp));
}

// Whether phyxel (i, j) sums its links in the grouped form
// (`GroupedLinks::at`): everywhere, or the interior of a wide enough grid.
fn grouped_at(i: u32, j: u32) -> bool {
    if (GROUPED == 0u) {
        return false;
    }
    if ((GROUPED & GROUPED_EVERYWHERE) != 0u) {
        return true;
    }
    return WIDTH >= GROUPED_MIN_WIDTH && i >= 1u && i + 1u < WIDTH && j >= 1u && j + 1u < HEIGHT;
}

// The grouped form's force (`GroupedLinks::force`): w·((W + E) + (N + S) − 4·y_i)
// over the axis, the same over the diagonals.
fn grouped_force(i: i32, j: i32) -> f32 {
    let yi4 = rounded(4.0 * potential(j * i32(P.width) + i));
    let s_axis = (potential(neighbour(i, j, -1, 0)) + potential(neighbour(i, j, 1, 0)))
        + (potential(neighbour(i, j, 0, 1)) + potential(neighbour(i, j, 0, -1)));
    let s_diag = (potential(neighbour(i, j, -1, 1)) + potential(neighbour(i, j, 1, 1)))
        + (potential(neighbour(i, j, -1, -1)) + potential(neighbour(i, j, 1, -1)));
    let axis = rounded(P.grouped_axis * (s_axis - yi4));
    let diagonal = rounded(P.grouped_diagonal * (s_diag - yi4));
    let mask = GROUPED & 0xFFu;
    if (mask == 0x0Fu) {
        return axis;
    }
    if (mask == 0xF0u) {
        return diagonal;
    }
    return axis + diagonal;
}

@compute @workgroup_size(16, 16, 1)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(workgroup_id) wg: vec3<u32>) {
    let i = gid.x;
    let j = gid.y;
    if (i >= WIDTH || j >= HEIGHT) {
        return;
    }
    // a step that failed keeps the last finite state: later steps do nothing
    if (atomicLoad(&status[0]) != 0u) {
        return;
    }
    let p = j * P.width + i;
    let z = heights[S.z_cur + p];
    let zp = heights[S.z_prev + p];
    let dz = z - zp;

    // 1. markers (unidirectional), in id order
    let mf = marker_force(i, j, z, dz, wg.y * P.tiles_x + wg.x);

    // 2. neighbours, with the edge rule: grouped where every kernel groups
    // them, else link by link in stencil order
    let grouped = grouped_at(i, j);
    var acc_k = 0.0;
    var acc_z = 0.0;
    var links = LINKS;
    if (grouped) {
        links = 0u;
    }
    for (var li = 0u; li < links; li = li + 1u) {
        let base = P.off_links + li * 4u;
        let di = i32(model[base]);
        let dj = i32(model[base + 1u]);
        let n = neighbour(i32(i), i32(j), di, dj);
        if (n == -2) {
            continue;
        }
        var zj = P.l0;
        var zpj = P.l0;
        if (n >= 0) {
            zj = heights[S.z_cur + u32(n)];
            zpj = heights[S.z_prev + u32(n)];
        }
        var wk = model[base + 2u];
        var wz = wk;
        if (has(PER_LINK)) {
            wk = model[P.off_wk + li * P.n + p];
            wz = model[P.off_wz + li * P.n + p];
        }
        let d = zj - z;
        var e = d;
        if (has(SLOPE)) {
            e = d - clamp(d, -P.slope, P.slope);
        }
        acc_k = acc_k + rounded(wk * e);
        acc_z = acc_z + rounded(wz * ((zj - zpj) - dz));
    }

    // 3. the ground
    var k0 = P.k0;
    var z0 = P.z0;
    var thr = P.threshold;
    var mobile = 1.0;
    if (has(MAP_K0)) { k0 = model[P.off_k0 + p]; }
    if (has(MAP_Z0)) { z0 = model[P.off_z0 + p]; }
    if (has(MAP_THRESHOLD)) { thr = model[P.off_threshold + p]; }
    if (has(MAP_MOBILE)) { mobile = model[P.off_mobile + p]; }
    var l = P.l0;
    if (has(PLASTIC)) {
        l = rest[S.l_cur + p];
        let lo = z - thr;
        let hi = z + thr;
        l = clamp(l, lo, hi);
        l = l + rounded(P.recovery * (P.l0 - l));
        rest[S.l_next + p] = l;
    }

    // 4. the new height
    var nb = rounded(P.kn * acc_k) + rounded(P.zn * acc_z);
    if (grouped) {
        nb = grouped_force(i32(i), i32(j));
    }
    let ground = rounded(-k0 * (z - l)) - rounded(z0 * dz);
    let f = ((ground + nb) + mf) * mobile;
    let z1 = (z + dz) + f;
    var stored = z1;
    if (Q_MAX != 0u) {
        // quantised storage (the paper's Fig. 6): the level nearest, ties to even
        let k = clamp(round(rounded((z1 - P.q_lo) * P.q_inv)), 0.0, f32(P.q_max));
        stored = P.q_lo + rounded(k * P.q_step);
    }
    heights[S.z_next + p] = stored;
    // NaN or infinite: the exponent all ones (compilers may fold `z1 − z1`)
    if ((bitcast<u32>(z1) & 0x7f800000u) == 0x7f800000u) {
        // the first failure wins: its step, then its phyxel and value
        loop {
            let r = atomicCompareExchangeWeak(&status[0], 0u, S.step);
            if (r.exchanged) {
                atomicStore(&status[1], p);
                atomicStore(&status[2], bitcast<u32>(z1));
                break;
            }
            if (r.old_value != 0u) {
                break;
            }
        }
    }
}
