// What the step shaders of coats and volumes share about a lattice, compiled
// before each.

// v brought into [0, n) by whole turns (a stencil reaches at most 8
// phyxels, so a few turns suffice). Not `%`: WGSL's `%` of a negative
// number is exact, but the GLSL naga writes for the GL backend leaves it
// undefined, and Mesa's GL wrapped periodic edges elsewhere.
fn wrap(v: i32, n: i32) -> i32 {
    var x = v;
    loop {
        if (x >= 0) { break; }
        x = x + n;
    }
    loop {
        if (x < n) { break; }
        x = x - n;
    }
    return x;
}
