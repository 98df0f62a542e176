//! Marker forces, splatted per row over only the phyxels each marker can
//! reach (its footprint), never markers × phyxels.

use crate::geometry::Placement;
use crate::markers::ActiveMarker;
use crate::simulation::law;

/// For each band of `rows` rows, the indices (in marker order) of the
/// markers whose footprint reaches it.
pub fn bin_by_band(markers: &[ActiveMarker], placement: &Placement, rows: usize, bands: &mut Vec<Vec<u32>>) {
    let n = placement.height.div_ceil(rows);
    bands.resize_with(n, Vec::new);
    bands.iter_mut().for_each(Vec::clear);
    for (k, m) in markers.iter().enumerate() {
        let r = placement.rows_within(m.p[1], m.radius);
        if r.is_empty() {
            continue;
        }
        for b in r.start / rows..=(r.end - 1) / rows {
            bands[b].push(k as u32);
        }
    }
}

/// Sum the marker forces on row j into `force` (length W), from the heights
/// of that row at n and n−1.
#[inline(always)]
pub fn row_forces(force: &mut [f32], z: &[f32], zp: &[f32], j: usize, placement: &Placement, markers: &[ActiveMarker], bin: &[u32]) {
    force.fill(0.0);
    let y = placement.y(j);
    for &k in bin {
        let m = &markers[k as usize];
        let dy = y - m.p[1];
        if !(dy.abs() < m.radius) {
            continue;
        }
        let cols = placement.columns_within(m.p[0], m.radius);
        let (f, z, zp) = (&mut force[cols.clone()], &z[cols.clone()], &zp[cols.clone()]);
        let dzm = m.dz();
        for (c, ((f, &z), &zp)) in f.iter_mut().zip(z).zip(zp).enumerate() {
            let dx = placement.x(cols.start + c) - m.p[0];
            let dz = placement.plane + z - m.p[2];
            *f += law::marker(dx, dy, dz, m.flattening, m.radius, m.km, m.zm, z - zp, dzm);
        }
    }
}
