// One step of a volume of phyxels (docs/model.md#volumes-the-3d-dpcm), in
// the order and form of `phyxel::volume::step` and `phyxel::volume::law`:
// markers, links (grouped or link by link), the ground, the integration.
// One invocation per phyxel; a 16×4×4 workgroup first finds the markers
// that can reach its box of displaced phyxels, so each phyxel visits those
// alone, in the one summation order every kernel uses. Compiled after
// `wrap.wgsl`.

struct Params {
    width: u32,
    height: u32,
    depth: u32,
    // phyxels in the block, and in one layer
    n: u32,
    layer_n: u32,
    // a bit the host never sets (`r`)
    guard: u32,
    _pad1: u32,
    _pad2: u32,
    k0: f32,
    z0: f32,
    l0: f32,
    threshold: f32,
    recovery: f32,
    kn: f32,
    zn: f32,
    slope: f32,
    origin_x: f32,
    origin_y: f32,
    pitch_x: f32,
    pitch_y: f32,
    plane: f32,
    dz: f32,
    // the grouped form's class weights (axis, diagonal, vertical, vertical
    // edges, corners)
    w_axis: f32,
    w_diagonal: f32,
    w_vertical: f32,
    w_vertical_edges: f32,
    w_corners: f32,
    _pad3: f32,
    // offsets into `model` (in floats)
    off_links: u32,
    off_k0: u32,
    off_z0: u32,
    off_threshold: u32,
    off_mobile: u32,
    off_wk: u32,
    off_wz: u32,
    _pad4: u32,
};

// Per dispatch (a dynamic offset picks the step's entry).
struct StepInfo {
    // float offsets of component 0 of u[n], u[n−1], u[n+1] in `state`, and
    // of L[n], L[n+1] in `rest`; a component c lies c·n further
    u_cur: u32,
    u_prev: u32,
    u_next: u32,
    l_cur: u32,
    l_next: u32,
    // this step's markers, in summation order, 12 words each from `marker_base`
    marker_base: u32,
    marker_count: u32,
    // the step number this dispatch computes (for the failure report)
    step: u32,
};

// `VolumeParams::flags`
const PLASTIC: u32 = 1u;
const SLOPE: u32 = 2u;
const PER_LINK: u32 = 4u;
const MAP_K0: u32 = 8u;
const MAP_Z0_COLUMNS: u32 = 16u;
const MAP_THRESHOLD: u32 = 32u;
const MAP_MOBILE: u32 = 64u;
const MAP_Z0_PHYXELS: u32 = 128u;
const FREE: u32 = 256u;
const MAP_MOBILE_PHYXELS: u32 = 512u;

// The grouped form's classes (`phyxel::volume::coefficients`), and its reach
const AXIS: u32 = 1u;
const DIAGONAL: u32 = 2u;
const VERTICAL: u32 = 4u;
const VERTICAL_EDGES: u32 = 8u;
const CORNERS: u32 = 16u;
const GROUPED_EVERYWHERE: u32 = 0x100u;

// A face's rule, two bits per face (west, east, south, north, bottom, top)
const FACE_FIXED: u32 = 0u;
const FACE_FREE: u32 = 1u;
const FACE_PERIODIC: u32 = 2u;

// The markers one workgroup can hold a bit for; those beyond are visited
// by every phyxel (the sum is the same, only slower)
const CULLED: u32 = 8192u;

@group(0) @binding(0) var<uniform> P: Params;
@group(0) @binding(1) var<storage, read> model: array<f32>;
@group(0) @binding(2) var<storage, read_write> state: array<f32>;
@group(0) @binding(3) var<storage, read_write> rest: array<f32>;
@group(0) @binding(4) var<storage, read> markers: array<f32>;
@group(0) @binding(5) var<storage, read_write> status: array<atomic<u32>, 4>;
@group(1) @binding(0) var<storage, read> S: StepInfo;

// What the branches depend on, specialised once per model (as in the 2D
// step shader: no branch reads the uniform P).
override FLAGS: u32 = 0u;
override FACES: u32 = 0u;
override GROUPED: u32 = 0u;
override GROUPED_MIN_WIDTH: u32 = 0u;
override WIDTH: u32 = 1u;
override HEIGHT: u32 = 1u;
override DEPTH: u32 = 1u;
override LINKS: u32 = 0u;

