// The volume seen (docs/gpu.md#drawing-a-volume): one ray a pixel through
// the density grid, as a ray-marched cloud of a channel (mode 0), as the
// material's surface at density ½ (mode 1), or as a colour-mapped slice
// (mode 2); the markers as spheres. The density comes from density.wgsl,
// the channel from the simulation's own displacement buffer.

@group(0) @binding(2) var<storage, read> density: array<u32>;
@group(0) @binding(3) var<storage, read> lut: array<u32, 256>;

struct VsOut {
    @builtin(position) pos: vec4<f32>,
};

@vertex
fn vs_main(@builtin(vertex_index) v: u32) -> VsOut {
    // one triangle covering the picture
    let x = f32((v << 1u) & 2u) * 2.0 - 1.0;
    let y = f32(v & 2u) * 2.0 - 1.0;
    var o: VsOut;
    o.pos = vec4<f32>(x, y, 0.0, 1.0);
    return o;
}

fn unpack(c: u32) -> vec3<f32> {
    return vec3<f32>(f32(c & 255u), f32((c >> 8u) & 255u), f32((c >> 16u) & 255u)) / 255.0;
}

fn cell(a: i32, b: i32, c: i32) -> f32 {
    let d = vec3<i32>(P.gdims.xyz);
    if (a < 0 || b < 0 || c < 0 || a >= d.x || b >= d.y || c >= d.z) {
        return 0.0;
    }
    return f32(density[(u32(c) * P.gdims.y + u32(b)) * P.gdims.x + u32(a)]) / 65536.0;
}

// the density at a world point, trilinear between cell centres
fn dens(q: vec3<f32>) -> f32 {
    let g = (q - P.gorigin.xyz) / P.pitch.xyz;
    let b = floor(g);
    let f = g - b;
    let i = vec3<i32>(b);
    let c00 = mix(cell(i.x, i.y, i.z), cell(i.x + 1, i.y, i.z), f.x);
    let c10 = mix(cell(i.x, i.y + 1, i.z), cell(i.x + 1, i.y + 1, i.z), f.x);
    let c01 = mix(cell(i.x, i.y, i.z + 1), cell(i.x + 1, i.y, i.z + 1), f.x);
    let c11 = mix(cell(i.x, i.y + 1, i.z + 1), cell(i.x + 1, i.y + 1, i.z + 1), f.x);
    return mix(mix(c00, c10, f.y), mix(c01, c11, f.y), f.z);
}

fn gradient(q: vec3<f32>) -> vec3<f32> {
    let h = P.pitch.xyz * 0.5;
    return vec3<f32>(
        dens(q + vec3<f32>(h.x, 0.0, 0.0)) - dens(q - vec3<f32>(h.x, 0.0, 0.0)),
        dens(q + vec3<f32>(0.0, h.y, 0.0)) - dens(q - vec3<f32>(0.0, h.y, 0.0)),
        dens(q + vec3<f32>(0.0, 0.0, h.z)) - dens(q - vec3<f32>(0.0, 0.0, h.z)),
    ) / (2.0 * h);
}

// the channel at the phyxel nearest to a world point of the lattice (its rest position)
fn channel(q: vec3<f32>) -> f32 {
    let l = round((q - P.lorigin.xyz) / P.pitch.xyz);
    let d = vec3<i32>(P.ldims.xyz);
    let i = clamp(vec3<i32>(l), vec3<i32>(0), d - vec3<i32>(1));
    let p = (u32(i.z) * P.ldims.y + u32(i.y)) * P.ldims.x + u32(i.x);
    let n = P.misc.y;
    let off = P.misc.x;
    var v = vec3<f32>(0.0, 0.0, 0.0);
    if (P.ldims.w == 3u) {
        v = vec3<f32>(u[off + p], u[off + n + p], u[off + 2u * n + p] - P.lorigin.w);
    } else {
        v.z = u[off + p] - P.lorigin.w;
    }
    switch P.misc.z {
        case 1u: { return v.x; }
        case 2u: { return v.y; }
        case 3u: { return v.z; }
        case 4u: { return dens(q); }
        default: { return length(v); }
    }
}

// a channel's value to [0, 1] of the colour table: a component over ±range, a size over [0, range]
fn shade_of(v: f32) -> vec3<f32> {
    let r = max(P.pitch.w, 1e-20);
    var t = v / r;
    if (P.misc.z >= 1u && P.misc.z <= 3u) {
        t = (v + r) / (2.0 * r);
    }
    return unpack(lut[u32(round(clamp(t, 0.0, 1.0) * 255.0))]);
}

fn lit(n: vec3<f32>, base: vec3<f32>, dir: vec3<f32>) -> vec3<f32> {
    let l = normalize(P.light.xyz);
    let diffuse = max(dot(n, l), 0.0);
    let h = normalize(l - dir);
    let spec = pow(max(dot(n, h), 0.0), 40.0) * 0.25;
    return base * (0.28 + 0.72 * diffuse) + vec3<f32>(spec);
}

