// What the simulation's shaders share (each is compiled after this file):
// the model's parameters, products rounded as the CPU rounds them, the
// phyxel positions and the marker law of `phyxel::simulation::law::marker`.
// Each shader declares `P` (the Params uniform) and `markers` itself.

struct Params {
    width: u32,
    height: u32,
    links: u32,
    flags: u32,
    edge: u32,
    tiles_x: u32,
    n: u32,
    q_max: u32,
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
    q_lo: f32,
    q_step: f32,
    q_inv: f32,
    // offsets into `model` (in floats)
    off_links: u32,
    off_k0: u32,
    off_z0: u32,
    off_threshold: u32,
    off_mobile: u32,
    off_wk: u32,
    off_wz: u32,
    // the grouped link form (mask | GROUPED_EVERYWHERE, 0: link by link),
    // its weights, and the narrowest grid whose interior it covers
    grouped: u32,
    grouped_axis: f32,
    grouped_diagonal: f32,
    grouped_min_width: u32,
    _pad5: u32,
};

// A product rounded on its own before it is summed, as the CPU kernel does:
// the shader compiler may otherwise fuse `a·b + c` into one rounding, and the
// two backends would drift apart in chaotic, lightly damped models. The
// selector is a flag the host never sets, which the compiler cannot know.
const NEVER: u32 = 0x80000000u;
fn rounded(p: f32) -> f32 {
    return select(p, 0.0, (P.flags & NEVER) != 0u);
}

// World x of column i and y of row j (`Placement::x`, `Placement::y`).
fn phyxel_x(i: u32) -> f32 {
    return P.origin_x + (f32(i32(i)) + 0.5) * P.pitch_x;
}

fn phyxel_y(j: u32) -> f32 {
    return P.origin_y + (f32(i32(j)) + 0.5) * P.pitch_y;
}

// One marker's record in `markers` (8 words from `at`): position at n,
// radius R, per-step Km and Zm, 1/f, height velocity.
struct MarkerRecord {
    x: f32,
    y: f32,
    z: f32,
    radius: f32,
    km: f32,
    zm: f32,
    inv_f: f32,
    dz: f32,
};

fn marker_at(at: u32) -> MarkerRecord {
    var m: MarkerRecord;
    m.x = bitcast<f32>(markers[at]);
    m.y = bitcast<f32>(markers[at + 1u]);
    m.z = bitcast<f32>(markers[at + 2u]);
    m.radius = bitcast<f32>(markers[at + 3u]);
    m.km = bitcast<f32>(markers[at + 4u]);
    m.zm = bitcast<f32>(markers[at + 5u]);
    m.inv_f = bitcast<f32>(markers[at + 6u]);
    m.dz = bitcast<f32>(markers[at + 7u]);
    return m;
}

// The law's distance d = |(dx, dy, dz/f)| of a phyxel tip `dzm` above the marker.
fn marker_distance(dx: f32, dy: f32, dzm: f32, inv_f: f32) -> f32 {
    let t = dzm * inv_f;
    return sqrt(rounded(rounded(dx * dx) + rounded(dy * dy)) + rounded(t * t));
}

// The marker's force on a phyxel within its reach (d < R), whose velocity is dz:
// s·Km·(R − d) − Zm·(Δz_phyxel − Δz_marker), s = sign(dzm), −1 at 0.
fn marker_law(m: MarkerRecord, d: f32, dzm: f32, dz: f32) -> f32 {
    let s = select(-1.0, 1.0, dzm > 0.0);
    return rounded(s * m.km * (m.radius - d)) - rounded(m.zm * (dz - m.dz));
}