fn has(f: u32) -> bool {
    return (FLAGS & f) != 0u;
}

// A product rounded on its own before it is summed, as the CPU kernel does
// (the compiler may otherwise fuse `a·b + c`): the selector reads a flag
// bit the host never sets.
const NEVER: u32 = 0x80000000u;
fn r(p: f32) -> f32 {
    return select(p, 0.0, (P.guard & NEVER) != 0u);
}

fn phyxel_x(i: u32) -> f32 {
    return P.origin_x + r((f32(i32(i)) + 0.5) * P.pitch_x);
}

fn phyxel_y(j: u32) -> f32 {
    return P.origin_y + r((f32(i32(j)) + 0.5) * P.pitch_y);
}

// World height of layer k at rest (`VolumeCoefficients::layer_z`).
fn layer_z(k: u32) -> f32 {
    return P.plane - r(f32(i32(DEPTH - 1u - k)) * P.dz);
}

// The components stepped: x, y, z (free) or z alone (pins), and where
// component a lies in a field.
fn first_component() -> u32 {
    if (has(FREE)) {
        return 0u;
    }
    return 2u;
}

fn slot(a: u32) -> u32 {
    return (a - first_component()) * P.n;
}

fn u_at(a: u32, p: u32) -> f32 {
    return state[S.u_cur + slot(a) + p];
}

fn up_at(a: u32, p: u32) -> f32 {
    return state[S.u_prev + slot(a) + p];
}

fn l0_of(a: u32) -> f32 {
    return select(0.0, P.l0, a == 2u);
}

// The neighbour at (i + di, j + dj, k + dk) under the faces' rules
// (`phyxel::volume::state::neighbour`): its index, −1 for a virtual phyxel
// at rest (beyond a fixed or absorbing face), −2 for none (a free face).
fn neighbour(i: u32, j: u32, k: u32, di: i32, dj: i32, dk: i32) -> i32 {
    let size = vec3<i32>(i32(WIDTH), i32(HEIGHT), i32(DEPTH));
    var at = vec3<i32>(i32(i) + di, i32(j) + dj, i32(k) + dk);
    var absent = false;
    var outside = false;
    for (var a = 0u; a < 3u; a = a + 1u) {
        if (at[a] < 0 || at[a] >= size[a]) {
            let face = 2u * a + select(0u, 1u, at[a] >= 0);
            let rule = (FACES >> (2u * face)) & 3u;
            if (rule == FACE_PERIODIC) {
                at[a] = wrap(at[a], size[a]);
            } else if (rule == FACE_FREE) {
                absent = true;
            } else {
                outside = true;
            }
        }
    }
    if (absent) {
        return -2;
    }
    if (outside) {
        return -1;
    }
    return (at.z * size.y + at.y) * size.x + at.x;
}

// A phyxel's link potential Kn·u + Zn·Δu (`law::potential`) of component
// a; the rest potential for a virtual phyxel or none.
fn potential(a: u32, n: i32) -> f32 {
    if (n < 0) {
        return r(P.kn * l0_of(a)) + r(P.zn * 0.0);
    }
    let z = u_at(a, u32(n));
    let zp = up_at(a, u32(n));
    return r(P.kn * z) + r(P.zn * (z - zp));
}

fn y3(a: u32, i: u32, j: u32, k: u32, di: i32, dj: i32, dk: i32) -> f32 {
    return potential(a, neighbour(i, j, k, di, dj, dk));
}

fn axis_sum(a: u32, i: u32, j: u32, k: u32, dk: i32) -> f32 {
    return (y3(a, i, j, k, -1, 0, dk) + y3(a, i, j, k, 1, 0, dk)) + (y3(a, i, j, k, 0, 1, dk) + y3(a, i, j, k, 0, -1, dk));
}

fn diagonal_sum(a: u32, i: u32, j: u32, k: u32, dk: i32) -> f32 {
    return (y3(a, i, j, k, -1, 1, dk) + y3(a, i, j, k, 1, 1, dk)) + (y3(a, i, j, k, -1, -1, dk) + y3(a, i, j, k, 1, -1, dk));
}