@fragment
fn fs_main(in: VsOut) -> @location(0) vec4<f32> {
    let ndc = vec2<f32>(in.pos.x / P.size.x * 2.0 - 1.0, 1.0 - in.pos.y / P.size.y * 2.0);
    let tf = P.up.w;
    let dir = normalize(P.fwd.xyz + ndc.x * P.right.w * tf * P.right.xyz + ndc.y * tf * P.up.xyz);
    let eye = P.eye.xyz;
    // the backdrop: dark, lighter towards the top
    var colour = mix(vec3<f32>(0.06, 0.06, 0.07), vec3<f32>(0.16, 0.17, 0.19), 0.5 + 0.5 * ndc.y);
    // the grid's box
    let lo = P.gorigin.xyz - 0.5 * P.pitch.xyz;
    let hi = P.gorigin.xyz + (vec3<f32>(P.gdims.xyz) - 0.5) * P.pitch.xyz;
    let inv = 1.0 / dir;
    let ta = (lo - eye) * inv;
    let tb = (hi - eye) * inv;
    let t0 = max(max(min(ta.x, tb.x), min(ta.y, tb.y)), max(min(ta.z, tb.z), 0.0));
    let t1 = min(min(max(ta.x, tb.x), max(ta.y, tb.y)), max(ta.z, tb.z));
    // the nearest marker along the ray
    var tm = 1e30;
    var nm = vec3<f32>(0.0, 0.0, 1.0);
    for (var k = 0u; k < u32(P.slice.z); k = k + 1u) {
        let m = P.marks[k];
        let oc = eye - m.xyz;
        let b = dot(oc, dir);
        let c = dot(oc, oc) - m.w * m.w;
        let disc = b * b - c;
        if (disc > 0.0) {
            let t = -b - sqrt(disc);
            if (t > 0.0 && t < tm) {
                tm = t;
                nm = normalize(eye + t * dir - m.xyz);
            }
        }
    }
    var t_hit = 1e30;
    var hit = vec3<f32>(0.0, 0.0, 0.0);
    let mode = P.gdims.w;
    if (t1 > t0) {
        let steps = max(P.misc.w, 8u);
        let dt = (t1 - t0) / f32(steps);
        if (mode == 1u) {
            // the surface: the first crossing of density ½, refined by bisection
            let iso = P.gorigin.w;
            var a = t0;
            for (var s = 0u; s < steps; s = s + 1u) {
                let t = t0 + (f32(s) + 0.5) * dt;
                if (dens(eye + t * dir) >= iso) {
                    var lo_t = a;
                    var hi_t = t;
                    for (var r = 0u; r < 6u; r = r + 1u) {
                        let mid = 0.5 * (lo_t + hi_t);
                        if (dens(eye + mid * dir) >= iso) {
                            hi_t = mid;
                        } else {
                            lo_t = mid;
                        }
                    }
                    t_hit = hi_t;
                    break;
                }
                a = t;
            }
            if (t_hit < 1e29) {
                let q = eye + t_hit * dir;
                let g = gradient(q);
                let n = select(-normalize(g), -dir, dot(g, g) < 1e-12);
                var base = vec3<f32>(0.78, 0.62, 0.45);
                if (P.misc.z != 4u) {
                    base = shade_of(channel(q));
                }
                hit = lit(n, base, dir);
            }
        } else if (mode == 2u) {
            // the slice: the plane through the block, colour-mapped, the void dimmed
            let axis = u32(P.slice.x);
            let t = (P.slice.y - eye[axis]) / dir[axis];
            if (t > t0 && t < t1) {
                let q = eye + t * dir;
                let inside = dens(q);
                let c = shade_of(channel(q));
                t_hit = t;
                hit = mix(c * 0.18, c, smoothstep(0.3, 0.7, inside));
            }
        } else {
            // the cloud: front to back, each sample's opacity from the density there
            // and the channel's strength, lit by the density's gradient
            var acc = vec3<f32>(0.0, 0.0, 0.0);
            var alpha = 0.0;
            let cells = dt / min(P.pitch.x, min(P.pitch.y, P.pitch.z));
            for (var s = 0u; s < steps; s = s + 1u) {
                let t = t0 + (f32(s) + 0.5) * dt;
                if (t > tm || alpha > 0.98) {
                    break;
                }
                let q = eye + t * dir;
                let rho = clamp(dens(q), 0.0, 1.0);
                if (rho > 0.01) {
                    let v = channel(q);
                    var strength = clamp(abs(v) / max(P.pitch.w, 1e-20), 0.0, 1.0);
                    if (P.misc.z == 4u) {
                        strength = rho;
                    }
                    let a = 1.0 - exp(-P.light.w * rho * (0.08 + strength) * cells);
                    let g = gradient(q);
                    var c = shade_of(v);
                    if (dot(g, g) > 1e-6) {
                        c = lit(-normalize(g), c, dir);
                    }
                    acc = acc + (1.0 - alpha) * a * c;
                    alpha = alpha + (1.0 - alpha) * a;
                }
            }
            colour = acc + (1.0 - alpha) * colour;
            if (tm < 1e29) {
                colour = mix(colour, lit(nm, vec3<f32>(0.85, 0.85, 0.9), dir), 0.65 * (1.0 - alpha));
            }
            return vec4<f32>(colour, 1.0);
        }
    }
    if (tm < t_hit) {
        // a marker in front: a grey sphere, seen through a little
        let m = lit(nm, vec3<f32>(0.85, 0.85, 0.9), dir);
        if (t_hit < 1e29) {
            return vec4<f32>(mix(hit, m, 0.7), 1.0);
        }
        return vec4<f32>(mix(colour, m, 0.85), 1.0);
    }
    if (t_hit < 1e29) {
        return vec4<f32>(hit, 1.0);
    }
    return vec4<f32>(colour, 1.0);
}