// Whether phyxel (i, j, k) is summed in the grouped form (`Grouped3::at`):
// everywhere, or in a grid wide enough wherever it lies on no free face the
// stencil reaches (the top and bottom only for a stencil linking layers).
fn grouped_at(i: u32, j: u32, k: u32) -> bool {
    if (GROUPED == 0u) {
        return false;
    }
    if ((GROUPED & GROUPED_EVERYWHERE) != 0u) {
        return true;
    }
    if (WIDTH < GROUPED_MIN_WIDTH) {
        return false;
    }
    let vertical = (GROUPED & (VERTICAL | VERTICAL_EDGES | CORNERS)) != 0u;
    var on = array<bool, 6>(i == 0u, i + 1u == WIDTH, j == 0u, j + 1u == HEIGHT, k == 0u, k + 1u == max(DEPTH, 1u));
    for (var f = 0u; f < 6u; f = f + 1u) {
        let free = ((FACES >> (2u * f)) & 3u) == FACE_FREE;
        if (free && (f < 4u || vertical) && on[f]) {
            return false;
        }
    }
    return true;
}

// The grouped form's force on component a (`Grouped3::force`): class by
// class, each w·(S − n·y_i), summed in the order of the classes.
fn grouped_force(a: u32, i: u32, j: u32, k: u32, p: u32) -> f32 {
    let yi = potential(a, i32(p));
    var f = 0.0;
    var first = true;
    if ((GROUPED & AXIS) != 0u) {
        let v = r(P.w_axis * (axis_sum(a, i, j, k, 0) - r(4.0 * yi)));
        f = v;
        first = false;
    }
    if ((GROUPED & DIAGONAL) != 0u) {
        let v = r(P.w_diagonal * (diagonal_sum(a, i, j, k, 0) - r(4.0 * yi)));
        f = select(f + v, v, first);
        first = false;
    }
    if ((GROUPED & VERTICAL) != 0u) {
        let v = r(P.w_vertical * ((y3(a, i, j, k, 0, 0, -1) + y3(a, i, j, k, 0, 0, 1)) - r(2.0 * yi)));
        f = select(f + v, v, first);
        first = false;
    }
    if ((GROUPED & VERTICAL_EDGES) != 0u) {
        let v = r(P.w_vertical_edges * ((axis_sum(a, i, j, k, -1) + axis_sum(a, i, j, k, 1)) - r(8.0 * yi)));
        f = select(f + v, v, first);
        first = false;
    }
    if ((GROUPED & CORNERS) != 0u) {
        let v = r(P.w_corners * ((diagonal_sum(a, i, j, k, -1) + diagonal_sum(a, i, j, k, 1)) - r(8.0 * yi)));
        f = select(f + v, v, first);
    }
    return f;
}

// The scaled norm of `law::norm`: (|e|, ê), |e| = 0 for the zero vector.
struct Norm {
    n: f32,
    dir: vec3<f32>,
};

fn norm(e: vec3<f32>) -> Norm {
    var out: Norm;
    let m = max(max(abs(e.x), abs(e.y)), abs(e.z));
    if (!(m > 0.0)) {
        out.n = 0.0;
        out.dir = vec3<f32>(0.0);
        return out;
    }
    let q = vec3<f32>(e.x / m, e.y / m, e.z / m);
    let s = sqrt((r(q.x * q.x) + r(q.y * q.y)) + r(q.z * q.z));
    out.n = r(m * s);
    out.dir = vec3<f32>(q.x / s, q.y / s, q.z / s);
    return out;
}

// One marker, 12 floats: position, R, per-step Km and Zm, 1/f, its
// displacement over the step (x, y, z).
struct MarkerRecord {
    c: vec3<f32>,
    radius: f32,
    km: f32,
    zm: f32,
    inv_f: f32,
    dc: vec3<f32>,
};

fn marker_at(m: u32) -> MarkerRecord {
    let at = S.marker_base + 12u * m;
    var out: MarkerRecord;
    out.c = vec3<f32>(markers[at], markers[at + 1u], markers[at + 2u]);
    out.radius = markers[at + 3u];
    out.km = markers[at + 4u];
    out.zm = markers[at + 5u];
    out.inv_f = markers[at + 6u];
    out.dc = vec3<f32>(markers[at + 7u], markers[at + 8u], markers[at + 9u]);
    return out;
}

// The force of one marker on the phyxel displaced to `pos` (rest x, y for
// pins), velocity `du`: `law::marker` (pins) or `volume::law::marker`
// (free). The w component says whether it reaches it (1) or not (0).
fn marker_force(m: MarkerRecord, pos: vec3<f32>, du: vec3<f32>) -> vec4<f32> {
    let rv = vec3<f32>(pos.x - m.c.x, pos.y - m.c.y, pos.z - m.c.z);
    let t = r(rv.z * m.inv_f);
    let d = sqrt((r(rv.x * rv.x) + r(rv.y * rv.y)) + r(t * t));
    if (!(d < m.radius)) {
        return vec4<f32>(0.0);
    }
    if (!has(FREE)) {
        let s_km = select(-m.km, m.km, 0.0 < rv.z);
        let f = r(s_km * (m.radius - d)) - r(m.zm * (du.z - m.dc.z));
        return vec4<f32>(0.0, 0.0, f, 1.0);
    }
    var n = vec3<f32>(0.0, 0.0, -1.0);
    if (d > 0.0) {
        n = vec3<f32>(rv.x / d, rv.y / d, t / d);
    }
    let vn = (r(n.x * (du.x - m.dc.x)) + r(n.y * (du.y - m.dc.y))) + r(n.z * (du.z - m.dc.z));
    let mag = r(m.km * (m.radius - d)) - r(m.zm * vn);
    return vec4<f32>(r(mag * n.x), r(mag * n.y), r(mag * n.z), 1.0);
}

// A float's order as an i32, for workgroup atomics: a < b ⇔ key(a) < key(b).
fn key(f: f32) -> i32 {
    let b = bitcast<i32>(f);
    return select(b ^ 0x7fffffff, b, b >= 0);
}

fn unkey(k: i32) -> f32 {
    return bitcast<f32>(select(k ^ 0x7fffffff, k, k >= 0));
}

var<workgroup> box_lo: array<atomic<i32>, 3>;
var<workgroup> box_hi: array<atomic<i32>, 3>;
var<workgroup> reaches: array<atomic<u32>, 256>;
var<workgroup> failed: u32;

@compute @workgroup_size(16, 4, 4)
fn main(
    @builtin(global_invocation_id) gid: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let i = gid.x;
    let j = gid.y;
    let k = gid.z;
    let inside = i < WIDTH && j < HEIGHT && k < DEPTH;
    let free = has(FREE);
    let a0 = first_component();
    let p = (k * HEIGHT + j) * WIDTH + min(i, WIDTH - 1u);

    // the phyxel's displaced position and velocity (pins: rest x and y)
    var u = vec3<f32>(0.0, 0.0, P.l0);
    var du = vec3<f32>(0.0);
    if (inside) {
        for (var a = a0; a < 3u; a = a + 1u) {
            u[a] = u_at(a, p);
            du[a] = u[a] - up_at(a, p);
        }
    }
    let pos = vec3<f32>(
        phyxel_x(i) + select(0.0, u.x, free),
        phyxel_y(j) + select(0.0, u.y, free),
        layer_z(min(k, DEPTH - 1u)) + u.z,
    );

    // the workgroup's box of displaced positions, and the markers that
    // can reach it (a bit each, in summation order)
    if (lid < 3u) {
        atomicStore(&box_lo[lid], 0x7fffffff);
        atomicStore(&box_hi[lid], -0x7fffffff - 1);
    }
    if (lid == 0u) {
        // a step that failed keeps the last finite state: later steps do nothing
        failed = atomicLoad(&status[0]);
    }
    atomicStore(&reaches[lid], 0u);
    workgroupBarrier();
    if (workgroupUniformLoad(&failed) != 0u) {
        return;
    }
    if (inside) {
        for (var a = 0u; a < 3u; a = a + 1u) {
            atomicMin(&box_lo[a], key(pos[a]));
            atomicMax(&box_hi[a], key(pos[a]));
        }
    }
    workgroupBarrier();
    let lo = vec3<f32>(unkey(atomicLoad(&box_lo[0])), unkey(atomicLoad(&box_lo[1])), unkey(atomicLoad(&box_lo[2])));
    let hi = vec3<f32>(unkey(atomicLoad(&box_hi[0])), unkey(atomicLoad(&box_hi[1])), unkey(atomicLoad(&box_hi[2])));
    let count = S.marker_count;
    let culled = min(count, CULLED);
    for (var m = lid; m < culled; m = m + 256u) {
        let rec = marker_at(m);
        // a phyxel the law reaches has |r| < R and |r_z/f| < R per axis
        // (d is at least each, to within its roundings): a margin of 1e-5
        let reach = rec.radius * 1.00001;
        let rlo = lo - rec.c;
        let rhi = hi - rec.c;
        let tlo = rlo.z * rec.inv_f;
        let thi = rhi.z * rec.inv_f;
        if (rlo.x < reach && rhi.x > -reach && rlo.y < reach && rhi.y > -reach && tlo < reach && thi > -reach) {
            atomicOr(&reaches[m / 32u], 1u << (m % 32u));
        }
    }
    workgroupBarrier();
    if (!inside) {
        return;
    }

    // 1. markers, in summation order
    var fm = vec3<f32>(0.0);
    for (var word = 0u; word * 32u < culled; word = word + 1u) {
        var bits = atomicLoad(&reaches[word]);
        loop {
            if (bits == 0u) { break; }
            let b = countTrailingZeros(bits);
            bits = bits & (bits - 1u);
            let f = marker_force(marker_at(word * 32u + b), pos, du);
            if (f.w != 0.0) {
                fm = vec3<f32>(fm.x + f.x, fm.y + f.y, fm.z + f.z);
            }
        }
    }
    for (var m = culled; m < count; m = m + 1u) {
        let f = marker_force(marker_at(m), pos, du);
        if (f.w != 0.0) {
            fm = vec3<f32>(fm.x + f.x, fm.y + f.y, fm.z + f.z);
        }
    }

    // 2. links: grouped, or link by link in stencil order
    var fnb = vec3<f32>(0.0);
    let col = j * WIDTH + i;
    if (grouped_at(i, j, k)) {
        for (var a = a0; a < 3u; a = a + 1u) {
            fnb[a] = grouped_force(a, i, j, k, p);
        }
    } else {
        var acc_k = vec3<f32>(0.0);
        var acc_z = vec3<f32>(0.0);
        for (var li = 0u; li < LINKS; li = li + 1u) {
            let base = P.off_links + li * 5u;
            let n = neighbour(i, j, k, i32(model[base]), i32(model[base + 1u]), i32(model[base + 2u]));
            if (n == -2) {
                continue;
            }
            var wk = model[base + 3u];
            var wz = wk;
            let layer_link = model[base + 4u];
            if (has(PER_LINK) && layer_link >= 0.0) {
                let ll = u32(layer_link);
                wk = model[P.off_wk + ll * P.layer_n + col];
                wz = model[P.off_wz + ll * P.layer_n + col];
            }
            var zj = vec3<f32>(0.0, 0.0, P.l0);
            var dzj = vec3<f32>(0.0);
            if (n >= 0) {
                for (var a = a0; a < 3u; a = a + 1u) {
                    zj[a] = u_at(a, u32(n));
                    dzj[a] = zj[a] - up_at(a, u32(n));
                }
            }
            if (has(SLOPE) && free) {
                // the slope threshold on the difference's norm (`volume::law::slope`)
                let dv = vec3<f32>(zj.x - u.x, zj.y - u.y, zj.z - u.z);
                // (selects, not branches, on what the uniform gives: see `pipeline`)
                let nr = norm(dv);
                let s = 1.0 - P.slope / nr.n;
                let e = select(vec3<f32>(0.0), vec3<f32>(r(dv.x * s), r(dv.y * s), r(dv.z * s)), nr.n > P.slope);
                for (var a = 0u; a < 3u; a = a + 1u) {
                    acc_k[a] = acc_k[a] + r(wk * e[a]);
                    acc_z[a] = acc_z[a] + r(wz * (dzj[a] - du[a]));
                }
            } else {
                for (var a = a0; a < 3u; a = a + 1u) {
                    let d = zj[a] - u[a];
                    var e = d;
                    if (has(SLOPE)) {
                        e = d - clamp(d, -P.slope, P.slope);
                    }
                    acc_k[a] = acc_k[a] + r(wk * e);
                    acc_z[a] = acc_z[a] + r(wz * (dzj[a] - du[a]));
                }
            }
        }
        for (var a = a0; a < 3u; a = a + 1u) {
            fnb[a] = r(P.kn * acc_k[a]) + r(P.zn * acc_z[a]);
        }
    }

    // 3. the ground (`volume::step::ground_at`, `volume::step::rest`)
    var k0 = P.k0;
    var z0 = P.z0;
    var thr = P.threshold;
    var mobile = 1.0;
    if (has(MAP_K0)) { k0 = model[P.off_k0 + col]; }
    if (has(MAP_Z0_COLUMNS)) { z0 = model[P.off_z0 + col]; }
    if (has(MAP_Z0_PHYXELS)) { z0 = model[P.off_z0 + p]; }
    if (has(MAP_THRESHOLD)) { thr = model[P.off_threshold + col]; }
    if (has(MAP_MOBILE)) { mobile = model[P.off_mobile + col]; }
    if (has(MAP_MOBILE_PHYXELS)) { mobile = model[P.off_mobile + p]; }
    var l = vec3<f32>(0.0, 0.0, P.l0);
    if (has(PLASTIC)) {
        for (var a = a0; a < 3u; a = a + 1u) {
            l[a] = rest[S.l_cur + slot(a) + p];
        }
        if (!free) {
            // the 2D clamp on z, its recovery always applied
            let lz = clamp(l.z, u.z - thr, u.z + thr);
            l.z = lz + r(P.recovery * (P.l0 - lz));
        } else {
            let e = vec3<f32>(u.x - l.x, u.y - l.y, u.z - l.z);
            let n2 = (r(e.x * e.x) + r(e.y * e.y)) + r(e.z * e.z);
            // the CPU skips the norm within the threshold; selects give the same
            let within = n2 < r(r(thr * thr) * 0.9999);
            let nr = norm(e);
            let moved = vec3<f32>(u.x - r(thr * nr.dir.x), u.y - r(thr * nr.dir.y), u.z - r(thr * nr.dir.z));
            l = select(l, moved, !within && nr.n > thr);
            let l0v = vec3<f32>(0.0, 0.0, P.l0);
            let recovered = vec3<f32>(
                l.x + r(P.recovery * (l0v.x - l.x)),
                l.y + r(P.recovery * (l0v.y - l.y)),
                l.z + r(P.recovery * (l0v.z - l.z)),
            );
            l = select(l, recovered, P.recovery > 0.0);
        }
        for (var a = a0; a < 3u; a = a + 1u) {
            rest[S.l_next + slot(a) + p] = l[a];
        }
    }

    // 4. integration (`law::integrate`), per component
    var bad = false;
    var bad_value = 0.0;
    for (var a = a0; a < 3u; a = a + 1u) {
        let ground = r(-k0 * (u[a] - l[a])) - r(z0 * du[a]);
        let f = r(((ground + fnb[a]) + fm[a]) * mobile);
        let v = (u[a] + du[a]) + f;
        state[S.u_next + slot(a) + p] = v;
        // NaN or infinite: the exponent all ones (compilers may fold `v − v`)
        if ((bitcast<u32>(v) & 0x7f800000u) == 0x7f800000u && !bad) {
            bad = true;
            bad_value = v;
        }
    }
    if (bad) {
        // the first failure wins: its step, then its phyxel and value
        loop {
            let x = atomicCompareExchangeWeak(&status[0], 0u, S.step);
            if (x.exchanged) {
                atomicStore(&status[1], p);
                atomicStore(&status[2], bitcast<u32>(bad_value));
                break;
            }
            if (x.old_value != 0u) {
                break;
            }
        }
    }
}
